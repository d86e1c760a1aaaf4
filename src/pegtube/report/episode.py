"""One episode in words and in a figure: the summary the CLI and the demo print, and the plot."""

from __future__ import annotations

from pathlib import Path
from typing import Any


def episode_summary(res: Any) -> str:
    """A one-screen summary of an episode (an :class:`~pegtube.control.EpisodeResult`)."""
    lines = [f"outcome            {res.outcome} ({'success' if res.success else 'FAILED'})"]
    if res.fault:
        lines.append(f"fault              {res.fault}")
    if res.hole_direction_deg is not None:
        true = res.true_hole_direction_deg
        err = res.extra.get("start_error_mm") if res.extra else None
        why = ("the commanded offset" if err == 0.0 else "the commanded offset plus the robot's hidden "
               "positioning error" + (f" of {err:.3f} mm" if err is not None else ""))
        grasp = res.extra.get("grasp_offset_mm") if res.extra else None
        if grasp:
            why += f" and the grasp's offset ({grasp[0]:.3f}, {grasp[1]:.3f}) mm"
        lines.append(f"hole direction     {res.hole_direction_deg:7.2f} deg estimated"
                     + (f", {true:7.2f} deg true (where the peg really started: {why})"
                        if true is not None else ""))
    g = res.extra.get("grasp_estimate") if res.extra else None
    if g:
        lines.append(f"grasp measured     cap ({g['offset_mm'][0]:.3f}, {g['offset_mm'][1]:.3f}) mm from the "
                     f"tool point, axis {g['tilt_deg']:.2f} deg off toward {g['tilt_azimuth_deg']:.0f} deg "
                     f"(calibration {res.extra.get('grasp_calibration_s', 0.0):.1f} s)")
    if res.estimated_offset_mm is not None:
        eo = res.estimated_offset_mm
        lines.append(f"estimated offset   ({eo[0]:.3f}, {eo[1]:.3f}) mm"
                     + (f", true ({res.true_offset_mm[0]:.3f}, {res.true_offset_mm[1]:.3f}) mm"
                        if res.true_offset_mm is not None else ""))
    lines.append(f"searches           {res.searches}"
                 + ("  (entered without touching)" if res.entered_without_touching else ""))
    peak_true = res.extra.get("peak_true_force_n") if res.extra else None
    lines.append(f"robot time         {res.robot_time_s:.2f} s   path {res.path_length_mm:.1f} mm   "
                 f"peak force {res.peak_force_n:.1f} N"
                 + (f" (true {peak_true:.1f} N)" if peak_true is not None else ""))
    ev = res.evidence
    if ev.walls is not None and ev.walls.ok:
        depth = ev.depth_below_surface_mm or 0.0
        lines.append(f"evidence           walls {ev.walls.span_mm:.3f} mm apart across the bore (the "
                     f"diametral clearance is {ev.walls.expected_span_mm:.3f} mm, radial "
                     f"{ev.walls.expected_span_mm / 2:.3f}), {depth:.2f} mm below the surface")
    lines.append("phases             " + ", ".join(f"{k} {v:.2f}s" for k, v in res.phase_times_s().items()))
    if getattr(res, "loop", None):
        from pegtube.control.realtime import LoopStats

        lines.append("control loop       " + LoopStats(**res.loop).describe())
    return "\n".join(lines)


def plot_episode(res: Any, peg: Any, tube: Any, tilt_deg: float, path: str) -> None:
    """Write the episode figure (profile vs geometry, force and height over time, the path)."""
    from pegtube.geometry import depth_profile
    from pegtube.report.plots import episode_figure, save

    exact = paper = None
    if res.true_offset_mm is not None:
        exact = depth_profile(peg, tube, tilt_deg, res.true_offset_mm, step_deg=0.25)
        paper = depth_profile(peg, tube, tilt_deg, res.true_offset_mm, step_deg=0.25, model="paper")
    title = (f"r={peg.radius_mm:g} mm, {tube.describe()}, "
             f"tilt {tilt_deg:g}°: {res.outcome[:60]} in {res.robot_time_s:.1f} s robot time")
    save(episode_figure(res, exact, paper, (tube.inner_radius_mm, tube.outer_radius_mm), title), path)


def read_result(path: str | Path) -> tuple[Any, Any, Any, float]:
    """A saved episode result (``--save``, ``EpisodeResult.save``): the result, the peg, the tube
    and the search tilt [deg].

    Raises:
        PegtubeError: a file that is not a saved result, or one saved before results named their
            parts.
    """
    import json

    from pegtube.control.outcome import EpisodeResult
    from pegtube.errors import PegtubeError
    from pegtube.geometry import Peg, Tube

    try:
        d = json.loads(Path(path).read_text())
        parts = d["extra"]["parts"]
        res = EpisodeResult.from_dict(d)
        return res, Peg(**parts["peg"]), Tube(**parts["tube"]), float(parts["tilt_deg"])
    except (OSError, ValueError, TypeError) as exc:
        raise PegtubeError(f"{path}: not a saved episode result ({type(exc).__name__}: {exc})") from None
    except KeyError as exc:
        raise PegtubeError(f"{path}: no {exc} in this result (saved before pegtube recorded the parts "
                           "with it)") from None
