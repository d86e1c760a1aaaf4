"""Running one trial: a pure function of its TrialSpec (what the Dask workers execute)."""

from __future__ import annotations

import math
import time
from dataclasses import asdict, replace
from typing import Any

from pegtube.campaign.spec import TrialSpec
from pegtube.control import InsertionConfig, make_strategy
from pegtube.estimation import angle_diff_deg
from pegtube.geometry import Peg, Tube

RESULT_COLUMNS = [
    "success", "outcome", "fault_kind", "reported_success", "truly_inserted", "false_success",
    "robot_time_s", "peak_force_n", "peak_true_force_n", "path_length_mm", "searches",
    "hole_direction_deg", "true_hole_direction_deg", "direction_error_deg", "final_radial_error_mm",
    "entered_without_touching", "search_time_s", "insert_time_s", "wall_s",
    # the loop's largest gap between commands and how many exceeded 2 periods, on this PC's clock
    # (a simulated cell waits for the controller: this is the computer's time per cycle)
    "loop_max_gap_s", "loop_late_cycles",
]
SPEC_COLUMNS = ["trial", "strategy", "fault", "seed", "peg_radius_mm", "inner_radius_mm",
                "outer_radius_mm", "tube_height_mm", "tilt_deg", "offset_x_mm", "offset_y_mm", "ideal",
                "friction", "method", "force_noise_n", "repeatability_mm"]
COLUMNS = [*SPEC_COLUMNS, "offset_mm", "offset_frac", *RESULT_COLUMNS]

_SEARCH_PHASES = ("settle", "rotate", "locate", "straighten", "advance", "spiral", "touch")


def strategy_for(t: TrialSpec) -> Any:
    """The strategy object of a trial (its randomness seeded from the trial), with the campaign's
    options for it."""
    options = dict(t.extra.get("strategy_options", {}))
    if t.strategy == "depth":
        options["method"] = t.method
    elif t.strategy == "particle":
        options["seed"] = t.seed
    return make_strategy(t.strategy, **options)


def parts(t: TrialSpec) -> tuple[Peg, Tube]:
    """The trial's peg and tube."""
    peg = Peg(t.peg_radius_mm, t.extra.get("peg_chamfer_mm", 0.0), t.extra.get("peg_chamfer_angle_deg", 45.0))
    return peg, Tube(t.inner_radius_mm, t.outer_radius_mm, t.tube_height_mm,
                                      chamfer_mm=t.extra.get("chamfer_mm", 0.0),
                                      chamfer_angle_deg=t.extra.get("chamfer_angle_deg", 45.0))


def episode(t: TrialSpec, video: str | None = None, recorder: Any = None, video_fps: int = 20) -> Any:
    """Simulate the trial's episode (an :class:`~pegtube.control.EpisodeResult`), optionally filmed
    and logged (``recorder``: an :class:`~pegtube.logs.EpisodeLog`)."""
    from pegtube.sim import CellConfig, Grasp, Imperfections, fault_class
    from pegtube.sim.episode import run_episode

    g = t.extra.get("grasp", {})
    grasp = Grasp(**{**g, "offset_mm": tuple(g["offset_mm"])}) if g else Grasp()
    cell = CellConfig(friction=t.friction, imperfections=replace(
        Imperfections(), force_noise_n=t.force_noise_n, repeatability_mm=t.repeatability_mm),
        faults=fault_class(t.fault), grasp=grasp)
    if t.ideal:
        cell = cell.ideal()
    peg, tube = parts(t)
    return run_episode(peg, tube,
                       (t.offset_x_mm, t.offset_y_mm), tilt_deg=t.tilt_deg, seed=t.seed, cell=cell,
                       insertion=InsertionConfig.from_mapping({
                           **t.extra.get("search", {}), "method": t.method,
                           "start_uncertainty_mm": t.extra.get("start_uncertainty_mm"),
                           "start_sigma_mm": t.extra.get("start_sigma_mm"),
                           "max_search_time_s": t.extra.get("max_search_time_s")}, "search"),
                       strategy=strategy_for(t), video=video, video_fps=video_fps, recorder=recorder,
                       calibrate_grasp=t.extra.get("calibrate_grasp", False))


def run_trial(t: TrialSpec) -> dict[str, Any]:
    """Simulate one episode and flatten what matters into a result row."""
    t0 = time.perf_counter()
    return result_row(t, episode(t), t0)


def result_row(t: TrialSpec, res: Any, t0: float) -> dict[str, Any]:
    """The result row of a trial's episode (``t0``: perf_counter when it began, for ``wall_s``)."""
    phases = res.phase_times_s()
    row: dict[str, Any] = {k: v for k, v in asdict(t).items() if k in SPEC_COLUMNS}
    err = (abs(angle_diff_deg(res.hole_direction_deg, res.true_hole_direction_deg))
           if res.hole_direction_deg is not None and res.true_hole_direction_deg is not None else math.nan)
    row.update({
        "offset_mm": t.offset_mm,
        "offset_frac": t.offset_mm / t.peg_radius_mm,
        "success": bool(res.success),
        "outcome": res.outcome,
        "fault_kind": res.fault or "",
        "reported_success": bool(res.extra.get("reported_success", res.success)),
        "truly_inserted": bool(res.extra.get("truly_inserted", res.success)),
        "false_success": bool(res.extra.get("false_success", False)),
        "peak_true_force_n": res.extra.get("peak_true_force_n", math.nan),
        "robot_time_s": res.robot_time_s,
        "peak_force_n": res.peak_force_n,
        "path_length_mm": res.path_length_mm,
        "searches": res.searches,
        "hole_direction_deg": res.hole_direction_deg if res.hole_direction_deg is not None else math.nan,
        "true_hole_direction_deg": (res.true_hole_direction_deg if res.true_hole_direction_deg is not None
                                    else math.nan),
        "direction_error_deg": err,
        "final_radial_error_mm": res.extra.get("final_radial_error_mm", math.nan),
        "entered_without_touching": bool(res.entered_without_touching),
        "search_time_s": sum(phases.get(p, 0.0) for p in _SEARCH_PHASES),
        "insert_time_s": phases.get("insert", 0.0),
        "wall_s": time.perf_counter() - t0,
        "loop_max_gap_s": res.loop.get("max_gap_s", math.nan),
        "loop_late_cycles": int(res.loop.get("late_cycles", 0)),
    })
    return row
