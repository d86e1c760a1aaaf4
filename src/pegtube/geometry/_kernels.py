"""Compiled scalar kernels for the depth of a tilted peg lowered onto a tube.

Everything here is in millimetres and radians, on plain floats; :mod:`pegtube.geometry.profile`
wraps it in the validated, broadcasting public API.

The exact model (see ``docs/geometry.md`` for the derivation)
-----------------------------------------------------------
Work in a frame rotated by the rotation angle alpha, with ``s`` along the lean direction and ``t``
across it; the peg's bottom-cap centre projects to ``(cs, ct)`` relative to the tube axis. The
tube plus table is a height field (0 on the closed annulus R1 <= rho <= R2, -H elsewhere) and the
peg is convex, so its lower envelope ``L(s, t)`` (height of the lowest peg point above each
horizontal point, relative to the cap centre) is a convex function, and the first-contact height
is ``-min L`` over the annulus (or the table). With ``w = sqrt(r^2 - t^2)``::

    L = -s tan(theta)                       on the cap,   s <= w cos(theta)
    L = (s cos(theta) - w) / sin(theta)     on the side,  s >= w cos(theta)

The lowest rim point decides the case: over the annulus -> ``r sin(theta)`` (rim on the face);
over the hole -> the minimum of L over the inner edge circle; outside the tube -> the minimum over
the disc R2, which lies on the outer edge circle. On an edge circle the minimum is at a rim
crossing (rim on the edge, a kink of L), at the circle point where the cap plane is lowest (cap
face on the edge), or on the side (a generator of the cylinder crossing the edge). Each candidate
is found by bracketed Newton root finding to ~1e-12 mm, never by sampling alone.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

# Contact state codes; labels live in pegtube.geometry.profile.ContactState.
FACE = 0  # rim of the bottom cap on the flat top face
INNER_RIM = 1  # rim on the inner edge (two-point cusp toward the hole at the profile minimum)
INNER_SIDE = 2  # curved side of the peg on the inner edge
INNER_CAP = 3  # cap face on the inner edge (kept for completeness; never a first contact)
OUTER_RIM = 4  # rim on the outer edge
OUTER_CAP = 5  # cap face on the outer edge
OUTER_SIDE = 6  # curved side on the outer edge (peg hanging beside the tube)
TABLE = 7  # peg dropped into the hole or beside the tube onto the table
CAP_FACE = 8  # vertical peg: the whole cap flat on the top face
UNDEFINED = 9  # paper model only: the algorithm has no answer for this pose
CHAMFER_RIM = 10  # rim of the bottom cap on the chamfer's cone
CHAMFER_EDGE = 11  # the chamfer's lower edge (where it meets the bore) under the peg

_GRID_SHIFT = 0.3183098861837907  # 1/pi: an irrational fraction of a cell
_N_SCAN = 32  # grid cells for bracketing the extrema of a degree-2 trigonometric polynomial
_TOL_MIN = 1e-9  # bracket width at which a smooth minimum stops: value error ~ f'' dx^2 < 1e-12 mm
_TOL = 1e-14  # bracket width (radians) at which root finding stops
_PI = math.pi
_GRID = -_PI + (np.arange(_N_SCAN + 1) + _GRID_SHIFT) * (2.0 * _PI / _N_SCAN)
_GRID_COS = np.cos(_GRID)
_GRID_SIN = np.sin(_GRID)
_GRID_SIN2 = np.sin(2.0 * _GRID)
_GRID_COS2 = np.cos(2.0 * _GRID)
_N_HALF = _N_SCAN // 2
_HALF = np.arange(_N_HALF + 1) * (2.0 * _PI / _N_SCAN)  # 0 .. pi
_HALF_COS = np.cos(_HALF)
_HALF_SIN = np.sin(_HALF)


@njit(cache=True, inline="always")
def _trig2(beta: float, a0: float, b1: float, c1: float, d2: float, order: int) -> tuple:
    """f = a0 + b1 cos(b) + c1 sin(b) + d2 cos(2b); returns (f^(order), f^(order+1))."""
    cb = math.cos(beta)
    sb = math.sin(beta)
    c2 = cb * cb - sb * sb
    s2 = 2.0 * sb * cb
    if order == 0:
        return a0 + b1 * cb + c1 * sb + d2 * c2, -b1 * sb + c1 * cb - 2.0 * d2 * s2
    return -b1 * sb + c1 * cb - 2.0 * d2 * s2, -b1 * cb - c1 * sb - 4.0 * d2 * c2


@njit(cache=True)
def _rtsafe(lo: float, hi: float, a0: float, b1: float, c1: float, d2: float, order: int) -> float:
    """Root of the order-th derivative of the trig polynomial in [lo, hi] (signs must differ)."""
    flo = _trig2(lo, a0, b1, c1, d2, order)[0]
    fhi = _trig2(hi, a0, b1, c1, d2, order)[0]
    return _rtsafe_f(lo, hi, flo, fhi, a0, b1, c1, d2, order)


@njit(cache=True)
def _rtsafe_f(lo: float, hi: float, flo: float, fhi: float, a0: float, b1: float, c1: float,
              d2: float, order: int) -> float:
    """:func:`_rtsafe` given the function values at the bracket ends (either order of lo, hi)."""
    if flo == 0.0:
        return lo
    if fhi == 0.0:
        return hi
    if flo < 0.0:
        xl, xh = lo, hi
    else:
        xl, xh = hi, lo
    x = lo - flo * (hi - lo) / (fhi - flo)  # regula falsi start: saves Newton steps
    dxold = abs(hi - lo)
    dx = dxold
    f, df = _trig2(x, a0, b1, c1, d2, order)
    for _ in range(100):
        if ((x - xh) * df - f) * ((x - xl) * df - f) > 0.0 or abs(2.0 * f) > abs(dxold * df):
            dxold = dx
            dx = 0.5 * (xh - xl)
            x = xl + dx
        else:
            dxold = dx
            dx = f / df
            x -= dx
        if abs(dx) < _TOL:
            break
        f, df = _trig2(x, a0, b1, c1, d2, order)
        if f < 0.0:
            xl = x
        else:
            xh = x
    return x


@njit(cache=True)
def first_root(a0: float, b1: float, c1: float, d2: float, direction: float) -> float:
    """First root of f = a0 + b1 cos b + c1 sin b + d2 cos 2b met going from b = 0 toward
    ``direction`` * pi (direction = +1 or -1); nan if f keeps its sign up to +-pi.

    Same cell logic as :func:`trig2_roots`, on a half grid starting at 0: a sign change of f
    brackets the root; a turn of f back from zero inside a cell (near-tangency) is refined.
    """
    f0 = a0 + b1 + d2
    gd0 = direction * c1  # derivative along the scan direction
    x0 = 0.0
    for k in range(1, _N_HALF + 1):
        ck, sk = _HALF_COS[k], direction * _HALF_SIN[k]
        x1 = direction * _HALF[k]
        f1 = a0 + b1 * ck + c1 * sk + d2 * (ck * ck - sk * sk)
        gd1 = direction * (-b1 * sk + c1 * ck - 4.0 * d2 * sk * ck)
        if f0 * f1 <= 0.0:
            return _rtsafe_f(x0, x1, f0, f1, a0, b1, c1, d2, 0)
        if gd0 * gd1 < 0.0 and (f0 > 0.0) == (gd0 < 0.0):
            e = _rtsafe(x0, x1, a0, b1, c1, d2, 1)
            fe = _trig2(e, a0, b1, c1, d2, 0)[0]
            if fe * f0 <= 0.0:
                return _rtsafe_f(x0, e, f0, fe, a0, b1, c1, d2, 0)
        x0, f0, gd0 = x1, f1, gd1
    return math.nan


@njit(cache=True)
def _wrap(beta: float) -> float:
    """Angle in (-pi, pi]."""
    return math.atan2(math.sin(beta), math.cos(beta))


@njit(cache=True)
def trig2_roots(a0: float, b1: float, c1: float, d2: float, out: np.ndarray) -> int:
    """All roots in (-pi, pi] of f = a0 + b1 cos b + c1 sin b + d2 cos 2b; returns how many.

    f and f' are tabulated on a fixed grid of ``_N_SCAN`` cells. A cell where f changes sign holds
    a root, found by bracketed Newton. A cell where f keeps its sign but f' changes sign toward
    zero holds an extremum that may cross zero (a near-tangency): the extremum is refined and, if
    it does cross, both roots are found on either side of it. The grid starts off every symmetric
    point (0, pi/2, pi) so that an extremum sitting exactly there falls inside a cell. ``out``
    must hold 4 values (a degree-2 trigonometric polynomial has at most 4 roots).
    """
    n = 0
    x0 = _GRID[0]
    f0 = a0 + b1 * _GRID_COS[0] + c1 * _GRID_SIN[0] + d2 * _GRID_COS2[0]
    g0 = -b1 * _GRID_SIN[0] + c1 * _GRID_COS[0] - 2.0 * d2 * _GRID_SIN2[0]
    for k in range(1, _N_SCAN + 1):
        x1 = _GRID[k]
        f1 = a0 + b1 * _GRID_COS[k] + c1 * _GRID_SIN[k] + d2 * _GRID_COS2[k]
        g1 = -b1 * _GRID_SIN[k] + c1 * _GRID_COS[k] - 2.0 * d2 * _GRID_SIN2[k]
        if f0 == 0.0:
            if n < 4:
                out[n] = _wrap(x0)
                n += 1
        elif f0 * f1 < 0.0:
            if n < 4:
                out[n] = _wrap(_rtsafe(x0, x1, a0, b1, c1, d2, 0))
                n += 1
        elif g0 * g1 < 0.0 and (f0 > 0.0) == (g0 < 0.0):
            e = _rtsafe(x0, x1, a0, b1, c1, d2, 1)
            fe = _trig2(e, a0, b1, c1, d2, 0)[0]
            if fe * f0 < 0.0 and n < 3:
                out[n] = _wrap(_rtsafe(x0, e, a0, b1, c1, d2, 0))
                out[n + 1] = _wrap(_rtsafe(e, x1, a0, b1, c1, d2, 0))
                n += 2
        x0, f0, g0 = x1, f1, g1
    return n


@njit(cache=True, inline="always")
def _side_inner(phi: float, cs: float, ct: float, r: float, rr: float, cth: float) -> tuple:
    """G(phi) = cos(theta) S - r cos(phi) and G'(phi) for a generator exiting circle rr.

    S = sqrt(rr^2 - y^2), y = ct + r sin(phi); L_side = (G - cos(theta) cs) / sin(theta).
    """
    sp = math.sin(phi)
    cp = math.cos(phi)
    y = ct + r * sp
    s2 = rr * rr - y * y
    s = math.sqrt(s2) if s2 > 0.0 else 0.0
    g = cth * s - r * cp
    if s > 1e-300:
        dg = r * (sp - cth * y * cp / s)
    else:
        dg = r * sp
    return g, dg


@njit(cache=True)
def _min_side_inner(lo: float, hi: float, cs: float, ct: float, r: float, rr: float,
                    cth: float) -> tuple:
    """Minimum of G over [lo, hi]: endpoints and every interior sign change - to + of G'."""
    best_x = lo
    best = _side_inner(lo, cs, ct, r, rr, cth)[0]
    ghi = _side_inner(hi, cs, ct, r, rr, cth)[0]
    if ghi < best:
        best, best_x = ghi, hi
    m = 8
    h = (hi - lo) / m
    x0 = lo
    d0 = _side_inner(x0, cs, ct, r, rr, cth)[1]
    for k in range(1, m + 1):
        x1 = lo + k * h if k < m else hi
        d1 = _side_inner(x1, cs, ct, r, rr, cth)[1]
        if d0 < 0.0 and d1 >= 0.0:
            # bisection with secant steps on G' (G'' is messy; the bracket keeps it safe)
            a, b, da, db = x0, x1, d0, d1
            for it in range(100):
                if b - a < _TOL_MIN:
                    break
                # secant steps, every third one a bisection so the bracket always shrinks
                xs = 0.5 * (a + b)
                if it % 3 != 2 and db != da:
                    xq = a - da * (b - a) / (db - da)
                    if a < xq < b:
                        xs = xq
                ds = _side_inner(xs, cs, ct, r, rr, cth)[1]
                if ds < 0.0:
                    a, da = xs, ds
                else:
                    b, db = xs, ds
            xm = 0.5 * (a + b)
            gm = _side_inner(xm, cs, ct, r, rr, cth)[0]
            if gm < best:
                best, best_x = gm, xm
        x0, d0 = x1, d1
    return best, best_x


