"""One line that names the machine a figure was measured on (the benchmarks print it first)."""

from __future__ import annotations

import os
import platform


def cpu_model() -> str:
    """The CPU's model name (``/proc/cpuinfo`` on Linux), else what ``platform`` knows."""
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def machine_line() -> str:
    """CPU model, cores, architecture, Python and the numeric libraries' versions."""
    import numpy

    parts = [f"cpu: {cpu_model()}", f"{os.cpu_count()} cores", platform.machine(),
             f"python {platform.python_version()}", f"numpy {numpy.__version__}"]
    try:
        from importlib.metadata import version

        parts.append(f"mujoco {version('mujoco')}")
    except Exception:  # not installed: the line says less
        pass
    return ", ".join(parts)


#: the packages whose versions decide a simulated episode's numbers (or its campaign's running)
ENVIRONMENT_PACKAGES = ("numpy", "scipy", "numba", "mujoco", "mujoco-core", "dask", "distributed")


def git_commit() -> str:
    """The checkout's commit ("+dirty" with uncommitted changes), or "" outside a git checkout."""
    import subprocess
    from pathlib import Path

    here = Path(__file__).resolve().parent
    try:
        head = subprocess.run(["git", "-C", str(here), "rev-parse", "HEAD"], capture_output=True,
                              text=True, timeout=5)
        if head.returncode != 0:
            return ""
        dirty = subprocess.run(["git", "-C", str(here), "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True, timeout=5)
    except (OSError, subprocess.SubprocessError):
        return ""
    return head.stdout.strip() + ("+dirty" if dirty.stdout.strip() else "")


def environment() -> dict[str, str]:
    """What a stored result was made with: pegtube (and its commit), Python, the numeric
    libraries, MuJoCo, Dask, the CPU and the time (UTC). A result that replays differently
    elsewhere can then name what differs."""
    import datetime
    from importlib.metadata import PackageNotFoundError, version

    import pegtube

    env = {"date_utc": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
           "pegtube": pegtube.__version__, "git_commit": git_commit(),
           "python": platform.python_version()}
    for name in ENVIRONMENT_PACKAGES:
        try:
            env[name] = version(name)
        except PackageNotFoundError:
            env[name] = ""
    env.update({"cpu": cpu_model(), "cores": str(os.cpu_count()), "machine": platform.machine(),
                "system": platform.system()})
    return env
