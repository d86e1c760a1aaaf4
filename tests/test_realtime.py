"""The loop's timing, the off-loop worker and the warm-up, without a robot on its own clock."""

import math
import os
import subprocess
import sys
import time

import pytest

import pegtube as pt
from pegtube.control import InsertionConfig, InsertionController
from pegtube.control.realtime import LoopStats, LoopTimer
from pegtube.errors import PegtubeError

# one worker runs every test that keeps a wall clock, one after another (make test: --dist
# loadgroup); the rest here (a fresh process's kernels, schedulers, exit statuses) run anywhere
wall_clock = pytest.mark.xdist_group("realtime")

PEG, TUBE = pt.Peg(9.42), pt.Tube(9.70, 12.65)


def test_loop_stats_count_the_gaps_over_two_periods_and_where_they_were():
    t = LoopTimer(0.012)
    t._times = [0.0, 0.012, 0.024, 0.060, 0.072, 0.110]  # gaps 12, 12, 36, 12, 38 ms
    t._back = [0.011, 0.023, 0.059, 0.071, 0.100]  # 1 ms of work a cycle, 10 ms before the last
    t._phases = ["tare", "tare", "rotate", "rotate", "insert", "insert"]
    s = t.stats()
    assert s.cycles == 6 and s.late_cycles == 2 and s.max_gap_s == pytest.approx(0.038)
    assert s.worst_gap_phase == "insert" and s.worst_work_phase == "insert"
    assert s.max_work_s == pytest.approx(0.010) and s.median_gap_s == pytest.approx(0.012)
    assert "2 over 2 periods" in s.describe() and "(longest in insert)" in s.describe()
    # each late gap by itself: where it ended on the host's clock and how long it was
    assert s.late_gaps == [(0.060, pytest.approx(0.036)), (0.110, pytest.approx(0.038))]
    assert LoopStats(0.012, 1).describe() == "1 command(s)" and math.isnan(LoopStats(0.012).max_gap_s)


def test_a_late_gap_is_explained_only_by_what_happened_during_it():
    from pegtube.sim.wallclock import StolenTime, unexplained_gaps

    host = StolenTime()
    host.tick_s = 0.01  # /proc/stat counts in ticks of 10 ms
    host._t = [0.0, 1.0, 1.2, 2.0, 2.2, 3.0, 3.2]
    # vCPU 1 lost 100 ms between 1.0 and 1.2, vCPU 0 20 ms between 2.0 and 2.2
    host._ticks = [[0, 0], [0, 0], [0, 10], [0, 10], [2, 10], [2, 10], [2, 10]]
    gaps = [(1.11, 0.110), (2.11, 0.110), (3.11, 0.110), (3.5, 0.030)]
    res = {"insert": {"loop": {"period_s": 0.012, "late_gaps": gaps}},
           "peer": {"late_sends": [(3.0, 0.090)]}, "stolen": host}
    left = unexplained_gaps(res)
    # the first gap: 110 ms within 24 ms + 100 ms stolen (+ a tick); the third: a send 90 ms late
    # in it; the second: 20 ms stolen does not make 110 ms; the fourth: a late send before it
    assert [round(g["gap_s"], 3) for g in left] == [0.110, 0.030]
    assert left[0]["stolen_s"] == pytest.approx(0.02) and left[1]["send_late_s"] == 0.0
    assert host.total_s() == [pytest.approx(0.02), pytest.approx(0.1)]
    # a burst is one vCPU's loss within a window (from the sample before it): 100 ms between the
    # samples at 1.0 and 1.2, seen in a 0.1 s window too (the sampler itself was held up)
    assert host.largest_burst_s(0.5) == pytest.approx(0.1) and host.largest_burst_s(0.1) == pytest.approx(0.1)
    host._ticks[2:] = [[0, 4], [0, 6], [2, 8], [2, 10], [2, 10]]  # the same 100 ms, spread thinly
    assert host.largest_burst_s(0.5) == pytest.approx(0.04)
    assert host.largest_burst_s(5.0) == pytest.approx(0.1)
    res["stolen"] = StolenTime()  # a machine that reports no stolen time: only the controller explains
    assert len(unexplained_gaps(res)) == 3


