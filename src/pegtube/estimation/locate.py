"""``locate``: hole direction (and position) from one revolution's depth profile."""

from __future__ import annotations

import functools
from collections.abc import Callable

import numpy as np
from numpy.typing import ArrayLike

from pegtube.errors import PegtubeError
from pegtube.estimation.estimate import HoleEstimate, angle_diff_deg
from pegtube.estimation.fit import locate_fit
from pegtube.estimation.minima import locate_argmin, locate_cusp
from pegtube.estimation.particle import locate_particle
from pegtube.estimation.profile_data import CleanProfile, clean_profile
from pegtube.geometry import Peg, Tube, depth_profile
from pegtube.geometry.parts import check_fit, check_tilt

METHODS: tuple[str, ...] = ("auto", "argmin", "cusp", "fit", "particle")
#: below this the profile's rise and fall (r sin tilt) drowns in a robot's noise
MIN_TILT_DEG = 1.0


def locate(
    alpha_deg: ArrayLike,
    depth_mm: ArrayLike,
    peg: Peg,
    tube: Tube,
    tilt_deg: float,
    method: str = "auto",
    *,
    rng: np.random.Generator | int | None = 0,
    fit_tube_tilt: bool = False,
    max_offset_mm: float | None = None,
) -> HoleEstimate:
    """Where is the hole, from a measured (alpha, depth) revolution?

    Args:
        alpha_deg: rotation angles of the samples [deg]; any order, any start, a little more or
            less than 360 deg, uneven spacing allowed.
        depth_mm: measured cap-centre heights [mm] (the robot's z, in the ``depth_profile``
            convention, up to a constant bias). Non-finite samples are dropped, spikes rejected.
        peg, tube, tilt_deg: what was measured.
        method: ``"argmin"`` (the paper), ``"cusp"``, ``"fit"``, ``"particle"``, or ``"auto"``:
            the fit when the exact model explains the profile, else the cusp, else the argmin;
            in a plate (no outer rim, so the deepest minimum is the hole's) the argmin after the
            fit.
        rng: seed or generator for the particle filter (the other methods are deterministic).
        fit_tube_tilt: let ``fit`` (and ``auto``) also estimate the tilt of the tube's axis
            against the robot's z (two more unknowns, a few ms more).
        max_offset_mm: the start is known to lie within this distance of the tube axis (default
            1.6 r); the fit searches and stays within it.

    Returns:
        A :class:`HoleEstimate`; falsy, with a reason, when no estimate can be made.

    Raises:
        PegtubeError: on an unknown method, bad parts or tilt, arrays of unequal length, or depths
            that cannot be millimetres of this peg at this tilt (a profile in metres or
            micrometres, a tilt in radians).
    """
    if method not in METHODS:
        raise PegtubeError(f"method={method!r} is unknown; allowed: {', '.join(METHODS)}")
    check_fit(peg, tube)
    tilt = check_tilt(tilt_deg)
    if tilt < MIN_TILT_DEG:
        raise PegtubeError(f"tilt_deg={tilt_deg!r}: the depth method needs the peg tilted by at least "
                           f"{MIN_TILT_DEG:g} deg (the paper uses 7.5 deg); was it given in radians?")
    clean = clean_profile(alpha_deg, depth_mm)
    if isinstance(clean, str):
        return HoleEstimate.failure(method, clean)
    _check_scale(clean, peg, tube, tilt, max_offset_mm)
    if clean.depth_mm.max() - clean.depth_mm.min() < 3.0 * clean.noise_mm + 1e-3:
        return HoleEstimate.failure(method, "the profile is flat: no dip toward a hole (no contact "
                                    "with an edge, or the peg was not tilted)", clean.alpha_deg.size)
    gen = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)
    runners: dict[str, Callable[[CleanProfile], HoleEstimate]] = {
        "argmin": lambda c: locate_argmin(c, outer_rim=not tube.is_plate),
        "cusp": locate_cusp,
        "fit": lambda c: locate_fit(c, peg, tube, tilt, max_distance_mm=max_offset_mm,
                                    tube_tilt=fit_tube_tilt),
        "particle": lambda c: locate_particle(c, peg, tube, tilt, gen),
    }
    if method != "auto":
        est = runners[method](clean)
    else:
        est = _auto(clean, runners, plate=tube.is_plate)
    if est and (clean.spikes or clean.dropped):
        note = f"{clean.spikes} spikes rejected, {clean.dropped} non-finite samples dropped"
        est = HoleEstimate(**{**est.__dict__, "reason": (est.reason + "; " if est.reason else "") + note})
    return est


#: a partial turn's fit starts along every one of these directions (it has no closed circle to
#: take candidate minima from) and polishes the best start of this many distinct directions
ARC_DIRECTIONS_DEG = np.arange(0.0, 360.0, 10.0)
ARC_POLISH = 4


