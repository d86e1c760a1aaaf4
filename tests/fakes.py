"""A scripted fake robot for the controller's failure branches (tests only).

Kinematics are perfect (the pose is what was commanded). The vertical force is a stiff spring on
the penetration below the exact first-contact height of the peg at that pose, so the controller
sees a plausible tube. Hooks let a test break it on purpose.
"""

from __future__ import annotations

import numpy as np

import pegtube as pt
from pegtube.control import ToolPose, Wrench


class FakeRobot:
    period_s = 0.012

    def __init__(self, peg, tube, start, stiffness_n_per_mm=200.0, frozen=False,
                 force_spike_at_s=None, plugged=False):
        self.peg, self.tube = peg, tube
        self.pose = ToolPose(*start)
        self.t = 0.0
        self.k = stiffness_n_per_mm
        self.frozen = frozen
        self.spike = force_spike_at_s
        self.plugged = plugged  # the hole is closed for a vertical peg: the force never drops
        self.fz = 0.0
        self.commands = 0

    def time_s(self):
        return self.t

    def read_pose(self):
        return self.pose

    def read_wrench(self, filtered=True):
        return Wrench((0.0, 0.0, self.fz), (0.0, 0.0, 0.0))

    def command(self, pose):
        self.commands += 1
        if not self.frozen:
            self.pose = pose

    def cycle(self):
        self.t += self.period_s
        p = self.pose
        a = p.azimuth_deg if p.tilt_deg > 0 else 0.0
        h = pt.depth_at(self.peg, self.tube, p.tilt_deg, (p.x_mm, p.y_mm), a)[0].item()
        if self.plugged and p.tilt_deg < 1e-6:
            h = max(h, 0.0)
        self.fz = self.k * max(0.0, h - p.z_mm)
        if self.spike is not None and self.t >= self.spike:
            self.fz = 100.0

    def stop(self):
        pass

    @property
    def xy(self):
        return np.array([self.pose.x_mm, self.pose.y_mm])
