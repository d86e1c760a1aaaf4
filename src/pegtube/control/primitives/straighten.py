"""Straightening: the tilted peg turned to the tube's axis, on the edge under force control."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from pegtube.control.phase import Phase
from pegtube.control.primitives.hold import hold_force
from pegtube.control.primitives.sideways import Sideways
from pegtube.control.robot import tool_axis

if TYPE_CHECKING:
    from pegtube.control.cycle import Motion
    from pegtube.control.episode import Episode

PHASE = Phase.STRAIGHTEN
#: a peg near the axis (:meth:`~pegtube.control.episode.Episode.near_axis`) straightens in no
#: less than this [s]: quicker, its rim meets the bore's edge as it drops into the mouth
#: (docs/cycle_time.md)
NEAR_AXIS_STRAIGHTEN_S = 0.6


def straighten(m: Episode, force_control: bool, to_deg: tuple[float, float] | None = None,
               near_axis: bool = False) -> Motion[None]:
    """Turn the peg from its tilt to the tube's axis (default) or ``to_deg`` = (tilt, azimuth).

    ``near_axis``: the estimate puts the peg near the axis: no quicker than
    :data:`NEAR_AXIS_STRAIGHTEN_S`. Under force control the contact force is kept, with the
    feed-forward of the cap centre's drop: resting on its rim, the centre sits
    r sin(tilt relative to the face) above it. Without (the peg is in the hole) it is a plain turn.

    Nothing moves sideways meanwhile: a slide blended into the straightening was measured and
    left out (docs/cycle_time.md, "the blended advance").
    """
    cfg, c = m.cfg, m.cycle
    c.begin(PHASE)
    tilt1, az1 = to_deg if to_deg is not None else m.state.tube_axis_deg
    p = c.cmd
    n0 = tool_axis(p.tilt_deg, p.azimuth_deg)
    n1 = tool_axis(tilt1, az1)
    ang = math.acos(max(-1.0, min(1.0, float(n0 @ n1))))
    duration = max(cfg.straighten_time_s, NEAR_AXIS_STRAIGHTEN_S) if near_axis else cfg.straighten_time_s
    steps = max(1, round(duration / c.period_s))
    r = m.peg.radius_mm
    z = p.z_mm
    adm = m.admittance(cfg.contact_force_n, 5.0)
    fz, fz_seen = c.last_fz(), None

    def rel_sin(n: np.ndarray) -> float:
        return math.sin(math.acos(max(-1.0, min(1.0, float(n @ n1)))))

    prev_n = n0
    side = Sideways()
    for k in range(steps):
        s = (k + 1) / steps
        if ang > 1e-12:  # slerp of the peg axis
            n = (math.sin((1 - s) * ang) * n0 + math.sin(s * ang) * n1) / math.sin(ang)
        else:
            n = n1
        tilt = math.degrees(math.acos(max(-1.0, min(1.0, float(n[2])))))
        az = math.degrees(math.atan2(n[1], n[0])) % 360.0 if tilt > 1e-9 else az1
        if force_control:
            z += r * (rel_sin(n) - rel_sin(prev_n))
            z += adm.dz_mm(fz, c.period_s, fz_seen)
        rd = yield side.moved(p, z_mm=z, tilt_deg=tilt, azimuth_deg=az)
        fz, fz_seen = rd.fz_guarded, rd.fz
        if force_control:  # on the edge, a stiff tool yields to its push as in the turn
            side.follow(rd, c.period_s)
        prev_n = n
    if force_control:
        yield from hold_force(m, min(0.25, cfg.settle_time_s))
