"""Turning a wedged peg with the moment on it: what a remote-centre-compliance wrist does by
itself, done by the controller once an insertion stops making progress
(docs/design-notes.md#wedge-turn).

A rigid peg tilted from the bore's axis by more than about the diametral clearance over the
inserted length touches the wall at its cap on one side and at the mouth on the other: the
wall's two pushes make a couple about the cap, and pushing harder only wedges it tighter. The
couple turns the peg toward the axis if the tool yields to it about the cap (Whitney's
compliance centre at the tip). The controller does that here: about the cap, at a rate
proportional to the moment across the axis above a dead band, bounded in rate, in angle and in
time, and only after the insertion has stalled, so an insertion that goes in is not touched.
"""

from __future__ import annotations

import math

import numpy as np

#: a moment across the axis about the cap below this turns nothing [N m]: the moment of a free
#: slide (the wall's friction at the cap) stays below it; a wedge of the NIST 8 mm peg 10 mm in
#: with 16 N along the axis read 0.25 N m
WEDGE_FROM_NM = 0.05
#: on a link whose moments are noisy, the dead band is this many times the free-air tare's
#: moment noise across the axis (raw, 1 sigma), if that is more: noise alone must not turn the peg
WEDGE_NOISE_SIGMAS = 4.0
#: the turn's rate per N m above the dead band [deg/s/(N m)], its limit [deg/s], the most it
#: turns in all [deg] (a crooked grasp's tilt left after its calibration is within 0.6 deg), the
#: most it turns for, summed over its turning cycles [s], and how long after the stall it may
#: turn at all [s]: each turning cycle starts the stall window again, so a moment that crosses
#: the dead band now and then would otherwise hold the jam off for 40 s (the longest insertion
#: of every stored campaign took 3.2 s in all)
WEDGE_DEG_S_PER_NM = 8.0
WEDGE_MAX_DEG_S = 2.0
WEDGE_MAX_DEG = 1.5
WEDGE_MAX_S = 2.0
WEDGE_WINDOW_S = 3.5
#: a cycle that turns the axis less than this does not count as turning [deg]
_TURNING_DEG = 1e-4


def _angle_deg(a: np.ndarray, b: np.ndarray) -> float:
    """Angle between two unit vectors [deg]."""
    return math.degrees(math.acos(max(-1.0, min(1.0, float(a @ b)))))


class WedgeTurn:
    """The axis of an insertion, turned about the cap with the moment once it is engaged.

    Args:
        axis: the insertion's axis (unit, up the peg).
        moment_noise_nm: the free-air tare's 1-sigma noise of the moments about x and y [N m],
            which sets the dead band with :data:`WEDGE_NOISE_SIGMAS` (at least
            :data:`WEDGE_FROM_NM`).
    """

    def __init__(self, axis: np.ndarray, moment_noise_nm: tuple[float, float] = (0.0, 0.0)) -> None:
        noise = math.hypot(*moment_noise_nm)
        # a noise that is not finite leaves no dead band that is safe: nothing turns
        band = WEDGE_NOISE_SIGMAS * noise if math.isfinite(noise) else math.inf
        self.dead_band_nm = max(WEDGE_FROM_NM, band)
        self.axis0 = np.asarray(axis, dtype=float)
        self.axis = self.axis0.copy()
        self.engaged = False
        self.busy_s = 0.0
        self.since_s = 0.0

    @property
    def turned_deg(self) -> float:
        """How far the axis has turned from the insertion's [deg]."""
        return _angle_deg(self.axis, self.axis0)

    def engage(self) -> None:
        """Start following the moment (the insertion has stalled)."""
        self.engaged = True

    def follow(self, moment_nm: np.ndarray, period_s: float) -> bool:
        """Turn the axis after one reading's moment about the cap; whether it turned.

        Nothing turns before :meth:`engage`, on a moment that is not finite, below the dead band,
        beyond :data:`WEDGE_MAX_DEG`, after :data:`WEDGE_MAX_S` of turning or later than
        :data:`WEDGE_WINDOW_S` after the stall.
        """
        if not self.engaged:
            return False
        self.since_s += period_s
        if self.busy_s >= WEDGE_MAX_S or self.since_s > WEDGE_WINDOW_S:
            return False
        m = np.asarray(moment_nm, dtype=float)
        if not np.isfinite(m).all():
            return False
        across = m - self.axis * float(m @ self.axis)
        n = float(np.linalg.norm(across))
        if n <= self.dead_band_nm:
            return False
        rate_deg_s = min(WEDGE_MAX_DEG_S, WEDGE_DEG_S_PER_NM * (n - self.dead_band_nm))
        w = across / n * math.radians(rate_deg_s) * period_s  # the rotation vector of the cycle
        turned = self.axis + np.cross(w, self.axis)
        turned /= np.linalg.norm(turned)
        if _angle_deg(turned, self.axis0) > WEDGE_MAX_DEG:
            return False
        moved = _angle_deg(turned, self.axis) > _TURNING_DEG
        self.axis = turned
        self.busy_s += period_s
        return moved
