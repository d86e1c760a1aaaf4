"""A full episode against a controller on its own clock, each side in a fresh process.

:func:`run_wallclock` starts the controller (``python -m pegtube.sim.serve``: the simulated cell
behind the real protocol, on the wall clock) and then ``pegtube insert --config`` against it, the
way a user brings up a cell, optionally with CPU-bound processes beside them and with an empty
numba cache (the first run after an install). It returns what both sides saw: the episode's
result (with the loop's command gaps) and the controller's report (late answers, a break-off,
the true force). ``benchmarks/loop_gaps.py`` prints it for every link; the tests require no gap
over two periods and no break-off.

Two things on this computer can make a gap that is not the loop's, and both are measured so that
each late gap is held against them (:func:`unexplained_gaps`): the simulated controller computes
the cell's physics between its sends and a contact-heavy cycle can make a send late (it lists its
late sends), and a virtual machine's vCPU can be descheduled by its host (the time the hypervisor
took is the ``steal`` column of ``/proc/stat``, sampled by :class:`StolenTime`; on this machine it
took 0.7 s of 10 s of CPU in one busy stretch). A real controller has a CPU of its own.
"""

from __future__ import annotations

import bisect
import contextlib
import json
import os
import subprocess
import sys
import tempfile
import threading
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


#: the steal column of /proc/stat is accounted at the next scheduler tick of the vCPU that lost the
#: time: a window is read this much later than its end [s]
STEAL_ACCOUNTING_S = 0.02


def _steal_ticks() -> list[int] | None:
    """Each CPU's stolen time so far, in clock ticks (None: no /proc/stat, or no steal column)."""
    try:
        with open("/proc/stat") as f:
            rows = [line.split() for line in f if line.startswith("cpu") and line[3:4].isdigit()]
        return [int(r[8]) for r in rows]
    except (OSError, IndexError, ValueError):
        return None


class StolenTime:
    """The CPU time the hypervisor took from this machine's vCPUs, sampled every ``interval_s``.

    A thread at SCHED_FIFO 90 (normal priority if that is refused) reads ``/proc/stat`` while the
    block runs; :meth:`during` is the most any one vCPU lost in a window. Zero on a machine that
    does not report steal (bare metal).
    """

    def __init__(self, interval_s: float = 0.005) -> None:
        self.interval_s = interval_s
        self.tick_s = 1.0 / os.sysconf("SC_CLK_TCK")
        self._t: list[float] = []
        self._ticks: list[list[int]] = []
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="stolen-time", daemon=True)

    def _run(self) -> None:
        with contextlib.suppress(OSError, AttributeError):
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(90))
        while not self._stop.is_set():
            ticks = _steal_ticks()
            if ticks is None:
                return
            self._t.append(time.perf_counter())
            self._ticks.append(ticks)
            self._stop.wait(self.interval_s)

    def __enter__(self) -> StolenTime:
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        self._thread.join(timeout=1.0)

    def during(self, t0: float, t1: float) -> float:
        """The most time one vCPU lost between ``t0`` and ``t1`` (perf_counter) [s]: from the last
        sample at or before ``t0`` to the first one :data:`STEAL_ACCOUNTING_S` after ``t1``."""
        if len(self._t) < 2:
            return 0.0
        i = max(0, bisect.bisect_right(self._t, t0) - 1)
        j = min(len(self._t) - 1, bisect.bisect_left(self._t, t1 + STEAL_ACCOUNTING_S))
        return self.tick_s * max(b - a for a, b in zip(self._ticks[i], self._ticks[j], strict=True))

    def largest_burst_s(self, window_s: float = 1.0) -> float:
        """The most time one vCPU lost in any ``window_s`` stretch of the block [s] (a stall that a
        device with a CPU of its own would not see, however little the block lost overall). Each
        stretch runs from the last sample before it, so a gap between two samples (the sampler's
        own vCPU taken) is inside the stretch that ends after it."""
        most, j = 0, 0
        for i in range(len(self._t)):
            while self._t[i] - self._t[j] > window_s:
                j += 1
            a = self._ticks[max(j - 1, 0)]
            most = max(most, *(y - x for x, y in zip(a, self._ticks[i], strict=True)))
        return self.tick_s * most

    def total_s(self) -> list[float]:
        """Each vCPU's stolen time over the whole block [s]."""
        if len(self._t) < 2:
            return []
        return [self.tick_s * (b - a) for a, b in zip(self._ticks[0], self._ticks[-1], strict=True)]


