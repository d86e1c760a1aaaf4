"""The external force loop of a position-controlled robot: admittance on the vertical axis."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass
class Admittance:
    """dz/dt = clip((Fz - F_desired) / B, +-v_max): keeps the contact force while the robot moves.

    Attributes:
        force_n: desired contact force F_desired [N] (pushing up on the peg).
        damping_n_s_per_mm: admittance damping B [N s/mm]. The discrete loop is stable only for
            k dt / B < 2 (k the servo-plus-contact stiffness, dt the period). At 200 N/mm and 12 ms
            that means B > 1.2. With B = 0.5 the simulated peg bounced at half the control rate.
            The default of 2.0 gives a loop gain of 1.2.
        max_speed_mm_s: speed limit of the correction [mm/s].
    """

    force_n: float = 5.0
    damping_n_s_per_mm: float = 2.0
    max_speed_mm_s: float = 5.0

    def dz_mm(self, fz_n: float, dt_s: float) -> float:
        """Height change for one period given the measured vertical force."""
        v = (fz_n - self.force_n) / self.damping_n_s_per_mm
        v = max(-self.max_speed_mm_s, min(self.max_speed_mm_s, v))
        return v * dt_s