@njit(cache=True, inline="always")
def _side_outer(phi: float, cs: float, ct: float, r: float, a: float, rr: float,
                cth: float) -> float:
    """G(phi) = -cos(theta) S - r cos(phi) for a generator entering the disc rr, or +inf."""
    sp = math.sin(phi)
    cp = math.cos(phi)
    y = ct + r * sp
    x = cs + a * cp
    s2 = rr * rr - y * y
    if s2 < 0.0 or x >= 0.0 or x * x + y * y < rr * rr:
        return math.inf
    return -cth * math.sqrt(s2) - r * cp


@njit(cache=True)
def _min_side_outer(lo: float, hi: float, cs: float, ct: float, r: float, a: float, rr: float,
                    cth: float) -> float:
    """Minimum of the outer side function over [lo, hi] (rare case: peg hanging beside the tube).

    Dense scan, then golden-section refinement around the best valid sample.
    """
    m = 64
    h = (hi - lo) / m
    best = math.inf
    kbest = -1
    for k in range(m + 1):
        g = _side_outer(lo + k * h, cs, ct, r, a, rr, cth)
        if g < best:
            best, kbest = g, k
    if kbest < 0:
        return math.inf
    ga = max(lo, lo + (kbest - 1) * h)
    gb = min(hi, lo + (kbest + 1) * h)
    invphi = 0.6180339887498949
    x1 = gb - invphi * (gb - ga)
    x2 = ga + invphi * (gb - ga)
    f1 = _side_outer(x1, cs, ct, r, a, rr, cth)
    f2 = _side_outer(x2, cs, ct, r, a, rr, cth)
    for _ in range(80):
        if gb - ga < _TOL_MIN:
            break
        if f1 < f2:
            gb, x2, f2 = x2, x1, f1
            x1 = gb - invphi * (gb - ga)
            f1 = _side_outer(x1, cs, ct, r, a, rr, cth)
        else:
            ga, x1, f1 = x1, x2, f2
            x2 = ga + invphi * (gb - ga)
            f2 = _side_outer(x2, cs, ct, r, a, rr, cth)
    return min(best, f1, f2)


