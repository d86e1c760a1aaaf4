"""The paper's advance: the straight peg slid toward the hole on the face, under force control,
until the force drops over the hole."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from pegtube.control.episode import known_sigma_mm
from pegtube.control.phase import Phase
from pegtube.control.primitives.drop import drop_count, dropped, note_surface
from pegtube.control.state import HoleFound

if TYPE_CHECKING:
    from pegtube.control.cycle import Motion
    from pegtube.control.episode import Episode

PHASE = Phase.ADVANCE
#: the advance moves fast toward a fitted hole position only on an estimate this confident: fast
#: over the hole (a wrong estimate's path crossing it), the peg drops in and meets the far wall
#: at the fast speed (docs/safety.md, "the advance's fast move")
FAST_MIN_CONFIDENCE = 0.9
#: a sideways push whose component along the slide is above this fraction of it comes from behind
FROM_BEHIND_FRAC = 0.5


def advance(m: Episode, direction_deg: float, distance_mm: float | None = None,
            sigma_mm: float | None = None, confidence: float = 1.0) -> Motion[bool]:
    """Slide the straight peg toward the hole under force control until the force drops.

    Returns False after the paper's check (moved more than the peg radius, R1 + r for a plate, or
    past a fitted position, without finding the hole). With an estimated ``distance_mm`` the peg
    moves fast to just short of it (``3 sigma_mm`` and the clearance short), then creeps, but only
    if the estimate is trusted: ``confidence`` at least :data:`FAST_MIN_CONFIDENCE` and the
    distance one the profile can show (a peg farther from the axis than
    ``Episode.profile_reach_mm`` does not touch the hole's edge in the rotation). Else it creeps
    all the way, at the speed at which meeting a wall stays in the force budget. If the rim
    catches an edge (a lateral force above ``edge_catch_force_n``), it backs off until that
    eases and gives this line up (False).
    """
    cfg, c = m.cfg, m.cycle
    c.begin(PHASE)
    adm = m.admittance(cfg.contact_force_n, 5.0)
    p = c.cmd
    z = z_face = p.z_mm
    if note_surface(m, z_face):
        return True
    phi = math.radians(direction_deg)
    ux, uy = math.cos(phi), math.sin(phi)
    clearance = m.tube.inner_radius_mm - m.peg.radius_mm
    # the paper's check: more than a peg radius (a plate has no outer rim, so the profile finds
    # holes out to its capture range R1 + r cos(tilt): that far)
    reach = m.tube.inner_radius_mm + m.peg.radius_mm if m.tube.is_plate else m.peg.radius_mm
    fast_mm, limit = 0.0, reach
    if distance_mm is not None:
        sig = known_sigma_mm(sigma_mm)
        plausible = m.offset_plausible(distance_mm, sig)
        if confidence >= FAST_MIN_CONFIDENCE and plausible:
            fast_mm = max(0.0, distance_mm - max(3.0 * clearance, clearance + 3.0 * sig) - 0.3)
            limit = max(reach, fast_mm + min(m.peg.radius_mm, 2.0 + 4.0 * clearance))
        else:
            if plausible:
                limit = max(reach, distance_mm + min(m.peg.radius_mm, 2.0 + 4.0 * clearance))
            c.log(f"estimate {distance_mm:.2f} mm away "
                  + (f"with confidence {confidence:.2f}" if plausible else
                     f"beyond what the profile can show ({m.profile_reach_mm():.2f} mm)")
                  + f": creeping at {cfg.advance_speed_mm_s:g} mm/s, no fast move")
            m.count("slow_advances")
    t_end = c.time_budget(fast_mm / cfg.move_speed_mm_s + limit / cfg.advance_speed_mm_s)
    x, y = p.x_mm, p.y_mm
    travelled, below, z_on = 0.0, 0, z_face
    fz, fz_seen = c.last_fz(), None
    backing = held_back = False
    while travelled < limit:
        v = cfg.move_speed_mm_s if travelled < fast_mm else cfg.advance_speed_mm_s
        if backing:
            v = -cfg.advance_speed_mm_s
        elif held_back:  # a sideways rise the guard holds back: do not slide on into it
            v = 0.0
        step = v * c.period_s
        x += ux * step
        y += uy * step
        travelled += step
        z += adm.dz_mm(fz, c.period_s, fz_seen)
        r = yield p.moved(x_mm=x, y_mm=y, z_mm=z)
        fz, fz_seen = r.fz_guarded, r.fz
        lateral = r.sideways_n(guarded=True)
        held_back = lateral <= cfg.edge_catch_force_n < r.sideways_n()
        # an edge ahead pushes back against the slide; a push mostly along it comes from a wall
        # behind (the cap already in the bore's mouth): backing off would press into that wall
        # (docs/design-notes.md#stiff-yield)
        from_behind = r.guarded[0] * ux + r.guarded[1] * uy > FROM_BEHIND_FRAC * lateral
        if not backing and lateral > cfg.edge_catch_force_n and not from_behind:
            # the cap's rim ran into the edge of the bore (the path passes beside the axis by more
            # than the clearance, and a step of the face at the far edge stops it): pressed on,
            # the lateral force would grow at speed x stiffness (docs/safety.md, "edge catches")
            backing = True
            m.count("edge_catches")
            c.log(f"lateral force {lateral:.1f} N after {travelled:.3f} mm: the rim caught an edge, "
                  "backing off")
        elif backing and lateral < 0.5 * cfg.edge_catch_force_n:
            return False
        below, z_on = drop_count(m, r, below, z_on)
        if dropped(m, r, below, z_on, z_face):
            c.log(f"force dropped after {travelled:.3f} mm: the peg is over the hole")
            m.evidence.hole_found = HoleFound("force drop", (r.pose.x_mm, r.pose.y_mm), travelled)
            return True
        c.check_time(t_end)
    return False
