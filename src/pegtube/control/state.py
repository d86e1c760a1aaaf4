"""The episode's state and its evidence, as named fields.

:class:`EpisodeState` is what the primitives and strategies share within an episode (the surface,
the tube's axis, how far from the axis the search may be); a strategy changes it only through
:class:`pegtube.control.motions.Motions`, whose setters validate. :class:`Evidence` is what the
controller found on the way, and what the proof of an insertion is judged on.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any


@dataclass(frozen=True)
class SurfaceContact:
    """The first contact of a descent: where, and where the geometry allowed it.

    Attributes:
        z_mm: the cap centre's height at contact [mm]; height_mm: above the surface in use [mm].
        expected_mm: the envelope (lo, hi) of heights the geometry allows [mm].
        tilt_deg: the peg's tilt in the descent [deg].
    """

    z_mm: float
    height_mm: float
    expected_mm: tuple[float, float]
    tilt_deg: float


@dataclass(frozen=True)
class HoleFound:
    """How the peg came over the hole: ``how`` in words, where (x, y) [mm], after how much travel."""

    how: str
    xy_mm: tuple[float, float]
    travel_mm: float | None = None


@dataclass
class WallProof:
    """What the guarded probes across the bore found (:mod:`pegtube.control.primitives.walls`).

    Attributes:
        direction_deg: the first probe's direction (the hole direction) [deg].
        chord_mm: the first pair's travels added up; span_mm: the second pair's, across the
            diameter [mm]; plus_mm, minus_mm: that pair's two travels [mm].
        expected_span_mm: twice the radial clearance; allowed_mm: the span accepted (lo, hi) [mm].
        max_travel_mm: the longest probe [mm].
        missing: the sides without a wall ("+u", "-v", ...).
        centre_offset_mm: the peg's set-point at the end, from where the probes began [mm].
        ok: every wall found and the span within what is allowed.
        centre_xy_mm: where the peg ended (x, y) [mm]; during_insertion: probed while pushing in.
    """

    direction_deg: float
    chord_mm: float
    span_mm: float
    plus_mm: float
    minus_mm: float
    expected_span_mm: float
    allowed_mm: tuple[float, float]
    max_travel_mm: float
    missing: list[str]
    centre_offset_mm: tuple[float, float, float]
    ok: bool
    centre_xy_mm: tuple[float, float] | None = None
    during_insertion: bool = False


@dataclass
class Evidence:
    """What the episode found; "inserted" is reported only if the proof holds.

    Attributes:
        touch_off_surface_z_mm: the surface found by the touch-off [mm].
        surface_contact: the last descent's first contact.
        surface_measured_z_mm: the straight peg resting on the face, corrected for the sag [mm].
        hole_found: how the peg came over the hole.
        entered_during_rotation: the peg slipped into the hole while it turned.
        depth_below_surface_mm: how deep the insertion went, below ``depth_reference``'s surface.
        depth_reference: ``"measured"`` (the face under the straight peg) or ``"given"``.
        walls: the proof's probes.
        proven: the proof held.
    """

    touch_off_surface_z_mm: float | None = None
    surface_contact: SurfaceContact | None = None
    surface_measured_z_mm: float | None = None
    hole_found: HoleFound | None = None
    entered_during_rotation: bool = False
    depth_below_surface_mm: float | None = None
    depth_reference: str | None = None
    walls: WallProof | None = None
    proven: bool = False

    def to_dict(self) -> dict[str, Any]:
        """The fields found (None left out), nested records as dicts."""
        return {k: v for k, v in asdict(self).items() if v is not None}


@dataclass
class EpisodeState:
    """What the episode knows beyond the last reading, shared by its primitives.

    Attributes:
        surface_z_mm: the tube top's height in use (given, or found by the touch-off) [mm].
        measured_surface_z_mm: the face under the straight peg, once measured [mm].
        tube_axis_deg: the fitted (tilt, azimuth) of the tube's axis [deg]; straighten, insert
            and the proof follow it.
        search_radius_mm: how far from the axis a search may start, beyond the prior (a
            strategy searching on a pattern around the start sets it) [mm].
        entered_hole: the last rotation ended with the peg in the hole.
        last_touch_z_mm: the height of the last descent's contact [mm].
        insert_axis_deg: the (tilt, azimuth) the last insertion's axis turned to with the moment
            of a wedge (:mod:`pegtube.control.primitives.wedge`), None if it did not turn: the
            retract backs out along it [deg].
    """

    surface_z_mm: float | None = None
    measured_surface_z_mm: float | None = None
    tube_axis_deg: tuple[float, float] = (0.0, 0.0)
    search_radius_mm: float | None = None
    entered_hole: bool = False
    last_touch_z_mm: float | None = None
    insert_axis_deg: tuple[float, float] | None = None