@njit(cache=True)
def exact_depth(cx: float, cy: float, alpha: float, theta: float, r: float, r1: float,
                r2: float, height: float) -> tuple:
    """Exact first-contact height (mm) of the bottom-cap centre and the contact state code."""
    return lowered(cx, cy, alpha, theta, r, r1, r2, height, True)


@njit(cache=True)
def lowered(cx: float, cy: float, alpha: float, theta: float, r: float, r1: float, r2: float,
            height: float, side: bool) -> tuple:
    """:func:`exact_depth` of the peg (``side``: with its curved side) or of its bottom disc alone
    (a disc of radius r: the rim and the cap, which is what one slice of a chamfer is)."""
    ca = math.cos(alpha)
    sa = math.sin(alpha)
    cs = cx * ca + cy * sa
    ct = -cx * sa + cy * ca
    sth = math.sin(theta)
    cth = math.cos(theta)
    if sth <= 0.0:
        d = math.hypot(cx, cy)
        if d + r >= r1 and d - r <= r2:
            return 0.0, CAP_FACE
        return -height, TABLE
    a = r * cth
    rho2 = (cs + a) ** 2 + ct * ct
    if r1 * r1 <= rho2 <= r2 * r2:
        return r * sth, FACE
    inside = rho2 < r1 * r1
    rr = r1 if inside else r2
    tan_th = sth / cth
    best = math.inf
    state = TABLE
    # rim crossings of the edge circle: the lowest rim point over the tube on each side
    a0 = cs * cs + ct * ct + 0.5 * (a * a + r * r) - rr * rr
    b1, c1, d2 = 2.0 * a * cs, 2.0 * r * ct, 0.5 * (a * a - r * r)
    plus = first_root(a0, b1, c1, d2, 1.0)
    minus = first_root(a0, b1, c1, d2, -1.0)
    for phi in (plus, minus):
        if phi == phi:
            lr = -r * sth * math.cos(phi)
            if lr < best:
                best = lr
                state = INNER_RIM if inside else OUTER_RIM
    # cap face over the edge circle, at the circle point furthest along the lean direction
    es = (rr - cs) / a
    et = ct / r
    if es * es + et * et < 1.0:
        lc = -(rr - cs) * tan_th
        if lc < best - 1e-12:
            best = lc
            state = INNER_CAP if inside else OUTER_CAP
    # curved side over the edge circle: generators from the front half of the rim
    lo = -0.5 * _PI if not (minus == minus) else max(minus, -0.5 * _PI)
    hi = 0.5 * _PI if not (plus == plus) else min(plus, 0.5 * _PI)
    # cheap lower bounds first: S >= S_min (inner) or S <= R2 (outer), cos(phi) <= 1; the side
    # is searched only when it could beat the rim and cap candidates
    g = math.inf
    if not side:
        pass
    elif inside:
        ymax = max(abs(ct + r * math.sin(lo)), abs(ct + r * math.sin(hi)))
        smin = math.sqrt(rr * rr - ymax * ymax) if ymax < rr else 0.0
        if (cth * (smin - cs) - r) / sth < best:
            g, _x = _min_side_inner(lo, hi, cs, ct, r, rr, cth)
    elif cs + a * min(math.cos(lo), math.cos(hi)) < 0.0 and (-cth * (cs + rr) - r) / sth < best:
        # a generator can only enter the disc from a rim point on its far side (x < 0)
        g = _min_side_outer(lo, hi, cs, ct, r, a, rr, cth)
    if g < math.inf:
        ls = (g - cth * cs) / sth
        if ls < best - 1e-12:
            best = ls
            state = INNER_SIDE if inside else OUTER_SIDE
    cz = -best
    table = -height + r * sth
    if table >= cz:
        return table, TABLE
    return cz, state


