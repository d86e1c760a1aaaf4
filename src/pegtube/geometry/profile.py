"""Depth profiles: the height of the peg's bottom-cap centre at first contact, per rotation angle.

Frames and conventions (used by the whole project):

* Tube frame: the tube axis is z, its top face is the plane z = 0, the table is z = -H.
* The peg is tilted by ``tilt_deg`` from vertical, its bottom-cap centre at horizontal offset
  ``offset_mm = (cx, cy)`` from the tube axis. The rotation angle ``alpha_deg`` is the azimuth
  (counter-clockwise from +x) of the lowest point of the bottom rim, i.e. the peg axis points
  along n = (sin t cos a, sin t sin a, cos t).
* The depth c_z(alpha) is the cap-centre height when the peg, in this pose, is lowered vertically
  until it first touches the tube or the table: r sin t on the flat face, negative in the hole.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pegtube.errors import PegtubeError
from pegtube.geometry import _kernels as K
from pegtube.geometry.parts import Peg, Tube, check_fit, check_tilt

Model = Literal["exact", "paper"]
MODELS: tuple[str, ...] = ("exact", "paper")


class ContactState(IntEnum):
    """Which feature of the peg touches which feature of the tube at first contact."""

    RIM_FACE = K.FACE
    RIM_INNER_EDGE = K.INNER_RIM
    SIDE_INNER_EDGE = K.INNER_SIDE
    CAP_INNER_EDGE = K.INNER_CAP
    RIM_OUTER_EDGE = K.OUTER_RIM
    CAP_OUTER_EDGE = K.OUTER_CAP
    SIDE_OUTER_EDGE = K.OUTER_SIDE
    RIM_TABLE = K.TABLE
    CAP_FACE = K.CAP_FACE
    UNDEFINED = K.UNDEFINED
    RIM_CHAMFER = K.CHAMFER_RIM
    CHAMFER_EDGE = K.CHAMFER_EDGE
    PEG_CHAMFER_EDGE = K.PEG_CHAMFER

    @property
    def label(self) -> str:
        """Short label, e.g. ``"rim-inner-edge"``."""
        return self.name.lower().replace("_", "-")


_LABELS = np.array([s.label for s in sorted(ContactState, key=int)])


@dataclass(frozen=True)
class DepthProfile:
    """Depths over rotation angles, for one offset or a batch of offsets.

    Attributes:
        alpha_deg: rotation angles in [deg], shape (m,).
        depth_mm: cap-centre heights in [mm], shape offset_shape + (m,).
        contact_code: :class:`ContactState` values (int8), same shape as ``depth_mm``.
        model: ``"exact"`` or ``"paper"``.
    """

    alpha_deg: NDArray[np.float64]
    depth_mm: NDArray[np.float64]
    contact_code: NDArray[np.int8]
    model: str

    @property
    def contact(self) -> NDArray[np.str_]:
        """Contact-state labels, same shape as ``depth_mm`` (built on access)."""
        return _LABELS[self.contact_code]

    def minima(self) -> NDArray[np.int64]:
        """Indices of the local minima of a single profile (cyclic in alpha), deepest first."""
        if self.depth_mm.ndim != 1:
            raise PegtubeError("minima() needs a single profile; index a batch first")
        d = self.depth_mm
        left, right = np.roll(d, 1), np.roll(d, -1)
        idx = np.flatnonzero((d <= left) & (d < right))
        return idx[np.argsort(d[idx])]


def _as_offsets(offset_mm: ArrayLike) -> NDArray[np.float64]:
    off = np.asarray(offset_mm, dtype=float)
    if off.ndim == 0 or off.shape[-1] != 2:
        raise PegtubeError(
            f"offset_mm must have a last axis of length 2 (cx, cy); got shape {off.shape}"
        )
    if not np.all(np.isfinite(off)):
        raise PegtubeError("offset_mm contains a non-finite value; finite millimetres are required")
    return off


def _as_alpha(alpha_deg: ArrayLike | None, step_deg: float) -> NDArray[np.float64]:
    if alpha_deg is None:
        if not (np.isfinite(step_deg) and 0.0 < step_deg <= 360.0):
            raise PegtubeError(f"step_deg={step_deg!r} is invalid; allowed: 0 < step <= 360")
        return np.arange(0.0, 360.0, step_deg)
    a = np.atleast_1d(np.asarray(alpha_deg, dtype=float))
    if a.ndim != 1:
        raise PegtubeError(f"alpha_deg must be one-dimensional; got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise PegtubeError("alpha_deg contains a non-finite value; finite degrees are required")
    return a


def depth_profile(
    peg: Peg,
    tube: Tube,
    tilt_deg: float,
    offset_mm: ArrayLike,
    alpha_deg: ArrayLike | None = None,
    *,
    model: Model = "exact",
    step_deg: float = 0.5,
) -> DepthProfile:
    """Depth of the peg's bottom-cap centre at first contact for each rotation angle.

    Args:
        peg, tube: the parts.
        tilt_deg: peg tilt from vertical in [deg], 0 <= tilt < 45.
        offset_mm: cap-centre offset (cx, cy) from the tube axis in [mm]; shape (..., 2) for a
            batch or grid of offsets.
        alpha_deg: rotation angles in [deg], shape (m,); default ``arange(0, 360, step_deg)``.
        model: ``"exact"`` (default) or ``"paper"`` (Algorithm III.1 as published).
        step_deg: angle step when ``alpha_deg`` is not given.

    Returns:
        A :class:`DepthProfile` whose ``depth_mm`` has shape ``offset_mm.shape[:-1] + (m,)``.

    Raises:
        PegtubeError: on invalid parts, tilt, offsets, angles or model.

    Example:
        >>> import pegtube as pt
        >>> p = pt.depth_profile(pt.Peg(9.42), pt.Tube(9.70, 12.65), 7.5, (-7.53, -7.2))
        >>> p.depth_mm.shape, str(p.contact[0])
        ((720,), 'rim-inner-edge')
    """
    check_fit(peg, tube)
    tilt = check_tilt(tilt_deg)
    if model not in MODELS:
        raise PegtubeError(f"model={model!r} is unknown; allowed: {', '.join(MODELS)}")
    off = _as_offsets(offset_mm)
    alpha = _as_alpha(alpha_deg, step_deg)
    shape = (*off.shape[:-1], alpha.size)
    cx = np.broadcast_to(off[..., 0, None], shape).ravel()
    cy = np.broadcast_to(off[..., 1, None], shape).ravel()
    al = np.broadcast_to(np.deg2rad(alpha), shape).ravel()
    depth, code = depth_flat(peg, tube, float(np.deg2rad(tilt)), cx, cy, al, model)
    return DepthProfile(alpha, depth.reshape(shape), code.reshape(shape), model)


def depth_at(
    peg: Peg,
    tube: Tube,
    tilt_deg: float,
    offset_mm: ArrayLike,
    alpha_deg: ArrayLike,
    *,
    model: Model = "exact",
) -> tuple[NDArray[np.float64], NDArray[np.int8]]:
    """Depths for offsets and angles paired elementwise (broadcast, not an outer product).

    ``offset_mm[..., :]`` pairs with ``alpha_deg[...]``: use it for poses that change from sample to
    sample. Returns ``(depth_mm, contact_code)`` with the broadcast shape.
    """
    check_fit(peg, tube)
    tilt = check_tilt(tilt_deg)
    if model not in MODELS:
        raise PegtubeError(f"model={model!r} is unknown; allowed: {', '.join(MODELS)}")
    off = _as_offsets(offset_mm)
    alpha = np.asarray(alpha_deg, dtype=float)
    if not np.all(np.isfinite(alpha)):
        raise PegtubeError("alpha_deg contains a non-finite value; finite degrees are required")
    shape = np.broadcast_shapes(off.shape[:-1], alpha.shape)
    cx = np.ascontiguousarray(np.broadcast_to(off[..., 0], shape)).ravel()
    cy = np.ascontiguousarray(np.broadcast_to(off[..., 1], shape)).ravel()
    al = np.ascontiguousarray(np.broadcast_to(np.deg2rad(alpha), shape)).ravel()
    depth, code = depth_flat(peg, tube, float(np.deg2rad(tilt)), cx, cy, al, model)
    return depth.reshape(shape), code.reshape(shape)


def depth_flat(peg: Peg, tube: Tube, tilt_rad: float | NDArray[np.float64], cx_mm: NDArray[np.float64],
               cy_mm: NDArray[np.float64], alpha_rad: NDArray[np.float64],
               model: str = "exact") -> tuple[NDArray[np.float64], NDArray[np.int8]]:
    """The unvalidated fast path: 1-D float arrays of equal length in, (depth_mm, code) out.

    For inner loops (fits, filters) that have validated their inputs once. The angles are in
    radians here. ``tilt_rad`` may be an array (one tilt per element, exact model only).
    """
    depth = np.empty(cx_mm.size)
    code = np.empty(cx_mm.size, dtype=np.int8)
    r, r1, r2 = peg.radius_mm, tube.inner_radius_mm, tube.outer_bound_mm
    if peg.chamfer_mm > 0 and model == "paper":
        r = peg.cap_radius_mm  # the paper's model knows the rim only: the cap's (docs/geometry.md)
    elif peg.chamfer_mm > 0:
        theta = np.broadcast_to(np.asarray(tilt_rad, dtype=float), cx_mm.shape).astype(float)
        K.peg_chamfer_depth_many(cx_mm, cy_mm, alpha_rad, theta, r, r1, r2, tube.height_mm, tube.chamfer_mm,
                                 math.tan(math.radians(tube.chamfer_angle_deg)), peg.chamfer_mm,
                                 math.tan(math.radians(peg.chamfer_angle_deg)), depth, code)
        return depth, code
    if tube.chamfer_mm > 0:
        if model != "exact":
            raise PegtubeError("the paper's model has no chamfer; use model='exact' for a chamfered tube")
        theta = np.broadcast_to(np.asarray(tilt_rad, dtype=float), cx_mm.shape).astype(float)
        K.chamfer_depth_many(cx_mm, cy_mm, alpha_rad, theta, r, r1, r2, tube.height_mm, tube.chamfer_mm,
                             math.tan(math.radians(tube.chamfer_angle_deg)), depth, code)
    elif isinstance(tilt_rad, np.ndarray):
        K.exact_depth_many_tilts(cx_mm, cy_mm, alpha_rad, tilt_rad.astype(float), r, r1, r2,
                                 tube.height_mm, depth, code)
    elif model == "exact":
        K.exact_depth_many(cx_mm, cy_mm, alpha_rad, tilt_rad, r, r1, r2, tube.height_mm, depth, code)
    else:
        K.paper_depth_many(cx_mm, cy_mm, alpha_rad, tilt_rad, r, r1, r2, depth, code)
    return depth, code


def tilt_in_tube_frame(tilt_rad: float, alpha_rad: NDArray[np.float64], tube_tilt_x_rad: float,
                       tube_tilt_y_rad: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The peg's (tilt, azimuth) relative to a tube whose axis leans by a small angle.

    The tube's axis is tilted by beta = |(bx, by)| toward the azimuth atan2(by, bx), so its top
    face descends that way. The peg's world axis n(alpha) is turned by -beta about the horizontal
    axis perpendicular to the lean: the pose the tube "sees". To first order in beta, the
    first-contact depth is then the exact depth for that relative pose, plus a constant (the
    face's height under the cap centre) that a fitted bias absorbs. The cap centre drifts
    sideways by about beta x depth during the descent (< 2 um for 0.1 deg and 1 mm); that drift
    is neglected.
    """
    st, ct = math.sin(tilt_rad), math.cos(tilt_rad)
    n = np.stack([st * np.cos(alpha_rad), st * np.sin(alpha_rad), np.full_like(alpha_rad, ct)])  # (3, m)
    beta = math.hypot(tube_tilt_x_rad, tube_tilt_y_rad)
    if beta > 0.0:
        k = np.array([-tube_tilt_y_rad, tube_tilt_x_rad, 0.0]) / beta
        cb, sb = math.cos(-beta), math.sin(-beta)
        kxn = np.cross(k, n, axis=0)
        n = n * cb + kxn * sb + np.outer(k, k @ n) * (1 - cb)
    tilt = np.arccos(np.clip(n[2], -1.0, 1.0))
    az = np.arctan2(n[1], n[0])
    return tilt, az


def hole_direction_deg(offset_mm: ArrayLike) -> NDArray[np.float64] | float:
    """Azimuth in [deg, 0-360) in which the peg must move to reach the tube axis: atan2(-cy, -cx)."""
    off = _as_offsets(offset_mm)
    out = np.mod(np.rad2deg(np.arctan2(-off[..., 1], -off[..., 0])), 360.0)
    return float(out) if out.ndim == 0 else out
