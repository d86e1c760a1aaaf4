"""Touch-based particle-filter localization (Chhatpar & Branicky 2005, ref. [3])."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, ClassVar

import numpy as np

from pegtube.control.strategies.base import SearchStrategy, accept_estimate, estimate_sigma_mm
from pegtube.estimation.particle import locate_particle
from pegtube.estimation.profile_data import CleanProfile

if TYPE_CHECKING:
    from pegtube.control.motions import Motions


@dataclass
class ParticleStrategy(SearchStrategy):
    """Plunges of the tilted peg at evenly spread azimuths, localized by the depth-map particle
    filter, then a move to the estimate.

    Attributes:
        touches: plunges of the tilted peg, at evenly spread azimuths.
        particles: particle count of the filter.
        depth_noise_mm: assumed depth noise of one touch (1 sigma).
        seed: the filter's random generator.
    """

    touches: int = 24
    particles: int = 2000
    depth_noise_mm: float = 0.02
    seed: int = 0
    name: ClassVar[str] = "particle"

    def find_hole(self, m: Motions) -> bool:
        alpha, depth = m.touches(self.touches)
        m.res.profile = {"alpha_deg": alpha, "depth_mm": depth}
        a, d = np.array(alpha), np.array(depth)
        order = np.argsort(a)
        gaps = np.diff(np.concatenate([a[order], a[order][:1] + 360.0])) if a.size else [360]
        clean = CleanProfile(a[order], d[order], 0, 0, self.depth_noise_mm, float(np.max(gaps)))
        rng = np.random.default_rng(self.seed)
        est = m.locate(locate_particle, clean, m.peg, m.tube, m.cfg.tilt_deg, rng,
                       n_particles=self.particles, batch=4, passes=3, what="the particle filter")
        accept_estimate(m, est)
        m.straighten(force_control=True)
        dist = math.hypot(*est.offset_mm) if est.offset_mm is not None else None
        return m.advance(est.hole_direction_deg, dist, estimate_sigma_mm(m), est.confidence)