@njit(cache=True)
def exact_depth_many(cx: np.ndarray, cy: np.ndarray, alpha: np.ndarray, theta: float, r: float,
                     r1: float, r2: float, height: float, depth: np.ndarray,
                     code: np.ndarray) -> None:
    """Loop of :func:`exact_depth` over flat arrays of equal length (outputs written in place)."""
    for i in range(cx.shape[0]):
        d, c = exact_depth(cx[i], cy[i], alpha[i], theta, r, r1, r2, height)
        depth[i] = d
        code[i] = c


@njit(cache=True)
def paper_depth(cx: float, cy: float, alpha: float, theta: float, r: float, r1: float,
                r2: float) -> tuple:
    """Scalar :func:`_paper_depth` (allocates its scratch)."""
    return _paper_depth(cx, cy, alpha, theta, r, r1, r2, np.empty(4))


@njit(cache=True)
def _paper_depth(cx: float, cy: float, alpha: float, theta: float, r: float, r1: float,
                 r2: float, roots: np.ndarray) -> tuple:
    """Algorithm III.1 of the paper (equations 1-13) as published, with two repairs noted inline.

    Returns (c_z in mm, state code); nan/UNDEFINED where the algorithm has no answer.
    """
    sth = math.sin(theta)
    ca = math.cos(alpha)
    sa = math.sin(alpha)
    psi = math.asin(sa * sth)  # eq. (5): tilt about X
    phi = math.asin(ca * sth)  # eq. (5): tilt about Y
    # n = Qx Qy e_z with the sign of Qx chosen so that P_l (beta = alpha) is the low point;
    # the paper does not print Qx and Qy, this is the convention that makes its text true.
    cps, sps = math.cos(psi), math.sin(psi)
    cph, sph = math.cos(phi), math.sin(phi)
    nx, ny, nz = sph, cph * sps, cph * cps
    ux, uy = cph, -sph * sps
    vx, vy = 0.0, cps
    xl = cx + r * (ca * ux + sa * vx)  # eq. (1) at beta = alpha
    yl = cy + r * (ca * uy + sa * vy)
    rho2 = xl * xl + yl * yl
    b = r * math.cos(theta)  # eq. (6): a = r along alpha, b = r cos(theta) across it
    cs = cx * ca + cy * sa
    ct = -cx * sa + cy * ca
    if rho2 < r1 * r1:
        rr = r1
        state = INNER_RIM
    elif rho2 <= r2 * r2:
        return r * sth, FACE
    else:
        rr = r2
        state = OUTER_RIM
        nh = math.hypot(nx, ny)
        if nh > 0.0:
            # eq. (11) prints y_t = sign(n_y) (n_y/n_x) x_t, which is never negative; its
            # evident intent (P_t along the projected normal, eq. 10) is used instead.
            xt = rr * nx / nh
            yt = rr * ny / nh
            et = (ca * (xt - cx) + sa * (yt - cy)) / r
            eu = (-sa * (xt - cx) + ca * (yt - cy)) / b
            if et * et + eu * eu - 1.0 < 0.0:
                return (nx * (xt - cx) + ny * (yt - cy)) / nz, OUTER_CAP  # eq. (13)
    # intersection of the ellipse (6)-(7) with the circle (4) of radius rr
    a0 = cs * cs + ct * ct + 0.5 * (r * r + b * b) - rr * rr
    n = trig2_roots(a0, 2.0 * r * cs, 2.0 * b * ct, 0.5 * (r * r - b * b), roots)
    if n == 0:
        return math.nan, UNDEFINED
    best_d = math.inf
    best_z = math.nan
    for i in range(n):
        bt = roots[i]
        xe = r * math.cos(bt)
        ye = b * math.sin(bt)
        xi = cx + ca * xe - sa * ye
        yi = cy + sa * xe + ca * ye
        d = (xi - xl) ** 2 + (yi - yl) ** 2
        if d < best_d:
            best_d = d
            best_z = (nx * (xi - cx) + ny * (yi - cy)) / nz  # eqs. (8) and (12)
    return best_z, state


