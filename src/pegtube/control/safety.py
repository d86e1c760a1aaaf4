"""The checks that run under every control cycle: what the robot reports is never trusted blindly.

Each check is a small class with one job, so that the motion layer, the robot adapters and the
tests use the same code:

* :class:`CommandLimits`: nothing non-finite, too fast, too tilted or outside the workspace box
  is ever sent.
* :class:`ClockMonitor`: the robot's clock must advance.
* :class:`TrackingMonitor`: the measured pose must follow the commanded one (a stall, partial
  motion, a runaway, a controller that does not apply the corrections).
* :class:`FrozenDetector`: an F/T sensor that showed noise must keep showing it.
* :class:`SpikeGuard`: one-cycle spikes are rejected without slowing the force limit for real
  (gradual) forces.
* :class:`WallDeadline`, :class:`WrenchAge`, :class:`ForceLimit`, :class:`SearchBudget`: the
  episode's wall-clock deadline, the F/T sample's age, the force limit, a search's time budget.

The speeds near contact are chosen against the force limit (:class:`ForceBudget`, in
:mod:`pegtube.control.budget`). :class:`pegtube.control.cycle.Cycle` runs them all, in order, every
cycle. Every failed check raises :class:`pegtube.control.outcome.Abort` with its fault class.
"""

from __future__ import annotations

import math
import time
from collections import deque
from collections.abc import Callable

import numpy as np

from pegtube.control.budget import ForceBudget
from pegtube.control.config import SafetyConfig
from pegtube.control.outcome import Abort, FaultKind
from pegtube.control.robot import ToolPose, Wrench, pose_is_finite, tool_axis


def check_pose_finite(p: ToolPose, what: str = "measured pose") -> None:
    """Abort (no retract: the robot's state is unknown) on a non-finite pose."""
    if not pose_is_finite(p):
        raise Abort(f"the {what} is not finite ({p}): the robot link or its kinematics failed",
                    FaultKind.POSE, retract=False)


def check_wrench_finite(w: Wrench, what: str = "F/T reading") -> None:
    """Abort on a non-finite force or torque: a NaN must stop the robot, never pass a limit."""
    v = w.as_array()
    if not np.all(np.isfinite(v)) or not math.isfinite(w.age_s):
        raise Abort(f"the {what} is not finite ({np.array2string(v, precision=3)}): the F/T sensor "
                    "or its channel failed", FaultKind.SENSOR)


def axis_angle_deg(a: ToolPose, b: ToolPose) -> float:
    """Angle between the peg axes of two poses [deg]."""
    ta, tb = math.radians(a.tilt_deg), math.radians(b.tilt_deg)  # the spherical law of cosines
    c = math.cos(ta) * math.cos(tb) + math.sin(ta) * math.sin(tb) * math.cos(
        math.radians(a.azimuth_deg - b.azimuth_deg))
    return math.degrees(math.acos(max(-1.0, min(1.0, c))))


