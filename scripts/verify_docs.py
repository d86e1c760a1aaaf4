"""Replay a sample of every stored campaign under docs/ on this environment, and say what reproduces.

    make verify-docs                                   # 5 rows of every stored campaign
    python scripts/verify_docs.py --rows 2 docs/campaigns/compare.csv

Each sampled row (evenly spaced through its file) is run again from the campaign's stored spec
and compared field by field (``pegtube.campaign.compare``: identical; within a microsecond, a
millinewton, a nanometre; or different). The table names, per file, the versions this run differs
in from the ones the campaign recorded. Result files without a stored spec cannot be replayed and
are listed as such. Exit status 0 only if every sampled row is identical or within tolerance.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from pegtube._machine import cpu_model, environment
from pegtube.campaign import load_spec, make_trials, run_trial
from pegtube.campaign.compare import compare_rows, identical, version_differences
from pegtube.campaign.store import ResultStore, read_environments, row_key, spec_path
from pegtube.errors import PegtubeError

DOCS = Path(__file__).resolve().parent.parent / "docs"


def sample(n_rows: int, k: int) -> list[int]:
    """``k`` row indices spread evenly over ``n_rows`` (all of them if there are fewer)."""
    if n_rows <= k:
        return list(range(n_rows))
    return sorted({round(i * (n_rows - 1) / (k - 1)) for i in range(k)}) if k > 1 else [0]


def verify(path: Path, k: int) -> tuple[list[str], list[str], list[str]]:
    """Per sampled row: 'identical', 'within' or 'different'; the lines describing differences;
    the version differences."""
    rows = ResultStore(path).rows()
    trials = {t.key: t for t in make_trials(load_spec(path))}  # the spec read once, not per row
    kinds, notes = [], []
    for i in sample(len(rows), k):
        stored = rows[i]
        t0 = time.perf_counter()
        if row_key(stored) not in trials:
            raise PegtubeError(f"{path}: row {row_key(stored)} is not in the campaign's stored spec")
        new = run_trial(trials[row_key(stored)])
        diffs = compare_rows(new, stored)
        kind = "identical" if identical(new, stored) else "within" if not diffs else "different"
        kinds.append(kind)
        key = "/".join(map(str, row_key(stored)))
        print(f"  {path.name} row {key}: {kind} ({time.perf_counter() - t0:.1f} s)", flush=True)
        notes += [f"{path.name} {key}: {d.describe()}" for d in diffs[:3]]
    return kinds, notes, version_differences(read_environments(path), environment())


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("files", nargs="*", type=Path, help="results files (default: every CSV under docs/)")
    ap.add_argument("--rows", type=int, default=5, help="rows replayed per file (default 5)")
    a = ap.parse_args(argv)
    if a.rows < 1:
        print(f"verify_docs: --rows {a.rows}: give at least 1", file=sys.stderr)
        return 2
    files = a.files or sorted(DOCS.rglob("*.csv"))
    missing = [f for f in files if not f.is_file()]
    if missing:
        print(f"verify_docs: {missing[0]} does not exist", file=sys.stderr)
        return 2
    env = environment()
    print(f"cpu: {cpu_model()}; python {env['python']}, numpy {env['numpy']}, scipy {env['scipy']}, "
          f"numba {env['numba']}, mujoco {env['mujoco']}")
    table, notes, bad = [], [], 0
    for f in files:
        here = f.resolve()
        name = str(here.relative_to(DOCS.parent)) if here.is_relative_to(DOCS.parent) else str(f)
        if not spec_path(f).exists():
            dashes = f"{'-':>4s} {'-':>9s} {'-':>6s} {'-':>9s}"
            table.append(f"{name:48s} {dashes}  not replayable: no stored spec")
            continue
        kinds, n, versions = verify(f, a.rows)
        bad += kinds.count("different")
        notes += n
        table.append(f"{name:48s} {len(kinds):4d} {kinds.count('identical'):9d} {kinds.count('within'):6d} "
                     f"{kinds.count('different'):9d}  {'; '.join(versions) or 'the same versions'}")
    print(f"\n{'file':48s} {'rows':>4s} {'identical':>9s} {'within':>6s} {'different':>9s}  versions")
    print("\n".join(table))
    if notes:
        print("\nwhat differs (up to three fields a row):")
        print("\n".join(f"  {n}" for n in notes))
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
