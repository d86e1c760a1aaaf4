"""Fit the exact model to the whole profile: the full hole position, with an uncertainty.

Unknowns: the cap-centre offset (cx, cy) and a constant depth bias b (tool calibration, the
force-controlled contact sinking in). The measured profile is z_i = c_z(alpha_i; cx, cy) + b + noise.
The fit starts from a coarse search along the directions of the candidate minima, keeping the
best starts, and polishes each with robust (soft-L1) least squares. It returns the best
hypothesis; the best start with the hole in a clearly different direction becomes the rejected
alternative. The cost gap between the two becomes the confidence.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from pegtube.estimation.calibration import calibrated_sigma_mm
from pegtube.estimation.estimate import HoleEstimate, angle_diff_deg, wrap_deg
from pegtube.estimation.minima import candidate_minima, fit_kink
from pegtube.estimation.profile_data import CleanProfile
from pegtube.geometry import Peg, Tube
from pegtube.geometry.profile import depth_flat, tilt_in_tube_frame

MODEL_FLOOR_MM = 0.003  # model/simulation mismatch assumed on top of the measured noise
ALTERNATIVE_DEG = 60.0  # hypotheses further apart than this are "different holes"
MAX_TUBE_TILT_RAD = math.radians(3.0)  # bound of the fitted tube tilt: beyond it, fix the fixture


class _Model:
    """Exact depth at the measured angles for given offsets, without per-call validation."""

    def __init__(self, peg: Peg, tube: Tube, tilt_deg: float, alpha_deg: NDArray[np.float64]):
        self.peg, self.tube = peg, tube
        self.alpha = np.deg2rad(alpha_deg)
        self.theta = math.radians(tilt_deg)

    def __call__(self, cx: float, cy: float, tube_tilt_x: float = 0.0,
                 tube_tilt_y: float = 0.0) -> NDArray[np.float64]:
        n = self.alpha.size
        if tube_tilt_x == 0.0 and tube_tilt_y == 0.0:
            return depth_flat(self.peg, self.tube, self.theta, np.full(n, cx), np.full(n, cy), self.alpha)[0]
        tilt, az = tilt_in_tube_frame(self.theta, self.alpha, tube_tilt_x, tube_tilt_y)
        return depth_flat(self.peg, self.tube, tilt, np.full(n, cx), np.full(n, cy), az)[0]

    def many(self, offsets: NDArray[np.float64]) -> NDArray[np.float64]:
        """Profiles for k offsets at once, shape (k, n)."""
        k, n = offsets.shape[0], self.alpha.size
        d = depth_flat(self.peg, self.tube, self.theta, np.repeat(offsets[:, 0], n),
                       np.repeat(offsets[:, 1], n), np.tile(self.alpha, k))[0]
        return d.reshape(k, n)


def _tilt_details(x: NDArray[np.float64]) -> dict[str, float]:
    if x.size < 5:
        return {}
    return {"tube_tilt_deg": math.degrees(math.hypot(x[3], x[4])),
            "tube_tilt_azimuth_deg": math.degrees(math.atan2(x[4], x[3])) % 360.0}


def _soft_l1(r: NDArray[np.float64], s: float) -> float:
    return float(np.sum(2.0 * (np.sqrt(1.0 + (r / s) ** 2) - 1.0)))


def locate_fit(p: CleanProfile, peg: Peg, tube: Tube, tilt_deg: float,
               max_distance_mm: float | None = None, tube_tilt: bool = False,
               directions_deg: NDArray[np.float64] | None = None, polish: int = 2) -> HoleEstimate:
    """Least-squares fit of (cx, cy, bias) to the profile; see the module docstring.

    With ``tube_tilt`` the tube's axis tilt (two small angles) is fitted too: a tube whose top
    is not square to the robot's z changes the peg's tilt relative to it around the rotation,
    which an unmodelled fit turns into an offset error (0.4 mm at 0.5 deg in the simulator).
    """
    from scipy.optimize import least_squares  # imported here: keeps `import pegtube` light

    n = p.alpha_deg.size
    model = _Model(peg, tube, tilt_deg, p.alpha_deg)
    scale = max(3.0 * math.hypot(p.noise_mm, MODEL_FLOOR_MM), 0.005)
    dmax = max_distance_mm if max_distance_mm is not None else 1.6 * peg.radius_mm
    # candidate directions: each minimum's kinked-fit bottom (or the minimum itself)
    dirs: list[float] = [] if directions_deg is None else [float(x) for x in directions_deg]
    for i in candidate_minima(p) if directions_deg is None else []:
        k = fit_kink(p, float(p.alpha_deg[i]))
        dirs.append(k.alpha0_deg if math.isfinite(k.depth_mm) else float(p.alpha_deg[i]))
    if not dirs:
        return HoleEstimate.failure("fit", "no minimum to start from", n)
    # coarse search along each direction, on every third sample
    dist = np.linspace(0.0, dmax, 17)[1:]
    phis = np.deg2rad(np.array(dirs))
    starts = np.stack([-np.outer(np.cos(phis), dist).ravel(), -np.outer(np.sin(phis), dist).ravel()], -1)
    sub = slice(0, None, 3)
    coarse = _Model(peg, tube, tilt_deg, p.alpha_deg[sub])
    resid = p.depth_mm[sub][None, :] - coarse.many(starts)
    bias = np.median(resid, axis=1)
    cost = np.array([_soft_l1(resid[j] - bias[j], scale) for j in range(starts.shape[0])])
    # polish the best start of the `polish` best distinct directions
    picked: list[int] = []
    for j in np.argsort(cost):
        hd = math.degrees(math.atan2(-starts[j, 1], -starts[j, 0]))
        if all(abs(angle_diff_deg(hd, math.degrees(math.atan2(-starts[q, 1], -starts[q, 0])))) > 20.0
               for q in picked):
            picked.append(int(j))
        if len(picked) == polish:
            break

    def fun(x: NDArray[np.float64]) -> NDArray[np.float64]:
        if tube_tilt:
            return np.asarray(model(x[0], x[1], x[3], x[4]) + x[2] - p.depth_mm)
        return np.asarray(model(x[0], x[1]) + x[2] - p.depth_mm)

    def jac(x: NDArray[np.float64]) -> NDArray[np.float64]:
        """Forward differences in (cx, cy) from one batched kernel call; d/d(bias) is exactly 1."""
        h = 1e-6
        prof3 = model.many(np.array([[x[0], x[1]], [x[0] + h, x[1]], [x[0], x[1] + h]]))
        return np.column_stack([(prof3[1] - prof3[0]) / h, (prof3[2] - prof3[0]) / h,
                                np.ones(prof3.shape[1])])

    results = []
    npar = 5 if tube_tilt else 3
    # the offset stays within the prior (the start is never further than dmax from the axis): a
    # near-centred peg's profile is also matched, to ~10 um, by an offset far outside the tube
    lim = np.r_[dmax, dmax, np.inf, [MAX_TUBE_TILT_RAD] * 2][:npar]
    for j in picked:
        x0 = np.r_[starts[j, 0], starts[j, 1], bias[j], 0.0, 0.0][:npar]
        res = least_squares(fun, x0, jac=jac if not tube_tilt else "2-point", loss="soft_l1",
                            f_scale=scale, diff_step=1e-6,
                            x_scale=np.r_[1.0, 1.0, 0.1, 1e-3, 1e-3][:npar], bounds=(-lim, lim),
                            max_nfev=80 if npar == 3 else 120, xtol=1e-10, ftol=1e-10)
        hd = wrap_deg(math.degrees(math.atan2(-res.x[1], -res.x[0])))
        results.append((float(res.cost), hd, res))
    # the box bounds let a solution into its corners: the prior is a disc
    results = [t for t in results if math.hypot(t[2].x[0], t[2].x[1]) <= 1.001 * dmax]
    if not results:
        return HoleEstimate.failure("fit", f"every fitted offset lies beyond the start prior of {dmax:.3g} "
                                    "mm from the axis", n)
    results.sort(key=lambda t: t[0])
    best_cost, hole_dir, best = results[0]
    alt = [t for t in results[1:] if abs(angle_diff_deg(t[1], hole_dir)) > ALTERNATIVE_DEG]
    r_final = best.fun
    # the best explanation has no hole in it: the fitted profile is flat within the noise (a
    # peg beyond the reach of the hole's edge, R1 + r cos(tilt) from a plate's axis, turns on the
    # flat face; its direction is meaningless, whatever the cost gap says: NIST 4 mm plate, a fit
    # 11.2 mm out with confidence 1 sent the peg fast across the hole)
    fitted = r_final + p.depth_mm - best.x[2]
    if float(np.ptp(fitted)) < 3.0 * math.hypot(p.noise_mm, MODEL_FLOOR_MM):
        return HoleEstimate(False, math.nan, "fit", reason=(
            f"the profile shows no hole edge: the exact model explains it as flat, with the peg "
            f"{math.hypot(best.x[0], best.x[1]):.2f} mm from the axis"), n_samples=n,
            details={"no_edge": True})
    inlier = np.abs(r_final) < 3.0 * scale
    rms = float(np.sqrt(np.mean(r_final[inlier] ** 2))) if inlier.any() else math.inf
    if inlier.mean() < 0.7 or rms > max(3.0 * p.noise_mm, 0.02):
        return HoleEstimate(False, math.nan, "fit", reason=(
            f"the exact model does not explain the profile (rms {rms:.3f} mm, "
            f"{100 * inlier.mean():.0f} % inliers)"), n_samples=n, details={"model_mismatch": True})
    J = best.jac[inlier]
    dof = max(int(inlier.sum()) - npar, 1)
    s2 = float(np.sum(r_final[inlier] ** 2)) / dof
    try:
        cov = s2 * np.linalg.inv(J.T @ J)
    except np.linalg.LinAlgError:
        cov = np.full((npar, npar), np.nan)
    cx, cy, b = (float(v) for v in best.x[:3])
    d = math.hypot(cx, cy)
    sig_xy = math.sqrt(max(cov[0, 0] + cov[1, 1], 0.0)) if np.all(np.isfinite(cov)) else math.nan
    # direction uncertainty: the offset covariance across the radial direction, over the distance
    if d > 1e-9 and np.all(np.isfinite(cov)):
        tang = np.array([-cy / d, cx / d])
        sig_dir = math.degrees(math.sqrt(max(tang @ cov[:2, :2] @ tang, 0.0)) / d)
    else:
        sig_dir = math.nan
    # confidence: posterior odds of the best hypothesis against the best one with the hole
    # elsewhere; least_squares' cost is ~ half the sum of squares, so delta chi^2 = 2 dcost / s2
    if alt:
        dchi2 = 2.0 * (alt[0][0] - best_cost) / max(s2, 1e-12)
        conf = float(1.0 / (1.0 + math.exp(-min(max(dchi2, -700.0), 700.0) / 2.0)))
        rejected = alt[0][1]
    else:
        conf, rejected = 1.0, None
    sig_raw = sig_xy
    sig_xy = calibrated_sigma_mm("fit", sig_raw)
    if math.isfinite(sig_dir) and sig_raw > 0:
        sig_dir *= sig_xy / sig_raw
    return HoleEstimate(True, hole_dir, "fit", offset_mm=(cx, cy), offset_sigma_mm=sig_xy,
                        direction_sigma_deg=sig_dir, confidence=conf,
                        rejected_direction_deg=rejected, depth_bias_mm=b, n_samples=n,
                        details={"rms_mm": rms, "nfev": int(best.nfev), "offset_sigma_raw_mm": sig_raw,
                                 "inlier_frac": float(inlier.mean()), **_tilt_details(best.x)})
