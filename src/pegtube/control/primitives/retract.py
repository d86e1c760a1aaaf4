"""Backing away: out along the tube's axis to above the approach height, after any fault."""

from __future__ import annotations

from collections.abc import Generator
from typing import TYPE_CHECKING

import numpy as np

from pegtube.control.phase import Phase
from pegtube.control.robot import ToolPose, tool_axis

if TYPE_CHECKING:
    from pegtube.control.episode import Episode

PHASE = Phase.RETRACT


def retract(m: Episode) -> None:
    """Back out along the tube's axis to above the approach height (best effort, never raises).

    Position control with the command limits and basic checks only
    (:meth:`pegtube.control.cycle.Cycle.run_basic`): after a force-limit stop the force is high at
    the start of the retract, and moving away is what lowers it. Inside the bore it backs out
    slowly (``wall_speed_mm_s``) and stops, holding, if pulling takes more than the jam force: a
    wedged peg pulled at the free-move speed broke loose with 50 N at the sensor
    (docs/safety.md); a peg that will not come out is left for the operator.
    """
    c = m.cycle
    c.begin(PHASE)
    try:
        c.run_basic(_back_out(m))
    except Exception as exc:  # a failed retract is logged, never raised over the first fault
        c.log(f"retract stopped: {exc}")
    finally:
        c.end_phase()


def _back_out(m: Episode) -> Generator[ToolPose, ToolPose, None]:
    cfg, c, st = m.cfg, m.cycle, m.state
    p = c.cmd
    surf = st.surface_z_mm if st.surface_z_mm is not None else p.z_mm
    top = max(p.z_mm, surf + cfg.approach_height_mm + 5.0)
    # in the hole, back out along its axis; above the face, straight up
    in_bore = p.z_mm < surf - 0.3  # the cap clearly below the face (not pressed onto it)
    axis = tool_axis(*(st.insert_axis_deg or st.tube_axis_deg)) if in_bore else np.array([0.0, 0.0, 1.0])
    dist = (top - p.z_mm) / axis[2]
    slow = min(dist, (surf + 0.5 - p.z_mm) / axis[2]) if in_bore else 0.0
    start = np.array([p.x_mm, p.y_mm, p.z_mm])
    done = 0.0
    while done < dist - 1e-12:
        speed = cfg.wall_speed_mm_s if done < slow else cfg.move_speed_mm_s
        done = min(dist, done + speed * c.period_s)
        x, y, z = start + axis * done
        pose = yield p.moved(x_mm=float(x), y_mm=float(y), z_mm=float(z))
        if done < slow:
            f = c.robot.read_wrench(filtered=True).as_array() - c.bias(pose)
            pull = float(np.linalg.norm(f[:3]))
            if pull > cfg.safety.jam_force_n:  # nan (a dead sensor) goes on, slowly
                c.send(pose)  # hold where it is
                c.log(f"retract stopped {done:.2f} mm out: pulling takes {pull:.1f} N "
                      f"(> {cfg.safety.jam_force_n:g} N), the peg is held in the bore")
                c.res.extra["retract_held"] = True
                return
