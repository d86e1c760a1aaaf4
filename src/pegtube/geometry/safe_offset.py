"""The largest offset at which the deepest point of the profile still points to the hole."""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np

from pegtube.geometry import _kernels as K
from pegtube.geometry.parts import Peg, Tube, check_fit, check_tilt


@dataclass(frozen=True)
class SafeOffset:
    """Safe offset for hole detection by the profile minimum (the paper's Sec. III-A).

    Attributes:
        paper_mm: positive root of the paper's equation (20), nan if it has none.
        exact_mm: offset at which, in the exact model, the smooth outer-rim minimum becomes as
            deep as the hole-ward cusp; beyond it the deepest point points away from the hole.
            nan if the hole-ward minimum stays the deepest up to R2 + r. For a hole in a plate
            (no outer rim, so no second minimum) it is the capture range R1 + r cos(tilt):
            beyond it the lowest rim point never reaches over the hole and the profile is flat.
            The paper's eq. (20) needs an outer rim: ``paper_mm`` is nan for a plate.
            A chamfer of width w moves the edge the rim must reach out to R1 + w (the capture
            range of a plate becomes R1 + w + r cos(tilt)); the paper's model has no chamfer, so
            ``paper_mm`` is nan for a chamfered hole. The paper's model knows the peg's rim
            only: for a chamfered peg it is the cap's rim, radius r minus the chamfer.
    """

    paper_mm: float
    exact_mm: float


def paper_safe_offset_mm(r: float, r1: float, r2: float, theta: float) -> float:
    """Positive root of (3 - tan^2 t) c^2 - 2 R2 (1 - tan^2 t) c + (r^2 - R2^2 tan^2 t - R1^2) = 0."""
    t2 = math.tan(theta) ** 2
    a, b, c = 3.0 - t2, -2.0 * r2 * (1.0 - t2), r * r - r2 * r2 * t2 - r1 * r1
    disc = b * b - 4.0 * a * c
    if disc < 0.0:
        return math.nan
    roots = sorted(x for x in ((-b - math.sqrt(disc)) / (2 * a), (-b + math.sqrt(disc)) / (2 * a)))
    pos = [x for x in roots if x > 0.0]
    return pos[0] if pos else math.nan


def _depth(d: float, a: float, theta: float, g: tuple[float, ...]) -> float:
    """Exact depth at offset (-d, 0) and rotation angle a; ``g``: the parts' numbers
    (r, R1, R2, H, tube chamfer width and tan(angle), peg chamfer width and tan(angle))."""
    return float(K.depth_one(-d, 0.0, a, theta, *g)[0])


def _margin_mm(d: float, theta: float, g: tuple[float, ...]) -> float:
    """Depth of the outer-side minimum minus the hole-ward cusp depth, peg at offset (-d, 0).

    The hole then lies at alpha = 0, where the cusp is (mirror symmetry); the smooth minimum lies
    on the opposite half, searched densely and polished with a bounded scalar minimisation.
    """
    from scipy.optimize import minimize_scalar

    cusp = _depth(d, 0.0, theta, g)
    grid = np.deg2rad(np.arange(90.0, 270.0 + 1e-9, 0.25))
    vals = np.array([_depth(d, a, theta, g) for a in grid])
    k = int(np.argmin(vals))
    lo, hi = grid[max(k - 1, 0)], grid[min(k + 1, grid.size - 1)]
    res = minimize_scalar(
        lambda a: _depth(d, a, theta, g),
        bounds=(lo, hi), method="bounded", options={"xatol": 1e-10},
    )
    return float(min(vals[k], res.fun)) - float(cusp)


def safe_offset(peg: Peg, tube: Tube, tilt_deg: float) -> SafeOffset:
    """Both safe offsets in [mm]: the paper's eq. (20) and the exact one.

    Raises:
        PegtubeError: on invalid parts or tilt.
    """
    from scipy.optimize import brentq

    check_fit(peg, tube)
    theta = math.radians(check_tilt(tilt_deg))
    r, r1, r2, h = peg.radius_mm, tube.inner_radius_mm, tube.outer_bound_mm, tube.height_mm
    w = tube.chamfer_mm
    g = (r, r1, r2, h, w, math.tan(math.radians(tube.chamfer_angle_deg)), peg.chamfer_mm,
         math.tan(math.radians(peg.chamfer_angle_deg)))
    if tube.is_plate:
        return SafeOffset(paper_mm=math.nan,
                          exact_mm=r1 + w + peg.lowest_point_mm(theta)[0] if theta > 0.0 else math.nan)
    paper = paper_safe_offset_mm(peg.cap_radius_mm, r1, r2, theta) if w == 0.0 else math.nan
    exact = math.nan
    if theta > 0.0:
        step = min(0.05, (r2 + r) / 200.0)  # 0.05 mm, finer for parts under 10 mm across
        ds = np.arange(step, r2 + r, step)
        prev = _margin_mm(ds[0], theta, g)
        for d0, d1 in itertools.pairwise(ds):
            cur = _margin_mm(d1, theta, g)
            if prev > 0.0 >= cur:
                exact = brentq(_margin_mm, d0, d1, args=(theta, g), xtol=1e-9)
                break
            prev = cur
    return SafeOffset(paper_mm=paper, exact_mm=float(exact))
