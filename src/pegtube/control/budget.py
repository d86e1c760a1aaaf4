"""The force budget: how fast the peg may move where it can touch, so that the true force stays in
budget while the controller reacts."""

from __future__ import annotations

from dataclasses import dataclass

from pegtube.control.config import InsertionConfig
from pegtube.errors import PegtubeError


@dataclass(frozen=True)
class ForceBudget:
    """How fast the peg may move where it can touch, so that the true force stays in budget.

    A contact at speed v into a stiffness k raises the force at v k. The controller stops the
    motion a reaction time T after the force crosses its threshold, so the true force can
    overshoot by v k T. The budget allows the true force to reach ``(1 + margin) x limit``:

    * healthy sensor: T = sensor delay + 3 cycles (the reading lags; over the limit for two
      readings, since one may be a spike; the stop goes out on the next cycle and takes one);
    * frozen sensor: T = sensor delay + (frozen_samples + 1) cycles, starting from the touch force.

    The smaller of the two speeds bounds every motion that may meet a surface: the descent,
    the slow zone of free moves near the surface, the wall check.
    """

    force_limit_n: float
    margin: float
    stiffness_n_per_mm: float
    period_s: float
    sensor_delay_s: float
    frozen_samples: int
    touch_force_n: float

    @classmethod
    def of(cls, cfg: InsertionConfig, period_s: float) -> ForceBudget:
        s = cfg.safety
        return cls(s.force_limit_n, s.budget_margin, s.contact_stiffness_n_per_mm, period_s,
                   s.sensor_delay_s, s.frozen_samples, cfg.touch_force_n)

    @property
    def allowed_n(self) -> float:
        """Largest true force the budget allows [N]."""
        return (1.0 + self.margin) * self.force_limit_n

    @property
    def reaction_s(self) -> float:
        """Reaction time of the healthy-sensor case [s]."""
        return self.sensor_delay_s + 3.0 * self.period_s

    @property
    def frozen_reaction_s(self) -> float:
        """Reaction time of the frozen-sensor case [s]."""
        return self.sensor_delay_s + (self.frozen_samples + 1) * self.period_s

    @property
    def contact_speed_mm_s(self) -> float:
        """Largest speed toward a possible contact [mm/s]."""
        k = self.stiffness_n_per_mm
        v_healthy = (self.allowed_n - self.touch_force_n) / (k * self.reaction_s)
        v_frozen = (self.allowed_n - self.touch_force_n) / (k * self.frozen_reaction_s)
        return min(v_healthy, v_frozen)

    def peak_n(self, speed_mm_s: float) -> float:
        """Worst true force for a contact at this speed [N] (frozen-sensor case)."""
        return self.touch_force_n + speed_mm_s * self.stiffness_n_per_mm * max(
            self.reaction_s, self.frozen_reaction_s)

    def check(self, cfg: InsertionConfig) -> None:
        """Raise PegtubeError if a contact speed of ``cfg`` exceeds the budget."""
        v = self.contact_speed_mm_s
        for name in ("descent_speed_mm_s", "wall_speed_mm_s"):
            if getattr(cfg, name) > v * (1 + 1e-9):
                raise PegtubeError(
                    f"{name}={getattr(cfg, name):g} exceeds the force budget: at "
                    f"{self.stiffness_n_per_mm:g} N/mm and a {1e3 * self.period_s:.1f} ms cycle a contact "
                    f"may approach at most {v:.2f} mm/s to stay within {self.allowed_n:.0f} N "
                    f"(force_limit_n {self.force_limit_n:g} + {100 * self.margin:.0f} %)")

    def check_loops(self, cfg: InsertionConfig) -> None:
        """Raise PegtubeError if a force loop of ``cfg`` is unstable on this stiffness and cycle.

        The admittance corrects the height by (F - F_desired) / B per second; against a contact of
        stiffness k, one cycle of dt turns a force error e into a correction of e k dt / B. Above
        a loop gain k dt / B of 2 the error grows every cycle (the peg bounces, then the force
        limit stops it): B must exceed k dt / 2. The insertion's loop has B = insert_force_n /
        insert_speed_mm_s, so its speed is bounded by it too.
        """
        k, dt = self.stiffness_n_per_mm, self.period_s
        b_min = 0.5 * k * dt
        where = f"at {k:g} N/mm and a {1e3 * dt:.1f} ms cycle"
        b = cfg.admittance_damping_n_s_per_mm
        if b <= b_min:
            raise PegtubeError(f"admittance_damping_n_s_per_mm={b:g} makes the force loop unstable {where} "
                               f"(loop gain k dt / B = {k * dt / b:.2f}, must be < 2): allowed > {b_min:.3g}")
        b_ins = cfg.insert_force_n / cfg.insert_speed_mm_s
        if b_ins <= b_min:
            raise PegtubeError(
                f"insert_speed_mm_s={cfg.insert_speed_mm_s:g} with insert_force_n={cfg.insert_force_n:g} "
                f"makes the insertion's force loop unstable {where} (its damping insert_force_n / "
                f"insert_speed_mm_s = {b_ins:.3g} N s/mm, must be > {b_min:.3g}): allowed insert_speed_mm_s "
                f"< {cfg.insert_force_n / b_min:.3g}")

    def describe(self) -> str:
        return (f"force budget: limit {self.force_limit_n:g} N + {100 * self.margin:.0f} % = "
                f"{self.allowed_n:.0f} N; stiffness {self.stiffness_n_per_mm:g} N/mm; reaction "
                f"{1e3 * self.reaction_s:.0f} ms (frozen sensor {1e3 * self.frozen_reaction_s:.0f} ms) -> "
                f"contact speed <= {self.contact_speed_mm_s:.2f} mm/s")