@njit(cache=True)
def paper_depth_many(cx: np.ndarray, cy: np.ndarray, alpha: np.ndarray, theta: float, r: float,
                     r1: float, r2: float, depth: np.ndarray, code: np.ndarray) -> None:
    """Loop of :func:`paper_depth` over flat arrays of equal length."""
    roots = np.empty(4)
    for i in range(cx.shape[0]):
        d, c = _paper_depth(cx[i], cy[i], alpha[i], theta, r, r1, r2, roots)
        depth[i] = d
        code[i] = c


@njit(cache=True)
def exact_depth_many_tilts(cx: np.ndarray, cy: np.ndarray, alpha: np.ndarray, theta: np.ndarray,
                           r: float, r1: float, r2: float, height: float, depth: np.ndarray,
                           code: np.ndarray) -> None:
    """:func:`exact_depth_many` with a tilt per element (for a tube whose axis is not vertical)."""
    for i in range(cx.shape[0]):
        d, c = exact_depth(cx[i], cy[i], alpha[i], theta[i], r, r1, r2, height)
        depth[i] = d
        code[i] = c


_N_CHAMFER = 512  # rim samples that bracket the maxima of the rim-on-cone height
_GOLD = 0.3819660112501051  # 2 - golden ratio


@njit(cache=True, inline="always")
def _rim_on_cone(phi: float, cs: float, ct: float, a: float, r: float, rsth: float, r1: float,
                 r_top: float, tanb: float) -> float:
    """Cap-centre height at which rim point phi rests on the chamfer's cone; -inf off the cone."""
    x = cs + a * math.cos(phi)
    y = ct + r * math.sin(phi)
    rho = math.sqrt(x * x + y * y)
    if rho < r1 or rho > r_top:
        return -math.inf
    return tanb * (rho - r_top) + rsth * math.cos(phi)


