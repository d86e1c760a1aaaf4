"""Minimum-based hole direction: the paper's argmin, and the cusp classifier built on its remark.

The paper notes (Sec. III) that the hole-ward minimum is a narrow, non-differentiable dip (two
rim contacts on the inner edge meet there), while the outer-rim minimum is wide and smooth.
``cusp`` turns that into a test. Around each candidate minimum it fits a kinked model
z = z0 + kL x- + kR x+ + q x^2, with x = alpha - alpha0 and alpha0 free. The jump of slope
kR - kL, in units of its standard error, separates a cusp from a smooth bottom.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from pegtube.estimation.estimate import HoleEstimate, angle_diff_deg, wrap_deg
from pegtube.estimation.profile_data import CleanProfile

SMOOTH_BANDWIDTH_DEG = 2.0  # Gaussian smoothing used only to find candidate minima
MIN_SEPARATION_DEG = 40.0  # candidate minima closer than this are one minimum
KINK_WINDOW_DEG = 16.0  # half-width of the window in which a minimum's shape is judged
KINK_T_MIN = 4.0  # slope jump, in standard errors, needed to call a minimum a cusp
#: a candidate minimum must dip this far [mm] (or 3 noise sigmas, if more) below the profile's top
#: (its 95th percentile): a dent in the plateau (the rim on the face) is noise, not a minimum (on
#: NIST's 12 mm peg near the axis the cusp test chose one, 0.01 mm under the top and 1.1 mm above
#: the deepest point, for its sharper kink). Not a fraction of the span: beyond 1.45 r on the
#: paper's tube the hole-ward cusp dips less than 20 % of it (the outer rim's minimum is deep)
MIN_DIP_MM = 0.02


def _circ_dist(a: NDArray[np.float64], b: float) -> NDArray[np.float64]:
    return np.abs((a - b + 180.0) % 360.0 - 180.0)


def smooth(p: CleanProfile, bandwidth_deg: float = SMOOTH_BANDWIDTH_DEG) -> NDArray[np.float64]:
    """Circular Gaussian smoothing of the depths in angle (uneven spacing allowed), O(n m)."""
    a, n = p.alpha_deg, p.alpha_deg.size
    spacing = 360.0 / n
    m = min(math.ceil(3.0 * bandwidth_deg / spacing) + 2, (n - 1) // 2)
    idx = (np.arange(n)[:, None] + np.arange(-m, m + 1)[None, :]) % n
    dist = np.abs((a[idx] - a[:, None] + 180.0) % 360.0 - 180.0)
    w = np.exp(-0.5 * (dist / bandwidth_deg) ** 2)
    return np.asarray((w * p.depth_mm[idx]).sum(axis=1) / w.sum(axis=1))


def candidate_minima(p: CleanProfile, max_count: int = 3) -> list[int]:
    """Indices of the deepest well-separated local minima of the smoothed profile."""
    z = smooth(p)
    a, n = p.alpha_deg, p.alpha_deg.size
    half = min(math.ceil(0.5 * MIN_SEPARATION_DEG / (360.0 / n)) + 1, (n - 1) // 2)
    idx = (np.arange(n)[:, None] + np.arange(-half, half + 1)[None, :]) % n
    near = np.abs((a[idx] - a[:, None] + 180.0) % 360.0 - 180.0) < MIN_SEPARATION_DEG / 2
    local = z <= np.where(near, z[idx], np.inf).min(axis=1) + 1e-12  # lowest within +-20 deg
    local &= z <= np.percentile(z, 95.0) - max(MIN_DIP_MM, 3.0 * p.noise_mm)
    chosen: list[int] = []
    for i in np.flatnonzero(local)[np.argsort(z[local])]:
        if all(_circ_dist(a[[j]], a[i])[0] >= MIN_SEPARATION_DEG for j in chosen):
            chosen.append(int(i))
        if len(chosen) == max_count:
            break
    return chosen


@dataclass(frozen=True)
class Kink:
    """Shape of one minimum: where its bottom is and how sharply the slope turns there."""

    alpha0_deg: float
    depth_mm: float
    slope_jump: float  # kR - kL [mm/deg]
    t_stat: float  # slope_jump / standard error
    n: int


def fit_kink(p: CleanProfile, alpha_c: float, window_deg: float = KINK_WINDOW_DEG) -> Kink:
    """Fit z = z0 + kL x- + kR x+ + q x^2 around ``alpha_c``, scanning alpha0 for the best fit."""
    x_all = (p.alpha_deg - alpha_c + 180.0) % 360.0 - 180.0
    sel = np.abs(x_all) <= window_deg
    x, z = x_all[sel], p.depth_mm[sel]
    if x.size < 8:
        return Kink(alpha_c, math.nan, 0.0, 0.0, int(x.size))
    # every trial alpha0 at once: batched normal equations, one 4x4 solve per trial; a 0.5 deg
    # grid, then 0.05 deg around its best
    coarse = _kink_scan(x, z, np.arange(-window_deg / 2, window_deg / 2 + 1e-9, 0.5))
    if coarse is None:
        return Kink(alpha_c, math.nan, 0.0, 0.0, int(x.size))
    fine = _kink_scan(x, z, coarse[1] + np.arange(-0.5, 0.5 + 1e-9, 0.05))
    rss, a0, coef, ata_best = fine if fine is not None and fine[0] <= coarse[0] else coarse
    dof = max(x.size - 5, 1)
    s2 = max(rss / dof, 1e-12)
    cov = s2 * np.linalg.pinv(ata_best)
    jump = float(coef[2] - coef[1])
    se = math.sqrt(max(cov[1, 1] + cov[2, 2] - 2 * cov[1, 2], 1e-30))
    return Kink(wrap_deg(alpha_c + a0), float(coef[0]), jump, jump / se, int(x.size))


_Scan = tuple[float, float, NDArray[np.float64], NDArray[np.float64]]


def _kink_scan(x: NDArray[np.float64], z: NDArray[np.float64], a0s: NDArray[np.float64]) -> _Scan | None:
    """Best (rss, alpha0, coefficients, normal matrix) of the kinked model over trial alpha0s."""
    u = x[None, :] - a0s[:, None]  # (t, m)
    A = np.stack([np.ones_like(u), np.minimum(u, 0.0), np.maximum(u, 0.0), u * u], -1)  # (t, m, 4)
    ata = np.einsum("tmi,tmj->tij", A, A)
    atz = np.einsum("tmi,m->ti", A, z)
    good = np.linalg.cond(ata) < 1e12
    if not good.any():
        return None
    coefs = np.zeros((a0s.size, 4))
    coefs[good] = np.linalg.solve(ata[good], atz[good][..., None])[..., 0]
    rss_all = np.where(good, np.sum((np.einsum("tmi,ti->tm", A, coefs) - z) ** 2, axis=1), np.inf)
    t = int(np.argmin(rss_all))
    return float(rss_all[t]), float(a0s[t]), coefs[t], ata[t]


def dip_significance(p: CleanProfile) -> float:
    """0..1: whether the profile's deepest point is a dip, not noise. Noise alone puts the lowest
    of N samples about sqrt(2 ln N) sigma below the median (3.6 sigma for 720); a flat noisy
    profile (no edge under the rim) had confidence 1 for a random direction. A hole's dip is
    tens to thousands of sigmas deep: 1.0."""
    z = float(np.median(p.depth_mm) - np.min(p.depth_mm)) / max(p.noise_mm, 1e-9)
    z_noise = math.sqrt(2.0 * math.log(max(p.depth_mm.size, 2)))
    return float(1.0 - math.exp(-max(z - z_noise - 1.0, 0.0)))


def locate_argmin(p: CleanProfile, outer_rim: bool = True) -> HoleEstimate:
    """The paper's Algorithm III.2: the hole is where the (cleaned) profile is lowest.

    ``outer_rim``: the part has one (a tube), so beyond the safe offset the deepest minimum may
    be the outer rim's; if the other minimum is the sharp one, the confidence says so. A plate
    (False) has only the hole's minimum to be deepest.
    """
    i = int(np.argmin(p.depth_mm))
    cands = candidate_minima(p)
    alpha = float(p.alpha_deg[i])
    rejected = None
    margin = math.nan
    for j in cands:
        if abs(angle_diff_deg(float(p.alpha_deg[j]), alpha)) > MIN_SEPARATION_DEG:
            rejected = float(p.alpha_deg[j])
            margin = float(smooth(p)[j] - p.depth_mm[i])
            break
    # confidence: how many noise sigmas separate the deepest point from the other minimum; with
    # no other minimum, how far the deepest point lies below what the noise alone would reach
    if rejected is None:
        conf = dip_significance(p)
    else:
        conf = float(1.0 - math.exp(-max(margin, 0.0) / max(p.noise_mm, 1e-4)))
    reason = "" if conf >= 0.5 or rejected is not None else (
        "no dip deeper than the noise alone reaches: the direction is a guess")
    details: dict[str, float] = {"depth_mm": float(p.depth_mm[i]), "margin_mm": margin}
    if rejected is not None and outer_rim:
        # ... but the rule "deepest = hole" only holds within the safe offset: beyond it the
        # outer rim's smooth minimum is the deeper one. When the other minimum is the sharp one
        # (the hole's cusp), the deepest point is probably the outer rim: say so.
        cusp = locate_cusp(p)
        if cusp and abs(angle_diff_deg(cusp.hole_direction_deg, alpha)) > MIN_SEPARATION_DEG:
            conf = min(conf, 1.0 - cusp.confidence)
            details["cusp_direction_deg"] = cusp.hole_direction_deg
            reason = (f"the deepest minimum is the smooth one; the sharp minimum at "
                      f"{cusp.hole_direction_deg:.1f} deg is more likely the hole (the start may be "
                      "beyond the safe offset, where the deepest minimum is the outer rim's)")
    return HoleEstimate(True, wrap_deg(alpha), "argmin", confidence=conf, reason=reason,
                        rejected_direction_deg=rejected, n_samples=p.alpha_deg.size, details=details)


def locate_cusp(p: CleanProfile) -> HoleEstimate:
    """The hole-ward minimum is the sharp one: choose the candidate with the largest slope jump."""
    cands = candidate_minima(p)
    if not cands:
        return HoleEstimate.failure("cusp", "no minimum found in the profile", p.alpha_deg.size)
    kinks = [fit_kink(p, float(p.alpha_deg[i])) for i in cands]
    order = sorted(range(len(kinks)), key=lambda k: -kinks[k].t_stat)
    best = kinks[order[0]]
    others = [kinks[k] for k in order[1:]]
    if best.t_stat < KINK_T_MIN:
        if len(cands) == 1:
            # a single minimum with no other dip: the peg leans into the hole only once
            only = kinks[0]
            # a kink that bends the wrong way (a rounded bottom) has no meaningful apex: the
            # smoothed minimum is the direction then
            direction = only.alpha0_deg if only.t_stat > 0 else float(p.alpha_deg[cands[0]])
            return HoleEstimate(True, direction, "cusp", confidence=0.5,
                                reason="single minimum without a clear cusp",
                                n_samples=p.alpha_deg.size, details={"kink_t": only.t_stat})
        return HoleEstimate.failure(
            "cusp", f"no minimum is sharp enough to be the hole (best slope jump {best.t_stat:.1f} "
            f"standard errors, {KINK_T_MIN:g} needed)", p.alpha_deg.size)
    second_t = others[0].t_stat if others else 0.0
    conf = float(1.0 / (1.0 + math.exp(-(best.t_stat - max(second_t, 0.0) - KINK_T_MIN) / 2.0)))
    return HoleEstimate(True, best.alpha0_deg, "cusp", confidence=conf,
                        rejected_direction_deg=others[0].alpha0_deg if others else None,
                        n_samples=p.alpha_deg.size,
                        details={"kink_t": best.t_stat, "rejected_kink_t": second_t,
                                 "cusp_depth_mm": best.depth_mm})
