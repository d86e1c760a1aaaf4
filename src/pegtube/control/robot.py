"""The robot protocol: what the controller needs from a position-controlled robot with an F/T sensor.

It is written for an industrial arm driven through a cyclic external interface (KUKA RSI, ABB EGM,
UR RTDE, Fanuc DPM, ...). Every ``period_s`` the controller reads the tool pose (the robot's own
forward kinematics, where the depth comes from) and the wrench, then sends the next Cartesian
set-point. The simulated cell and the real adapters implement it. The controller imports nothing
else.

Frames and units: the robot base frame, z up along the tube axis. Millimetres, degrees, newtons,
newton-metres. The tool centre point is the peg's bottom-cap centre. The tool orientation is
given as a tilt from vertical and the azimuth of the lean, with no spin about the tool axis:
R = Rz(azimuth) Ry(tilt) Rz(-azimuth). So a rotation sweep makes the peg roll on the edge
instead of scrubbing it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np


@dataclass(frozen=True)
class ToolPose:
    """Tool pose in the robot base frame.

    Attributes:
        x_mm, y_mm, z_mm: position of the peg's bottom-cap centre [mm].
        tilt_deg: tilt of the peg axis from vertical [deg].
        azimuth_deg: azimuth of the lean (the lowest rim point), counter-clockwise from +x [deg].
    """

    x_mm: float
    y_mm: float
    z_mm: float
    tilt_deg: float = 0.0
    azimuth_deg: float = 0.0

    def moved(self, **changes: float) -> ToolPose:
        """A copy with some fields changed."""
        return ToolPose(**{**self.__dict__, **changes})


@dataclass(frozen=True)
class Wrench:
    """Force and torque that the environment applies to the tool, in the base frame, the
    moments about the tool point (a UR's TCP wrench; an external sensor's are moved there by its
    mount offset, :mod:`pegtube.sensors.combined`).

    ``force_n[2] > 0`` means the tube pushes the peg up.

    Attributes:
        force_n, torque_nm: [N], [N m].
        age_s: how old the sample is at the time it is read [s]. A source that knows (an
            external sensor with its own stream, a ROS message stamp) sets it; a reading that
            arrives in the same packet as the pose is fresh (0). The controller holds still on a
            stale sample and stops on one older than its limit.
        raw: the device's own reading, before any rotation, scaling or unit change (an RDT
            box's integer counts; the numbers of an RSI packet or a ROS message as they came),
            or None (then the force and torque are what the device gave). The frozen-sensor
            check compares these: a frozen box repeats its counts, but its counts rotated into
            the base frame by a pose that moves by micrometres differ in the last digits.
        sequence: the device's sample number, when it has one: a reading with the same number
            as the last is not a new sample.
    """

    force_n: tuple[float, float, float]
    torque_nm: tuple[float, float, float]
    age_s: float = 0.0
    raw: tuple[float, ...] | None = None
    sequence: int | None = None

    @property
    def fz_n(self) -> float:
        return self.force_n[2]

    def as_array(self) -> np.ndarray:
        """(Fx, Fy, Fz, Tx, Ty, Tz), shape (6,)."""
        return np.array([*self.force_n, *self.torque_nm], dtype=float)

    @classmethod
    def from_array(cls, v: np.ndarray, age_s: float = 0.0, raw: tuple[float, ...] | None = None,
                   sequence: int | None = None) -> Wrench:
        """From (Fx, Fy, Fz, Tx, Ty, Tz)."""
        return cls((float(v[0]), float(v[1]), float(v[2])), (float(v[3]), float(v[4]), float(v[5])),
                   age_s, raw, sequence)

    def device_reading(self) -> tuple[float, ...]:
        """What the device sent: :attr:`raw` if known, else the force and torque."""
        return self.raw if self.raw is not None else (*self.force_n, *self.torque_nm)


class RobotError(RuntimeError):
    """A robot link or sensor failed (timeout, malformed or hostile data, a refused handshake).

    The controller turns it into a stop, a retract attempt (unless ``retract`` is False: a robot
    that does not follow its commands gets no further ones) and a failed result of the fault
    class ``fault`` (a :class:`pegtube.control.FaultKind` value: ``"robot-error"``, or
    ``"sensor-fault"`` for a sensor); the CLI prints it as one line.
    """

    retract: bool = True
    fault: str = "robot-error"


@runtime_checkable
class Robot(Protocol):
    """A position-controlled robot with a wrist force/torque sensor, driven cyclically."""

    @property
    def period_s(self) -> float:
        """Control period [s] (12 ms for KUKA RSI, the paper's 83.33 Hz)."""
        ...

    def time_s(self) -> float:
        """Robot time since start [s]."""
        ...

    def read_pose(self) -> ToolPose:
        """Measured tool pose (forward kinematics of the joint encoders)."""
        ...

    def read_wrench(self, filtered: bool = True) -> Wrench:
        """Latest wrench; ``filtered`` is the real-time low-pass output, else the raw sample."""
        ...

    def command(self, pose: ToolPose) -> None:
        """Set-point for the next cycle. The robot interpolates; keep steps small."""
        ...

    def cycle(self) -> None:
        """Advance one control period (block until the next cycle on a real robot)."""
        ...

    def stop(self) -> None:
        """Hold the current pose; no further motion until a new command."""
        ...


def waits_for_controller(robot: object) -> bool:
    """Whether the robot's clock waits for the controller (a simulated cell stepped by ``cycle``,
    a lock-step dry-run peer: its ``simulated_time`` attribute is True), rather than running on
    its own, as a real controller's does. Work between cycles costs such a robot no time, so the
    controller does it in place; for any other robot it is done off the loop."""
    return bool(getattr(robot, "simulated_time", False))


def link_step_limits(robot: object) -> tuple[float, float]:
    """The largest set-point step a robot link passes in one cycle: (travel [mm], turn of the
    tool axis [deg]). A link's guard cuts every longer step to that (its ``step_limits``), and a
    motion planned faster would lag its own commands until the tracking check stopped it (the
    fast preset's 90 deg/s approach turn through a KUKA RSI link at 0.5 deg a 12 ms cycle); the
    motions go no faster. (inf, inf) for a robot that cuts nothing (the simulated cell)."""
    limits = getattr(robot, "step_limits", None)
    if limits is None:
        return math.inf, math.inf
    return float(limits[0]), float(limits[1])


def rot_from_tool(tilt_deg: float, azimuth_deg: float) -> np.ndarray:
    """pegtube's tool orientation: R = Rz(az) Ry(tilt) Rz(-az), no spin about the peg axis."""
    t, p = math.radians(tilt_deg), math.radians(azimuth_deg)
    ct, st, cp, sp = math.cos(t), math.sin(t), math.cos(p), math.sin(p)
    rz = np.array([[cp, -sp, 0], [sp, cp, 0], [0, 0, 1.0]])
    ry = np.array([[ct, 0, st], [0, 1.0, 0], [-st, 0, ct]])
    return rz @ ry @ rz.T


def tool_axis(tilt_deg: float, azimuth_deg: float) -> np.ndarray:
    """Unit vector of the peg axis (pointing up along the peg) for a tool pose, shape (3,)."""
    t, p = math.radians(tilt_deg), math.radians(azimuth_deg)
    return np.array([math.sin(t) * math.cos(p), math.sin(t) * math.sin(p), math.cos(t)])


def pose_is_finite(p: ToolPose) -> bool:
    """Whether every field of a pose is a finite number."""
    return all(math.isfinite(v) for v in (p.x_mm, p.y_mm, p.z_mm, p.tilt_deg, p.azimuth_deg))


def tool_from_rot(R: np.ndarray) -> tuple[float, float]:
    """(tilt, azimuth) [deg] of the peg axis R e_z."""
    return tool_from_axis(R[:, 2])


def tool_from_axis(n: np.ndarray) -> tuple[float, float]:
    """(tilt, azimuth) [deg] of a unit peg axis (pointing up along the peg)."""
    tilt = math.degrees(math.acos(max(-1.0, min(1.0, float(n[2])))))
    az = math.degrees(math.atan2(float(n[1]), float(n[0]))) % 360.0 if tilt > 1e-6 else 0.0
    return tilt, az