class CommandLimits:
    """Refuses a set-point that is non-finite, too fast, too tilted or outside the workspace box.

    The box is centred on the start pose: ``workspace_radius_mm`` horizontally, from
    ``floor_z_mm`` up to ``workspace_above_mm`` above the start.
    """

    def __init__(self, safety: SafetyConfig, start: ToolPose, floor_z_mm: float, period_s: float):
        self.s = safety
        self.start = start
        self.floor_z_mm = floor_z_mm
        self.top_z_mm = start.z_mm + safety.workspace_above_mm
        self.period_s = period_s

    def check(self, prev: ToolPose, new: ToolPose) -> None:
        s = self.s
        if not pose_is_finite(new):
            raise Abort(f"refusing a non-finite set-point {new}", FaultKind.POSE, retract=False)
        if new.tilt_deg > s.max_tilt_deg + 1e-9 or new.tilt_deg < -1e-6:
            raise Abort(f"refusing tilt {new.tilt_deg:.2f} deg: allowed 0 to {s.max_tilt_deg:g} deg",
                        FaultKind.WORKSPACE)
        dist = math.dist((new.x_mm, new.y_mm, new.z_mm), (prev.x_mm, prev.y_mm, prev.z_mm))
        if dist > s.max_speed_mm_s * self.period_s * (1 + 1e-6) + 1e-9:
            raise Abort(f"refusing a step of {dist:.3f} mm in one {1e3 * self.period_s:.1f} ms cycle "
                        f"(> {s.max_speed_mm_s:g} mm/s)", FaultKind.WORKSPACE)
        turn = axis_angle_deg(prev, new)
        if turn > s.max_turn_deg_s * self.period_s * (1 + 1e-6) + 1e-9:
            raise Abort(f"refusing a turn of {turn:.3f} deg in one cycle (> {s.max_turn_deg_s:g} deg/s)",
                        FaultKind.WORKSPACE)
        self.check_inside(new, "set-point")

    def check_inside(self, p: ToolPose, what: str) -> None:
        r = math.hypot(p.x_mm - self.start.x_mm, p.y_mm - self.start.y_mm)
        if r > self.s.workspace_radius_mm:
            raise Abort(f"workspace limit: the {what} is {r:.1f} mm from the start "
                        f"(allowed {self.s.workspace_radius_mm:g} mm)", FaultKind.WORKSPACE)
        if p.z_mm < self.floor_z_mm:
            raise Abort(f"workspace limit: the {what} is at z = {p.z_mm:.2f} mm, below the floor "
                        f"z = {self.floor_z_mm:.2f} mm", FaultKind.WORKSPACE)
        if p.z_mm > self.top_z_mm:
            raise Abort(f"workspace limit: the {what} is at z = {p.z_mm:.2f} mm, above "
                        f"z = {self.top_z_mm:.2f} mm", FaultKind.WORKSPACE)


class ClockMonitor:
    """The robot's clock must advance every cycle (a stalled link would otherwise hang us)."""

    def __init__(self, stall_cycles: int) -> None:
        self.stall_cycles = stall_cycles
        self._last: float | None = None
        self._stuck = 0

    def update(self, t_s: float) -> None:
        if not math.isfinite(t_s):
            raise Abort(f"the robot clock reads {t_s}", FaultKind.CLOCK, retract=False)
        if self._last is not None and t_s <= self._last:
            self._stuck += 1
            if self._stuck >= self.stall_cycles:
                raise Abort(f"the robot clock did not advance for {self._stuck} cycles (stuck at "
                            f"{t_s:.3f} s): the robot or its link stopped", FaultKind.CLOCK,
                            retract=False)
        else:
            self._stuck = 0
        self._last = t_s


class TrackingMonitor:
    """The measured pose must stay near one of the last few commanded poses.

    Taking the nearest of the last ``lag + 1`` set-points allows the robot's normal lag behind a
    moving set-point without widening the tolerance. ``cycles`` violations in a row stop the
    robot, without a retract: a robot that does not follow its commands should not be given
    more of them.
    """

    def __init__(self, tol_mm: float, tol_deg: float, lag_cycles: int, cycles: int) -> None:
        self.tol_mm, self.tol_deg, self.cycles = tol_mm, tol_deg, cycles
        self._cmds: deque[ToolPose] = deque(maxlen=lag_cycles + 1)
        self._bad = 0
        self.worst_mm = 0.0

    def reset(self, pose: ToolPose) -> None:
        self._cmds.clear()
        self._cmds.append(pose)
        self._bad = 0

    def commanded(self, pose: ToolPose) -> None:
        self._cmds.append(pose)

    def measured(self, m: ToolPose) -> None:
        if not self._cmds:
            self._cmds.append(m)
            return
        err_mm = min(math.dist((m.x_mm, m.y_mm, m.z_mm), (c.x_mm, c.y_mm, c.z_mm)) for c in self._cmds)
        err_deg = min(axis_angle_deg(m, c) for c in self._cmds)
        self.worst_mm = max(self.worst_mm, err_mm)
        if err_mm > self.tol_mm or err_deg > self.tol_deg:
            self._bad += 1
            if self._bad >= self.cycles:
                c = self._cmds[-1]
                raise Abort(
                    f"the robot does not follow its commands: measured ({m.x_mm:.3f}, {m.y_mm:.3f}, "
                    f"{m.z_mm:.3f}) mm / tilt {m.tilt_deg:.2f} deg, commanded ({c.x_mm:.3f}, "
                    f"{c.y_mm:.3f}, {c.z_mm:.3f}) mm / tilt {c.tilt_deg:.2f} deg, {err_mm:.3f} mm and "
                    f"{err_deg:.2f} deg off for {self._bad} cycles (a stall, partial motion, a "
                    "runaway, or corrections not applied as sent)", FaultKind.TRACKING, retract=False)
        else:
            self._bad = 0