@njit(cache=True)
def chamfer_depth(cx: float, cy: float, alpha: float, theta: float, r: float, r1: float,
                  r2: float, height: float, width: float, tanb: float) -> tuple:
    """:func:`chamfered_lowered` of the whole peg."""
    return chamfered_lowered(cx, cy, alpha, theta, r, r1, r2, height, width, tanb, True)


@njit(cache=True)
def chamfered_lowered(cx: float, cy: float, alpha: float, theta: float, r: float, r1: float,
                      r2: float, height: float, width: float, tanb: float, side: bool) -> tuple:
    """Exact first contact on a tube whose inner edge has a chamfer (a cone from R1 at depth
    ``width`` x ``tanb`` up to the face at R1 + ``width``).

    The contact is the highest of: the tube without the chamfer but with the bore widened to
    R1 + w (the face, its edges, the table); the chamfer's lower edge circle (R1, at depth
    w tan(beta)), as an edge circle of :func:`exact_depth` lowered by that depth; and the rim
    resting on the cone. Nothing else can touch first when beta + tilt < 90 deg: on the cap
    region the height above the cone is convex (cone convex, cap plane linear) and on the side
    region it falls monotonically away from the rim (the side rises at cot(tilt) > tan(beta)),
    so neither has an interior maximum. The rim-on-cone maximum is bracketed on 512 rim samples
    and refined by golden-section search to 1e-12 rad. ``side`` False: the bottom disc alone
    (see :func:`lowered`).
    """
    r_top = r1 + width
    depth, code = lowered(cx, cy, alpha, theta, r, r_top, r2, height, side)
    if code == FACE or code == CAP_FACE:
        return depth, code  # nothing on the chamfer (below the face) can be higher
    sth = math.sin(theta)
    drop = width * tanb
    if sth <= 0.0:  # vertical peg: the cap is a flat disc; its contact is at the highest cone point
        d = math.hypot(cx, cy)
        if d + r >= r1 and d - r <= r_top:
            zc = tanb * (min(d + r, r_top) - r_top)
            if zc > depth:
                return zc, CHAMFER_RIM
        return depth, code
    # the chamfer's lower edge, when the lowest rim point is over the bore
    ca = math.cos(alpha)
    sa = math.sin(alpha)
    cs = cx * ca + cy * sa
    ct = -cx * sa + cy * ca
    a = r * math.cos(theta)
    if (cs + a) ** 2 + ct * ct < r1 * r1:
        d_edge, c_edge = lowered(cx, cy, alpha, theta, r, r1, math.inf, height, side)
        if c_edge != TABLE and d_edge - drop > depth:
            depth, code = d_edge - drop, CHAMFER_EDGE
    # the rim on the cone
    rsth = r * sth
    step = 2.0 * _PI / _N_CHAMFER
    prev2 = _rim_on_cone(-_PI - step, cs, ct, a, r, rsth, r1, r_top, tanb)
    prev1 = _rim_on_cone(-_PI, cs, ct, a, r, rsth, r1, r_top, tanb)
    for k in range(1, _N_CHAMFER + 2):
        phi = -_PI + k * step
        cur = _rim_on_cone(phi, cs, ct, a, r, rsth, r1, r_top, tanb)
        if prev1 > -math.inf and prev1 >= prev2 and prev1 >= cur:
            lo, hi = phi - 2.0 * step, phi
            x1 = lo + _GOLD * (hi - lo)
            x2 = hi - _GOLD * (hi - lo)
            f1 = _rim_on_cone(x1, cs, ct, a, r, rsth, r1, r_top, tanb)
            f2 = _rim_on_cone(x2, cs, ct, a, r, rsth, r1, r_top, tanb)
            best = prev1
            while hi - lo > 1e-12:
                if f1 >= f2:
                    hi, x2, f2 = x2, x1, f1
                    x1 = lo + _GOLD * (hi - lo)
                    f1 = _rim_on_cone(x1, cs, ct, a, r, rsth, r1, r_top, tanb)
                else:
                    lo, x1, f1 = x1, x2, f2
                    x2 = hi - _GOLD * (hi - lo)
                    f2 = _rim_on_cone(x2, cs, ct, a, r, rsth, r1, r_top, tanb)
            best = max(best, f1, f2)
            if best > depth:
                depth, code = best, CHAMFER_RIM
        prev2, prev1 = prev1, cur
    return depth, code


