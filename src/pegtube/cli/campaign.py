"""``pegtube campaign``, ``report`` and ``replay``: Monte-Carlo campaigns and their results."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from pegtube.cli._common import (
    add_log_options,
    finite,
    nonneg_int,
    open_log,
    output_path,
    require_mujoco,
    say_logged,
    say_written,
    video_fps,
)
from pegtube.errors import PegtubeError


def register(sub: Any) -> None:
    cp = sub.add_parser("campaign", help="Monte-Carlo campaign of simulated episodes on Dask")
    cp.add_argument("config", nargs="?", metavar="CONFIG.toml", help="campaign spec ([campaign] table)")
    cp.add_argument("--out", required=True, metavar="RESULTS.csv", help="results file (appended)")
    cp.add_argument("--trials", type=nonneg_int, help="trials per strategy (default 50)")
    cp.add_argument("--seed", type=nonneg_int, help="campaign seed; trial i draws from [seed, i] (default 0)")
    cp.add_argument("--strategies", nargs="+", metavar="NAME",
                    help="any of depth spiral force particle adaptive (default: the first four)")
    cp.add_argument("--faults", nargs="+", metavar="CLASS",
                    help="fault classes to inject (default: none); see docs/safety.md")
    cp.add_argument("--peg-radius", type=finite, nargs="+", metavar="MM",
                    help="value or LOW HIGH (default 9.0)")
    cp.add_argument("--clearance", type=finite, nargs="+", metavar="MM",
                    help="radial clearance R1 - r: value or LOW HIGH (default 0.10)")
    cp.add_argument("--wall", type=finite, metavar="MM", help="tube wall R2 - R1 (default 3.0)")
    cp.add_argument("--inner-radius", type=finite, metavar="MM",
                    help="tube inner radius R1, with one --peg-radius (instead of --clearance)")
    cp.add_argument("--outer-radius", type=finite, metavar="MM",
                    help="tube outer radius R2, with --inner-radius (instead of --wall)")
    cp.add_argument("--plate", action="store_true",
                    help="holes in a plate (no outer rim) instead of tubes (no --wall/--outer-radius)")
    cp.add_argument("--chamfer", type=finite, metavar="MM",
                    help="radial width of a chamfer on the inner edge (default 0: a sharp edge)")
    cp.add_argument("--chamfer-angle", type=finite, metavar="DEG",
                    help="the chamfer's angle from the face, 0 < angle <= 45 (default 45)")
    cp.add_argument("--peg-chamfer", type=finite, metavar="MM",
                    help="radial width of a chamfer on the peg's bottom edge (default 0: a sharp edge)")
    cp.add_argument("--peg-chamfer-angle", type=finite, metavar="DEG",
                    help="the peg chamfer's angle from the cap face, 0 < angle <= 60 (default 45)")
    cp.add_argument("--tilt", type=finite, nargs="+", metavar="DEG", help="value or LOW HIGH (default 7.5)")
    cp.add_argument("--offset-frac", type=finite, nargs="+", metavar="F",
                    help="start offset / peg radius: value or LOW HIGH (default 0 1.2)")
    cp.add_argument("--offset-sigma", type=finite, metavar="MM",
                    help="Gaussian start errors instead: 1 sigma per axis [mm] (default: off)")
    cp.add_argument("--friction", type=finite, help="peg-tube friction coefficient (default 0.3)")
    cp.add_argument("--grasp-tilt", type=finite, metavar="DEG",
                    help="a crooked grasp: each trial's peg tilted from the tool axis by up to this, "
                         "any azimuth, unknown to the controller (default 0)")
    cp.add_argument("--calibrate-grasp", action="store_true",
                    help="measure each trial's grasp on the plate beside the hole first (plates only)")
    cp.add_argument("--grasp-offset", type=finite, metavar="MM",
                    help="a crooked grasp: each trial's peg off the tool point by up to this, any "
                         "direction, unknown to the controller (default 0)")
    cp.add_argument("--force-noise", type=finite, nargs="+", metavar="N",
                    help="F/T noise, 1 sigma [N]: value or LOW HIGH (default 0.05)")
    cp.add_argument("--repeatability", type=finite, nargs="+", metavar="MM",
                    help="robot repeatability [mm]: value or LOW HIGH (default 0.1)")
    cp.add_argument("--method", choices=("auto", "argmin", "cusp", "fit", "particle"),
                    help="localization method of the depth strategy (default auto)")
    cp.add_argument("--ideal", action="store_true", help="imperfections off (friction stays)")
    cp.add_argument("--max-search-time", type=finite, metavar="S",
                    help="search budget per episode, robot time before the insertion; 0: none "
                         "(default 120)")
    cp.add_argument("--scheduler", metavar="tcp://HOST:PORT", help="a Dask scheduler (default: local)")
    cp.add_argument("--workers", type=nonneg_int,
                    help="local worker processes (default: all cores); 0: the trials one after another "
                         "in this process, without Dask")
    cp.add_argument("--dashboard", metavar="HOST:PORT",
                    help="serve Dask's dashboard here (e.g. 127.0.0.1:8787); default: none")
    cp.add_argument("--resume", action="store_true", help="continue an interrupted campaign")
    cp.add_argument("--no-progress", action="store_true", help="no progress bar")
    cp.add_argument("--log-dir", metavar="DIR",
                    help="after the campaign, replay the trials --log-trials names with an MCAP log each, "
                         "DIR/<strategy>_<fault>_<trial>.mcap (docs/logs.md)")
    cp.add_argument("--log-trials", choices=("failures", "all"), default="failures",
                    help="which trials --log-dir logs")
    cp.set_defaults(func=cmd_campaign)

    rp = sub.add_parser("replay", help="run one stored campaign trial again, alone")
    rp.add_argument("results", metavar="RESULTS.csv", help="the campaign's results file")
    rp.add_argument("--trial", type=nonneg_int, required=True, help="trial number")
    rp.add_argument("--strategy", required=True, help="strategy name of the row")
    rp.add_argument("--fault", default="none", help="fault class of the row")
    rp.add_argument("--json", action="store_true", help="print both rows as JSON")
    rp.add_argument("--plot", metavar="FILE.png", help="the episode's figure (profile, force, path)")
    rp.add_argument("--video", metavar="FILE.mp4", help="film the episode (offscreen rendering)")
    rp.add_argument("--video-fps", type=video_fps, default=20, metavar="N",
                    help="the video's frames per robot second (1-60)")
    rp.add_argument("--save", metavar="FILE.json", help="the whole episode result (trace, events)")
    add_log_options(rp)
    rp.set_defaults(func=cmd_replay)

    rep = sub.add_parser("report", help="tables and figures of a campaign, or the figure of one episode")
    rep.add_argument("results", metavar="RESULTS.csv|EPISODE.mcap|EPISODE.json",
                     help="the campaign's results file, an episode log (--log) or a saved result (--save)")
    rep.add_argument("--plot", metavar="FILE.png", help="one episode's figure (profile, force, path)")
    rep.add_argument("--html", metavar="report.html", help="self-contained HTML report")
    rep.add_argument("--out", metavar="DIR", help="write the figures (PNG) and report.md here")
    rep.set_defaults(func=cmd_report)


def cmd_campaign(args: argparse.Namespace) -> int:
    from dataclasses import asdict

    require_mujoco()
    from pegtube.campaign import CampaignSpec, run_campaign

    base: dict[str, Any] = {}
    if args.config:
        base = asdict(CampaignSpec.from_toml(args.config))
    over = {"trials": args.trials, "seed": args.seed, "strategies": args.strategies, "faults": args.faults,
            "peg_radius_mm": args.peg_radius, "clearance_mm": args.clearance, "wall_mm": args.wall,
            "tilt_deg": args.tilt, "offset_frac": args.offset_frac, "offset_sigma_mm": args.offset_sigma,
            "chamfer_mm": args.chamfer, "chamfer_angle_deg": args.chamfer_angle,
            "peg_chamfer_mm": args.peg_chamfer, "peg_chamfer_angle_deg": args.peg_chamfer_angle,
            "friction": args.friction, "grasp_tilt_deg": args.grasp_tilt,
            "grasp_offset_mm": args.grasp_offset, "calibrate_grasp": args.calibrate_grasp or None,
            "method": args.method, "force_noise_n": args.force_noise, "repeatability_mm": args.repeatability,
            "max_search_time_s": args.max_search_time}
    base.update({k: v for k, v in over.items() if v is not None})
    _radii(args, base)
    if args.plate:
        if args.wall is not None or args.outer_radius is not None:
            raise PegtubeError("--plate has no outer rim: remove --wall/--outer-radius")
        base["plate"] = True
    if args.ideal:
        base["ideal"] = True
    spec = CampaignSpec.from_mapping(base)
    log_dir = _log_dir(args.log_dir)
    n = run_campaign(spec, args.out, scheduler=args.scheduler, workers=args.workers, resume=args.resume,
                     progress=not args.no_progress, dashboard=args.dashboard)
    print(f"{n} trials run; results in {args.out}")
    if log_dir is not None:
        from pegtube.campaign.runner import log_trials

        logged = log_trials(args.out, log_dir, args.log_trials, progress=print)
        same = sum(ok for _, ok in logged)
        print(f"{len(logged)} trials logged in {log_dir} ({same} replayed the same as their rows)")
    return 0


def _report_episode(args: argparse.Namespace) -> int:
    """``report EPISODE.mcap|EPISODE.json --plot FILE.png``: the episode figure from its log or its
    saved result (``--save``)."""
    plot = output_path(args.plot, (".png", ".pdf", ".svg"), "--plot")
    if plot is None:
        raise PegtubeError(f"{args.results}: an episode's report is its figure: give --plot FILE.png")
    if not Path(args.results).is_file():
        raise PegtubeError(f"{args.results!r}: no such file")
    from pegtube.report.episode import plot_episode

    if str(args.results).endswith(".mcap"):
        from pegtube.logs import logging_available

        if not logging_available():
            raise PegtubeError("reading an episode log needs the MCAP libraries: pip install 'pegtube[logs]'")
        from pegtube.logs.read import read_episode

        res, peg, tube, tilt = read_episode(args.results)
    else:
        from pegtube.report.episode import read_result

        res, peg, tube, tilt = read_result(args.results)
    plot_episode(res, peg, tube, tilt, str(plot))
    print(f"{args.results}: {res.outcome} after {res.robot_time_s:.2f} s robot time, "
          f"{len(res.trace.get('time_s', []))} cycles")
    say_written(args, plot)
    return 0


def _log_dir(path: str | None) -> Path | None:
    """``--log-dir``: a folder for the logs (made if its parent exists), checked before the campaign."""
    if path is None:
        return None
    from pegtube.logs import logging_available

    d = Path(path)
    if not d.parent.is_dir():
        raise PegtubeError(f"--log-dir {path!r}: the folder {str(d.parent)!r} does not exist")
    if d.exists() and not d.is_dir():
        raise PegtubeError(f"--log-dir {path!r} is a file; give a folder")
    if not logging_available():
        raise PegtubeError("--log-dir needs the MCAP libraries: pip install 'pegtube[logs]'")
    d.mkdir(exist_ok=True)
    return d


def _radii(args: argparse.Namespace, base: dict[str, Any]) -> None:
    """--inner-radius / --outer-radius (as every other command takes them) into clearance and wall."""
    if args.inner_radius is None and args.outer_radius is None:
        return
    if args.clearance is not None or args.wall is not None:
        raise PegtubeError("give --inner-radius/--outer-radius or --clearance/--wall, not both")
    if args.inner_radius is None:
        raise PegtubeError("--outer-radius needs --inner-radius as well")
    r = base.get("peg_radius_mm", 9.0)
    if isinstance(r, list | tuple):
        if len(r) != 1 and r[0] != r[-1]:
            raise PegtubeError(f"--inner-radius needs one --peg-radius, not a range {list(r)}")
        r = r[0]
    if not args.inner_radius > r:
        raise PegtubeError(f"--inner-radius {args.inner_radius:g} must be larger than the peg radius {r:g}")
    base["clearance_mm"] = args.inner_radius - r
    if args.outer_radius is not None:
        if not args.outer_radius > args.inner_radius:
            raise PegtubeError(f"--outer-radius {args.outer_radius:g} must be larger than --inner-radius "
                               f"{args.inner_radius:g}")
        base["wall_mm"] = args.outer_radius - args.inner_radius


def cmd_replay(args: argparse.Namespace) -> int:
    from pegtube._machine import environment
    from pegtube.campaign.compare import compare_rows, identical, version_differences
    from pegtube.campaign.runner import find_trial, replay_episode
    from pegtube.campaign.store import read_environments

    plot = output_path(args.plot, (".png",), "--plot")
    video = output_path(args.video, (".mp4",), "--video")
    save = output_path(args.save, (".json",), "--save")
    if video is not None:
        require_mujoco()
    t = find_trial(args.results, args.trial, args.strategy, args.fault)
    with open_log(args, t.peg_radius_mm, lossless=True) as log:
        new, old, res, t = replay_episode(args.results, args.trial, args.strategy, args.fault,
                                          video=str(video) if video else None, recorder=log,
                                          video_fps=args.video_fps)
    if plot is not None:
        from pegtube.campaign.trial import parts
        from pegtube.report.episode import plot_episode

        plot_episode(res, *parts(t), t.tilt_deg, str(plot))
    if save is not None:
        res.save(save)
    keys = ("success", "outcome", "robot_time_s", "peak_force_n", "hole_direction_deg",
            "true_hole_direction_deg", "searches")
    diffs = compare_rows(new, old) if old is not None else []
    same_bits = old is not None and identical(new, old)
    versions = version_differences(read_environments(args.results), environment())
    if args.json:
        print(json.dumps({"replayed": new, "stored": old, "differences": [d.describe() for d in diffs],
                          "versions": versions}, default=str))
    else:
        def fmt(v: Any) -> str:
            return f"{v:.6g}" if isinstance(v, float) else str(v)

        for k in keys:
            print(f"{k:24s} replayed {fmt(new[k]):28s} stored {fmt(old[k]) if old else '-'}")
        if old is None:
            print("the results file has no row of this trial: nothing to compare")
        elif not diffs:
            print("identical to the stored row" if same_bits else
                  "the same as the stored row within the tolerances (a microsecond, a millinewton, "
                  "a nanometre; pegtube.campaign.compare)")
        else:
            print(f"{len(diffs)} field(s) differ from the stored row:")
            for d in diffs:
                print(f"  {d.describe()}")
        if old is not None and not same_bits:
            for line in versions:
                print(f"  versions: {line}")
    say_written(args, plot, video, save)
    say_logged(args, log)
    if diffs:
        sys.stderr.write("pegtube: replay differs from the stored result\n")
        return 1
    return 0


def cmd_report(args: argparse.Namespace) -> int:
    if str(args.results).endswith((".mcap", ".json")):
        return _report_episode(args)
    if args.plot:
        raise PegtubeError("--plot draws one episode (EPISODE.mcap or EPISODE.json); a campaign's "
                           "figures: --out DIR")
    from pegtube.campaign import ResultStore
    from pegtube.campaign.runner import load_spec
    from pegtube.report.campaign_report import write_report

    store = ResultStore(args.results)
    rows = store.rows()
    if not rows:
        raise PegtubeError(f"{args.results} has no finished trials yet")
    try:
        spec = load_spec(args.results)
    except PegtubeError as exc:
        spec = None
        sys.stderr.write(f"pegtube: warning: {exc}; the report has no parameters table\n")
    if store.problems:
        sys.stderr.write(f"pegtube: warning: {len(store.problems)} line(s) of {args.results} not used "
                         f"({store.problems[0]}{'; ...' if len(store.problems) > 1 else ''})\n")
    from pegtube.campaign.store import read_environments

    md = write_report(rows, args.out, args.html, spec=spec, problems=store.problems,
                      source=str(args.results), environments=read_environments(args.results))
    print(md)
    return 0