def test_the_timer_sees_a_garbage_collection():
    import gc

    t = LoopTimer(0.012).start()
    gc.collect()
    s = t.stop()
    assert s.gc_collections >= 1 and s.gc_max_s > 0.0
    gc.collect()
    assert t.stop().gc_collections == s.gc_collections  # stopped: no longer counting


@wall_clock
def test_every_episode_result_carries_the_loops_figures():
    from fakes import FakeRobot

    res = InsertionController(FakeRobot(PEG, TUBE, (-7.53, -7.2, 3.0)), PEG, TUBE,
                              InsertionConfig(surface_z_mm=0.0)).run()
    loop = res.loop
    assert res.success and loop["cycles"] == len(res.trace["time_s"])  # one command per recorded cycle
    assert loop["period_s"] == 0.012 and loop["max_gap_s"] >= loop["median_gap_s"] > 0.0
    # the fake's clock waits for each command: the summary must not read as a real-time figure
    assert loop["clock_waits"] and "not a real-time figure" in LoopStats(**loop).describe()
    wall = SlowWallClock()
    res = InsertionController(wall, PEG, TUBE, InsertionConfig(surface_z_mm=0.0, max_search_time_s=0.5)).run()
    assert not res.loop["clock_waits"] and "not a real-time" not in LoopStats(**res.loop).describe()


class SlowWallClock:
    """A robot on its own clock (paced to the wall clock) that counts its commands."""

    def __init__(self):
        from fakes import FakeRobot

        self.inner = FakeRobot(PEG, TUBE, (-7.53, -7.2, 3.0))
        self.inner.simulated_time = False
        self.cycles = 0

    def __getattr__(self, name):
        return getattr(self.inner, name)

    def cycle(self):
        self.inner.cycle()
        self.cycles += 1
        time.sleep(self.inner.period_s)


def _slow_square(x, delay_s):
    time.sleep(delay_s)
    return x * x


def _refuse(text):
    raise PegtubeError(text)


@wall_clock
def test_long_work_runs_off_the_loop_while_the_robot_is_held():
    """On a robot on its own clock, work of 0.3 s goes to the worker process while every cycle
    commands the hold; the answer, or the exception, comes back as if the call were local."""
    from pegtube.control.motions import Motions

    robot = SlowWallClock()
    m = Motions(robot, PEG, TUBE, InsertionConfig(surface_z_mm=0.0))
    assert not m.in_place
    m.start_episode()
    z0 = m.commanded.z_mm
    assert m.compute(_slow_square, 7, 0.3, what="a test job", contact=False) == 49
    held = m.res.extra["held_cycles"]
    assert held >= 0.3 / 0.012 * 0.5 and robot.cycles == held  # the robot was commanded meanwhile
    assert m.commanded.z_mm == z0  # and held where it was
    with pytest.raises(PegtubeError, match="refused in the worker"):
        m.compute(_refuse, "refused in the worker", what="a test job", contact=False)


def test_on_a_simulated_robot_long_work_runs_in_place():
    from fakes import FakeRobot
    from pegtube.control.motions import Motions

    robot = FakeRobot(PEG, TUBE, (-7.53, -7.2, 3.0))  # its clock waits for the controller
    m = Motions(robot, PEG, TUBE, InsertionConfig(surface_z_mm=0.0))
    m.start_episode()
    assert m.in_place and m.compute(_slow_square, 3, 0.0, what="x", contact=False) == 9
    assert robot.commands == 0 and "held_cycles" not in m.res.extra


