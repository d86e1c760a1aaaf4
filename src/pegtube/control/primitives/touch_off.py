"""Finding the surface: the vertical peg lowered under force control until it lands on the face."""

from __future__ import annotations

from typing import TYPE_CHECKING

from pegtube.control.outcome import Abort, FaultKind
from pegtube.control.phase import Phase
from pegtube.control.primitives import TOUCH_CYCLES
from pegtube.control.primitives.hold import hold_force
from pegtube.control.primitives.move import move_to

if TYPE_CHECKING:
    from pegtube.control.cycle import Motion
    from pegtube.control.episode import Episode

PHASE = Phase.TOUCH_OFF


def touch_off(m: Episode) -> Motion[float]:
    """Lower the vertical peg under force control until it lands on the face; the surface height.

    Raises:
        Abort: (no contact) if nothing is met within ``touch_off_travel_mm``.
    """
    cfg, c = m.cfg, m.cycle
    c.begin(PHASE)
    if c.cmd.tilt_deg > 1e-6:
        yield from move_to(m, c.cmd.moved(tilt_deg=0.0, azimuth_deg=0.0))
    adm = m.admittance(cfg.contact_force_n, cfg.descent_speed_mm_s, integral=False)
    p = c.cmd
    z, bottom = p.z_mm, p.z_mm - cfg.touch_off_travel_mm
    t_end = c.time_budget(cfg.touch_off_travel_mm / cfg.descent_speed_mm_s)
    above = 0
    while True:
        r = yield p.moved(z_mm=z)
        above = above + 1 if r.fz_guarded >= cfg.touch_force_n else 0
        if above >= TOUCH_CYCLES:
            break
        if r.pose.z_mm < bottom:
            raise Abort(f"touch-off: no surface within {cfg.touch_off_travel_mm:g} mm below the start "
                        f"(z = {p.z_mm:.2f} mm): the peg is not over the tube, or the F/T sensor does "
                        "not see the contact", FaultKind.NO_CONTACT)
        z += adm.dz_mm(r.fz_guarded, c.period_s, r.fz)
        c.check_time(t_end)
    yield from hold_force(m, 0.3)
    surf = c.last.z_mm
    m.found_surface(surf)
    m.evidence.touch_off_surface_z_mm = surf
    c.log(f"touch-off: surface at z = {surf:.3f} mm")
    return surf
