"""``pegtube simulate``: one search-and-insert episode in the MuJoCo cell."""

from __future__ import annotations

import argparse
import json
import math
import sys
from typing import Any

from pegtube.cli._common import (
    add_log_options,
    add_parts,
    finite,
    nonneg_int,
    open_log,
    output_path,
    parts,
    progress_printer,
    require_mujoco,
    say_logged,
    say_written,
    video_fps,
)
from pegtube.errors import PegtubeError


def register(sub: Any) -> None:
    sp = sub.add_parser("simulate", help="one simulated search-and-insert episode (MuJoCo)")
    add_parts(sp)
    sp.add_argument("--offset", type=finite, nargs=2, required=True, metavar=("CX", "CY"),
                    help="start offset of the peg from the tube axis [mm]")
    sp.add_argument("--seed", type=nonneg_int, default=0, help="seed of every random draw in the cell")
    sp.add_argument("--ideal", action="store_true",
                    help="switch off noise, filter, quantisation, repeatability, compliance, tube tilt and "
                         "flatness (friction stays)")
    sp.add_argument("--friction", type=finite, default=0.3, help="peg-tube friction coefficient, >= 0")
    sp.add_argument("--grasp-tilt", type=finite, nargs=2, metavar=("DEG", "AZ"),
                    help="the peg held crooked: tilted from the tool axis by DEG toward azimuth AZ of "
                         "the tool frame, unknown to the controller")
    sp.add_argument("--grasp-offset", type=finite, nargs=2, metavar=("X", "Y"),
                    help="the peg held off the tool point by (X, Y) mm in the tool frame, unknown to "
                         "the controller")
    sp.add_argument("--calibrate-grasp", action="store_true",
                    help="measure the grasp first: two tilted turns on the plate beside the hole "
                         "(a plate only; docs/design-notes.md#crooked-grasp)")
    sp.add_argument("--fault", default="none", metavar="CLASS",
                    help="inject a fault class (see pegtube.sim.FAULT_CLASSES and docs/safety.md)")
    sp.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", dest="settings",
                    help="a setting of the procedure (InsertionConfig, as in a cell file's [search] "
                         "table), e.g. --set rotation_stop=confident --set rotation_time_s=3; repeatable")
    sp.add_argument("--preset", choices=("paper", "fast"),
                    help="a named set of procedure settings (pegtube.control.presets); --set "
                         "overrides it (default: paper, the paper's procedure)")
    sp.add_argument("--json", action="store_true", help="print the result record as JSON")
    sp.add_argument("--plot", metavar="FILE.png", help="profile, force and phases over time")
    sp.add_argument("--video", metavar="FILE.mp4", help="render the episode offscreen")
    sp.add_argument("--video-fps", type=video_fps, default=20, metavar="N",
                    help="the video's frames per robot second (1-60; each frame costs about 65 ms "
                         "of rendering on a CPU without a GPU)")
    sp.add_argument("--save", metavar="FILE.json", help="save the full result record")
    add_log_options(sp)
    sp.set_defaults(func=cmd_simulate)


def procedure_settings(items: list[str], preset: str | None = None) -> Any:
    """InsertionConfig from ``KEY=VALUE`` items (values in TOML: 3, 0.5, true, "confident" or a
    bare word) over a ``preset``; one-line errors name the item."""
    import tomllib

    from pegtube.control import InsertionConfig

    data: dict[str, Any] = {"preset": preset} if preset else {}
    for item in items:
        key, sep, value = item.partition("=")
        key = key.strip()
        if not sep or not key:
            raise PegtubeError(f"--set {item!r}: expected KEY=VALUE, e.g. rotation_stop=confident")
        try:
            data[key] = tomllib.loads(f"v = {value.strip()}")["v"]
        except tomllib.TOMLDecodeError:
            data[key] = value.strip()  # a bare word: a string
    if "tilt_deg" in data:
        raise PegtubeError("--set tilt_deg: give the tilt with --tilt")
    return InsertionConfig.from_mapping(data, "--set") if data else None


def cmd_simulate(args: argparse.Namespace) -> int:
    from pegtube.geometry.parts import check_fit, check_tilt

    peg, tube = parts(args)
    from pegtube.geometry.parts import check_cell_parts

    check_cell_parts(peg, tube)
    check_fit(peg, tube)
    check_tilt(args.tilt)
    if not 0.0 < args.tilt:
        raise PegtubeError(f"tilt_deg={args.tilt:g}: the search needs a tilt; allowed: 0 < tilt < 45")
    if args.friction < 0:
        raise PegtubeError(f"--friction {args.friction:g}: allowed >= 0")
    plot = output_path(args.plot, (".png", ".pdf", ".svg"), "--plot")
    video = output_path(args.video, (".mp4",), "--video")
    save = output_path(args.save, (".json",), "--save")
    insertion = procedure_settings(args.settings, args.preset)
    require_mujoco()
    from pegtube.sim import CellConfig, Grasp, fault_class
    from pegtube.sim.episode import run_episode

    tilt, az = args.grasp_tilt or (0.0, 0.0)
    grasp = Grasp(tilt, az, tuple(args.grasp_offset or (0.0, 0.0)))
    cell = CellConfig(friction=args.friction, faults=fault_class(args.fault), grasp=grasp)
    if args.ideal:
        cell = cell.ideal()
    progress = progress_printer("simulating")
    with open_log(args, peg.radius_mm, lossless=True) as log:
        res = run_episode(peg, tube, tuple(args.offset), tilt_deg=args.tilt, seed=args.seed, cell=cell,
                          insertion=insertion, video=video, video_fps=args.video_fps, progress=progress,
                          recorder=log,
                          calibrate_grasp=args.calibrate_grasp)
    if sys.stderr.isatty():
        sys.stderr.write("\r" + " " * 40 + "\r")
    if save:
        res.save(save)
    if plot:
        from pegtube.report.episode import plot_episode

        plot_episode(res, peg, tube, args.tilt, str(plot))
    if args.json:
        print(json.dumps(res.to_dict(with_trace=False)))
    else:
        from pegtube.report.episode import episode_summary

        print(episode_summary(res))
        if math.hypot(*args.offset) < 1e-9:
            print("note               the start is on the axis: the true hole direction is undefined")
    say_written(args, save, plot, video)
    say_logged(args, log)
    return 0 if res.success else 1
