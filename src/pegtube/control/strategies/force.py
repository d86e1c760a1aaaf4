"""The hole direction from the force surge of the tilted rotation (the paper's Fig. 7 comparison)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, ClassVar

from pegtube.control.strategies.base import SearchStrategy, accept_estimate, entered
from pegtube.estimation.force import locate_force

if TYPE_CHECKING:
    from pegtube.control.motions import Motions


@dataclass
class ForceStrategy(SearchStrategy):
    """The same tilted rotation as the depth search, the direction from the force surge after the
    cusp, raw or filtered (with the filter's lag subtracted), then the creep until the drop.

    Attributes:
        signal: ``"filtered"`` (the real-time low-pass output) or ``"raw"``.
        filter_delay_s: group delay of the robot's force filter, subtracted when the filtered
            signal is used (10.3 ms for the paper's 4th-order 40 Hz Butterworth run at 1 kHz);
            0 leaves the lag in, as the paper observed it.
    """

    signal: str = "filtered"
    filter_delay_s: float = 0.0103
    name: ClassVar[str] = "force"

    def find_hole(self, m: Motions) -> bool:
        prof = m.rotate()
        if m.state.entered_hole:
            return entered(m)
        if self.signal == "raw":
            est = m.locate(locate_force, prof["alpha_deg"], prof["fz_raw_n"], 0.0, smooth_deg=3.0)
        else:
            omega_deg_s = 360.0 / m.cfg.rotation_time_s
            lag_deg = self.filter_delay_s * omega_deg_s
            est = m.locate(locate_force, prof["alpha_deg"], prof["fz_filtered_n"], lag_deg)
        accept_estimate(m, est)
        m.straighten(force_control=True)
        return m.advance(est.hole_direction_deg, None)
