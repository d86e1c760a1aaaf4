"""The insertion: the straight peg pushed in along the tube's axis, force-limited, to the depth."""

from __future__ import annotations

from collections import deque
from typing import TYPE_CHECKING

import numpy as np

from pegtube.control.force import Admittance
from pegtube.control.outcome import Abort, FaultKind
from pegtube.control.phase import Phase
from pegtube.control.primitives.walls import Probes, proof_nominal_s, wall_probes
from pegtube.control.primitives.wedge import WedgeTurn
from pegtube.control.robot import tool_axis, tool_from_axis
from pegtube.control.state import WallProof

if TYPE_CHECKING:
    from pegtube.control.cycle import Motion
    from pegtube.control.episode import Episode

PHASE = Phase.INSERT
#: with ``prove_while_inserting`` the wall probes start once the peg is this far into the bore:
#: its side is then inside the bore's wall, which the probes must meet
PROVE_FROM_DEPTH_MM = 3.0
#: a chamfered peg's push along its cone: the lateral admittance's speed per newton [mm/s/N] and
#: its speed limit [mm/s] (docs/design-notes.md#chamfered-peg)
CONE_COMPLY_MM_S_PER_N = 0.3
CONE_COMPLY_MAX_MM_S = 5.0
#: where the cone ends on the edge the push turns vertical a hair short of the bore: the peg then
#: creeps on the way it yielded, at this speed [mm/s], while it presses without progress
CONE_CREEP_MM_S = 1.0


