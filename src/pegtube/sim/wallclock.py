"""A full episode against a controller on its own clock, each side in a fresh process.

:func:`run_wallclock` starts the controller (``python -m pegtube.sim.serve``: the simulated cell
behind the real protocol, on the wall clock) and then ``pegtube insert --config`` against it, the
way a user brings up a cell, optionally with CPU-bound processes beside them and with an empty
numba cache (the first run after an install). It returns what both sides saw: the episode's
result (with the loop's command gaps) and the controller's report (late answers, a break-off,
the true force). ``benchmarks/loop_gaps.py`` prints it for every link; the tests require no gap
over two periods and no break-off.
"""

from __future__ import annotations

import contextlib
import json
import os
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

#: a CPU-bound process (what the tests put beside the episode)
HOG = "while True: pass"


@contextlib.contextmanager
def cpu_hogs(n: int) -> Iterator[list[subprocess.Popen[bytes]]]:
    """``n`` CPU-bound processes for the duration of the block."""
    procs = [subprocess.Popen([sys.executable, "-c", HOG]) for _ in range(n)]
    try:
        yield procs
    finally:
        for p in procs:
            p.kill()
        for p in procs:
            p.wait(timeout=5)


def run_wallclock(cell_toml: str | Path, *, hogs: int = 0, cold_cache: bool = False,
                  offset_mm: tuple[float, float] = (-7.53, -7.2), seed: int = 0,
                  peer_rt_priority: int = 0, rt_priority: int | None = None,
                  env: dict[str, str] | None = None, timeout_s: float = 240.0,
                  workdir: str | Path | None = None, insert_args: tuple[str, ...] = ()) -> dict[str, Any]:
    """One episode through the cell file's link against its controller on the wall clock.

    Args:
        cell_toml: a cell file (surface_z_mm = 0 or touch_off; the addresses on 127.0.0.1).
        hogs: CPU-bound processes running beside both sides.
        cold_cache: give ``pegtube insert`` an empty numba cache (``NUMBA_CACHE_DIR``).
        peer_rt_priority: SCHED_FIFO priority of the controller (a real one has a real-time OS).
        rt_priority: ``pegtube insert --rt-priority`` (None: its default).
        env: extra environment for both processes (ROS_DOMAIN_ID, ...).
        insert_args: more arguments for ``pegtube insert`` (``--log FILE.mcap``).

    Returns:
        ``{"insert": episode result (dict), "peer": controller report, "stdout", "stderr" and
        "returncode": pegtube's}``.
    """
    from pegtube.sim.serve import served_peer

    with tempfile.TemporaryDirectory(dir=workdir) as tmp:
        base_env = {**os.environ, **(env or {})}
        ins_env = dict(base_env)
        if cold_cache:
            ins_env["NUMBA_CACHE_DIR"] = str(Path(tmp, "numba-cache"))
        res, out, err = Path(tmp, "insert.json"), Path(tmp, "insert.out"), Path(tmp, "insert.err")
        deadline = time.monotonic() + timeout_s
        with cpu_hogs(hogs), served_peer(cell_toml, tmp, seed=seed, offset_mm=offset_mm,
                                         rt_priority=peer_rt_priority, max_seconds=timeout_s,
                                         env=base_env, ready_within_s=timeout_s) as peer:
            with open(out, "w") as fo, open(err, "w") as fe:
                prio = [] if rt_priority is None else ["--rt-priority", str(rt_priority)]
                ins = subprocess.Popen([sys.executable, "-m", "pegtube.cli", "insert", "--config",
                                        str(cell_toml), "--save", str(res), *prio, *insert_args], stdout=fo,
                                       stderr=fe, env=ins_env)
                while "connecting to the" not in out.read_text():  # bound and listening
                    if ins.poll() is not None or time.monotonic() > deadline:
                        break
                    time.sleep(0.02)
                peer.switch_on()
                ins.wait(timeout=max(1.0, deadline - time.monotonic()))
        report = peer.report
        return {"insert": json.loads(res.read_text()) if res.exists() else {},
                "peer": json.loads(report.read_text()) if report.exists() else {},
                "stdout": out.read_text(), "stderr": err.read_text(), "returncode": ins.returncode}
