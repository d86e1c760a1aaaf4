"""The paper's rotation: the tilted peg turned once about the vertical through its cap centre, on
the edge under force control, recording the depth of the cap centre against the turn angle."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from pegtube.control.arcstop import ArcStop
from pegtube.control.outcome import Abort, FaultKind
from pegtube.control.phase import Phase
from pegtube.control.primitives.sideways import Sideways

if TYPE_CHECKING:
    from pegtube.control.cycle import Motion
    from pegtube.control.episode import Episode

PHASE = Phase.ROTATE
PROFILE_KEYS = ("alpha_deg", "depth_mm", "fz_raw_n", "fz_filtered_n", "time_s")


def rotate_record(m: Episode, stop: ArcStop | None = None) -> Motion[dict[str, list[float]]]:
    """The tilted 360 deg rotation under force control; returns (and stores) the samples.

    With ``stop`` (``rotation_stop = "confident"``) the rotation ends as soon as its rule is met;
    the arc turned is ``res.extra["rotation_arc_deg"]``. If the peg sinks into the hole on the way
    (a start near the axis), the turn ends and ``m.state.entered_hole`` says so. Pressed sideways
    above :data:`~pegtube.control.primitives.sideways.YIELD_FROM_N` (a stiff tool's rim against
    the bore's edge), the turn yields that way (:class:`~pegtube.control.primitives.sideways.Sideways`);
    how far is ``res.extra["turn_yield_mm"]``.

    Raises:
        Abort: (no contact) when the force is gone for long without the peg sinking: the tube
            moved, or the peg slipped off it.
    """
    cfg, c = m.cfg, m.cycle
    c.begin(PHASE)
    adm = m.admittance(cfg.contact_force_n, 5.0)
    p = c.cmd
    z = p.z_mm
    n = max(36, round(cfg.rotation_time_s / c.period_s))
    a0 = p.azimuth_deg
    surf = m.surface()
    prof: dict[str, list[float]] = {k: [] for k in PROFILE_KEYS}
    t_end = c.time_budget(cfg.rotation_time_s)
    fz = c.last_fz()
    env = yield from m.envelope(p.tilt_deg)
    inside = surf + env.floor_mm - 0.5  # the whole cap well below the face
    below_face = surf - m.peg.radius_mm * math.sin(math.radians(p.tilt_deg)) - cfg.drop_depth_mm
    lost, lost_max = 0, max(3, round(0.3 / c.period_s))
    m.state.entered_hole = False
    if stop is not None:
        stop.start(a0)
    turned = 0.0
    side = Sideways()
    for k in range(n):
        z += adm.dz_mm(fz, c.period_s)
        r = yield side.moved(p, z_mm=z, azimuth_deg=(a0 + 360.0 * (k + 1) / n) % 360.0)
        side.follow(r, c.period_s)
        fz = r.fz
        # the rolling peg never leaves the edge: a long loss of contact means the tube is not
        # under the peg any more; sinking with its whole cap below the face while it still
        # pushes on the edge means it slipped into the hole (a start near the axis)
        lost = lost + 1 if r.fz_low < cfg.drop_force_frac * cfg.contact_force_n else 0
        if lost >= lost_max and r.pose.z_mm < below_face:
            # the force is gone and the cap is lower than any tilted peg on the face: it sank
            # into the bore's mouth (or past the outer edge); straighten, insert, let the proof tell
            m.state.entered_hole = True
            c.log(f"the peg sank into the hole during the rotation (z = {r.pose.z_mm:.3f} mm, no "
                  "contact force)")
            break
        # below the face with no force, the cap is sinking into the bore's mouth (a start near the
        # axis: the tilted peg's cross-section, r / cos(tilt) by r, fits the bore) at the force
        # loop's free-space speed: give it time to get below the face's range
        sinking = r.pose.z_mm < surf and lost < 4 * lost_max
        if lost >= lost_max and not sinking:
            raise Abort(f"lost the tube during the rotation at {r.pose.azimuth_deg:.1f} deg: Fz "
                        f"{fz:.2f} N for {lost} cycles at z = {r.pose.z_mm:.3f} mm: the tube moved, "
                        "or the peg slipped off it", FaultKind.NO_CONTACT)
        if r.pose.z_mm < inside and lost == 0:
            m.state.entered_hole = True
            c.log(f"the peg slipped into the hole during the rotation (z = {r.pose.z_mm:.3f} mm, "
                  "its whole cap below the face)")
            break
        sag = fz / cfg.tool_stiffness_n_per_mm if cfg.tool_stiffness_n_per_mm else 0.0
        prof["alpha_deg"].append(r.pose.azimuth_deg)
        prof["depth_mm"].append(r.pose.z_mm - surf + sag)
        c.recorder.profile(r.time_s, r.pose.azimuth_deg, prof["depth_mm"][-1])
        prof["fz_raw_n"].append(float(r.raw[2]))
        prof["fz_filtered_n"].append(fz)
        prof["time_s"].append(r.time_s)
        turned = 360.0 * (k + 1) / n
        if stop is not None and stop.poll(turned, prof["alpha_deg"], prof["depth_mm"]):
            c.log(f"the fits of the arc agree after {turned:.0f} deg of the turn: rotation stopped")
            break
        c.check_time(t_end)
    if side.mm > 0:
        c.log(f"the turn yielded {side.mm:.3f} mm sideways to the edge's push")
        c.res.extra["turn_yield_mm"] = side.mm
    if stop is not None:
        stop.cancel()
        c.res.extra["rotation_arc_deg"] = turned
        m.count("arc_fits", len(stop.fits))
    c.res.profile = prof
    return prof

