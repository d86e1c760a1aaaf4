"""Touches: plunges of the tilted peg at chosen azimuths (the particle-filter search, ref. [3])."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from pegtube.control.phase import Phase
from pegtube.control.primitives.descend import guarded_descent
from pegtube.control.primitives.move import move_to

if TYPE_CHECKING:
    from pegtube.control.cycle import Motion
    from pegtube.control.episode import Episode

PHASE = Phase.TOUCH


def touch(m: Episode, azimuth_deg: float, lift_mm: float = 0.4) -> Motion[float]:
    """Lift, turn the tilted peg to ``azimuth_deg`` in the air, touch down; the depth at first
    contact, measured like the rotation's samples; nan if the peg entered without touching."""
    c = m.cycle
    p = c.cmd
    # clear the face before turning: after a touch inside the bore's mouth, a turn just above that
    # touch would sweep the tilted rim into the edge
    clear = m.surface() + m.peg.radius_mm * math.sin(math.radians(p.tilt_deg)) + 0.3
    yield from move_to(m, p.moved(z_mm=max(p.z_mm + lift_mm, clear)))
    q = c.cmd
    yield from move_to(m, q.moved(azimuth_deg=azimuth_deg), turn_speed_deg_s=120.0)
    if not (yield from guarded_descent(m, tilted=True, tilt_deg=q.tilt_deg, phase=None)):
        return math.nan
    return c.last.z_mm - m.surface()


def touches(m: Episode, count: int) -> Motion[tuple[list[float], list[float]]]:
    """``count`` touches at evenly spread azimuths from the present one; (azimuths, depths) of
    those that touched."""
    c = m.cycle
    c.begin(PHASE)
    start = c.cmd.azimuth_deg
    alpha, depth = [], []
    for k in range(count):
        a = (start + 360.0 * k / count) % 360.0
        d = yield from touch(m, a)
        if math.isfinite(d):
            alpha.append(a)
            depth.append(d)
    return alpha, depth
