"""A straight-line free move of the position-controlled tool."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from pegtube.control.outcome import Abort, FaultKind
from pegtube.control.primitives import TOUCH_CYCLES
from pegtube.control.robot import ToolPose
from pegtube.control.safety import axis_angle_deg

if TYPE_CHECKING:
    from pegtube.control.cycle import Motion
    from pegtube.control.episode import Episode


#: below this tilt [deg] the tool axis is upright and its azimuth is noise: a UR's rotation vector
#: read back at rest gave 1e-4 deg and azimuth 180, and a tilt from there toward another azimuth,
#: interpolated in (tilt, azimuth), swept the azimuth 110 deg in 12 cycles: each step turned the
#: axis more than the link passes, the robot lagged, and the tracking check stopped the fast
#: preset's approach. At 0.05 deg a 10 mm peg's rim is 9 um from level.
UPRIGHT_DEG = 0.05


def move_to(m: Episode, target: ToolPose, turn_speed_deg_s: float = 20.0, guarded: bool = True,
            speed_mm_s: float | None = None) -> Motion[None]:
    """Straight-line position-controlled move to ``target``.

    Where the peg's lowest point is within ``approach_height_mm + surface_tolerance_mm`` of the
    surface (or anywhere below the start while the surface is unknown) it goes no faster than
    the descent speed: a surface that is off by up to that much is met at a speed the force
    budget allows. ``guarded``: an unexpected contact (the touch force for two cycles) aborts,
    since a free move should touch nothing; a pure lift away from a contact is not guarded.
    """
    cfg, c = m.cfg, m.cycle
    p = c.cmd
    if p.tilt_deg < UPRIGHT_DEG:  # upright, the azimuth means nothing: turn from the target's own
        p = p.moved(azimuth_deg=target.azimuth_deg)
    v_fast = speed_mm_s or cfg.move_speed_mm_s
    v_slow = cfg.descent_speed_mm_s
    dist = math.dist((p.x_mm, p.y_mm, p.z_mm), (target.x_mm, target.y_mm, target.z_mm))
    daz = (target.azimuth_deg - p.azimuth_deg + 180.0) % 360.0 - 180.0
    dtilt = target.tilt_deg - p.tilt_deg
    # how far the tool axis turns: the tilt change, the azimuth swing at the smaller tilt
    turn = max(abs(dtilt), abs(daz) * math.sin(math.radians(min(p.tilt_deg, target.tilt_deg))),
               axis_angle_deg(p, target))
    # no faster than the robot's link passes a set-point: its guard would cut the step, and the
    # robot lag the plan until the tracking check stopped it
    step_mm, step_deg = c.max_step
    link_mm_s, link_deg_s = step_mm / c.period_s, step_deg / c.period_s
    if (dist > 1e-12 and v_fast > link_mm_s) or (turn > 1e-12 and turn_speed_deg_s > link_deg_s):
        c.log(f"free move at up to {min(v_fast, link_mm_s):g} mm/s and {min(turn_speed_deg_s, link_deg_s):g} "
              f"deg/s, the most the link passes ({step_mm:g} mm and {step_deg:g} deg a "
              f"{1e3 * c.period_s:g} ms cycle), not {v_fast:g} mm/s and {turn_speed_deg_s:g} deg/s")
    v_fast, v_slow = min(v_fast, link_mm_s), min(v_slow, link_mm_s)
    turn_speed_deg_s = min(turn_speed_deg_s, link_deg_s)
    nominal = max(dist / min(v_fast, v_slow), turn / turn_speed_deg_s, c.period_s)
    t_end = c.time_budget(nominal)
    s, touching = 0.0, 0
    r_sin = m.peg.radius_mm
    lateral = math.hypot(target.x_mm - p.x_mm, target.y_mm - p.y_mm)
    lifting = target.z_mm > p.z_mm and lateral < 1e-9 and turn < 1e-9
    guarded = guarded and not lifting
    while s < 1.0 - 1e-12:
        low = p.z_mm + (target.z_mm - p.z_mm) * s - r_sin * math.sin(math.radians(
            max(p.tilt_deg, target.tilt_deg)))
        v = v_fast if low > m.slow_top_z() or target.z_mm >= p.z_mm else v_slow
        ds = 1.0 - s
        if dist > 1e-12:
            ds = min(ds, v * c.period_s / dist)
        if turn > 1e-12:
            ds = min(ds, turn_speed_deg_s * c.period_s / turn)
        s = min(1.0, s + ds)
        pose = ToolPose(p.x_mm + (target.x_mm - p.x_mm) * s, p.y_mm + (target.y_mm - p.y_mm) * s,
                        p.z_mm + (target.z_mm - p.z_mm) * s, p.tilt_deg + dtilt * s,
                        (p.azimuth_deg + daz * s) % 360.0)
        r = yield pose
        if guarded:
            touching = touching + 1 if float(np.linalg.norm(r.guarded[:3])) > cfg.touch_force_n else 0
            if touching >= TOUCH_CYCLES:
                raise Abort(f"unexpected contact during a free move at z = {r.pose.z_mm:.3f} mm "
                            f"({np.linalg.norm(r.guarded[:3]):.1f} N): the surface is higher than "
                            "expected, or an obstacle", FaultKind.BAD_CONTACT)
        c.check_time(t_end)
