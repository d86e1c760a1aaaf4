"""Where the geometry puts the first contact of a descending peg, over the start prior.

The guarded descent uses it both ways: a contact outside the envelope is the wrong surface, and
no contact below it means the sensor does not see the contact or the tube is not where expected.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from pegtube.geometry import ContactState, Peg, Tube, depth_at


@dataclass(frozen=True)
class ContactEnvelope:
    """Where the geometry puts the first contact of a descending peg, over the start prior.

    Heights are of the cap centre above the tube's top face [mm].

    Attributes:
        lo_mm, hi_mm: lowest and highest first-contact height for starts within the prior.
        hole_entry_possible: some start lets the whole cap sink below the face inside the hole
            before anything touches (a loose tube, or a start within the clearance).
        floor_mm: below this height the whole cap is below the face.
    """

    lo_mm: float
    hi_mm: float
    hole_entry_possible: bool
    floor_mm: float


def contact_envelope(peg: Peg, tube: Tube, tilt_deg: float, prior_radius_mm: float,
                     drop_depth_mm: float) -> ContactEnvelope:
    """The exact geometry over a polar grid of start offsets within ``prior_radius_mm``.

    The descent is at a fixed azimuth and the prior is a disc about the axis, so one azimuth
    covers all. Starts from which the peg misses the tube (it would reach the table beside it)
    give no contact height; they are not counted. 5 ms for its 6816 starts (0.7 s the first
    time in a process): too long for a control cycle, so it is cached (:func:`cached_envelope`)
    and computed ahead or off the loop (:meth:`pegtube.control.motions.Motions.envelope`).
    """
    floor = -drop_depth_mm - 0.5 - peg.radius_mm * math.sin(math.radians(tilt_deg))
    if tilt_deg <= 1e-9:
        # a vertical cap lands flat on the face (or on the edge at face height), or enters
        return ContactEnvelope(0.0, 0.0, True, floor)
    r = np.linspace(0.0, prior_radius_mm, 71)
    a = np.linspace(0.0, 2.0 * math.pi, 96, endpoint=False)
    R, A = np.meshgrid(r, a)
    off = np.stack([(R * np.cos(A)).ravel(), (R * np.sin(A)).ravel()], axis=-1)
    d, code = depth_at(peg, tube, tilt_deg, off, 0.0)
    table = code == ContactState.RIM_TABLE
    inside = np.hypot(off[:, 0], off[:, 1]) < tube.inner_radius_mm
    touches = ~table
    lo = float(d[touches].min()) if touches.any() else floor
    hi = float(d[touches].max()) if touches.any() else 0.0
    entry = bool(np.any(inside & (table | (d < floor))))
    return ContactEnvelope(lo, hi, entry, floor)


_ENVELOPES: dict[tuple[Any, ...], ContactEnvelope] = {}


def cached_envelope(peg: Peg, tube: Tube, tilt_deg: float, prior_radius_mm: float,
                    drop_depth_mm: float) -> ContactEnvelope:
    """:func:`contact_envelope`, computed once per process for each set of arguments."""
    key = envelope_key(peg, tube, tilt_deg, prior_radius_mm, drop_depth_mm)
    if key not in _ENVELOPES:
        _ENVELOPES[key] = contact_envelope(*key)
    return _ENVELOPES[key]


def envelope_key(peg: Peg, tube: Tube, tilt_deg: float, prior_radius_mm: float,
                 drop_depth_mm: float) -> tuple[Any, ...]:
    """The cache key (the prior rounded to a nanometre: it grows by what the search moved)."""
    return (peg, tube, tilt_deg, round(prior_radius_mm, 9), drop_depth_mm)


def is_cached(key: tuple[Any, ...]) -> bool:
    return key in _ENVELOPES


def store(key: tuple[Any, ...], env: ContactEnvelope) -> ContactEnvelope:
    _ENVELOPES[key] = env
    return env
