"""Free moves that bring the peg over the part: the tilted approach pose, the remembered hole."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from pegtube.control.phase import Phase
from pegtube.control.primitives.move import move_to
from pegtube.control.robot import ToolPose

if TYPE_CHECKING:
    from pegtube.control.cycle import Motion
    from pegtube.control.episode import Episode

PHASE = Phase.APPROACH


def approach(m: Episode, tilt_deg: float) -> Motion[None]:
    """Up to the approach height (lift first), then tilt to ``tilt_deg`` at azimuth 0 in the air.

    The tilted peg's lowest rim point sits r sin(tilt) below the cap centre: the height is the
    surface + ``approach_height_mm`` + that.
    """
    cfg, c = m.cfg, m.cycle
    c.begin(PHASE)
    z_top = m.surface() + cfg.approach_height_mm + m.peg.radius_mm * math.sin(math.radians(tilt_deg))
    p = c.cmd
    if p.z_mm < z_top:
        yield from move_to(m, p.moved(z_mm=z_top))
    yield from move_to(m, c.cmd.moved(z_mm=z_top, tilt_deg=tilt_deg, azimuth_deg=0.0),
                       turn_speed_deg_s=cfg.approach_turn_deg_s)


def go_to_hole(m: Episode, xy_mm: tuple[float, float]) -> Motion[None]:
    """To the approach height over a remembered hole, the peg on the tube's axis."""
    c = m.cycle
    c.begin(Phase.KNOWN_HOLE)
    hx, hy = xy_mm
    c.log(f"going to the remembered hole at ({hx:.3f}, {hy:.3f}) mm")
    z = m.surface() + m.cfg.approach_height_mm
    p = c.cmd
    yield from move_to(m, p.moved(z_mm=max(p.z_mm, z)))
    yield from move_to(m, ToolPose(hx, hy, z, *m.state.tube_axis_deg))
