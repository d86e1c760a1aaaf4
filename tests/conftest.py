import os
import sys
import time
from pathlib import Path

import pytest
from _pytest.runner import runtestprotocol

# the brute-force reference lives beside the tests
sys.path.insert(0, str(Path(__file__).parent))
os.environ.setdefault("MUJOCO_GL", "egl")


@pytest.fixture
def realtime_harness(request):
    """The test's thread, and every thread and process it starts, at real-time priority (when the
    kernel allows it): an emulated box or controller stands in for a device with its own CPU, and
    the cell is the robot's physics. Beside a busy host (CI, two CPU hogs) their threads at normal
    priority were held up for tens of milliseconds, which a real box never is. Back to normal after."""
    from pegtube.control.realtime import set_realtime_priority
    from pegtube.control.warmup import prepare_process

    prepare_process()  # the off-loop worker starts now, at normal priority, not inheriting this one
    before = os.sched_getscheduler(0), os.sched_getparam(0)
    said = set_realtime_priority(40, reset_on_fork=False)
    if "refused" in said:  # the end of the run says so: these tests then share the CPU with all else
        request.node.user_properties.append(("realtime_refused", said))
    yield
    try:
        os.sched_setscheduler(0, *before)
    except OSError:
        pass


def pytest_terminal_summary(terminalreporter):
    """The wall-clock episodes' loop figures at the end of every run (CI's log included), so the
    real-time claims in docs/realtime.md can be checked against each host the suite ran on. The
    tests record them with ``record_property("loop", ...)``; xdist carries them over."""
    reports = [rep for key in ("passed", "failed", "error") for rep in terminalreporter.stats.get(key, [])]
    lines = [value for rep in reports if rep.when == "call"
             for name, value in rep.user_properties if name == "loop"]
    if lines:
        terminalreporter.section("control loops against controllers on their own clock")
        for line in sorted(lines):
            terminalreporter.line(line)
    reruns = [value for rep in reports for name, value in rep.user_properties if name == "host_rerun"]
    refused = {value for rep in reports for name, value in rep.user_properties if name == "realtime_refused"}
    if refused:
        terminalreporter.section("real-time priority refused")
        terminalreporter.line("\n".join(sorted(refused)))
    timed = [value for rep in reports for name, value in rep.user_properties if name == "host_clock"]
    if timed:
        terminalreporter.section("wall-clock tests run again because the host took a vCPU")
        terminalreporter.line(f"{len(reruns)} attempt(s) run again, of {len(timed)} tests on the wall clock")
        for line in sorted(reruns):
            terminalreporter.line(line)


#: a ``host_clock`` test that failed while one vCPU lost at least this much to the hypervisor within
#: any HOST_WINDOW_S stretch of the attempt is run again, up to HOST_CLOCK_ATTEMPTS times. The
#: tightest deadline such a test keeps is 9 ms (an RSI answer, 0.75 of a 12 ms cycle); quiet hosts
#: here lose nothing (0 ticks in minutes); the CI host that failed four RSI tests at once lost
#: 0.5-0.8 s of each vCPU in one later 20 s episode, with a 207 ms stall of the simulated controller
HOST_STALL_S = 0.03
HOST_WINDOW_S = 1.0
HOST_CLOCK_ATTEMPTS = 4


def pytest_collection_modifyitems(items):
    """Every test of the real-time group keeps the wall clock against a peer on this computer:
    it is a ``host_clock`` test."""
    for item in items:
        group = item.get_closest_marker("xdist_group")
        if group is not None and group.args[:1] == ("realtime",):
            item.add_marker(pytest.mark.host_clock)


#: before running a disturbed test again, wait at most HOST_QUIET_WAIT_S for HOST_QUIET_SECONDS
#: seconds in a row in which no vCPU lost HOST_STALL_S (steal comes in stretches of minutes here,
#: with quiet seconds between bursts: three attempts in a row fell in one)
HOST_QUIET_WAIT_S = 60.0
HOST_QUIET_SECONDS = 3


def _wait_for_a_quiet_host() -> float:
    """Wait (up to HOST_QUIET_WAIT_S) for HOST_QUIET_SECONDS quiet seconds in a row; the time waited."""
    from pegtube.sim.wallclock import _steal_ticks

    tick_s = 1.0 / os.sysconf("SC_CLK_TCK")
    t0, quiet = time.monotonic(), 0
    while time.monotonic() - t0 < HOST_QUIET_WAIT_S and quiet < HOST_QUIET_SECONDS:
        a = _steal_ticks()
        time.sleep(HOST_WINDOW_S)
        b = _steal_ticks()
        if a is None or b is None:
            break
        lost = max(y - x for x, y in zip(a, b, strict=True)) * tick_s
        quiet = quiet + 1 if lost < HOST_STALL_S else 0
    return time.monotonic() - t0


@pytest.hookimpl(tryfirst=True)
def pytest_runtest_protocol(item, nextitem):
    """Run a ``host_clock`` test again when it failed while the host took the CPU.

    Its device emulator (an F/T box streaming at 1 kHz, an RSI controller on a 12 ms clock, a
    thread of the test's process or a process beside it) runs on this computer: when the
    hypervisor deschedules the vCPU (steal: seen at 11-23 % of the CPU for minutes), the box goes
    silent for tens of milliseconds or the controller stalls, and pegtube's checks rightly stop,
    which a device with a CPU of its own would not cause. The stolen time is measured during each
    attempt (``pegtube.sim.wallclock.StolenTime``); an attempt that fails while no vCPU lost
    HOST_STALL_S in a HOST_WINDOW_S stretch is reported at once, and no check of the test is
    changed. A disturbed attempt is run again once the host has had HOST_QUIET_SECONDS quiet
    seconds in a row (or after HOST_QUIET_WAIT_S). Every test run again is listed at the end of
    the run with what the host took.
    """
    if item.get_closest_marker("host_clock") is None:
        return None
    from pegtube.sim.wallclock import StolenTime

    item.ihook.pytest_runtest_logstart(nodeid=item.nodeid, location=item.location)
    reruns = []
    for attempt in range(1, HOST_CLOCK_ATTEMPTS + 1):
        item.user_properties = []  # what this attempt records (a loop's figures), not an earlier one's
        with StolenTime() as host:
            reports = runtestprotocol(item, nextitem=nextitem, log=False)
        burst = host.largest_burst_s(HOST_WINDOW_S)
        failed = any(r.failed for r in reports)
        if failed:
            for r in reports:
                r.sections.append(("host clock", f"attempt {attempt} failed; one vCPU lost up to "
                                                 f"{burst:.2f} s in {HOST_WINDOW_S:g} s to the host "
                                                 f"({max(host.total_s(), default=0.0):.2f} s in all)"))
        if not failed or burst < HOST_STALL_S or attempt == HOST_CLOCK_ATTEMPTS:
            break
        waited = _wait_for_a_quiet_host()
        reruns.append(("host_rerun", f"{item.nodeid}: attempt {attempt} failed while one vCPU lost "
                                     f"{burst:.2f} s in {HOST_WINDOW_S:g} s (then waited {waited:.0f} s "
                                     "for quiet seconds)"))
        item._initrequest()  # fresh fixtures for the next attempt
    # what the summary counts goes with the call's report, or the last one (a failed set-up has no call)
    last = next((r for r in reports if r.when == "call"), reports[-1])
    last.user_properties = [*last.user_properties, ("host_clock", attempt), *reruns]
    for r in reports:
        item.ihook.pytest_runtest_logreport(report=r)
    item.ihook.pytest_runtest_logfinish(nodeid=item.nodeid, location=item.location)
    return True
