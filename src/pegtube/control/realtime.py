"""Keeping the robot's clock: how late the control loop was, and what makes it late.

A real controller does not wait for pegtube. A KUKA KRC sends an RSI packet every 12 ms and
counts every answer that misses its cycle (RSI breaks off after its ETHERNET object's Timeout,
100 late packets by default); a UR's servo script stops the arm when the set-points stop for its
watchdog time; a ROS 2 driver goes on publishing. So the loop measures itself on this PC's clock
(:class:`LoopTimer`): the gap between consecutive commands sent, per episode, with the garbage
collector's pauses, and reports it (:class:`LoopStats`) in every episode result.

What makes a Python loop late is mostly work done there for the first time (a numba kernel
loaded or compiled: 0.3-0.8 s; about 11 s with an empty cache) or work that is long by nature (a fit:
30-100 ms). The first is done before the link connects by :func:`pegtube.control.warmup.prepare`;
the second runs in a worker process while the loop holds (:mod:`pegtube.control.offloop`).
"""

from __future__ import annotations

import contextlib
import gc
import math
import os
import threading
import time
import weakref
from collections.abc import Iterator
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

#: a gap between two commands longer than this many periods counts as a late cycle
LATE_PERIODS = 2.0
#: how many late gaps a :class:`LoopStats` lists one by one (the count is always complete)
MAX_LATE_LISTED = 100
#: the control loop's default SCHED_FIFO priority (ros2_control's controller manager asks for 50)
DEFAULT_RT_PRIORITY = 50

#: threads that hand the control loop its data (see :func:`feeds_the_loop`)
_FEEDERS: weakref.WeakSet[threading.Thread] = weakref.WeakSet()
#: helper processes of the loop (see :func:`helps_the_loop`), by pid
_HELPERS: set[int] = set()
#: a helper process's niceness beside a loop at normal priority: it must not take the CPU from it
#: (with two CPU-bound processes beside them on 2 cores, a fit at the loop's priority left the loop
#: 38 ms without a command; at nice 10 the fit takes longer and the loop holds the robot meanwhile)
HELPER_NICE_BESIDE_NORMAL_LOOP = 10
#: the loop's scheduling (policy without reset-on-fork, parameters), once it is real-time
_LOOP_SCHED: tuple[int, os.sched_param] | None = None


def set_realtime_priority(priority: int, *, reset_on_fork: bool = True) -> str:
    """Run the calling thread at SCHED_FIFO ``priority`` (0: leave it as it is); what happened, in words.

    A loop that sleeps between a controller's messages at normal priority shares the CPU with
    everything else: with two CPU-bound processes on two cores it was, rarely, more than two
    cycles late. With real-time priority it is woken first. With ``reset_on_fork`` every thread
    and process started afterwards (the off-loop worker, a sensor client's thread) runs at normal
    priority (``SCHED_RESET_ON_FORK``, which the kernel applies to threads too). The kernel's
    real-time throttling (95 % of each second by default) still leaves the rest to other work.
    Refused without the privilege (``CAP_SYS_NICE``, an rtprio limit): then it says so.
    """
    if priority <= 0:
        return "normal priority"
    try:
        policy = os.SCHED_FIFO | (getattr(os, "SCHED_RESET_ON_FORK", 0) if reset_on_fork else 0)
        os.sched_setscheduler(0, policy, os.sched_param(priority))
    except (AttributeError, OSError) as exc:
        return (f"real-time priority {priority} refused ({exc}); running at normal priority: late cycles "
                "are likelier on a busy PC (see docs/realtime.md)")
    global _LOOP_SCHED
    _LOOP_SCHED = (os.SCHED_FIFO, os.sched_param(priority))
    for thread in list(_FEEDERS):
        _lift(thread)
    for pid in list(_HELPERS):
        _place(pid)
    return f"real-time priority {priority} (SCHED_FIFO)"


def feeds_the_loop(thread: threading.Thread) -> None:
    """Give a started thread that hands the control loop its data the loop's priority: now (the
    caller's if it is real-time, else the loop's if one has been made real-time: a worker started
    again from another thread), and whenever :func:`set_realtime_priority` runs later.

    The off-loop worker's reader thread is started before the loop has its priority. The
    interpreter lock knows no priorities: when that thread holds it and a CPU-bound process
    preempts it, the loop at SCHED_FIFO waits for the lock until the thread runs again (a
    priority inversion of a scheduler slice, 4-24 ms, the length of one or two 12 ms cycles).
    """
    _FEEDERS.add(thread)
    _lift(thread)


