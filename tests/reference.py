"""Independent brute-force reference for the first-contact depth (tests only).

It shares no code with pegtube: the tube and table are sampled densely, each sample point gets
the highest cap-centre height at which it lies inside the peg (from the point-in-cylinder test
solved for the height), and the depth is the maximum over all samples. Sampling is refined by
repeated zooming around the best samples so that the result converges to well below 1 um.
"""

from __future__ import annotations

import numpy as np


def contact_height(qx, qy, qz, cx, cy, alpha, theta, r, pw=0.0, pdeg=45.0):
    """Highest cap-centre height at which point q is inside the peg; -inf if never.

    Peg: points c + lam n + radial, lam >= 0, |radial| <= r, n = (sin t cos a, sin t sin a, cos t);
    with a chamfer of radial width ``pw`` at ``pdeg`` from the cap also |radial| <= (r - pw) +
    lam / tan(pdeg) (a cone; the tests keep the tilt below 90 deg - pdeg, so a vertical line
    leaves the cone only downward).
    """
    dx = np.asarray(qx) - cx
    dy = np.asarray(qy) - cy
    st, ct = np.sin(theta), np.cos(theta)
    h = dx * st * np.cos(alpha) + dy * st * np.sin(alpha)
    dxy2 = dx * dx + dy * dy
    k = 1.0 / np.tan(np.radians(pdeg))  # radial growth per unit of lam on the chamfer
    rc = r - pw
    if st == 0.0:
        rad = np.sqrt(dxy2)
        zlow = np.maximum(0.0, (rad - rc) / k) if pw > 0 else np.zeros_like(rad)
        return np.where(dxy2 <= r * r, qz - zlow, -np.inf)
    # radial^2(z) = st^2 z^2 - 2 h ct z + dxy2 - h^2 <= r^2, z = qz - cz relative height
    disc = (h * ct) ** 2 - st**2 * (dxy2 - h * h - r * r)
    sq = np.sqrt(np.maximum(disc, 0.0))
    z1 = (h * ct - sq) / st**2
    z2 = (h * ct + sq) / st**2
    zlow = np.maximum(z1, -h / ct)  # axial coordinate lam = h + z ct >= 0
    if pw > 0:
        # radial^2(z) <= (rc + k lam(z))^2: A z^2 + B z + C <= 0 with A < 0, so z >= the larger root
        a_ = st**2 - (k * ct) ** 2
        assert a_ < 0, "tilt too steep for this reference"
        b_ = -2.0 * h * ct - 2.0 * k * ct * (rc + k * h)
        c_ = dxy2 - h * h - (rc + k * h) ** 2
        dq = np.maximum(b_ * b_ - 4.0 * a_ * c_, 0.0)
        zc = (-b_ - np.sqrt(dq)) / (2.0 * a_)  # a_ < 0: this is the larger root
        zlow = np.maximum(zlow, zc)
    ok = (disc >= 0.0) & (zlow <= z2)
    return np.where(ok, qz - zlow, -np.inf)


def _zoom_max(f, lo, hi, n0=4000, keep=8, rounds=40):
    """Max of f over the box [lo, hi] by a grid search, then zooming around the best samples.

    Each round keeps the best samples and resamples a 9-point-per-axis window of +-2 cells
    around each, halving the cell: slow enough for a window to travel along a sharp ridge.
    """
    lo = np.asarray(lo, float)
    hi = np.asarray(hi, float)
    dim = lo.size
    per = round(n0 ** (1.0 / dim))
    axes = [np.linspace(lo[k], hi[k], per) for k in range(dim)]
    pts = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, dim)
    cell = (hi - lo) / (per - 1)
    vals = f(pts)
    best = vals.max()
    offs = np.stack(np.meshgrid(*[np.linspace(-2, 2, 9)] * dim, indexing="ij"), -1)
    offs = offs.reshape(-1, dim)
    for _ in range(rounds):
        idx = np.argsort(vals)[-keep:]
        pts = np.clip((pts[idx][:, None, :] + offs[None] * cell).reshape(-1, dim), lo, hi)
        cell = cell * 0.5
        vals = f(pts)
        best = max(best, vals.max())
    return best


def brute_depth(cx, cy, alpha, theta, r, r1, r2, height, chamfer=0.0, chamfer_deg=45.0,
                peg_chamfer=0.0, peg_chamfer_deg=45.0):
    """Depth of the bottom-cap centre at first contact, by dense sampling.

    Two families of samples cover every possible first contact of a convex peg with the tube:
    points of the tube's two top edges (each tested against the peg), and points of the peg's
    bottom rim (each tested against the tube and table: a face or the table can only be first
    touched by the peg's rim, since the peg is convex and the faces are planar).

    A chamfer (radial width ``chamfer``, angle ``chamfer_deg`` from the face) adds a cone, which
    is not planar: its whole surface is sampled in two dimensions (each point tested against the
    peg), and so are both of its edge circles.

    A chamfer on the peg (``peg_chamfer`` wide at ``peg_chamfer_deg`` from the cap) changes the
    peg of the point test, and the peg then has two lowest circles (the cap's rim, radius
    r - peg_chamfer, and the chamfer's top circle, radius r, peg_chamfer tan(angle) up the axis):
    both are sampled against the faces and the table.
    """
    pw, pdeg = peg_chamfer, peg_chamfer_deg

    def circle(rad, z=0.0):
        return lambda p: contact_height(
            rad * np.cos(p[:, 0]), rad * np.sin(p[:, 0]), z, cx, cy, alpha, theta, r, pw, pdeg)

    top = r1 + chamfer
    drop = chamfer * np.tan(np.radians(chamfer_deg))

    def cone(p):
        rho, psi = p[:, 0], p[:, 1]
        z = (rho - top) * drop / chamfer
        return contact_height(rho * np.cos(psi), rho * np.sin(psi), z, cx, cy, alpha, theta, r, pw, pdeg)

    st, ct = np.sin(theta), np.cos(theta)
    ca, sa = np.cos(alpha), np.sin(alpha)

    def rim(p, rad=r - pw, up=0.0):
        phi = p[:, 0]
        # rim point relative to the cap centre: rad (cos phi u + sin phi v), u points down-slope,
        # plus ``up`` along the peg's axis n
        s_, t_ = rad * ct * np.cos(phi) + up * st, rad * np.sin(phi)
        x = cx + s_ * ca - t_ * sa
        y = cy + s_ * sa + t_ * ca
        z = -rad * st * np.cos(phi) + up * ct
        rho = np.hypot(x, y)
        ground = np.where((rho >= top) & (rho <= r2), 0.0, -height)  # r2 = inf: a plate
        if chamfer > 0:
            on_cone = (rho >= r1) & (rho < top)
            ground = np.where(on_cone, (rho - top) * drop / chamfer, ground)
        return ground - z

    cands = [_zoom_max(circle(top), [-np.pi], [np.pi]), _zoom_max(rim, [-np.pi], [np.pi])]
    if pw > 0:
        top_circle = lambda p: rim(p, r, pw * np.tan(np.radians(pdeg)))  # noqa: E731
        cands.append(_zoom_max(top_circle, [-np.pi], [np.pi]))
    if np.isfinite(r2):  # a plate has no outer edge
        cands.append(_zoom_max(circle(r2), [-np.pi], [np.pi]))
    if chamfer > 0:
        cands.append(_zoom_max(circle(r1, -drop), [-np.pi], [np.pi]))
        cands.append(_zoom_max(cone, [r1, -np.pi], [top, np.pi], n0=20000))
    return max(cands)
