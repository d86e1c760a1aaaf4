"""A robot whose wrench comes from an external F/T sensor: any link plus any sensor.

The robot link gives the pose, the time and the motion (KUKA RSI without F/T channels, a UR, the
simulated cell); the sensor gives the wrench in its own frame. The one place where the sensor
frame becomes pegtube's is :meth:`SensorRobot.read_wrench`: the mount rotation and offset take
it to the tool (the moments to the TCP), the measured tool orientation to the base frame, with
the sign convention of the rest of pegtube (the force the environment applies on the tool).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

from pegtube.control.robot import Robot, ToolPose, Wrench, rot_from_tool
from pegtube.sensors.netft import FtSensor
from pegtube.units import m_from_mm


def tool_from_sensor(cfg_rotvec_deg: tuple[float, float, float], offset_mm: tuple[float, float, float],
                     wrench_s: np.ndarray) -> np.ndarray:
    """A wrench from the sensor frame to the tool frame, moments about the TCP, shape (6,).

    Args:
        cfg_rotvec_deg: the rotation taking sensor axes to tool axes (rotation vector) [deg].
        offset_mm: the sensor's origin in the tool frame [mm].
        wrench_s: (Fx..Tz) in the sensor frame [N, N m].
    """
    R = Rotation.from_rotvec(np.radians(cfg_rotvec_deg)).as_matrix()
    f = R @ wrench_s[:3]
    r = np.array([m_from_mm(v) for v in offset_mm])
    t = R @ wrench_s[3:] + np.cross(r, f)
    return np.concatenate([f, t])


class SensorRobot:
    """``robot`` with its wrench replaced by ``sensor``'s. Implements :class:`pegtube.control.Robot`."""

    def __init__(self, robot: Robot, sensor: FtSensor) -> None:
        self.inner, self.sensor = robot, sensor

    def __getattr__(self, name: str) -> Any:  # stats, truth accessors, close of the link, ...
        return getattr(self.inner, name)

    @property
    def period_s(self) -> float:
        return self.inner.period_s

    def time_s(self) -> float:
        return self.inner.time_s()

    def read_pose(self) -> ToolPose:
        return self.inner.read_pose()

    def read_wrench(self, filtered: bool = True) -> Wrench:
        s = self.sensor.read()
        w_tool = tool_from_sensor(self.sensor.cfg.mount_rotvec_deg, self.sensor.cfg.mount_offset_mm,
                                  s.filtered if filtered else s.raw)
        p = self.inner.read_pose()
        R = rot_from_tool(p.tilt_deg, p.azimuth_deg)
        # the box's counts, as it sent them, are what says whether it is live (see FrozenDetector)
        raw = s.counts if not filtered else None
        return Wrench.from_array(np.concatenate([R @ w_tool[:3], R @ w_tool[3:]]), age_s=s.age_s,
                                 raw=raw, sequence=s.sequence)

    def command(self, pose: ToolPose) -> None:
        self.inner.command(pose)

    def cycle(self) -> None:
        self.inner.cycle()

    def stop(self) -> None:
        self.inner.stop()