@njit(cache=True)
def chamfer_depth_many(cx: np.ndarray, cy: np.ndarray, alpha: np.ndarray, theta: np.ndarray,
                       r: float, r1: float, r2: float, height: float, width: float, tanb: float,
                       depth: np.ndarray, code: np.ndarray) -> None:
    """Loop of :func:`chamfer_depth` over flat arrays (``theta``: one tilt per element)."""
    for i in range(cx.shape[0]):
        d, c = chamfer_depth(cx[i], cy[i], alpha[i], theta[i], r, r1, r2, height, width, tanb)
        depth[i] = d
        code[i] = c


PEG_CHAMFER = 12  # the peg's chamfer (the cone between its cap and its side) on an edge of the tube
_N_BAND = 16  # slices of the peg's chamfer sampled before the highest one is refined


@njit(cache=True)
def _body(cx: float, cy: float, alpha: float, theta: float, r: float, r1: float, r2: float,
          height: float, tw: float, ttan: float, side: bool) -> tuple:
    """The first contact of a chamferless peg (``side``) or of a disc, on a tube chamfered or not."""
    if tw > 0.0:
        return chamfered_lowered(cx, cy, alpha, theta, r, r1, r2, height, tw, ttan, side)
    return lowered(cx, cy, alpha, theta, r, r1, r2, height, side)


@njit(cache=True, inline="always")
def _slice(lam: float, cx: float, cy: float, alpha: float, theta: float, r: float, r1: float,
           r2: float, height: float, tw: float, ttan: float, pw: float, ph: float) -> tuple:
    """Cap-centre height at which slice ``lam`` of the peg's chamfer (0: the cap, 1: its top
    circle) first touches, and the contact code."""
    up = lam * ph  # the slice's height above the cap, along the axis
    sth = math.sin(theta)
    d, code = _body(cx + up * sth * math.cos(alpha), cy + up * sth * math.sin(alpha), alpha, theta,
                    r - pw + lam * pw, r1, r2, height, tw, ttan, False)
    return d - up * math.cos(theta), code


@njit(cache=True)
def _reach(miss: float, hit: float, cx: float, cy: float, alpha: float, theta: float, r: float,
           r1: float, r2: float, height: float, tw: float, ttan: float, pw: float, ph: float) -> float:
    """Between a slice that misses the tube and one that touches it, the slice that just touches
    (bisection to 1e-14 in lam): the touching end of the last bracket."""
    for _ in range(60):
        if abs(hit - miss) < 1e-14:
            break
        mid = 0.5 * (miss + hit)
        if _slice(mid, cx, cy, alpha, theta, r, r1, r2, height, tw, ttan, pw, ph)[1] == TABLE:
            miss = mid
        else:
            hit = mid
    return hit


@njit(cache=True)
def _golden_slice(lo: float, hi: float, cx: float, cy: float, alpha: float, theta: float, r: float,
                  r1: float, r2: float, height: float, tw: float, ttan: float, pw: float,
                  ph: float) -> float:
    """The highest slice contact in [lo, hi] (golden-section search to 1e-12, ends included)."""
    best = max(_slice(lo, cx, cy, alpha, theta, r, r1, r2, height, tw, ttan, pw, ph)[0],
               _slice(hi, cx, cy, alpha, theta, r, r1, r2, height, tw, ttan, pw, ph)[0])
    x1 = lo + _GOLD * (hi - lo)
    x2 = hi - _GOLD * (hi - lo)
    f1 = _slice(x1, cx, cy, alpha, theta, r, r1, r2, height, tw, ttan, pw, ph)[0]
    f2 = _slice(x2, cx, cy, alpha, theta, r, r1, r2, height, tw, ttan, pw, ph)[0]
    while hi - lo > 1e-12:
        if f1 >= f2:
            hi, x2, f2 = x2, x1, f1
            x1 = lo + _GOLD * (hi - lo)
            f1 = _slice(x1, cx, cy, alpha, theta, r, r1, r2, height, tw, ttan, pw, ph)[0]
        else:
            lo, x1, f1 = x1, x2, f2
            x2 = hi - _GOLD * (hi - lo)
            f2 = _slice(x2, cx, cy, alpha, theta, r, r1, r2, height, tw, ttan, pw, ph)[0]
    return max(best, f1, f2)


