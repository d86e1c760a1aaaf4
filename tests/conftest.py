import os
import sys
from pathlib import Path

import pytest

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