def locate_arc(
    alpha_deg: ArrayLike,
    depth_mm: ArrayLike,
    peg: Peg,
    tube: Tube,
    tilt_deg: float,
    *,
    fit_tube_tilt: bool = False,
    max_offset_mm: float | None = None,
) -> HoleEstimate:
    """The hole position from an arc of the rotation (a partial turn), by the exact model's fit.

    The samples are taken in the order they were recorded, from the first; the arc may be any
    length the fit can use (from about 90 deg). Only the fit: the minima methods need the whole
    circle. Whether to stop the rotation on it is the caller's rule (two fits in a row that agree,
    see :class:`pegtube.control.InsertionConfig`'s ``rotation_stop``).
    """
    check_fit(peg, tube)
    tilt = check_tilt(tilt_deg)
    if tilt < MIN_TILT_DEG:
        raise PegtubeError(f"tilt_deg={tilt_deg!r}: the depth method needs the peg tilted by at least "
                           f"{MIN_TILT_DEG:g} deg (the paper uses 7.5 deg); was it given in radians?")
    clean = clean_profile(alpha_deg, depth_mm, closed=False)
    if isinstance(clean, str):
        return HoleEstimate.failure("arc:fit", clean)
    _check_scale(clean, peg, tube, tilt, max_offset_mm)
    est = locate_fit(clean, peg, tube, tilt, max_distance_mm=max_offset_mm, tube_tilt=fit_tube_tilt,
                     directions_deg=ARC_DIRECTIONS_DEG, polish=ARC_POLISH)
    return _tag(est, "arc:fit")


@functools.lru_cache(maxsize=64)
def expected_span_mm(r: float, r1: float, r2: float | None, h: float, tilt_deg: float,
                     max_offset_mm: float) -> float:
    """The largest rise-and-fall of an exact profile for starts up to ``max_offset_mm`` [mm]."""
    peg, tube = Peg(r), Tube(r1, r2, h)
    a = np.arange(0.0, 360.0, 2.0)
    span = 0.0
    near = 3.0 * (r1 - r) + 1.0  # near the axis the low rim dips deep into the bore: sample finely
    for d in np.unique(np.r_[np.linspace(0.0, near, 61), np.linspace(0.0, max_offset_mm, 41)]):
        z = depth_profile(peg, tube, tilt_deg, (float(d), 0.0), a).depth_mm
        z = z[np.isfinite(z)]
        if z.size:
            span = max(span, float(z.max() - z.min()))
    return span


def _check_scale(clean: CleanProfile, peg: Peg, tube: Tube, tilt: float, max_offset_mm: float | None) -> None:
    """Refuse a profile that cannot be depths in mm of this peg at this tilt (metres, um, radians)."""
    got = float(clean.depth_mm.max() - clean.depth_mm.min())
    reach = max_offset_mm if max_offset_mm is not None else 1.6 * peg.radius_mm
    span = expected_span_mm(peg.radius_mm, tube.inner_radius_mm, tube.outer_radius_mm, tube.height_mm,
                            tilt, reach)
    if got > 1.5 * span + 0.2:
        raise PegtubeError(
            f"depth_mm spans {got:.3g} mm, but a peg of radius {peg.radius_mm:g} mm tilted {tilt:g} deg "
            f"rises and sinks by at most {span:.3g} mm on this tube (starts within {reach:.3g} mm): give "
            "the depths in mm and the tilt in degrees")
    if 1e-6 < got < 0.01 and clean.noise_mm <= 1.0001e-4 and span > 0.1:  # 1e-4: the noise estimate's floor
        raise PegtubeError(
            f"depth_mm varies by only {got:.2g} mm without any noise (a robot resolves ~1e-3 mm): these "
            "are not depths in mm of a tilted peg on this tube (metres?)")


def _auto(clean: CleanProfile, runners: dict[str, Callable[[CleanProfile], HoleEstimate]],
          plate: bool = False) -> HoleEstimate:
    fit = runners["fit"](clean)
    if fit or fit.details.get("no_edge"):  # no hole in view: a cusp or argmin would pick noise
        return _tag(fit, "auto:fit")
    if plate:
        # a plate has no outer rim: its profile's deepest minimum is the hole's wherever the peg
        # is. The cusp test is for telling the hole's sharp minimum from the outer rim's smooth
        # one; on a plate it can only pick a sharper, shallower dent (NIST's 12 mm peg 0.33 mm
        # from the axis, where the model did not explain the profile: the cusp said 208 deg,
        # the argmin 356, the hole lay at 5.6 deg; both searches failed)
        return _tag(runners["argmin"](clean), "auto:argmin", f"fit failed: {fit.reason}")
    cusp = runners["cusp"](clean)
    if cusp:
        return _tag(_doubted(cusp, fit), "auto:cusp", f"fit failed: {fit.reason}")
    arg = runners["argmin"](clean)
    return _tag(_doubted(arg, fit), "auto:argmin", f"fit failed: {fit.reason}; cusp failed: {cusp.reason}")


#: the most a fallback's confidence can be when the exact model did not explain the profile
MISMATCH_CONFIDENCE = 0.5


def _doubted(est: HoleEstimate, fit: HoleEstimate) -> HoleEstimate:
    """A fallback after a fit the exact model could not make: the parts or the tilt given may be
    wrong (a 3 deg tilt for a 7.5 deg profile gave 'auto:cusp, confidence 1.000'), so its
    confidence is capped and the reason says what to check."""
    if not fit.details.get("model_mismatch") or est.confidence <= MISMATCH_CONFIDENCE:
        return est
    return HoleEstimate(**{**est.__dict__, "confidence": MISMATCH_CONFIDENCE, "reason": "; ".join(
        x for x in (est.reason, "confidence capped: check the radii and the tilt given") if x)})


def _tag(est: HoleEstimate, method: str, reason: str = "") -> HoleEstimate:
    return HoleEstimate(**{**est.__dict__, "method": method,
                           "reason": "; ".join(x for x in (est.reason, reason) if x)})


__all__ = ["METHODS", "angle_diff_deg", "locate"]