@njit(cache=True)
def peg_chamfer_depth(cx: float, cy: float, alpha: float, theta: float, r: float, r1: float,
                      r2: float, height: float, tw: float, ttan: float, pw: float,
                      ptan: float) -> tuple:
    """Exact first contact of a peg whose bottom edge has a chamfer: a cone of radial width
    ``pw`` rising at ``atan(ptan)`` from the cap (radius r - pw) to the side (radius r), on a tube
    with a chamfer of width ``tw`` (0: none) at ``atan(ttan)``.

    The peg is the union of the cylinder above the chamfer (a chamferless peg of radius r whose
    cap is the chamfer's top circle, ``pw`` x ``ptan`` up the axis) and the chamfer, which is the
    union of its horizontal slices: discs of radius r - pw + lam pw, lam pw ptan up the axis,
    0 <= lam <= 1. The first contact of a union is the highest of its parts': the cylinder's by
    :func:`lowered` and each slice's by the same analysis without the side (rim crossings, the
    cap on an edge, the face, the table). The highest slice is bracketed on 17 samples of lam and
    refined by golden-section search to 1e-12 around each sampled local maximum; a slice that
    misses the tube (a jump to the table) is cut off by bisection first. When the cap's
    lowest rim point rests on the face and the tilt is below the chamfer's angle (the cone
    rises away from the rim), nothing else can be higher and the rest is skipped; so is the
    chamfer when the same peg without it (which contains it) touches no higher than the parts
    found so far.
    """
    ph = pw * ptan
    sth = math.sin(theta)
    cth = math.cos(theta)
    best, state = _slice(0.0, cx, cy, alpha, theta, r, r1, r2, height, tw, ttan, pw, ph)
    if (state == FACE or state == CAP_FACE) and sth <= ptan * cth:
        return best, state
    d, code = _body(cx + ph * sth * math.cos(alpha), cy + ph * sth * math.sin(alpha), alpha, theta,
                    r, r1, r2, height, tw, ttan, True)
    if d - ph * cth > best + 1e-12:
        best, state = d - ph * cth, code
    # the peg lies inside the same peg without its chamfer: if that one touches no higher, no
    # slice of the chamfer can
    if _body(cx, cy, alpha, theta, r, r1, r2, height, tw, ttan, True)[0] <= best + 1e-12:
        return best, state
    # the slices: sampled, then refined around each sampled local maximum. A slice that misses
    # the tube falls to the table (a jump in lam, and a table contact is highest at an end of the
    # chamfer, which the cap and the cylinder cover): such slices are left out, and where a
    # neighbour misses, the slice that just reaches the tube is found by bisection first
    vals = np.empty(_N_BAND + 1)
    hits = np.empty(_N_BAND + 1, dtype=np.bool_)
    for k in range(_N_BAND + 1):
        v, c = _slice(k / _N_BAND, cx, cy, alpha, theta, r, r1, r2, height, tw, ttan, pw, ph)
        vals[k], hits[k] = v, c != TABLE
    for k in range(_N_BAND + 1):
        if not hits[k]:
            continue
        left = vals[k - 1] if k > 0 and hits[k - 1] else -math.inf
        right = vals[k + 1] if k < _N_BAND and hits[k + 1] else -math.inf
        if vals[k] < left or vals[k] < right:
            continue
        lo = (k - 1) / _N_BAND if k > 0 else 0.0
        hi = (k + 1) / _N_BAND if k < _N_BAND else 1.0
        if k > 0 and not hits[k - 1]:
            lo = _reach(lo, k / _N_BAND, cx, cy, alpha, theta, r, r1, r2, height, tw, ttan, pw, ph)
        if k < _N_BAND and not hits[k + 1]:
            hi = _reach(hi, k / _N_BAND, cx, cy, alpha, theta, r, r1, r2, height, tw, ttan, pw, ph)
        top = max(vals[k], _golden_slice(lo, hi, cx, cy, alpha, theta, r, r1, r2, height, tw, ttan, pw, ph))
        if top > best + 1e-12:
            best, state = top, PEG_CHAMFER
    return best, state


@njit(cache=True)
def peg_chamfer_depth_many(cx: np.ndarray, cy: np.ndarray, alpha: np.ndarray, theta: np.ndarray,
                           r: float, r1: float, r2: float, height: float, tw: float, ttan: float,
                           pw: float, ptan: float, depth: np.ndarray, code: np.ndarray) -> None:
    """Loop of :func:`peg_chamfer_depth` over flat arrays (``theta``: one tilt per element)."""
    for i in range(cx.shape[0]):
        d, c = peg_chamfer_depth(cx[i], cy[i], alpha[i], theta[i], r, r1, r2, height, tw, ttan, pw, ptan)
        depth[i] = d
        code[i] = c


@njit(cache=True)
def depth_one(cx: float, cy: float, alpha: float, theta: float, r: float, r1: float, r2: float,
              height: float, tw: float, ttan: float, pw: float, ptan: float) -> tuple:
    """The exact first contact of any peg on any tube (chamfers of width 0: none)."""
    if pw > 0.0:
        return peg_chamfer_depth(cx, cy, alpha, theta, r, r1, r2, height, tw, ttan, pw, ptan)
    return _body(cx, cy, alpha, theta, r, r1, r2, height, tw, ttan, True)