class FrozenDetector:
    """Counts identical new F/T readings; ``samples`` in a row is a frozen sensor.

    What is compared is the device's own reading (:meth:`Wrench.device_reading`: an RDT box's
    counts, before the rotation into the base frame, whose rounding would make a repeated reading
    look new). A stale sample that says it is stale (``age_s`` > 0), or one with the same
    ``sequence`` as the last, is not a new reading: it is the age check's business.

    ``armed`` is set by the tare: always for a sensor that must show noise
    (``SafetyConfig.require_sensor_noise``, the default: the tare refuses one whose raw readings
    never change), else only if its readings changed during the tare (a noiseless simulated one).
    """

    def __init__(self, samples: int) -> None:
        self.samples = samples
        self.armed = False
        self._last: tuple[float, ...] | None = None
        self._seq: int | None = None
        self._same = 1

    def reset(self) -> None:
        """Forget the last reading (a stream that restarted: new sequence numbers)."""
        self._last, self._seq, self._same = None, None, 1

    def update(self, w: Wrench, period_s: float) -> None:
        if w.age_s > 0.5 * period_s:
            return
        if w.sequence is not None:
            if w.sequence == self._seq:
                return  # the same sample again, not a new identical one
            self._seq = w.sequence
        v = w.device_reading()
        if v == self._last:
            self._same += 1
            if self.armed and self._same >= self.samples:
                raise Abort(f"the F/T sensor is frozen: {self._same} identical readings in a row "
                            f"({', '.join(f'{x:g}' for x in v[:3])} as the device sent them) from a "
                            "sensor that must show noise", FaultKind.SENSOR)
        else:
            self._same = 1
        self._last = v


class SpikeGuard:
    """Rejects short spikes: a jump larger than ``jump_n`` counts only once it persists.

    A reading that jumps by more than ``jump_n`` from the last accepted value is replaced by that
    value for up to ``hold_cycles`` cycles. If the readings come back, it was a spike; if they
    stay away, the change is real and is accepted, ``hold_cycles`` late. Forces that change by less
    than ``jump_n`` per cycle pass unchanged, so the force limit sees them without delay. With
    ``hold_cycles = 2``, spikes of one and two readings are rejected, unless they come close
    together: a jump is also accepted once
    ``hold_cycles + 1`` of the last ``hold_cycles + 2`` readings jumped: a stiff contact that
    chatters (26, 3, 26, 32 N: one reading back between the jumps) is not a train of spikes, and
    holding it back let a loop push on into it (docs/design-notes.md#held-rise).
    """

    def __init__(self, jump_n: float, hold_cycles: int = 2) -> None:
        self.jump_n = jump_n
        self.hold_cycles = hold_cycles
        self._accepted: np.ndarray | None = None
        self._held = 0
        self._jumps: deque[bool] = deque(maxlen=hold_cycles + 2)
        self.rejected = 0

    def reset(self, value: np.ndarray | None = None) -> None:
        """Start over from ``value`` (the tared free-air reading, zeros) or from the next reading."""
        self._accepted = None if value is None else np.asarray(value, float).copy()
        self._held = 0
        self._jumps.clear()

    def filter(self, v: np.ndarray) -> np.ndarray:
        """The guarded value of a reading (force part checked), shape like ``v``."""
        if self._accepted is None or float(np.max(np.abs(v[:3] - self._accepted[:3]))) <= self.jump_n:
            if self._held:
                self.rejected += 1  # the readings came back: what was held was a spike
            self._accepted, self._held = v.copy(), 0
            self._jumps.append(False)
            return v
        self._held += 1
        self._jumps.append(True)
        if self._held > self.hold_cycles or sum(self._jumps) > self.hold_cycles:  # it persisted: real
            self._accepted, self._held = v.copy(), 0
            self._jumps.clear()
            return v
        return self._accepted.copy()


