"""One control cycle as the controller sees it, after every check."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from pegtube.control.robot import ToolPose

#: what the trace records every cycle
TRACE_KEYS = ("time_s", "x_mm", "y_mm", "z_mm", "tilt_deg", "azimuth_deg", "fz_raw_n", "fz_filtered_n",
              "phase")


@dataclass(frozen=True)
class Reading:
    """One cycle as the controller sees it: the measured pose and the tared, spike-free wrench.

    The force limit uses ``force`` as it is, and so does the force loop where fast force changes
    are physical (the rotation over the cusp, the insertion): holding a real fast rise back would
    let it grow. Decisions (contact, jam, wall) and the force loop on the flat face (settle,
    straighten, advance, spiral) use ``guarded``; the loss of contact (the drop) needs both low,
    :attr:`fz_low`. From ``guarded``, spikes of one or two readings are removed: a spike fed to
    the loop there lifts the peg off the face for long enough to fake the force drop over the hole.

    Attributes:
        pose: measured tool pose.
        force: filtered wrench minus the tare, shape (6,) [N, N m].
        guarded: the same with spikes of one or two readings rejected (:class:`SpikeGuard`).
        raw: raw wrench minus the tare, shape (6,).
        time_s: robot time [s].
    """

    pose: ToolPose
    force: np.ndarray
    guarded: np.ndarray
    raw: np.ndarray
    time_s: float

    @property
    def fz(self) -> float:
        return float(self.force[2])

    @property
    def fz_guarded(self) -> float:
        return float(self.guarded[2])

    @property
    def fz_low(self) -> float:
        """The force for a loss-of-contact decision: low only if both readings say so.

        The guard holds its last accepted value through a jump, and that value can itself be a
        short low: a real rise after it would read as a lasting low (a fake drop over the hole).
        """
        return max(self.fz, self.fz_guarded)

    def sideways_n(self, guarded: bool = False) -> float:
        """The force across the base frame's z [N]."""
        v = self.guarded if guarded else self.force
        return math.hypot(float(v[0]), float(v[1]))

    def along(self, u: np.ndarray, guarded: bool = False) -> float:
        """Force component along the unit vector ``u`` [N]."""
        return float((self.guarded if guarded else self.force)[:3] @ u)
