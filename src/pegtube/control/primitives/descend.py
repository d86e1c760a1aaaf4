"""The guarded descent: lowered under force control until the first contact, or into the hole."""

from __future__ import annotations

from typing import TYPE_CHECKING

from pegtube.control.outcome import Abort, FaultKind
from pegtube.control.phase import Phase
from pegtube.control.primitives import TOUCH_CYCLES
from pegtube.control.state import SurfaceContact

if TYPE_CHECKING:
    from pegtube.control.cycle import Motion
    from pegtube.control.episode import Episode

PHASE = Phase.DESCEND


def guarded_descent(m: Episode, tilted: bool, tilt_deg: float | None = None,
                    phase: Phase | None = PHASE) -> Motion[bool]:
    """Lower under force control until contact (True) or until the whole cap is in the hole (False).

    The admittance moves down at F_desired / B (at most the descent speed) in free space and
    settles at F_desired on contact, so the contact itself is force-limited. Contact counts after
    two readings above the touch force (spike-proof). A contact outside the range the geometry
    allows (:mod:`pegtube.control.envelope`), or no contact where the geometry says one must have
    happened, aborts. ``phase`` None: in the caller's phase (a touch of the particle search).
    """
    cfg, c = m.cfg, m.cycle
    if phase is not None:
        c.begin(phase)
    tilt = (tilt_deg if tilt_deg is not None else cfg.tilt_deg) if tilted else 0.0
    env = yield from m.envelope(tilt)
    surf = m.surface()
    tol = cfg.surface_tolerance_mm
    adm = m.admittance(cfg.contact_force_n, cfg.descent_speed_mm_s, integral=False)
    p = c.cmd
    z = p.z_mm
    floor = surf + env.floor_mm
    no_contact_z = surf + env.lo_mm - tol
    t_end = c.time_budget(max(p.z_mm - min(floor, no_contact_z), 1.0) / cfg.descent_speed_mm_s)
    above = 0
    while True:
        r = yield p.moved(z_mm=z)
        above = above + 1 if r.fz_guarded >= cfg.touch_force_n else 0
        if above >= TOUCH_CYCLES:
            zt = r.pose.z_mm
            m.state.last_touch_z_mm = zt
            h = zt - surf
            m.evidence.surface_contact = SurfaceContact(zt, h, (env.lo_mm, env.hi_mm), tilt)
            c.log(f"contact at z = {zt:.4f} mm (Fz {r.fz:.2f} N), {h:+.3f} mm from the surface; "
                  f"the geometry allows {env.lo_mm:+.3f} to {env.hi_mm:+.3f} mm")
            if not (env.lo_mm - tol <= h <= env.hi_mm + tol):
                raise Abort(f"contact at {h:+.3f} mm from the surface, outside the {env.lo_mm:+.3f} to "
                            f"{env.hi_mm:+.3f} mm (+- {tol:g}) the geometry allows: the surface is not "
                            f"at z = {surf:.3f} mm, or something else is in the way", FaultKind.BAD_CONTACT)
            return True
        zm = r.pose.z_mm
        if zm < no_contact_z and not env.hole_entry_possible:
            raise Abort(f"no contact by z = {zm:.3f} mm although the geometry puts the first contact "
                        f"between {env.lo_mm:+.3f} and {env.hi_mm:+.3f} mm from the surface for any start "
                        f"within {m.prior_radius_mm():.1f} mm of the axis: the F/T sensor does not see "
                        "the contact, or the tube is not where expected", FaultKind.NO_CONTACT)
        if zm < floor:
            return False
        if cfg.fast_descent and max(r.fz, r.fz_guarded) < cfg.touch_force_n:
            z -= cfg.descent_speed_mm_s * c.period_s  # free space: at the budget's speed
        else:
            z += adm.dz_mm(r.fz_guarded, c.period_s, r.fz)
        c.check_time(t_end)
