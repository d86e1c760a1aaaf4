"""Yielding sideways to a push on the edge: what a compliant tool does by itself, done by the
controller for a stiff one (the turn, the straightening; docs/design-notes.md#stiff-yield)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from pegtube.control.reading import Reading
    from pegtube.control.robot import ToolPose

#: a motion yields sideways to a sideways force above this [N], at this speed per newton above
#: it [mm/s/N], at most this fast [mm/s] and this far in all [mm]: a stiff tool near the axis
#: presses the rim against the bore's edge (38 N sideways with 9 N down, measured); a compliant
#: tool yields by itself and stays below it (docs/design-notes.md#stiff-yield)
YIELD_FROM_N = 20.0
YIELD_MM_S_PER_N = 0.1
YIELD_MAX_MM_S = 1.0
YIELD_MAX_MM = 0.5


def yield_sideways(shift: np.ndarray, r: Reading, period_s: float) -> np.ndarray:
    """A motion's sideways shift after one reading: along a sideways force above
    :data:`YIELD_FROM_N`, within :data:`YIELD_MAX_MM` of where the motion began; a reading that
    is not finite moves nothing (the cycle's checks stop on it)."""
    f = np.array([float(r.guarded[0]), float(r.guarded[1])])
    n = float(np.linalg.norm(f))
    if not (math.isfinite(n) and n > YIELD_FROM_N):
        return shift
    v = min(YIELD_MAX_MM_S, YIELD_MM_S_PER_N * (n - YIELD_FROM_N))
    out = shift + f / n * v * period_s
    way = float(np.linalg.norm(out))
    return out * (YIELD_MAX_MM / way) if way > YIELD_MAX_MM else out


@dataclass
class Sideways:
    """One motion's sideways yield: the set-points it shifts and the readings it follows."""

    shift: np.ndarray = field(default_factory=lambda: np.zeros(2))

    def moved(self, p: ToolPose, **changes: Any) -> ToolPose:
        """``p.moved(**changes)``, shifted sideways by the yield so far."""
        return p.moved(x_mm=p.x_mm + float(self.shift[0]), y_mm=p.y_mm + float(self.shift[1]), **changes)

    def follow(self, r: Reading, period_s: float) -> None:
        self.shift = yield_sideways(self.shift, r, period_s)

    @property
    def mm(self) -> float:
        """How far it has yielded [mm]."""
        return float(np.linalg.norm(self.shift))
