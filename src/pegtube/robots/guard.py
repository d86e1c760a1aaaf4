"""The checks every robot link makes before it sends and after it reads, in one place.

A link never sends a target that is non-finite, too tilted or outside the box around its start
pose; it approaches a target in steps no larger than its limits (a Euclidean norm per cycle and a
speed over the measured period, the tool axis turning by a bounded angle); and it stops when the
measured pose does not follow its own model of the set-point (a runaway, a correction-mode
mismatch, a robot that ignores the set-points). Used by the KUKA RSI, UR RTDE and ROS 2 adapters,
which also share how their configurations are read from a cell file (:func:`config_from_mapping`).
"""

from __future__ import annotations

import math
import select
import time
from dataclasses import dataclass, fields
from typing import Any, TypeVar

from pegtube.control.robot import RobotError, ToolPose, pose_is_finite
from pegtube.control.safety import TrackingMonitor, limit_step
from pegtube.errors import PegtubeError


@dataclass(frozen=True)
class GuardLimits:
    """Lengths mm, angles deg, speeds per second.

    Attributes:
        max_step_mm, max_step_deg: largest change of the set-point per cycle.
        max_speed_mm_s: largest set-point speed (with the link's period).
        max_tilt_deg: largest tool tilt ever commanded.
        workspace_mm: half-size of the box around the start pose.
        track_tol_mm, track_tol_deg, track_lag_cycles, track_cycles: see
            :class:`pegtube.control.safety.TrackingMonitor`.
    """

    max_step_mm: float = 0.5
    max_step_deg: float = 0.5
    max_speed_mm_s: float = 50.0
    max_tilt_deg: float = 20.0
    workspace_mm: float = 60.0
    track_tol_mm: float = 1.0
    track_tol_deg: float = 1.0
    track_lag_cycles: int = 5
    track_cycles: int = 3


#: how long before a controller's next message is due a link stops sleeping and polls [s]. An
#: idle vCPU (or a laptop core in a power-saving state) woke up to 7 ms late for a blocking
#: receive here (p99 1.6 ms); polling the last moments cut that to 0.17 ms. It costs that much of
#: a core per cycle (1.5 ms of 12 ms).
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


def limits_of(config: Any) -> GuardLimits:
    """The :class:`GuardLimits` of a link's configuration (its fields of the same names)."""
    return GuardLimits(*(getattr(config, f.name) for f in fields(GuardLimits)))


C = TypeVar("C")


def config_from_mapping(cls: type[C], data: dict[str, Any], where: str, *, tuples: tuple[str, ...] = (),
                        none_if_empty: tuple[str, ...] = ()) -> C:
    """A link configuration from a cell file's table: unknown keys, lists and "" handled, errors prefixed.

    Args:
        tuples: fields given as TOML arrays (lists) that the dataclass holds as tuples.
        none_if_empty: fields where ``""`` means None (TOML has no null).
    """
    known = {f.name for f in fields(cls)}  # type: ignore[arg-type]
    bad = sorted(set(data) - known)
    if bad:
        raise PegtubeError(f"{where}: unknown keys {bad}; allowed: {', '.join(sorted(known))}")
    kw = dict(data)
    for k in tuples:
        if isinstance(kw.get(k), list):
            kw[k] = tuple(kw[k])
    for k in none_if_empty:
        if kw.get(k) == "":
            kw[k] = None
    try:
        return cls(**kw)
    except PegtubeError as exc:
        raise PegtubeError(f"{where}: {exc}") from None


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
        self.tracking = TrackingMonitor(limits.track_tol_mm, limits.track_tol_deg,
                                        limits.track_lag_cycles, limits.track_cycles)
        self.tracking.reset(start)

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