def helps_the_loop(pid: int) -> None:
    """Schedule a helper process of the loop (the off-loop worker) so that it never takes the CPU
    from the loop and is not starved by other work either: always at normal policy (never a
    real-time one it would inherit from a real-time thread that started it); nice 0 once the loop
    is real-time (the loop pre-empts it whatever its niceness, and by the kernel's weights a nice-10
    process beside four CPU-bound ones gets about 5 % of a core: a new worker beside three of them
    took more than 30 s to load its kernels); :data:`HELPER_NICE_BESIDE_NORMAL_LOOP` while the
    loop runs at normal priority. Again whenever :func:`set_realtime_priority` runs later."""
    _HELPERS.add(pid)
    _place(pid)


def loads_before_the_loop(pid: int) -> None:
    """A helper process started before any control loop runs (a worker loading its kernels while
    the link is not yet connected) at normal policy and nice 0: there is no loop yet to keep the
    CPU for, and at nice 10 beside two CPU-bound processes a worker took 24.6 s to load what it
    loads in 2-3 s at nice 0. Call :func:`helps_the_loop` once it is loaded (before the link
    connects), which gives it its place beside the loop."""
    with contextlib.suppress(AttributeError, OSError):
        os.sched_setscheduler(pid, os.SCHED_OTHER, os.sched_param(0))
    with contextlib.suppress(AttributeError, OSError):
        os.setpriority(os.PRIO_PROCESS, pid, 0)


def forget_helper(pid: int) -> None:
    """A helper process that has ended."""
    _HELPERS.discard(pid)


def _place(pid: int) -> None:
    nice = 0 if _LOOP_SCHED is not None else HELPER_NICE_BESIDE_NORMAL_LOOP
    with contextlib.suppress(AttributeError, OSError):  # not Linux, ended, or refused: as it was
        os.sched_setscheduler(pid, os.SCHED_OTHER, os.sched_param(0))
    with contextlib.suppress(AttributeError, OSError):
        os.setpriority(os.PRIO_PROCESS, pid, nice)


def _lift(thread: threading.Thread) -> None:
    """The calling thread's real-time scheduling (without reset-on-fork), or the loop's, to ``thread``."""
    tid = thread.native_id
    if tid is None or not thread.is_alive():
        return
    try:
        policy = os.sched_getscheduler(0) & ~getattr(os, "SCHED_RESET_ON_FORK", 0)
        param = os.sched_getparam(0)
        if policy not in (os.SCHED_FIFO, os.SCHED_RR):
            if _LOOP_SCHED is None:
                return
            policy, param = _LOOP_SCHED
        os.sched_setscheduler(tid, policy, param)
    except (AttributeError, OSError):
        pass  # not Linux, the thread has ended, or the kernel refuses: it stays as it was


@contextlib.contextmanager
def threads_inherit_priority() -> Iterator[None]:
    """Threads started inside this block run at the calling thread's real-time priority.

    :func:`set_realtime_priority` starts everything later at normal priority (``reset_on_fork``),
    but an F/T client's receiver thread is on the control path: at normal priority beside two
    CPU-bound processes it was held up for more than the sensor's ``max_age_s`` (20 ms), and the
    loop stopped on a stale sample the box had sent in time. So the sensor opens inside this
    block. Nothing happens if the caller is not real-time or the kernel refuses.
    """
    reset = getattr(os, "SCHED_RESET_ON_FORK", 0)
    try:
        policy = os.sched_getscheduler(0)
        param = os.sched_getparam(0)
    except (AttributeError, OSError):
        policy, param = 0, None
    if not reset or not policy & reset or param is None:
        yield
        return
    try:
        os.sched_setscheduler(0, policy & ~reset, param)
    except OSError:
        yield
        return
    try:
        yield
    finally:
        os.sched_setscheduler(0, policy, param)