class WallDeadline:
    """No episode runs longer than ``seconds`` on this PC's clock (a robot whose clock runs but
    goes nowhere would otherwise keep the episode alive)."""

    def __init__(self, seconds: float) -> None:
        self.seconds = seconds
        self._t_end = time.monotonic() + seconds

    def check(self, phase: str) -> None:
        if time.monotonic() > self._t_end:
            raise Abort(f"episode wall-clock deadline ({self.seconds:g} s) passed in phase {phase}",
                        FaultKind.TIMEOUT)


class WrenchAge:
    """An F/T sample older than ``max_s`` is a sensor that stopped streaming; one older than
    ¾ of a cycle is stale: the cycle holds still and reads again."""

    def __init__(self, max_s: float, period_s: float) -> None:
        self.max_s, self.stale_s = max_s, 0.75 * period_s

    def check(self, raw: Wrench, filtered: Wrench) -> bool:
        """True if the sample is fresh enough to act on."""
        age = max(raw.age_s, filtered.age_s)
        if age > self.max_s:
            raise Abort(f"the F/T sample is {1e3 * age:.0f} ms old (allowed {1e3 * self.max_s:.0f}"
                        " ms): the sensor stopped streaming", FaultKind.SENSOR)
        return age <= self.stale_s


class ForceLimit:
    """The force magnitude above ``limit_n`` for two readings in a row (one is a spike), or
    twice over it at once, stops the robot."""

    def __init__(self, limit_n: float) -> None:
        self.limit_n = limit_n
        self._over = 0

    def check(self, magnitude_n: float, phase: str) -> None:
        self._over = self._over + 1 if magnitude_n > self.limit_n else 0
        if self._over >= 2 or magnitude_n > 2.0 * self.limit_n:
            raise Abort(f"force limit: {magnitude_n:.1f} N > {self.limit_n:g} N in {phase}",
                        FaultKind.FORCE_LIMIT)


class SearchBudget:
    """A cycle-time budget: the search gives up once the episode has run ``budget_s`` on the
    robot's clock, unless the insertion has begun (``after`` holds its phases)."""

    def __init__(self, budget_s: float | None, t_start_s: float, after: frozenset[str]) -> None:
        self.budget_s, self.t_start_s, self.after = budget_s, t_start_s, after

    def check(self, robot_time: Callable[[], float], phase: str) -> None:
        """``robot_time`` is read only when a budget applies."""
        if self.budget_s is None or phase in self.after:
            return
        if robot_time() - self.t_start_s > self.budget_s:
            raise Abort(f"timeout: the search budget of {self.budget_s:g} s is spent (phase {phase})",
                        FaultKind.TIMEOUT)


def limit_step(prev: ToolPose, target: ToolPose, max_mm: float, max_deg: float) -> ToolPose:
    """The pose one cycle from ``prev`` toward ``target``: at most ``max_mm`` of travel (Euclidean)
    and ``max_deg`` of turn of the tool axis, both scaled by the same fraction so the path stays
    straight. Used by the robot adapters, before anything is sent.
    """
    dist = math.dist((prev.x_mm, prev.y_mm, prev.z_mm), (target.x_mm, target.y_mm, target.z_mm))
    turn = axis_angle_deg(prev, target)
    s = 1.0
    if dist > max_mm:
        s = min(s, max_mm / dist)
    if turn > max_deg:
        s = min(s, max_deg / turn)
    if s >= 1.0:
        return target
    n0, n1 = tool_axis(prev.tilt_deg, prev.azimuth_deg), tool_axis(target.tilt_deg, target.azimuth_deg)
    ang = math.radians(turn)
    n = (math.sin((1 - s) * ang) * n0 + math.sin(s * ang) * n1) / math.sin(ang) if ang > 1e-12 else n1
    tilt = math.degrees(math.acos(max(-1.0, min(1.0, float(n[2])))))
    az = math.degrees(math.atan2(n[1], n[0])) % 360.0 if tilt > 1e-9 else target.azimuth_deg
    return ToolPose(prev.x_mm + s * (target.x_mm - prev.x_mm), prev.y_mm + s * (target.y_mm - prev.y_mm),
                    prev.z_mm + s * (target.z_mm - prev.z_mm), tilt, az)


__all__ = ["ClockMonitor", "CommandLimits", "ForceBudget", "ForceLimit", "FrozenDetector", "SearchBudget",
           "SpikeGuard", "TrackingMonitor", "WallDeadline", "WrenchAge", "axis_angle_deg",
           "check_pose_finite", "check_wrench_finite", "limit_step"]
