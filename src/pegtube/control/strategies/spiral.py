"""The blind spiral search (ref. [4]), as commercial force-control packages implement it."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, ClassVar

from pegtube.control.episode import DROP_CONFIRM_S
from pegtube.control.strategies.base import SearchStrategy

if TYPE_CHECKING:
    from pegtube.control.config import InsertionConfig
    from pegtube.control.motions import Motions


@dataclass
class SpiralStrategy(SearchStrategy):
    """Blind Archimedean spiral of the vertical peg under force control until the force drops.

    Attributes:
        pitch_factor: pitch = this x radial clearance. Every point then lies within half a pitch
            of the path, which is inside the capture zone.
        dwell_s: time the peg must spend over the hole for the drop to register (twice the
            drop's confirmation time); it sets the speed, v = 2 x clearance / dwell_s.
        max_speed_mm_s: speed cap. The safety layer's contact speed caps it too: a peg dropping
            into the hole meets the far wall a clearance later at the spiral's speed, and the
            true force must stay in the force budget (docs/design-notes.md#spiral).
        max_radius_factor: the spiral stops at this x the peg radius (then: re-search).
        max_radius_mm: overrides ``max_radius_factor`` (the adaptive strategy's prior).
    """

    pitch_factor: float = 1.5
    dwell_s: float = 2 * DROP_CONFIRM_S
    max_speed_mm_s: float = 10.0
    max_radius_factor: float = 1.5
    max_radius_mm: float | None = None
    name: ClassVar[str] = "spiral"

    def search_tilt_deg(self, cfg: InsertionConfig) -> float:
        return 0.0

    def pitch_speed(self, m: Motions) -> tuple[float, float]:
        """The pitch [mm] and path speed [mm/s] on these parts.

        The capture range is the radial clearance, chamfer or not: a chamfer guides a peg in
        only as far as the lateral stiffness lets the cone's push move it
        (docs/design-notes.md#spiral).
        """
        clearance = m.tube.inner_radius_mm - m.peg.radius_mm
        pitch = self.pitch_factor * clearance
        dwell = max(self.dwell_s, 2 * m.drop_cycles * m.cycle.period_s)
        # dropping in, the peg meets the far wall at the path speed: the contact speed caps it
        speed = min(self.max_speed_mm_s, 2.0 * clearance / dwell, m.budget.contact_speed_mm_s)
        return pitch, speed

    def find_hole(self, m: Motions) -> bool:
        pitch, speed = self.pitch_speed(m)
        m.log(f"spiral: pitch {pitch:.3f} mm, speed {speed:.2f} mm/s")
        reach = self.max_radius_mm
        if reach is None:
            reach = self.max_radius_factor * m.peg.radius_mm
        return m.spiral(pitch, speed, reach)
