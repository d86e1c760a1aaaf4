"""The fastest of a short spiral, a depth search and depth searches on a pattern, for the prior."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, ClassVar

from pegtube.control.outcome import Abort, FaultKind
from pegtube.control.strategies.base import SearchStrategy
from pegtube.control.strategies.depth import DepthStrategy
from pegtube.control.strategies.spiral import SpiralStrategy

if TYPE_CHECKING:
    from pegtube.control.config import InsertionConfig
    from pegtube.control.motions import Motions

#: with ``rotation_stop = "confident"`` the turn stops, on average, after this fraction of the
#: circle (mean of 240 exact-profile starts from 0 to r on the paper's tube: 250 deg)
EXPECTED_ARC_FRACTION = 0.7


def depth_reach_mm(peg_radius_mm: float, inner_radius_mm: float, tilt_deg: float) -> float:
    """How far from the axis one depth search reliably finds the hole [mm].

    The rotating rim sweeps a circle of radius r cos(tilt) around the cap centre; the profile
    sees the hole while that circle reaches into it, out to R1 + r cos(tilt) (the capture range).
    9/10 of it: near the limit the rim barely dips into the hole and the fit can take the
    mirror solution (docs/design-notes.md#depth-reach).
    """
    return 0.9 * (inner_radius_mm + peg_radius_mm * math.cos(math.radians(tilt_deg)))


def hex_ring(centre_xy: tuple[float, float], spacing_mm: float,
             first_deg: float) -> list[tuple[float, float]]:
    """Six points at ``spacing_mm`` around ``centre_xy``, nearest in angle to ``first_deg`` first.

    With the reach of one search as the spacing, the centre and the ring cover every start
    within sqrt(3) x the reach of the hole.
    """
    angles = [first_deg + 60.0 * k for k in range(6)]
    order = sorted(range(6), key=lambda k: min(k, 6 - k))  # 0, 1, 5, 2, 4, 3: nearest first
    cx, cy = centre_xy
    return [(cx + spacing_mm * math.cos(math.radians(angles[k])),
             cy + spacing_mm * math.sin(math.radians(angles[k]))) for k in order]


@dataclass
class AdaptiveStrategy(SearchStrategy):
    """The fastest of a short spiral, a depth search and depth searches on a pattern.

    The start lies within the prior radius R (``InsertionConfig.start_uncertainty_mm``) of the
    hole's axis, at a distance taken as uniform in [0, R] (a campaign's draw), or Gaussian with
    ``start_sigma_mm`` per axis. The spiral reaches distance d after pi d^2 / (pitch x speed), so
    its expected search time is pi E[d^2] / (pitch speed), E[d^2] = R^2 / 3 or 2 sigma^2 (a
    benchmark at sigma 1 mm chose the depth search from R^2 / 3 and was 5 s slower); the depth
    search costs its rotation and straightening plus ``depth_overhead_s`` whatever the
    distance. The spiral runs out to R plus ``margin_mm`` only; if it misses, the next search is
    the depth search.

    When R exceeds the reach of one depth search (:func:`depth_reach_mm`), a search that does
    not find the hole (a flat profile, or an advance that ends beside it) is followed by depth
    searches from a hexagonal ring of six points around the start, one reach away, the point
    nearest the last estimated hole direction first: together they cover sqrt(3) x the reach.

    Attributes:
        depth_overhead_s: the depth search's time beyond its rotation and straightening (the
            tilted approach and the advance; 1.5 s measured on the paper's tube).
        margin_mm: the spiral searches this far beyond the prior (the robot's own error).
    """

    spiral: SpiralStrategy = field(default_factory=SpiralStrategy)
    depth: DepthStrategy = field(default_factory=DepthStrategy)
    depth_overhead_s: float = 1.5
    margin_mm: float = 0.5
    name: ClassVar[str] = "adaptive"

    def __post_init__(self) -> None:
        self._chosen: SearchStrategy = self.depth
        self._pattern: list[tuple[float, float]] = []
        self._centre: tuple[float, float] | None = None

    def expected_s(self, m: Motions) -> tuple[float, float]:
        """(spiral, depth) expected search times [s] for this prior and these parts."""
        pitch, speed = self.spiral.pitch_speed(m)
        t_spiral = math.pi * m.cfg.mean_square_start_mm2(m.peg.radius_mm) / (pitch * speed)
        turn = EXPECTED_ARC_FRACTION if m.cfg.rotation_stop == "confident" else 1.0
        t_depth = turn * m.cfg.rotation_time_s + m.cfg.straighten_time_s + self.depth_overhead_s
        return t_spiral, t_depth

    def reach_mm(self, m: Motions) -> float:
        """The reach of one depth search on these parts at the search tilt [mm]."""
        return depth_reach_mm(m.peg.radius_mm, m.tube.inner_radius_mm, m.cfg.tilt_deg)

    def uses_pattern(self, m: Motions) -> bool:
        """Whether the prior reaches beyond one depth search."""
        return m.cfg.prior_radius_mm(m.peg.radius_mm) > self.reach_mm(m)

    def max_searches(self, cfg: InsertionConfig) -> int:
        return cfg.max_searches + 6  # the ring's six points

    def plan(self, m: Motions) -> None:
        if m.res.searches > 0:  # this episode's first choice did not find it: the depth search now
            self._chosen = self.depth
            if self._pattern:
                self._go_to_next_point(m)
            return
        self._pattern, self._centre = [], (m.commanded.x_mm, m.commanded.y_mm)
        t_spiral, t_depth = self.expected_s(m)
        prior = m.cfg.prior_radius_mm(m.peg.radius_mm)
        if t_spiral < t_depth:
            self._chosen = self.spiral
            self.spiral.max_radius_mm = prior + self.margin_mm
        else:
            self._chosen = self.depth
        note = ""
        if self._chosen is self.depth and self.uses_pattern(m):
            reach = self.reach_mm(m)
            m.set_search_radius(prior + reach)
            self._pattern = hex_ring(self._centre, reach, 0.0)
            note = f", then a ring of 6 depth searches {reach:.2f} mm around the start if needed"
        m.log(f"adaptive: prior radius {prior:.2f} mm, expected search {t_spiral:.1f} s by spiral, "
              f"{t_depth:.1f} s by depth: {self._chosen.name}{note}")
        m.res.extra["adaptive_choice"] = self._chosen.name + (" + pattern" if self._pattern else "")

    def _go_to_next_point(self, m: Motions) -> None:
        """Lift clear of the face and move above the next point of the ring."""
        if len(self._pattern) == 6 and m.res.hole_direction_deg is not None and self._centre is not None:
            # first time on the ring: start with the point nearest the last estimated direction
            self._pattern = hex_ring(self._centre, self.reach_mm(m), m.res.hole_direction_deg)
        x, y = self._pattern.pop(0)
        m.count("pattern_points")
        m.log(f"adaptive: next depth search from ({x:.3f}, {y:.3f}) mm ({len(self._pattern)} left)")
        rim_mm = m.peg.radius_mm * math.sin(math.radians(m.cfg.tilt_deg))  # the tilted rim below the cap
        clear = m.surface() + m.cfg.approach_height_mm + rim_mm
        p = m.commanded
        if p.z_mm < clear:
            m.move_to(p.moved(z_mm=clear))
        m.move_to(m.commanded.moved(x_mm=x, y_mm=y))

    def search_tilt_deg(self, cfg: InsertionConfig) -> float:
        return self._chosen.search_tilt_deg(cfg)

    def find_hole(self, m: Motions) -> bool:
        try:
            return self._chosen.find_hole(m)
        except Abort as exc:
            if exc.kind is FaultKind.NOT_FOUND and self._pattern:  # a flat profile: not near here
                m.log(f"adaptive: {exc}; the pattern goes on")
                return False
            raise