def test_warm_up_loads_every_kernel_an_episode_uses_in_a_fresh_process():
    """After prepare_process, every compiled kernel that Python code of an episode calls (the
    geometry's entry points, whichever the parts, and the F/T filter) has its signature loaded:
    none is compiled or loaded inside the loop. Kernels called only from other kernels are compiled
    into them."""
    import re
    from pathlib import Path

    profile = (Path(pt.__file__).parent / "geometry" / "profile.py").read_text()
    entry = sorted(set(re.findall(r"K\.(\w+_many\w*)\(", profile)))
    assert entry == ["chamfer_depth_many", "exact_depth_many", "exact_depth_many_tilts", "paper_depth_many",
                     "peg_chamfer_depth_many"]
    code = f"""
import pegtube.geometry._kernels as K, pegtube.filters as F
from pegtube.control.warmup import prepare_process

rep = prepare_process()
missing = [n for n in {entry!r} if not getattr(K, n).signatures]
missing += [] if F.sosfilt_block.signatures else ["sosfilt_block"]
print("MISSING", missing, rep.worker_ready)
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    assert "MISSING [] True" in out.stdout, out.stdout


def test_a_thread_that_feeds_the_loop_runs_at_the_loops_priority():
    """The off-loop worker's reader, started before the loop has its priority, takes the
    interpreter lock to hand over answers: at normal priority it could hold the lock while a CPU
    hog runs and the loop waits. It follows the loop's priority; other threads keep theirs."""
    code = """
import os, threading
from pegtube.control import offloop
from pegtube.control.realtime import set_realtime_priority
worker = offloop.worker()
nice_before = os.getpriority(os.PRIO_PROCESS, worker._proc.pid)
reader = next(t for t in threading.enumerate() if t.name == "pegtube-offloop")
stop = threading.Event()
other = threading.Thread(target=stop.wait)
other.start()
said = set_realtime_priority(7)
print(said)
for tid in (reader.native_id, other.native_id):
    print(os.sched_getscheduler(tid) & ~os.SCHED_RESET_ON_FORK, os.sched_getparam(tid).sched_priority)
print(os.sched_getscheduler(worker._proc.pid), nice_before, os.getpriority(os.PRIO_PROCESS, worker._proc.pid))
stop.set()
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    said, reader, other, worker = out.stdout.strip().splitlines()
    if "refused" in said:  # no privilege: nothing was lifted, nothing pretends to be
        assert reader.split()[0] == str(os.SCHED_OTHER) and worker.split()[1:] == ["10", "10"]
        return
    assert said == "real-time priority 7 (SCHED_FIFO)"
    assert reader.split() == [str(os.SCHED_FIFO), "7"]
    assert other.split() == [str(os.SCHED_OTHER), "0"]  # not a feeder: left as it was
    policy, nice_before, nice_after = map(int, worker.split())
    assert policy & ~os.SCHED_RESET_ON_FORK == os.SCHED_OTHER  # the worker's numbers stay normal
    # beside a loop at normal priority the worker yields to it (nice 10); beside a real-time loop it
    # cannot take the loop's CPU, and at nice 10 other work starved it (seconds for a 0.1 s fit)
    assert (nice_before, nice_after) == (10, 0)


def test_a_worker_started_before_the_loop_loads_at_nice_0_then_yields_to_the_loop():
    """The episode's worker is started before the link connects (``prepare_process``): no loop
    runs yet, so it loads its kernels at nice 0 (at nice 10 beside two CPU-bound processes it took
    24.6 s to be ready, 2-3 s at nice 0), and takes its place beside a loop at normal priority,
    nice 10, before it says it is ready."""
    code = """
import os
from pegtube.control import offloop
w = offloop.worker(before_the_loop=True)
loading = os.getpriority(os.PRIO_PROCESS, w._proc.pid), w.ready.is_set()
assert offloop.prestart()
print(*loading, os.sched_getscheduler(w._proc.pid), os.getpriority(os.PRIO_PROCESS, w._proc.pid), w.compiled)
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    nice_loading, ready_then, policy, nice_ready, compiled = out.stdout.split()
    assert (nice_loading, ready_then) == ("0", "False")
    assert compiled == "0"  # its ready message says what it compiled: nothing, the cache is warm
    assert int(policy) & ~os.SCHED_RESET_ON_FORK == os.SCHED_OTHER
    assert nice_ready == "10"  # this process's loop is not real-time: the worker yields to it


