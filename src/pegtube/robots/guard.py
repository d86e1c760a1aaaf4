"""The checks every robot link makes before it sends and after it reads, in one place.

A link never sends a target that is non-finite, too tilted or outside the box around its start
pose; it approaches a target in steps no larger than its limits (a Euclidean norm per cycle and a
speed over the measured period, the tool axis turning by a bounded angle); and it stops when the
measured pose does not follow its own model of the set-point (a runaway, a correction-mode
mismatch, a robot that ignores the set-points). Used by the KUKA RSI, UR RTDE and ROS 2 adapters,
whose configurations hold their limits as one :class:`GuardLimits` (``[robot.limits]`` in a cell
file, ``limits.*`` among the ROS 2 node's parameters).
"""

from __future__ import annotations

import math
import select
import time
from dataclasses import dataclass
from typing import Any

from pegtube.control.robot import RobotError, ToolPose, pose_is_finite
from pegtube.control.safety import TrackingMonitor, limit_step
from pegtube.errors import PegtubeError, check_number


@dataclass(frozen=True)
class GuardLimits:
    """What a robot link may send, and how closely the robot must follow. Lengths mm, angles deg,
    times s. The same for every link; the tracking times are counted in the link's own cycles
    (see docs/robots.md, "The link's limits", for why they are times).

    Attributes:
        max_step_mm, max_step_deg: largest change of the set-point per cycle.
        max_speed_mm_s: largest set-point speed (with the link's period).
        max_tilt_deg: largest tool tilt ever commanded.
        workspace_mm: half-size of the box around the start pose.
        track_tol_mm, track_tol_deg: the measured pose must stay this close to one of the
            set-points sent in the last ``track_lag_s`` ...
        track_lag_s: ... (how far the robot may lag behind its set-point) ...
        track_grace_s: ... or once it has been further for this long, the link stops (a
            runaway, a correction-mode mismatch, corrections not applied). Both are rounded up
            to whole cycles (:meth:`tracking_cycles`): at 12 ms 5 and 3 cycles, at 8 ms 8 and 4,
            at 2 ms 30 and 16. A measured step of more than twice the largest step sent stops
            the link at once.

    Raises:
        PegtubeError: naming the value and the allowed range.
    """

    max_step_mm: float = 0.5
    max_step_deg: float = 0.5
    max_speed_mm_s: float = 50.0
    max_tilt_deg: float = 20.0
    workspace_mm: float = 60.0
    track_tol_mm: float = 1.0
    track_tol_deg: float = 1.0
    track_lag_s: float = 0.06
    track_grace_s: float = 0.032

    def __post_init__(self) -> None:
        for name in ("max_step_mm", "max_step_deg", "max_speed_mm_s", "workspace_mm", "track_tol_mm",
                     "track_tol_deg"):
            check_number(name, getattr(self, name), lo=0.0, lo_open=True, hi=1e4)
        check_number("max_tilt_deg", self.max_tilt_deg, lo=0.0, hi=45.0, lo_open=True)
        check_number("track_lag_s", self.track_lag_s, lo=0.0, hi=1.0)
        check_number("track_grace_s", self.track_grace_s, lo=0.0, lo_open=True, hi=1.0)

    def tracking_cycles(self, period_s: float) -> tuple[int, int]:
        """(lag, count) in cycles of ``period_s`` for :class:`pegtube.control.safety.TrackingMonitor`:
        ``track_lag_s`` and ``track_grace_s`` rounded up to whole cycles (the count at least 1).

        >>> GuardLimits().tracking_cycles(0.012), GuardLimits().tracking_cycles(0.008)
        ((5, 3), (8, 4))
        """
        def cycles(t: float) -> int:
            return math.ceil(t / period_s - 1e-9)  # a whole number of cycles stays that, rounding aside

        return cycles(self.track_lag_s), max(1, cycles(self.track_grace_s))


#: the keys a link's table held before its limits became ``[robot.limits]``: where they are now
LIMITS_MOVED: dict[str, tuple[str, str, str]] = {
    **{name: ("limits", name, "") for name in ("max_step_mm", "max_step_deg", "max_speed_mm_s",
                                                "max_tilt_deg", "workspace_mm", "track_tol_mm",
                                                "track_tol_deg")},
    "track_lag_cycles": ("limits", "track_lag_s", ", in seconds (cycles x the link's period)"),
    "track_cycles": ("limits", "track_grace_s", ", in seconds (cycles x the link's period)"),
}


def check_limits(limits: object) -> None:
    """A link configuration's ``limits`` must be a :class:`GuardLimits`."""
    if not isinstance(limits, GuardLimits):
        raise PegtubeError(f"limits={limits!r}: a GuardLimits ([robot.limits] in a cell file)")


