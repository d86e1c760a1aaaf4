import os
import sys
from pathlib import Path

import pytest
from _pytest.runner import runtestprotocol

# the brute-force reference lives beside the tests
sys.path.insert(0, str(Path(__file__).parent))
os.environ.setdefault("MUJOCO_GL", "egl")


@pytest.fixture
def realtime_harness():
    """The test's thread, and every thread and process it starts, at real-time priority (when the
    kernel allows it): an emulated box or controller stands in for a device with its own CPU, and
    the cell is the robot's physics. Beside a busy host (CI, two CPU hogs) their threads at normal
    priority were held up for tens of milliseconds, which a real box never is. Back to normal after."""
    from pegtube.control.realtime import set_realtime_priority
    from pegtube.control.warmup import prepare_process

    prepare_process()  # the off-loop worker starts now, at normal priority, not inheriting this one
    before = os.sched_getscheduler(0), os.sched_getparam(0)
    set_realtime_priority(40, reset_on_fork=False)
    yield
    try:
        os.sched_setscheduler(0, *before)
    except OSError:
        pass


def pytest_terminal_summary(terminalreporter):
    """The wall-clock episodes' loop figures at the end of every run (CI's log included), so the
    real-time claims in docs/realtime.md can be checked against each host the suite ran on. The
    tests record them with ``record_property("loop", ...)``; xdist carries them over."""
    reports = terminalreporter.stats.get("passed", []) + terminalreporter.stats.get("failed", [])
    lines = [value for rep in reports if rep.when == "call"
             for name, value in rep.user_properties if name == "loop"]
    if lines:
        terminalreporter.section("control loops against controllers on their own clock")
        for line in sorted(lines):
            terminalreporter.line(line)


#: a test marked ``host_clock`` that failed while the hypervisor took at least this much of one
#: vCPU [s] is run again, up to HOST_CLOCK_ATTEMPTS times (quiet runs here: under 0.15 s; the
#: contended stretches that failed: 3.1-24 s)
HOST_DISTURBED_S = 1.0
HOST_CLOCK_ATTEMPTS = 3


@pytest.hookimpl(tryfirst=True)
def pytest_runtest_protocol(item, nextitem):
    """Run a ``host_clock`` test again when it failed while the host took the CPU.

    Its device emulator (an F/T box streaming at 1 kHz, a thread of the test's process) or simulated
    controller (a wall-clock peer) runs on this computer: when the hypervisor deschedules the vCPU
    (steal: seen at 11-23 % of the CPU for minutes), the box goes silent for tens of milliseconds or
    the controller stalls, and pegtube's checks rightly stop, which a device with a CPU of its own
    would not cause. The stolen time is measured during each attempt
    (``pegtube.sim.wallclock.StolenTime``); an attempt that fails with less than
    HOST_DISTURBED_S stolen is reported at once, and no check of the test is changed.
    """
    if item.get_closest_marker("host_clock") is None:
        return None
    from pegtube.sim.wallclock import StolenTime

    item.ihook.pytest_runtest_logstart(nodeid=item.nodeid, location=item.location)
    for attempt in range(1, HOST_CLOCK_ATTEMPTS + 1):
        with StolenTime() as host:
            reports = runtestprotocol(item, nextitem=nextitem, log=False)
        stolen = max(host.total_s(), default=0.0)
        failed = any(r.failed for r in reports)
        if not failed or stolen < HOST_DISTURBED_S or attempt == HOST_CLOCK_ATTEMPTS:
            break
        item._initrequest()  # fresh fixtures for the next attempt
    for r in reports:
        if attempt > 1 or (failed and stolen >= HOST_DISTURBED_S):
            r.sections.append(("host clock", f"attempt {attempt}; the host took {stolen:.2f} s of a vCPU "
                                             "during it"))
        item.ihook.pytest_runtest_logreport(report=r)
    item.ihook.pytest_runtest_logfinish(nodeid=item.nodeid, location=item.location)
    return True