@dataclass(frozen=True)
class LoopStats:
    """How well one episode's loop kept the robot's cycle, on this PC's clock.

    For a simulated cell whose clock waits for the controller the gaps are the computer's time per
    cycle (physics and control), not a real-time figure.

    Attributes:
        period_s: the robot's cycle [s].
        cycles: commands sent.
        max_gap_s, p99_gap_s, median_gap_s: between consecutive commands [s] (nan: < 2 commands).
            A gap is the wait for the robot's next state plus the loop's own work: a controller
            that sends late makes it longer too.
        late_cycles: gaps longer than :data:`LATE_PERIODS` periods.
        max_work_s, p99_work_s: the loop's own time per cycle, from the robot's state in hand to
            the next command sent [s]: what a controller waiting for the answer sees.
        gc_max_s: the longest garbage-collector pause during the episode [s].
        gc_collections: how many collections ran.
        worst_gap_phase, worst_work_phase: the phase of the longest gap, of the longest work.
        late_gaps: the late gaps one by one (the first :data:`MAX_LATE_LISTED`), each
            ``(end, length)`` [s], ``end`` on ``time.perf_counter``'s clock (CLOCK_MONOTONIC on
            Linux: one clock for every process of the machine), so that a test can hold each one
            against what the controller and the host did at that moment.
        clock_waits: the robot's clock waited for the loop (a simulated cell): the gaps are the
            computer's time per cycle, not a real-time figure, and the summary says so.
    """

    period_s: float
    cycles: int = 0
    max_gap_s: float = math.nan
    p99_gap_s: float = math.nan
    median_gap_s: float = math.nan
    late_cycles: int = 0
    max_work_s: float = math.nan
    p99_work_s: float = math.nan
    gc_max_s: float = 0.0
    gc_collections: int = 0
    worst_gap_phase: str = ""
    worst_work_phase: str = ""
    clock_waits: bool = False
    late_gaps: list[tuple[float, float]] = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    def describe(self) -> str:
        """One line for a summary."""
        if self.cycles < 2:
            return f"{self.cycles} command(s)"
        ms = 1e3
        return (f"{self.cycles} commands, gap median {ms * self.median_gap_s:.1f} ms, p99 "
                f"{ms * self.p99_gap_s:.1f} ms, max {ms * self.max_gap_s:.1f} ms "
                f"({self.max_gap_s / self.period_s:.2f} periods of {ms * self.period_s:.1f} ms), "
                f"{self.late_cycles} over {LATE_PERIODS:g} periods (longest in {self.worst_gap_phase}); "
                f"own work per cycle p99 {ms * self.p99_work_s:.2f} ms, max {ms * self.max_work_s:.1f} ms "
                f"(in {self.worst_work_phase}); longest GC pause {ms * self.gc_max_s:.1f} ms"
                + ("; the robot's clock waited for each command (a simulated cell): the computer's time "
                   "per cycle, not a real-time figure" if self.clock_waits else ""))


class LoopTimer:
    """Times the commands of one episode; :meth:`stop` gives the :class:`LoopStats`.

    :meth:`tick` is called right before each command goes out, :meth:`tock` when the robot's
    next state is in. Garbage-collector pauses are timed through :data:`gc.callbacks` while the
    timer runs.
    """

    def __init__(self, period_s: float) -> None:
        self.period_s = period_s
        self._times: list[float] = []
        self._back: list[float] = []
        self._phases: list[str] = []
        self._gc_start = 0.0
        self._gc_max = 0.0
        self._gc_n = 0
        self._running = False

    def start(self) -> LoopTimer:
        if not self._running:
            gc.callbacks.append(self._on_gc)
            self._running = True
        return self

    def tick(self, phase: str = "") -> None:
        self._times.append(time.perf_counter())
        self._phases.append(phase)

    def tock(self) -> None:
        self._back.append(time.perf_counter())

    def _on_gc(self, phase: str, info: dict[str, Any]) -> None:
        if phase == "start":
            self._gc_start = time.perf_counter()
        else:
            self._gc_max = max(self._gc_max, time.perf_counter() - self._gc_start)
            self._gc_n += 1

    def stats(self) -> LoopStats:
        """The figures so far."""
        n = len(self._times)
        if n < 2:
            return LoopStats(self.period_s, n, gc_max_s=self._gc_max, gc_collections=self._gc_n)
        t = np.asarray(self._times)
        gaps = np.diff(t)
        k = min(len(self._back), n - 1)  # each state received, to the command after it
        work = t[1:k + 1] - np.asarray(self._back[:k]) if k else np.full(1, math.nan)
        ph = self._phases
        late = np.flatnonzero(gaps > LATE_PERIODS * self.period_s)
        return LoopStats(self.period_s, n, float(gaps.max()), float(np.percentile(gaps, 99)),
                         float(np.median(gaps)), len(late),
                         float(np.nanmax(work)), float(np.nanpercentile(work, 99)), self._gc_max, self._gc_n,
                         ph[int(np.argmax(gaps)) + 1], ph[int(np.nanargmax(work)) + 1] if k else "",
                         late_gaps=[(float(t[i + 1]), float(gaps[i])) for i in late[:MAX_LATE_LISTED]])

    def stop(self) -> LoopStats:
        """Stop timing the garbage collector; the episode's figures."""
        if self._running:
            self._running = False
            try:
                gc.callbacks.remove(self._on_gc)
            except ValueError:
                pass
        return self.stats()
