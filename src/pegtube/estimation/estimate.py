"""The result of hole localization."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Any


@dataclass(frozen=True)
class HoleEstimate:
    """Where the hole is, seen from the peg, or why that cannot be said.

    Sign convention: ``hole_direction_deg`` is the azimuth in the tube/robot frame
    (counter-clockwise from +x) in which the peg must move to reach the hole. It is the paper's
    alpha_min when the right minimum is chosen: at the hole-ward cusp the peg leans toward the
    hole. ``offset_mm`` is the peg's cap-centre offset (cx, cy) from the tube axis, so the move
    that centres the peg is ``-offset_mm``.

    A failed estimate is falsy: ``success`` is False, ``reason`` says why, and the numbers are nan.

    Attributes:
        success: whether the estimate can be acted on.
        hole_direction_deg: direction to move [deg, 0-360).
        offset_mm: estimated (cx, cy) [mm], or None for methods that give a direction only.
        offset_sigma_mm: 1-sigma radial uncertainty of ``offset_mm`` [mm], or None.
        direction_sigma_deg: 1-sigma uncertainty of the direction [deg], or None.
        confidence: 0..1, how clearly the chosen hypothesis beats the rejected one.
        rejected_direction_deg: the alternative that was not chosen (e.g. the other minimum).
        method: the method that produced this estimate.
        reason: why it failed, or notes on a success.
        depth_bias_mm: estimated constant depth offset of the measurement, if fitted.
        n_samples: samples used after cleaning.
        details: method-specific extras (JSON-friendly).
    """

    success: bool
    hole_direction_deg: float
    method: str
    offset_mm: tuple[float, float] | None = None
    offset_sigma_mm: float | None = None
    direction_sigma_deg: float | None = None
    confidence: float = 0.0
    rejected_direction_deg: float | None = None
    reason: str = ""
    depth_bias_mm: float | None = None
    n_samples: int = 0
    details: dict[str, Any] = field(default_factory=dict)

    def __bool__(self) -> bool:
        return self.success

    @classmethod
    def failure(cls, method: str, reason: str, n_samples: int = 0) -> HoleEstimate:
        """A falsy estimate that says why it could not be made."""
        return cls(False, math.nan, method, reason=reason, n_samples=n_samples)

    def to_dict(self) -> dict[str, Any]:
        """JSON-friendly dict (nan becomes None)."""
        out = asdict(self)
        for k, v in out.items():
            if isinstance(v, float) and not math.isfinite(v):
                out[k] = None
        if self.offset_mm is not None:
            out["offset_mm"] = [float(self.offset_mm[0]), float(self.offset_mm[1])]
        return out


def wrap_deg(angle: float) -> float:
    """Angle in [0, 360)."""
    return float(angle % 360.0)


def angle_diff_deg(a: float, b: float) -> float:
    """Signed difference a - b in (-180, 180]."""
    d = (a - b + 180.0) % 360.0 - 180.0
    return float(180.0 if d == -180.0 else d)
