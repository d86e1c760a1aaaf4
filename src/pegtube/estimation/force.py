"""Hole direction from the force surge during the tilted rotation (the paper's Fig. 7 comparison).

While the peg rotates under force control, the vertical force follows the depth profile's slope.
Past the hole-ward cusp the contact climbs steeply out of the dip and the force surges (Sec. IV-D).
The estimate is the angle of the steepest force rise, after zero-phase smoothing. When the signal
came through a real-time low-pass filter, its group delay is subtracted as an angle,
delay x angular speed. Otherwise the filter would bias the direction (the paper's point about
filtered data).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

from pegtube.estimation.estimate import HoleEstimate, wrap_deg
from pegtube.estimation.minima import smooth
from pegtube.estimation.profile_data import CleanProfile


def locate_force(alpha_deg: ArrayLike, fz_n: ArrayLike, delay_deg: float = 0.0,
                 smooth_deg: float = 2.0) -> HoleEstimate:
    """Direction of the steepest rise of Fz over a rotation with increasing alpha.

    Args:
        alpha_deg: rotation angles of the samples, in recording order [deg].
        fz_n: vertical force at each sample [N] (raw or filtered).
        delay_deg: lag of the signal expressed as an angle (filter group delay x angular speed).
        smooth_deg: zero-phase Gaussian smoothing applied before differentiating.
    """
    a = np.mod(np.asarray(alpha_deg, dtype=float), 360.0)
    f = np.asarray(fz_n, dtype=float)
    ok = np.isfinite(a) & np.isfinite(f)
    a, f = a[ok], f[ok]
    if a.size < 36:
        return HoleEstimate.failure("force", f"too few samples: {a.size}")
    order = np.argsort(a, kind="stable")
    a, f = a[order], f[order]
    fs = smooth(CleanProfile(a, f, 0, 0, 0.0, 0.0), smooth_deg)
    # circular central difference in angle
    da = (np.roll(a, -1) - np.roll(a, 1)) % 360.0
    slope = (np.roll(fs, -1) - np.roll(fs, 1)) / np.where(da > 0, da, np.nan)
    k = int(np.nanargmax(slope))
    # the runner-up: the steepest rise at least 60 deg away
    far = np.abs((a - a[k] + 180.0) % 360.0 - 180.0) > 60.0
    k2 = int(np.nanargmax(np.where(far, slope, -np.inf))) if far.any() else k
    s1, s2 = float(slope[k]), float(slope[k2])
    conf = float(1.0 - math.exp(-max(s1 - max(s2, 0.0), 0.0) / max(abs(s1), 1e-9) * 3.0))
    return HoleEstimate(True, wrap_deg(float(a[k]) - delay_deg), "force", confidence=conf,
                        rejected_direction_deg=wrap_deg(float(a[k2]) - delay_deg) if k2 != k else None,
                        n_samples=int(a.size),
                        details={"surge_n_per_deg": s1, "delay_deg": delay_deg})
