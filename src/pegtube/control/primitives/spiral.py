"""The blind spiral search (ref. [4]): the straight peg on an Archimedean spiral, under force
control, until the force drops; and a short one around a fitted hole position."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from pegtube.control.phase import Phase
from pegtube.control.primitives.descend import guarded_descent
from pegtube.control.primitives.drop import drop_count, dropped, note_surface
from pegtube.control.primitives.move import move_to
from pegtube.control.state import HoleFound

if TYPE_CHECKING:
    from pegtube.control.cycle import Motion
    from pegtube.control.episode import Episode

PHASE = Phase.SPIRAL


def spiral(m: Episode, pitch_mm: float, speed_mm_s: float, max_radius_mm: float) -> Motion[bool]:
    """Archimedean spiral of the straight peg under force control until the force drops (True),
    or out to ``max_radius_mm`` (False). Sliding back over the hole's edge, the flat cap's rim
    can catch it: the path then stops and the peg lifts until the lateral force eases."""
    cfg, c = m.cfg, m.cycle
    c.begin(PHASE)
    adm = m.admittance(cfg.contact_force_n, 5.0)
    p = c.cmd
    z = z_face = p.z_mm
    if note_surface(m, z_face):
        return True
    b = pitch_mm / (2 * math.pi)
    phi = 0.0
    below, z_on = 0, z_face
    t_end = c.time_budget(math.pi * max_radius_mm**2 / (pitch_mm * speed_mm_s) + 3.0)
    fz, fz_seen = c.last_fz(), None
    caught = held_back = False
    while b * phi < max_radius_mm:
        rad = max(b * phi, pitch_mm / 4)
        if caught:  # the rim caught the hole's edge: stand and lift (no force loop) until it eases
            z += cfg.edge_catch_lift_mm
        elif held_back:  # a sideways rise the guard holds back: stand, do not go on into it
            z += adm.dz_mm(fz, c.period_s, fz_seen)
        else:
            phi += speed_mm_s * c.period_s / math.hypot(rad, b)  # constant path speed
            z += adm.dz_mm(fz, c.period_s, fz_seen)
        now = b * phi
        r = yield p.moved(x_mm=p.x_mm + now * math.cos(phi), y_mm=p.y_mm + now * math.sin(phi), z_mm=z)
        fz, fz_seen = r.fz_guarded, r.fz
        lateral = r.sideways_n(guarded=True)
        held_back = lateral <= cfg.edge_catch_force_n < r.sideways_n()
        if not caught and lateral > cfg.edge_catch_force_n:
            # pressed on at the path speed the lateral force would rise at speed x stiffness (past
            # the budget): stop the path, lift off the edge, and go on once it has eased
            caught = True
            m.count("edge_catches")
        elif caught and (lateral < 0.5 * cfg.edge_catch_force_n or z > z_face + 1.0):
            caught = False
        below, z_on = drop_count(m, r, below, z_on)
        if dropped(m, r, below, z_on, z_face):
            c.log(f"force dropped at spiral radius {b * phi:.3f} mm")
            m.evidence.hole_found = HoleFound("force drop (spiral)", (r.pose.x_mm, r.pose.y_mm), b * phi)
            return True
        c.check_time(t_end)
    return False


def local_spiral(m: Episode, x_mm: float, y_mm: float, radius_mm: float, pitch_mm: float,
                 speed_mm_s: float) -> Motion[bool]:
    """A short spiral of the straight peg around a fitted hole position; True over the hole.

    Lifts off the face, moves to ``(x_mm, y_mm)`` just above it, touches down (a peg that enters
    without touching is over the hole) and spirals out to ``radius_mm``.
    """
    c = m.cycle
    p = c.cmd
    lift = p.z_mm + 0.3
    yield from move_to(m, p.moved(z_mm=lift))
    yield from move_to(m, c.cmd.moved(x_mm=x_mm, y_mm=y_mm))
    if not (yield from guarded_descent(m, tilted=False)):
        c.log("the peg entered at the fitted hole position without touching")
        m.evidence.hole_found = HoleFound("entered at the fitted position", (x_mm, y_mm))
        return True
    m.count("local_spirals")
    c.log(f"spiral around the fitted hole position, out to {radius_mm:.3f} mm")
    return (yield from spiral(m, pitch_mm, speed_mm_s, radius_mm))