def unexplained_gaps(result: dict[str, Any]) -> list[dict[str, float]]:
    """The loop's late gaps that neither the controller nor the host explains.

    A gap over :data:`pegtube.control.realtime.LATE_PERIODS` periods is explained by the
    controller's late sends due in it (a send due one period before the gap began holds the gap
    up too) and by the most time one vCPU lost in it: what is left over two periods, past one
    clock tick of the steal count's resolution, is the loop's.

    Args:
        result: what :func:`run_wallclock` returned.

    Returns:
        one entry per unexplained gap: ``gap_s``, ``send_late_s`` and ``stolen_s`` in it.
    """
    from pegtube.control.realtime import LATE_PERIODS

    loop, peer, steal = result["insert"]["loop"], result["peer"], result["stolen"]
    period = loop["period_s"]
    sends = peer.get("late_sends", [])
    out = []
    for end, gap in loop.get("late_gaps", []):
        start = end - gap
        send_late = max((late for due, late in sends if start - period <= due <= end), default=0.0)
        stolen = steal.during(start, end) if steal is not None else 0.0
        tick = steal.tick_s if steal is not None else 0.0
        if gap > LATE_PERIODS * period + send_late + stolen + (tick if stolen else 0.0):
            out.append({"gap_s": gap, "send_late_s": send_late, "stolen_s": stolen})
    return out


def run_wallclock(cell_toml: str | Path, *, hogs: int = 0, hogs_from: str = "start",
                  cold_cache: bool = False,
                  offset_mm: tuple[float, float] = (-7.53, -7.2), seed: int = 0,
                  peer_rt_priority: int = 0, rt_priority: int | None = None,
                  env: dict[str, str] | None = None, timeout_s: float = 240.0,
                  workdir: str | Path | None = None, insert_args: tuple[str, ...] = ()) -> dict[str, Any]:
    """One episode through the cell file's link against its controller on the wall clock.

    Args:
        cell_toml: a cell file (surface_z_mm = 0 or touch_off; the addresses on 127.0.0.1).
        hogs: CPU-bound processes running beside both sides.
        hogs_from: ``"start"``: from before either side starts; ``"connect"``: from when pegtube
            says it connects (its kernels and worker loaded), through the episode: the loop under
            load, without the seconds of start-up they slow down.
        cold_cache: give ``pegtube insert`` an empty numba cache (``NUMBA_CACHE_DIR``).
        peer_rt_priority: SCHED_FIFO priority of the controller (a real one has a real-time OS).
        rt_priority: ``pegtube insert --rt-priority`` (None: its default).
        env: extra environment for both processes (ROS_DOMAIN_ID, ...).
        insert_args: more arguments for ``pegtube insert`` (``--log FILE.mcap``).

    Returns:
        ``{"insert": episode result (dict), "peer": controller report, "stolen": the host's
        :class:`StolenTime` over the run, "stdout", "stderr" and "returncode": pegtube's}``.
    """
    from pegtube.sim.serve import served_peer

    with tempfile.TemporaryDirectory(dir=workdir) as tmp:
        base_env = {**os.environ, **(env or {})}
        ins_env = dict(base_env)
        if cold_cache:
            ins_env["NUMBA_CACHE_DIR"] = str(Path(tmp, "numba-cache"))
        res, out, err = Path(tmp, "insert.json"), Path(tmp, "insert.out"), Path(tmp, "insert.err")
        deadline = time.monotonic() + timeout_s
        if hogs_from not in ("start", "connect"):
            raise ValueError(f"hogs_from={hogs_from!r}; allowed: 'start', 'connect'")
        with StolenTime() as stolen, contextlib.ExitStack() as load:
            if hogs_from == "start":
                load.enter_context(cpu_hogs(hogs))
            peer = load.enter_context(served_peer(
                cell_toml, tmp, seed=seed, offset_mm=offset_mm, rt_priority=peer_rt_priority,
                max_seconds=timeout_s, env=base_env, ready_within_s=timeout_s))
            with open(out, "w") as fo, open(err, "w") as fe:
                prio = [] if rt_priority is None else ["--rt-priority", str(rt_priority)]
                ins = subprocess.Popen([sys.executable, "-m", "pegtube.cli", "insert", "--config",
                                        str(cell_toml), "--save", str(res), *prio, *insert_args], stdout=fo,
                                       stderr=fe, env=ins_env)
                while "connecting to the" not in out.read_text():  # bound and listening
                    if ins.poll() is not None or time.monotonic() > deadline:
                        break
                    time.sleep(0.02)
                if hogs_from == "connect":
                    load.enter_context(cpu_hogs(hogs))
                peer.switch_on()
                ins.wait(timeout=max(1.0, deadline - time.monotonic()))
        report = peer.report
        return {"insert": json.loads(res.read_text()) if res.exists() else {},
                "peer": json.loads(report.read_text()) if report.exists() else {}, "stolen": stolen,
                "stdout": out.read_text(), "stderr": err.read_text(), "returncode": ins.returncode}
