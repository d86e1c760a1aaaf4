"""Refresh constraints.txt: resolve pyproject.toml's ranges afresh and pin what pip would install.

    make lock            # then: make verify-docs, to see whether the stored results still replay

Runs pip's resolver (``pip install --dry-run --ignore-installed --report``) for pegtube with every
extra the Makefile installs, without the old lock, and writes the exact versions it picked. Prints
what changed. MuJoCo is held at the version the stored campaigns ran on unless ``--mujoco`` names
another (a new MuJoCo changes simulated results: re-run the campaigns, then move it).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
LOCK = ROOT / "constraints.txt"
EXTRAS = "sim,logs,campaign,ros2,ros2-build,dev"


def read_lock(path: Path) -> dict[str, str]:
    """``name: version`` of a constraints file (comments and blank lines skipped)."""
    out = {}
    for line in path.read_text().splitlines():
        line = line.split("#", 1)[0].strip()
        if line:
            name, _, version = line.partition("==")
            out[name.strip().lower()] = version.strip()
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--mujoco", help="the MuJoCo version to pin (default: the one in the lock now)")
    a = ap.parse_args(argv)
    old = read_lock(LOCK) if LOCK.exists() else {}
    mujoco = a.mujoco or old.get("mujoco")
    with tempfile.TemporaryDirectory() as tmp:
        pins = Path(tmp, "mujoco.txt")
        names = ("mujoco", "mujoco-core", "mujoco-studio", "mujoco-studio-wasm")
        pins.write_text("".join(f"{n}=={mujoco}\n" for n in names) if mujoco else "")
        report = Path(tmp, "report.json")
        subprocess.run([sys.executable, "-m", "pip", "install", "--quiet", "--dry-run", "--ignore-installed",
                        "-e", f"{ROOT}[{EXTRAS}]", "-c", str(pins), "--report", str(report)], check=True)
        picked = json.loads(report.read_text())["install"]
    new = {i["metadata"]["name"].lower(): i["metadata"]["version"] for i in picked}
    new.pop("pegtube", None)
    head = [line for line in LOCK.read_text().splitlines() if line.startswith("#")] if LOCK.exists() else []
    LOCK.write_text("\n".join(head + [f"{n}=={v}" for n, v in sorted(new.items())]) + "\n")
    changed = [f"  {n}: {old.get(n, '-')} -> {new.get(n, '-')}" for n in sorted(old.keys() | new.keys())
               if old.get(n) != new.get(n)]
    print(f"{LOCK.name}: {len(new)} packages, {len(changed)} changed" + (":" if changed else ""))
    print("\n".join(changed))
    if changed:
        print("now run `make verify-docs`: it replays the stored results on the new versions")
    return 0


if __name__ == "__main__":
    sys.exit(main())
