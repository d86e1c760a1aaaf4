"""How the gripper holds the peg, measured once per grasp on a flat face, and the robot as the peg.

A gripper leaves the peg's bottom-cap centre off the tool point by o and its axis tilted from the
tool axis by δ (both in the tool frame; docs/design-notes.md#crooked-grasp). Turned on a flat face
at the search tilt t (R = Rz(a) Ry(t) Rz(-a)), the tool point's height is

    z(a) = r sin t + (sin t · o + r cos t · δ) · (cos a, sin a)      (δ as a vector, in rad)

to first order: the grasp is the profile's first harmonic h(t). Turns at two tilts give two
harmonics and separate o from δ (:func:`solve_grasp`). A tilt of the face itself enters as δ
does: what is measured is the peg's tilt relative to the face, the one that matters for a hole
square to it. :class:`GraspCorrected` then shows the controller the robot as the peg: poses are
the peg's cap and axis, set-points are turned into the tool's.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from pegtube.control.robot import Robot, ToolPose, Wrench, rot_from_tool, tool_axis
from pegtube.units import M_PER_MM


@dataclass(frozen=True)
class GraspEstimate:
    """A measured grasp, in the tool frame.

    Attributes:
        offset_mm: the peg's bottom-cap centre from the tool point, (x, y) [mm].
        tilt_deg, tilt_azimuth_deg: the peg axis's tilt from the tool axis and its direction
            (relative to the face it was measured on) [deg].
    """

    offset_mm: tuple[float, float]
    tilt_deg: float
    tilt_azimuth_deg: float

    def axis(self) -> np.ndarray:
        """The peg axis in the tool frame, shape (3,)."""
        return tool_axis(self.tilt_deg, self.tilt_azimuth_deg)

    def describe(self) -> str:
        ox, oy = self.offset_mm
        return (f"grasp: cap ({ox:.3f}, {oy:.3f}) mm from the tool point, axis {self.tilt_deg:.2f} deg from "
                f"the tool's toward {self.tilt_azimuth_deg:.0f} deg")


def first_harmonic(azimuth_deg: Any, z_mm: Any) -> np.ndarray:
    """(h_x, h_y) of the least-squares fit z = c + h_x cos a + h_y sin a [mm]."""
    a = np.radians(np.asarray(azimuth_deg, dtype=float))
    A = np.column_stack([np.ones_like(a), np.cos(a), np.sin(a)])
    coef, *_ = np.linalg.lstsq(A, np.asarray(z_mm, dtype=float), rcond=None)
    return coef[1:]


def solve_grasp(h1: np.ndarray, tilt1_deg: float, h2: np.ndarray, tilt2_deg: float,
                peg_radius_mm: float) -> GraspEstimate:
    """The grasp from the first harmonics of turns on a flat face at two tilts.

    h(t) = sin t · o + r cos t · δ for each component; two tilts make a 2 x 2 system.
    """
    t1, t2 = math.radians(tilt1_deg), math.radians(tilt2_deg)
    A = np.array([[math.sin(t1), peg_radius_mm * math.cos(t1)],
                  [math.sin(t2), peg_radius_mm * math.cos(t2)]])
    sol = np.linalg.solve(A, np.vstack([h1, h2]))  # rows: o, δ [rad]
    o, d = sol[0], sol[1]
    return GraspEstimate((float(o[0]), float(o[1])), math.degrees(float(np.hypot(*d))),
                         math.degrees(math.atan2(float(d[1]), float(d[0]))) % 360.0)


def _tilt_vector(n: np.ndarray) -> np.ndarray:
    """An axis as the (tilt, azimuth) pair's vector tilt (cos az, sin az) [rad]."""
    t = math.acos(max(-1.0, min(1.0, float(n[2]))))
    h = math.hypot(float(n[0]), float(n[1]))
    return np.zeros(2) if h < 1e-15 else t * np.array([n[0], n[1]]) / h


def _pose_of(v: np.ndarray) -> tuple[float, float]:
    """(tilt, azimuth) [deg] of a tilt vector [rad]."""
    t = float(np.hypot(*v))
    return math.degrees(t), (math.degrees(math.atan2(float(v[1]), float(v[0]))) % 360.0 if t > 1e-12 else 0.0)


class GraspCorrected:
    """A robot shown as its peg: the measured pose is the peg's cap and axis, a set-point is the
    peg's and is turned into the tool's. Implements :class:`pegtube.control.Robot`; everything else
    is the robot's own.

    Args:
        robot: the robot; grasp: how it holds the peg (:func:`solve_grasp`).
    """

    def __init__(self, robot: Robot, grasp: GraspEstimate) -> None:
        self.robot, self.grasp = robot, grasp
        self._o = np.array([*grasp.offset_mm, 0.0])
        self._g = grasp.axis()

    def __getattr__(self, name: str) -> Any:  # period_s, time_s, cycle, stop, simulated_time, ...
        return getattr(self.robot, name)

    def _peg(self, tilt_deg: float, azimuth_deg: float) -> np.ndarray:
        return rot_from_tool(tilt_deg, azimuth_deg) @ self._g

    def read_pose(self) -> ToolPose:
        m = self.robot.read_pose()
        R = rot_from_tool(m.tilt_deg, m.azimuth_deg)
        cap = np.array([m.x_mm, m.y_mm, m.z_mm]) + R @ self._o
        tilt, az = _pose_of(_tilt_vector(R @ self._g))
        return ToolPose(float(cap[0]), float(cap[1]), float(cap[2]), tilt, az)

    def command(self, pose: ToolPose) -> None:
        want = _tilt_vector(tool_axis(pose.tilt_deg, pose.azimuth_deg))
        u = want - _tilt_vector(self._g)  # the tool's tilt vector: a few fixed-point steps
        for _ in range(4):
            u = u + (want - _tilt_vector(self._peg(*_pose_of(u))))
        tilt, az = _pose_of(u)
        tcp = np.array([pose.x_mm, pose.y_mm, pose.z_mm]) - rot_from_tool(tilt, az) @ self._o
        self.robot.command(ToolPose(float(tcp[0]), float(tcp[1]), float(tcp[2]), tilt, az))

    def read_wrench(self, filtered: bool = True) -> Wrench:
        """The robot's wrench with its moments moved from the tool point to the peg's cap."""
        w = self.robot.read_wrench(filtered)
        if not self._o.any():
            return w
        m = self.robot.read_pose()
        f = np.asarray(w.force_n, dtype=float)
        cap_m = rot_from_tool(m.tilt_deg, m.azimuth_deg) @ self._o * M_PER_MM  # the cap from the tool point
        t = np.asarray(w.torque_nm, dtype=float) - np.cross(cap_m, f)
        return replace(w, torque_nm=(float(t[0]), float(t[1]), float(t[2])))