def insert(m: Episode) -> Motion[None]:
    """Push the peg in along the tube's axis, force-limited, to the insertion depth.

    The admittance along the axis moves at the insertion speed in free sliding and settles at
    ``insert_force_n`` against a resistance, so a jam cannot drive the force up; a force above the
    jam force, or no progress for ``jam_time_s`` while pushing, is a jam. A chamfered peg's force
    drops as soon as its cap is over the bore, its side still the chamfer's width out: the peg
    then also yields sideways to the push of its cone on the edge, which points to the axis, by up
    to the chamfer's width and the clearance; over the chamfer's height (and half a millimetre) it
    creeps on that way while it presses without progress (where the cone meets the side, the push
    turns vertical a hair short of the bore); deeper, it keeps yielding to the bore's wall until
    the wall probes begin. A compliant tool does that by itself; a stiff one would jam or drag
    along the wall. With
    ``prove_while_inserting`` the proof's wall probes run during the push, from
    :data:`PROVE_FROM_DEPTH_MM` in on: across the axis, so the push goes on while they move; if
    the depth is reached first, the peg holds it until they are done.

    Raises:
        Abort: (jam) as above.
    """
    cfg, c, st = m.cfg, m.cycle, m.state
    c.begin(PHASE)
    surf_ref = st.measured_surface_z_mm if st.measured_surface_z_mm is not None else m.surface()
    axis = tool_axis(*st.tube_axis_deg)
    p = c.cmd
    target_z = surf_ref - cfg.insert_depth_mm
    s_target = (p.z_mm - target_z) / axis[2]
    adm = Admittance(cfg.insert_force_n, cfg.insert_force_n / cfg.insert_speed_mm_s, None,
                     cfg.insert_speed_mm_s)
    probes: Probes | None = None
    found: WallProof | None = None
    lateral = np.zeros(3)
    nominal = max(s_target, 1.0) / cfg.insert_speed_mm_s
    if cfg.prove_while_inserting:
        nominal += proof_nominal_s(m)
    t_end = c.time_budget(nominal)
    s = 0.0
    window = max(2, round(cfg.jam_time_s / c.period_s))
    hist: deque[float] = deque(maxlen=window)
    start = np.array([p.x_mm, p.y_mm, p.z_mm])
    f_ax = 0.0
    yields = m.peg.chamfer_mm > 0
    cone_mm = m.peg.chamfer_height_mm + 0.5
    max_yield = m.peg.chamfer_mm + m.tube.inner_radius_mm - m.peg.radius_mm
    yielded = np.zeros(3)
    noise = c.tare.noise[3:5] if c.tare is not None else (0.0, 0.0)
    wedge = WedgeTurn(axis, (float(noise[0]), float(noise[1])))
    path = start.copy()  # once the wedge turn is engaged: where the push along its axis has come
    tilt_deg, azimuth_deg = st.tube_axis_deg
    st.insert_axis_deg = None
    while True:
        s_was = s
        s = min(s_target, s - adm.dz_mm(f_ax, c.period_s))
        if wedge.engaged:
            path = path - wedge.axis * (s - s_was)
            base = path + yielded
        else:
            base = start - axis * s + yielded
        x, y, z = base + lateral
        r = yield p.moved(x_mm=float(x), y_mm=float(y), z_mm=float(z), tilt_deg=tilt_deg,
                          azimuth_deg=azimuth_deg)
        pos = np.array([r.pose.x_mm, r.pose.y_mm, r.pose.z_mm])
        s_meas = float((start - pos) @ axis)
        f_ax = r.along(axis)
        if r.along(axis, guarded=True) > cfg.safety.jam_force_n:
            raise Abort(f"jammed during insertion at {s_meas:.3f} mm in (force along the axis "
                        f"{f_ax:.1f} N > {cfg.safety.jam_force_n:g} N)", FaultKind.JAM)
        hist.append(s_meas)
        if yields and probes is None:
            f = np.asarray(r.guarded[:3], dtype=float)
            push = (f - axis * (f @ axis)) * CONE_COMPLY_MM_S_PER_N
            speed = float(np.linalg.norm(push))
            if speed > CONE_COMPLY_MAX_MM_S:
                push *= CONE_COMPLY_MAX_MM_S / speed
            way = float(np.linalg.norm(yielded))
            if s_meas < cone_mm and speed < CONE_CREEP_MM_S and way > 0 and f_ax > 0.5 * cfg.insert_force_n:
                push = yielded * (CONE_CREEP_MM_S / way)
            yielded += push * c.period_s
            n = float(np.linalg.norm(yielded))
            if n > max_yield:
                yielded *= max_yield / n
        if wedge.follow(np.asarray(r.guarded[3:], dtype=float), c.period_s):
            tilt_deg, azimuth_deg = st.insert_axis_deg = tool_from_axis(wedge.axis)
            hist.clear()  # the stall window starts again once the turn stops
        if (len(hist) == window and hist[-1] - hist[0] < 0.05
                and f_ax > 0.5 * cfg.insert_force_n and s_meas < s_target - 0.05):
            if wedge.engaged:
                turned = (f" after turning {wedge.turned_deg:.2f} deg with the moment"
                          if wedge.turned_deg >= 0.005 else "")
                raise Abort(f"jammed during insertion at {s_meas:.3f} mm in: no progress for "
                            f"{cfg.jam_time_s:g} s while pushing with {f_ax:.1f} N{turned}", FaultKind.JAM)
            wedge.engage()
            path = start - axis * s
            hist.clear()
            c.log(f"no progress at {s_meas:.3f} mm in while pushing with {f_ax:.1f} N: the peg turns about "
                  "its cap with the moment on it")
        if probes is not None and found is None:
            try:
                lateral = probes.send((r, base))
            except StopIteration as done:
                found = done.value
        elif (probes is None and cfg.prove_while_inserting
              and s_meas >= min(PROVE_FROM_DEPTH_MM, s_target - 0.05)):
            probes = wall_probes(m, c.res.hole_direction_deg or 0.0)
            lateral = next(probes)
        if s_meas >= s_target - 0.05 and (not cfg.prove_while_inserting or found is not None):
            break
        c.check_time(t_end)
    depth = surf_ref - c.last.z_mm
    m.evidence.depth_below_surface_mm = depth
    m.evidence.depth_reference = "measured" if st.measured_surface_z_mm is not None else "given"
    turned = (f", the axis turned {wedge.turned_deg:.2f} deg with the moment" if wedge.turned_deg >= 0.005
              else "")
    c.log(f"inserted to z = {c.last.z_mm:.3f} mm, {depth:.3f} mm below the {m.evidence.depth_reference} "
          f"surface{turned}")
    if found is not None:
        found.during_insertion = True
        found.centre_xy_mm = (c.cmd.x_mm, c.cmd.y_mm)
        m.evidence.walls = found
