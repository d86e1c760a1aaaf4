"""The external force loop of a position-controlled robot: admittance along one axis."""

from __future__ import annotations

import math
from dataclasses import dataclass, field


@dataclass
class Admittance:
    """PI admittance: v = e + (1/T_i) integral(e), with e = (F - F_desired) / B.

    The height follows dz/dt = clip(v, +-v_max). The proportional part alone is the classic
    admittance and holds a force error of B x (surface velocity) on a slope. The integral part
    removes that error on the ramps of a depth profile, so the force stays nearer F_desired and
    the measured depth is less skewed by the robot's own compliance.

    In free space (F = 0) the loop moves toward the contact at F_desired / B (clipped to v_max);
    pushing on an obstacle, the force settles at F_desired instead of growing with the commanded
    depth. That makes it the guarded descent and the force-limited insertion as well.

    Attributes:
        force_n: desired contact force F_desired [N] (pushing up on the peg).
        damping_n_s_per_mm: admittance damping B [N s/mm]. The discrete loop is stable only for
            k dt / B < 2 (k the servo-plus-contact stiffness, dt the period). At 200 N/mm and 12 ms
            that means B > 1.2. With B = 0.5 the simulated peg bounced at half the control rate.
            The sensor's filter and any latency of the F/T path eat into that margin: at B = 2
            (gain 1.2) the cell was steady with its own sensor but, with the force from an
            external Net F/T stream (3-4 ms later), the rotating peg bounced off the edge (Fz
            std 4 N, contact lost). The default 3.0 (gain 0.8) kept it at 0.9 N in both cases.
        integral_time_s: T_i [s]; None for a pure proportional admittance.
        max_speed_mm_s: speed limit of the correction [mm/s].
    """

    force_n: float = 5.0
    damping_n_s_per_mm: float = 3.0
    integral_time_s: float | None = 0.1
    max_speed_mm_s: float = 5.0
    _integral: float = field(default=0.0, repr=False)

    def reset(self) -> None:
        """Forget the integral (at the start of a new contact phase)."""
        self._integral = 0.0

    def dz_mm(self, fz_n: float, dt_s: float, unguarded_n: float | None = None) -> float:
        """Height change for one period given the measured force along the axis.

        ``unguarded_n`` is the same force before the spike guard, where ``fz_n`` is the guarded
        one (the loops on the flat face): while it reads above the target and the guarded force
        below, the height is held, not lowered, and the integral waits. The guard holds a jump
        back for up to two readings; a real fast rise (a stiff tool meeting an edge) would grow
        under a loop that went on pushing down on the held value (docs/design-notes.md#held-rise).
        A spike only holds the peg still for as long.

        Raises:
            ValueError: on a non-finite force: a NaN must stop the loop, never move it (clipping a
                NaN error would otherwise read as full speed or as zero).
        """
        if not math.isfinite(fz_n):
            raise ValueError(f"admittance: non-finite force {fz_n!r}")
        e = (fz_n - self.force_n) / self.damping_n_s_per_mm
        if (unguarded_n is not None and unguarded_n > self.force_n > fz_n
                and e + self._integral < 0.0):
            return 0.0  # a rise the guard holds back: do not push on into it
        if self.integral_time_s is not None:
            self._integral += e * dt_s / self.integral_time_s
            # anti-windup: the integral alone may not exceed the speed limit
            self._integral = max(-self.max_speed_mm_s, min(self.max_speed_mm_s, self._integral))
        v = e + self._integral
        v = max(-self.max_speed_mm_s, min(self.max_speed_mm_s, v))
        return v * dt_s
