"""A scripted fake robot for the controller's branches (tests only).

Kinematics are perfect (the pose is what was commanded). The vertical force is a stiff spring on
the penetration below the exact first-contact height of the peg at that pose, so the controller
sees a plausible tube. Once the straight peg is inside the hole, the table is far below and the
walls push back laterally through a compliant gripper. F/T noise is seeded. Hooks let a test
break it on purpose; the general faults (NaN, freezing, spikes, stalls, ...) come from
:class:`pegtube.sim.faults.FaultyRobot` wrapped around it.
"""

from __future__ import annotations

import math

import numpy as np

import pegtube as pt
from pegtube.control import ToolPose, Wrench


class FakeRobot:
    period_s = 0.012
    #: its clock advances only when the controller cycles it: long work is done in place
    simulated_time = True

    def __init__(self, peg, tube, start, stiffness_n_per_mm=200.0, lateral_n_per_mm=50.0, frozen=False,
                 force_spike_at_s=None, plugged=False, noise_n=0.05, seed=0, tube_present=True,
                 burr=None):
        self.peg, self.tube = peg, tube
        self.pose = ToolPose(*start)
        self.t = 0.0
        self.k = stiffness_n_per_mm
        self.k_lat = lateral_n_per_mm
        self.frozen = frozen  # the robot ignores commands
        self.spike = force_spike_at_s
        self.plugged = plugged  # the hole is closed for a vertical peg: the force never drops
        self.tube_present = tube_present
        self.burr = burr  # (rho_lo, rho_hi, height): a raised band of the face [mm]
        self.noise_n = noise_n
        self.rng = np.random.default_rng(seed)
        self.f_true = np.zeros(3)
        self.w = np.zeros(6)
        self.in_hole = False
        self.commands = 0
        self.peak_true_force_n = 0.0

    def time_s(self):
        return self.t

    def read_pose(self):
        return self.pose

    def read_wrench(self, filtered=True):
        return Wrench.from_array(self.w)

    def command(self, pose):
        self.commands += 1
        if not self.frozen:
            self.pose = pose

    def _true_force(self) -> np.ndarray:
        p = self.pose
        if not self.tube_present:
            return np.zeros(3)
        c = self.tube.inner_radius_mm - self.peg.radius_mm
        rho = math.hypot(p.x_mm, p.y_mm)
        straight = p.tilt_deg < 0.5
        if p.z_mm >= 0.0:
            self.in_hole = False
        elif straight and rho <= c + 0.02:
            self.in_hole = True
        if self.in_hole and not self.plugged:
            f = np.zeros(3)
            if rho > c:  # the wall pushes the peg back toward the axis
                f[:2] = -self.k_lat * (rho - c) * np.array([p.x_mm, p.y_mm]) / rho
            return f
        a = p.azimuth_deg if p.tilt_deg > 0 else 0.0
        h = pt.depth_at(self.peg, self.tube, p.tilt_deg, (p.x_mm, p.y_mm), a)[0].item()
        if self.plugged and straight:
            h = max(h, 0.0)
        if self.burr is not None and straight and self.burr[0] < rho < self.burr[1]:
            h += self.burr[2]
        return np.array([0.0, 0.0, self.k * max(0.0, h - p.z_mm)])

    def cycle(self):
        self.t += self.period_s
        self.f_true = self._true_force()
        self.peak_true_force_n = max(self.peak_true_force_n, float(np.linalg.norm(self.f_true)))
        noise = self.rng.normal(0.0, self.noise_n, 6) * np.array([1, 1, 1, 0.01, 0.01, 0.01])
        self.w = np.concatenate([self.f_true, np.zeros(3)]) + noise
        if self.spike is not None and self.t >= self.spike:
            self.w[2] = 100.0

    def stop(self):
        pass

    @property
    def xy(self):
        return np.array([self.pose.x_mm, self.pose.y_mm])


class ScriptedRobot:
    """A robot whose state is a known function of its clock: pose and wrench encode the time.

    x = 1000 t mm, y = -2 mm, z = 3 + t mm, upright; force (t, 2t, 3t) N, torque (0.1, 0.2, 0.3) N m.
    Commands are recorded, not followed. For checking that a reader returns exactly what was sent.
    """

    def __init__(self, period_s=0.008):
        self.period_s = period_s
        self.t = 0.0
        self.commands = []

    @staticmethod
    def pose_at(t):
        return ToolPose(1000.0 * t, -2.0, 3.0 + t, 0.0, 0.0)

    @staticmethod
    def wrench_at(t):
        return Wrench((t, 2 * t, 3 * t), (0.1, 0.2, 0.3))

    def time_s(self):
        return self.t

    def read_pose(self):
        return self.pose_at(self.t)

    def read_wrench(self, filtered=True):
        return self.wrench_at(self.t)

    def command(self, pose):
        self.commands.append(pose)

    def cycle(self):
        self.t += self.period_s

    def stop(self):
        pass