#: how long before a controller's next message is due a link stops sleeping and polls [s]: an
#: idle core wakes a blocking receive up late, polling the last moments does not (measured in
#: docs/realtime.md, "The links wait the way real-time loops do"). It costs that much of a core
#: per cycle.
POLL_BEFORE_S = 0.0015


def wait_readable(sock: Any, deadline: float, due: float | None, poll_s: float = POLL_BEFORE_S) -> bool:
    """Wait until ``sock`` is readable or ``deadline`` passes (``time.monotonic``); True if readable.

    Sleeps in ``select`` until ``poll_s`` before ``due`` (when the next message is expected), then
    polls until it comes or ``poll_s`` after ``due``, then sleeps again.
    """
    while True:
        now = time.monotonic()
        if due is not None and due - poll_s <= now <= due + poll_s:
            ready, _, _ = select.select([sock], [], [], 0.0)
            if ready:
                return True
            if now >= deadline:
                return False
            continue
        until = deadline if due is None or now > due + poll_s else min(deadline, due - poll_s)
        ready, _, _ = select.select([sock], [], [], max(0.0, until - now))
        if ready:
            return True
        if time.monotonic() >= deadline:
            return False


class GuardedLink:
    """What every robot link shares about its guard (a :class:`LinkGuard` in ``_guard`` once connected)."""

    _guard: LinkGuard

    @property
    def step_limits(self) -> tuple[float, float] | None:
        """The largest step the link sends in one cycle (mm, deg), once connected (see
        :func:`pegtube.control.robot.link_step_limits`)."""
        guard = getattr(self, "_guard", None)
        return guard.step_limits if guard is not None else None


class LinkGuard:
    """Target checks, step limiting and tracking of one link session.

    Args:
        start: the measured pose at connect (the workspace box is centred on it).
        limits: the limits.
        period_s: the link's cycle (for the speed limit).
        error: the link's error type (raised with ``retract = False`` for tracking faults).
        hint: appended to tracking errors (what to check on this robot).
    """

    def __init__(self, start: ToolPose, limits: GuardLimits, period_s: float,
                 error: type[RobotError], hint: str = "") -> None:
        self.start, self.lim, self.error, self.hint = start, limits, error, hint
        self.step_mm = min(limits.max_step_mm, limits.max_speed_mm_s * period_s)
        lag, count = limits.tracking_cycles(period_s)
        self.tracking = TrackingMonitor(limits.track_tol_mm, limits.track_tol_deg, lag, count)
        self.tracking.reset(start)

    @property
    def step_limits(self) -> tuple[float, float]:
        """The largest set-point step sent in one cycle: (travel [mm], turn of the tool axis [deg])."""
        return self.step_mm, self.lim.max_step_deg

    def check_target(self, pose: ToolPose) -> None:
        """Refuse a target that is non-finite, too tilted or outside the workspace box."""
        lim = self.lim
        if not pose_is_finite(pose):
            raise self.error(f"refusing a non-finite set-point {pose}")
        if pose.tilt_deg > lim.max_tilt_deg:
            raise self.error(f"refusing tilt {pose.tilt_deg:.2f} deg: max_tilt_deg = {lim.max_tilt_deg:g}")
        off = max(abs(pose.x_mm - self.start.x_mm), abs(pose.y_mm - self.start.y_mm),
                  abs(pose.z_mm - self.start.z_mm))
        if off > lim.workspace_mm:
            raise self.error(f"refusing a target {off:.1f} mm from the start pose: workspace_mm = "
                             f"{lim.workspace_mm:g}")

    def next_setpoint(self, setpoint: ToolPose, target: ToolPose) -> ToolPose:
        """One limited step from the current set-point toward the target; recorded for tracking."""
        nxt = limit_step(setpoint, target, self.step_mm, self.lim.max_step_deg)
        self.tracking.commanded(nxt)
        return nxt

    def measured(self, before: ToolPose, now: ToolPose) -> None:
        """Check a new measured pose: a runaway step at once, a divergence after a few cycles."""
        moved = math.dist((now.x_mm, now.y_mm, now.z_mm), (before.x_mm, before.y_mm, before.z_mm))
        if moved > 2.0 * self.step_mm + 0.05:
            self._stop(f"runaway: the robot moved {moved:.2f} mm in one cycle, more than twice the largest "
                       f"step ever sent ({self.step_mm:g} mm)")
        try:
            self.tracking.measured(now)
        except Exception as exc:
            self._stop(str(exc))

    def _stop(self, msg: str) -> None:
        err = self.error(msg + (f"; {self.hint}" if self.hint else ""))
        err.retract = False  # a robot that does not follow must not be sent further moves
        raise err