def test_with_numbas_jit_switched_off_no_kernel_is_called_compiled_or_cached():
    """``NUMBA_DISABLE_JIT=1`` (a debugging set-up): ``prepare`` does not take the run for an empty
    cache, and the worker's ready message says nothing about the cache (it once said "from the
    cache")."""
    code = ("from pegtube.control.warmup import compiled_here, kernels_cached\n"
            "print(kernels_cached(), compiled_here())")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120,
                         env={**os.environ, "NUMBA_DISABLE_JIT": "1"})
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["True", "None"]


def test_a_worker_that_died_is_replaced_off_the_loop_and_the_new_reader_follows_the_loop():
    """A dead worker used to leave every later job to a thread of the loop's own process (numpy and
    numba holding the interpreter lock: late cycles), for the rest of the process's life (an
    action node serving goals for days). Now a job submitted after the death waits for a new
    worker, started from a helper thread, whose reader runs at the loop's priority; and
    ``prestart`` (before an episode connects) replaces a dead one and waits until it is ready."""
    code = """
import os, threading
from pegtube.control import offloop
from pegtube.control.realtime import set_realtime_priority
w0 = offloop.worker()
assert offloop.prestart()
said = set_realtime_priority(7, reset_on_fork=False)  # what it starts inherits SCHED_FIFO 7
w0._proc.kill(); w0._proc.wait()
print(offloop.submit(pow, 2, 10).result(timeout=60))
w1 = offloop.worker()
pid = w1._proc.pid
print(w1 is not w0, w1.alive, os.sched_getscheduler(pid), os.getpriority(os.PRIO_PROCESS, pid))
print(said)
readers = [t for t in threading.enumerate() if t.name == "pegtube-offloop" and t.is_alive()]
print(len(readers), os.sched_getscheduler(readers[0].native_id) & ~os.SCHED_RESET_ON_FORK)
print(any(t.name.startswith("pegtube-offloop-thread") for t in threading.enumerate()))
w1._proc.kill(); w1._proc.wait()
print(offloop.prestart(), offloop.worker() is not w1, offloop.worker().alive)
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    answer, replaced, said, readers, threaded, again = out.stdout.strip().splitlines()
    replaced, alive, policy1, nice1 = replaced.split()
    assert answer == "1024" and (replaced, alive) == ("True", "True")
    if "refused" not in said:  # the new worker at normal policy, at the weight of other work
        assert (int(policy1) & ~os.SCHED_RESET_ON_FORK, int(nice1)) == (os.SCHED_OTHER, 0)
    assert threaded == "False"  # no job ran in a thread of this process
    assert again == "True True True"
    n, policy = readers.split()
    assert n == "1"  # the dead worker's reader has ended
    if "refused" not in said:
        assert int(policy) == os.SCHED_FIFO


def test_a_worker_that_ends_under_a_job_says_how():
    """The job's error names the worker's exit (a signal or a status), so that a log says whether
    it was killed (an OOM kill, a crash in a kernel) or exited."""
    from pegtube.control.offloop import Worker

    w = Worker()
    try:
        assert w.ready.wait(120)
        with pytest.raises(RuntimeError, match=r"^the worker process ended \(exit status 3\)$"):
            w.submit(os._exit, 3).result(timeout=30)
        assert not w.alive and w.how_it_ended() == " (exit status 3)"
    finally:
        w.close()


def test_a_cancelled_jobs_late_answer_leaves_the_worker_answering():
    """A job given up on (its hold timed out, a partial turn's fit no longer needed) is answered
    later all the same; that answer once ended the worker's reader (InvalidStateError) and left
    a live worker nobody heard: every later job timed out (seen beside two CPU hogs)."""
    from pegtube.control.offloop import Worker

    w = Worker()
    try:
        assert w.ready.wait(120)
        slow = w.submit(time.sleep, 0.3)
        assert slow.cancel()
        assert w.submit(pow, 2, 10).result(timeout=30) == 1024 and w.alive
    finally:
        w.close()
