"""``pegtube insert`` and ``pegtube check``: a real robot (KUKA RSI, UR RTDE, ROS 2), or a dry run of
its link; ``pegtube robot-files``: the robot side of a link.

The link, part and procedure flags are a view of the cell file: each sets one key of it
(:data:`LINK_FLAGS`, :data:`PARTS_FLAGS`, :data:`SEARCH_FLAGS`, :data:`FT_FLAGS`), an absent flag
leaves the key out, so its default is the cell file's (its config dataclass's), and the tables
they build are validated as a file's are. ``--print-config`` prints them as TOML.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

from pegtube.cli._common import (
    add_log_options,
    add_parts,
    finite,
    nonneg_int,
    open_log,
    output_path,
    port,
    positive,
    say_logged,
    say_written,
)
from pegtube.errors import PegtubeError

KINDS = ("kuka-rsi", "ur-rtde", "ros2")  # pegtube.robots.cellfile.ROBOT_KINDS, not imported to start fast
#: link flag (its dest) -> the ``[robot]`` key it sets, for each kind that has it
LINK_FLAGS: dict[str, dict[str, str]] = {
    "host": {"kuka-rsi": "bind_host", "ur-rtde": "host"},
    "port": {"kuka-rsi": "bind_port", "ur-rtde": "port"},
    "controller_host": {"kuka-rsi": "controller_host"},
    "mode": {"kuka-rsi": "mode"},
    "sentype": {"kuka-rsi": "sentype"},
    "frequency": {"ur-rtde": "frequency_hz", "ros2": "rate_hz"},
    "vertical": {"kuka-rsi": "vertical_abc_deg", "ur-rtde": "vertical_rotvec", "ros2": "vertical_quat_xyzw"},
    "timeout": {"kuka-rsi": "timeout_s", "ur-rtde": "timeout_s", "ros2": "timeout_s"},
}
#: part flag -> its ``[parts]`` key
PARTS_FLAGS = {"peg_radius": "peg_radius_mm", "peg_chamfer": "peg_chamfer_mm",
               "peg_chamfer_angle": "peg_chamfer_angle_deg", "inner_radius": "inner_radius_mm",
               "outer_radius": "outer_radius_mm", "plate": "plate", "tube_height": "tube_height_mm",
               "chamfer": "chamfer_mm", "chamfer_angle": "chamfer_angle_deg"}
#: procedure flag -> its ``[search]`` key
SEARCH_FLAGS = {"tilt": "tilt_deg", "surface_z": "surface_z_mm", "touch_off": "touch_off",
                "strategy": "strategy", "method": "method"}
#: sensor flag -> its ``[ft]`` key (``--ft`` is the table's ``kind``; ``--ft robot``: no table)
FT_FLAGS = {"ft_host": "host", "ft_port": "port", "ft_rate": "rate_hz",
            "ft_counts_per_force": "counts_per_force", "ft_counts_per_torque": "counts_per_torque"}


def _flag(dest: str) -> str:
    return "--" + dest.replace("_", "-")


def _show(v: Any) -> str:
    if isinstance(v, tuple):
        return " ".join(_show(x) for x in v)
    return f"{v:g}" if isinstance(v, float) else str(v)


def _default_texts() -> dict[str, Callable[[], str]]:
    """The help's "(default: ...)" of every cell flag: the cell file's own, looked up when shown."""
    def link(dest: str) -> Callable[[], str]:
        def text() -> str:
            from pegtube.config_schema import default_of
            from pegtube.robots.cellfile import LINK_CONFIGS

            keys = LINK_FLAGS[dest].items()
            shown = {kind: _show(default_of(LINK_CONFIGS[kind], key)) for kind, key in keys}
            if len(shown) == len(KINDS) and len(set(shown.values())) == 1:
                return next(iter(shown.values()))  # every link's
            return ", ".join(f"{kind} {v}" for kind, v in shown.items())
        return text

    def of(table: str, key: str) -> Callable[[], str]:
        def text() -> str:
            from pegtube.config_schema import default_of
            from pegtube.control.config import InsertionConfig
            from pegtube.robots.cellfile import PartsTable, SearchKeys
            from pegtube.sensors.netft import FtSensorConfig

            cls = {"parts": PartsTable, "search": SearchKeys, "insertion": InsertionConfig,
                   "ft": FtSensorConfig}[table]
            return _show(default_of(cls, key))
        return text

    out = {dest: link(dest) for dest in LINK_FLAGS if dest not in ("host", "controller_host")}
    out.update({d: of("parts", k) for d, k in PARTS_FLAGS.items()
                if d in ("tube_height", "chamfer", "chamfer_angle", "peg_chamfer", "peg_chamfer_angle")})
    out.update({"strategy": of("search", "strategy"), "method": of("insertion", "method")})
    out.update({d: of("ft", k) for d, k in FT_FLAGS.items() if not d.startswith("ft_counts")})

    def offset() -> str:
        from pegtube.sim.dryrun import DRY_RUN_OFFSET_MM

        return _show(DRY_RUN_OFFSET_MM)

    out["dry_run_offset"] = offset
    return out


def _link_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--config", metavar="CELL.toml",
                   help="the cell file (robot link, parts, procedure, limits); replaces the flags below")
    p.add_argument("--print-config", action="store_true",
                   help="print the cell file the flags amount to (TOML) and exit: save it, then use --config")
    add_parts(p, required=False, defaults=False)
    g = p.add_argument_group("robot link and surface (each flag sets one key of the cell file)")
    g.add_argument("--robot", choices=KINDS, help="the controller's interface: [robot] kind")
    g.add_argument("--host", help="RSI: this PC's address on the robot network (where RSI sends); "
                                  "RTDE: the controller's address; needed except with --dry-run")
    g.add_argument("--port", type=port, help="RSI: the ETHERNET object's PORT; RTDE: the controller's port")
    g.add_argument("--controller-host", help="RSI: accept packets only from this address "
                                             "(default: the first sender)")
    g.add_argument("--mode", choices=("absolute", "relative"),
                   help="RSI correction mode: must match RSI_ON(#ABSOLUTE/#RELATIVE) in the KRL")
    g.add_argument("--sentype", help="RSI: the SENTYPE of the ethernet config")
    g.add_argument("--frequency", type=positive,
                   help="RTDE output rate [Hz] (at most 125 on CB3, 500 on e-Series); ROS 2: the "
                        "target's rate")
    g.add_argument("--vertical", type=finite, nargs="+", metavar="V",
                   help="TCP orientation with the peg vertical: KUKA A B C [deg], UR rotation vector [rad] "
                        "or ROS 2 quaternion x y z w (a tool pointing down)")
    g.add_argument("--timeout", type=positive, help="longest wait for a packet in a cycle [s]")
    g.add_argument("--surface-z", type=finite, metavar="MM",
                   help="height of the tube's top face in the robot base frame")
    g.add_argument("--touch-off", action="store_true",
                   help="find the surface by a guarded touch-off below the start instead")
    f = p.add_argument_group("external F/T sensor (instead of the robot's own force reading)")
    f.add_argument("--ft", choices=("robot", "ati", "netft", "onrobot"), default="robot",
                   help="where the force comes from: the robot link, an ATI Net F/T (ati or netft), an "
                        "OnRobot/OptoForce box ([ft] kind)")
    f.add_argument("--ft-host", help="the sensor box's address")
    f.add_argument("--ft-port", type=port, help="the box's RDT port")
    f.add_argument("--ft-rate", type=positive, help="the box's sample rate [Hz]")
    f.add_argument("--ft-counts-per-force", type=positive,
                   help="counts per N (ATI: read from the box's netftapi2.xml if not given)")
    f.add_argument("--ft-counts-per-torque", type=positive, help="counts per N m (as above)")
    p.add_argument("--rt-priority", type=nonneg_int, default=50, metavar="N",
                   help="run the control loop at SCHED_FIFO priority N, as ros2_control does (0: normal "
                        "priority; refused without the privilege, with a note)")
    d = p.add_argument_group("dry run")
    d.add_argument("--dry-run", action="store_true",
                   help="talk the real protocol on 127.0.0.1 to pegtube's controller peer driving the "
                        "simulated cell, instead of a robot")
    d.add_argument("--dry-run-offset", type=finite, nargs=2, metavar=("CX", "CY"),
                   help="start offset of the simulated peg from the tube axis [mm]")
    d.add_argument("--seed", type=nonneg_int, default=0, help="seed of the simulated cell")


def _attach_default_texts(p: argparse.ArgumentParser) -> None:
    texts = _default_texts()
    for action in p._actions:
        if action.dest in texts:
            action.default_text = texts[action.dest]  # type: ignore[attr-defined]


def register(sub: Any) -> None:
    ip = sub.add_parser("insert", help="search and insert on a real robot (KUKA RSI, UR RTDE or ROS 2)")
    _link_args(ip)
    ip.add_argument("--strategy", choices=("depth", "spiral", "force", "particle", "adaptive"),
                    help="search strategy ([search] strategy)")
    ip.add_argument("--method", choices=("auto", "argmin", "cusp", "fit", "particle"),
                    help="localization method of the depth strategy ([search] method)")
    ip.add_argument("--json", action="store_true", help="print the result record as JSON")
    ip.add_argument("--plot", metavar="FILE.png", help="profile, force and phases over time")
    ip.add_argument("--save", metavar="FILE.json", help="save the full result record")
    add_log_options(ip)
    ip.set_defaults(func=cmd_insert)
    _attach_default_texts(ip)

    ck = sub.add_parser("check", help="preflight: connect, hold still, report the link and the sensor; "
                                      "exits 1 if anything is off")
    _link_args(ck)
    ck.add_argument("--seconds", type=positive, default=2.0, help="how long to hold and watch [s]")
    ck.add_argument("--jog", action="store_true",
                    help="also move 1 mm up and tilt 1 deg about two axes, slowly, and check that the "
                         "robot follows (verifies the correction mode and the orientation rule)")
    ck.add_argument("--json", action="store_true", help="print the report as JSON")
    ck.set_defaults(func=cmd_check)
    _attach_default_texts(ck)

    rf = sub.add_parser("robot-files", help="write the robot-side files of a link (KRL and RSI ethernet "
                                            "config, or the URScript), from a cell file or flags")
    rf.add_argument("--config", metavar="CELL.toml", help="the cell file whose link the files are for")
    rf.add_argument("--robot", choices=("kuka-rsi", "ur-rtde"), help="the link (instead of --config)")
    rf.add_argument("--out", required=True, metavar="DIR", help="output folder")
    rf.add_argument("--pc-ip", help="RSI: this PC's address on the robot network ([robot] bind_host)")
    rf.add_argument("--port", type=port, help="RSI: the port pegtube listens on ([robot] bind_port)")
    rf.add_argument("--mode", choices=("absolute", "relative"), help="RSI correction mode ([robot] mode)")
    rf.add_argument("--sentype", help="RSI: the SENTYPE ([robot] sentype)")
    rf.add_argument("--period", type=positive,
                    help="RSI: the sensor cycle [s]: 0.012 (#IPO) or 0.004 (#IPO_FAST) ([robot] period_s)")
    rf.add_argument("--frequency", type=positive,
                    help="UR: the RTDE rate pegtube runs at [Hz]; servoj's time is its period "
                         "([robot] frequency_hz)")
    rf.add_argument("--start-timeout", type=positive,
                    help="UR: how long the script waits for pegtube's first set-point [s]")
    rf.add_argument("--watchdog", type=positive,
                    help="UR: the script stops the arm after this long without a new set-point [s]")
    rf.set_defaults(func=cmd_robot_files)
    texts = {"port": ("kuka-rsi", "bind_port"), "mode": ("kuka-rsi", "mode"),
             "sentype": ("kuka-rsi", "sentype"), "period": ("kuka-rsi", "period_s"),
             "frequency": ("ur-rtde", "frequency_hz")}
    for action in rf._actions:
        if action.dest in texts:
            action.default_text = _robot_default(*texts[action.dest])
        elif action.dest in ("start_timeout", "watchdog"):
            action.default_text = _script_default(action.dest + "_s")

    rs = sub.add_parser(
        "ros2-serve",
        help="offer search-and-insert as the ROS 2 action pegtube_interfaces/action/Insert (docs/robots.md)",
    )
    rs.add_argument(
        "--params-file",
        metavar="PARAMS.yaml",
        help="ROS 2 parameters of the node 'pegtube': topics, frames, rate, limits",
    )
    rs.add_argument(
        "-p",
        "--param",
        action="append",
        default=[],
        metavar="NAME:=VALUE",
        help="one parameter (repeatable), as ros2 run's -p",
    )
    rs.add_argument("--max-seconds", type=positive, help="exit after this long (default: run until Ctrl-C)")
    rs.set_defaults(func=cmd_ros2_serve)


def _robot_default(kind: str, key: str) -> Callable[[], str]:
    def text() -> str:
        from pegtube.config_schema import default_of
        from pegtube.robots.cellfile import LINK_CONFIGS

        return _show(default_of(LINK_CONFIGS[kind], key))
    return text


def _script_default(name: str) -> Callable[[], str]:
    def text() -> str:
        import inspect

        from pegtube.robots.ur_rtde import urscript

        return _show(inspect.signature(urscript).parameters[name].default)
    return text


def cell_tables(args: argparse.Namespace) -> dict[str, Any]:
    """The tables of the cell file the flags amount to (or of ``--config``'s file), unvalidated.

    Every flag given sets its key; an absent one leaves it out (the cell file's default).

    Raises:
        PegtubeError: a flag missing, two that exclude each other, or a flag that is not a
            setting of the chosen ``--robot``.
    """
    from pegtube.robots.cellfile import read_toml

    cell_flags = [*LINK_FLAGS, *PARTS_FLAGS, *SEARCH_FLAGS, *FT_FLAGS, "robot"]
    # a flag is given when it is not None (nor False for a switch): 0 is a value
    given = {d: v for d in cell_flags if (v := getattr(args, d, None)) is not None and v is not False}
    if args.config:
        if given or args.ft != "robot":
            flag = _flag(next(iter(given))) if given else "--ft"
            raise PegtubeError(f"--config replaces the link, part and procedure flags; remove {flag} (or set "
                               "its key in the file)")
        return read_toml(args.config)
    needed = ("robot", "peg_radius", "inner_radius", "tilt")
    missing = [_flag(f) for f in needed if f not in given]
    if "outer_radius" not in given and "plate" not in given:
        missing.append("--outer-radius (or --plate)")
    if missing:
        raise PegtubeError(f"give --config CELL.toml, or the flags {', '.join(missing)}")
    if "surface_z" not in given and "touch_off" not in given:
        raise PegtubeError("give --surface-z MM (the tube top's height in the robot base frame) or "
                           "--touch-off; pegtube never assumes a surface height")
    if "surface_z" in given and "touch_off" in given:
        raise PegtubeError("give --surface-z or --touch-off, not both")
    kind = args.robot
    if "host" not in given and kind != "ros2" and not args.dry_run:
        raise PegtubeError(f"--robot {kind} needs --host: "
                           + ("this PC's address on the robot network" if kind == "kuka-rsi"
                              else "the address of the UR controller"))
    robot: dict[str, Any] = {"kind": kind}
    for dest, keys in LINK_FLAGS.items():
        if dest in given:
            if kind not in keys:
                raise PegtubeError(f"{_flag(dest)} is not a setting of --robot {kind} (only of "
                                   f"{', '.join(keys)})")
            v = given[dest]
            robot[keys[kind]] = list(v) if isinstance(v, list | tuple) else v
    data: dict[str, Any] = {
        "robot": robot,
        "parts": {key: given[d] for d, key in PARTS_FLAGS.items() if d in given},
        "search": {key: given[d] for d, key in SEARCH_FLAGS.items() if d in given},
    }
    ft = {key: given[d] for d, key in FT_FLAGS.items() if d in given}
    if args.ft != "robot":
        data["ft"] = {"kind": args.ft, **ft}
    elif ft:
        first = next(d for d in FT_FLAGS if d in given)
        raise PegtubeError(f"{_flag(first)} needs --ft ati, netft or onrobot")
    return data


def cell_from_args(args: argparse.Namespace) -> Any:
    """The cell file, or the same built from the flags (validated the same way)."""
    from pegtube.robots.cellfile import cell_from_mapping

    return cell_from_mapping(cell_tables(args), args.config or "flags")


def print_config(args: argparse.Namespace) -> int:
    """``--print-config``: the cell file the flags amount to, validated, on stdout."""
    from pegtube.config_schema import to_toml
    from pegtube.robots.cellfile import cell_from_mapping

    tables = cell_tables(args)
    cell_from_mapping(tables, args.config or "flags")  # the errors of a run: a printed file is valid
    print(to_toml(tables), end="")
    return 0


def open_link(cell: Any, args: argparse.Namespace) -> Any:
    """The cell's robot, connected (a context manager): the real link, or with ``--dry-run`` the
    same link against the simulated cell (:func:`pegtube.sim.dryrun.open_dry_run`)."""
    if args.dry_run:
        from pegtube.sim.dryrun import DRY_RUN_OFFSET_MM, open_dry_run

        offset = tuple(args.dry_run_offset) if args.dry_run_offset else DRY_RUN_OFFSET_MM
        return open_dry_run(cell, offset, seed=args.seed, peer_rt_priority=args.rt_priority)
    from pegtube.robots.cellfile import open_robot

    return open_robot(cell)


def say(args: argparse.Namespace, msg: str) -> None:
    """A progress line on stdout (none with --json, whose stdout is the record)."""
    if not getattr(args, "json", False):
        print(f"pegtube: {msg}", flush=True)


def prepare_link(cell: Any, args: argparse.Namespace) -> None:
    """Load everything the episode runs before the link connects: a robot on its own clock is
    answered every cycle from then on, and even a lock-step dry run's simulated controller waits
    only 0.5 s for an answer, as a controller would (on an empty numba cache, the first run after
    an install, the descent's first kernel compiled for seconds there and the peer broke off).
    A lock-step dry run does its long work in place (its robot's clock waits): no off-loop worker."""
    from pegtube.control.warmup import prepare

    worker = not lock_step(cell, args)
    say(args, "loading the numeric kernels" + (" and the off-loop worker" if worker else "")
        + " before connecting")
    rep = prepare(cell.peg, cell.tube, cell.insertion, worker=worker)
    say(args, rep.describe())


def lock_step(cell: Any, args: argparse.Namespace) -> bool:
    """A dry run without an external F/T box: its simulated peer's clock waits for each answer
    (a box on its own clock keeps time)."""
    return bool(args.dry_run and cell.ft is None)


def loop_priority(cell: Any, args: argparse.Namespace) -> str:
    """Give the control loop its real-time priority (``--rt-priority``), before the link starts its
    threads: a ROS 2 link's DDS threads hand the loop its messages, so they inherit it; the other
    links' data come through the kernel, and what starts later runs at normal priority."""
    from pegtube.control.realtime import set_realtime_priority

    return set_realtime_priority(args.rt_priority, reset_on_fork=cell.kind != "ros2")


def describe_link(cell: Any) -> str:
    """Where the link listens or connects, in words."""
    r = cell.robot
    if cell.kind == "kuka-rsi":
        return f"waiting for RSI packets on {r.bind_host}:{r.bind_port}: start the KRL program now"
    if cell.kind == "ur-rtde":
        return f"RTDE at {r.host}:{r.port}"
    return f"ROS 2 topics {r.pose_topic}, {r.wrench_topic} -> {r.target_topic}"


def cmd_insert(args: argparse.Namespace) -> int:
    if args.print_config:
        return print_config(args)
    plot = output_path(args.plot, (".png", ".pdf", ".svg"), "--plot")
    save = output_path(args.save, (".json",), "--save")
    cell = cell_from_args(args)
    if args.dry_run:
        from pegtube.cli._common import require_mujoco

        require_mujoco()
    waits = lock_step(cell, args)  # a lock-step dry run keeps no clock
    # the log's writer starts first: at normal priority, ready before anything moves
    with open_log(args, cell.peg.radius_mm, lossless=waits) as log:
        prepare_link(cell, args)
        if not waits:
            say(args, f"control loop: {loop_priority(cell, args)}")
        where = "dry run: on 127.0.0.1 against the simulated cell" if args.dry_run else describe_link(cell)
        say(args, f"connecting to the {cell.kind} link ({where})")
        res = _run_insert(cell, args, log)
    if res is None:
        return 1
    code = _insert_done(cell, args, res, plot, save)
    say_logged(args, log)
    return code


def _run_insert(cell: Any, args: argparse.Namespace, log: Any) -> Any:
    """One insertion on the cell's link; None if the link failed (said on stderr)."""
    from pegtube.control import InsertionController, RobotError

    try:
        with open_link(cell, args) as robot:
            res = InsertionController(robot, cell.peg, cell.tube, cell.insertion,
                                      log=None if args.json else print, strategy=cell.make_strategy(),
                                      recorder=log).run()
            truth = getattr(robot, "dry_run_truth", None)
        if truth is not None:  # a dry run: the simulator knows the truth
            res.extra.update(truth())
    except RobotError as exc:
        sys.stderr.write(f"pegtube: robot link failed: {exc}\n")
        return None
    return res


def _insert_done(cell: Any, args: argparse.Namespace, res: Any, plot: Any, save: Any) -> int:
    """Save, plot and print an insertion's result; the exit code."""
    if save:
        res.save(save)
    if plot:
        from pegtube.report.episode import plot_episode

        plot_episode(res, cell.peg, cell.tube, cell.insertion.tilt_deg, str(plot))
    if args.json:
        print(json.dumps(res.to_dict(with_trace=False)))
    else:
        from pegtube.report.episode import episode_summary

        print(episode_summary(res))
        if "dry_run_truly_inserted" in res.extra:
            really = "" if res.extra["dry_run_truly_inserted"] else "NOT "
            print(f"dry run truth      the peg is {really}in the simulated hole")
    say_written(args, save, plot)
    return 0 if res.success else 1


def cmd_check(args: argparse.Namespace) -> int:
    from pegtube.control import RobotError
    from pegtube.robots.check import preflight

    if args.print_config:
        return print_config(args)
    cell = cell_from_args(args)
    if args.dry_run:
        from pegtube.cli._common import require_mujoco

        require_mujoco()
    prepare_link(cell, args)
    if not lock_step(cell, args):
        say(args, f"control loop: {loop_priority(cell, args)}")
    try:
        with open_link(cell, args) as robot:
            rep = preflight(robot, cell.insertion, args.seconds, jog=args.jog)
    except RobotError as exc:
        sys.stderr.write(f"pegtube: robot link failed: {exc}\n")
        return 1
    if args.json:
        from dataclasses import asdict

        print(json.dumps({**asdict(rep), "ok": rep.ok}, default=str))
    else:
        print(f"pegtube check: {cell.kind} from {cell.source}" + (" (dry run)" if args.dry_run else ""))
        print("\n".join(rep.lines()))
    return 0 if rep.ok else 1


def cmd_robot_files(args: argparse.Namespace) -> int:
    from pegtube.robots.cellfile import load_cell
    from pegtube.robots.kuka_rsi import RsiConfig
    from pegtube.robots.robot_files import write_robot_files
    from pegtube.robots.ur_rtde import RtdeConfig

    link_flags = {"pc_ip": "bind_host", "port": "bind_port", "mode": "mode", "sentype": "sentype",
                  "period": "period_s", "frequency": "frequency_hz"}
    given = {d: getattr(args, d) for d in link_flags if getattr(args, d) is not None}
    if args.config:
        if given or args.robot:
            flag = _flag(next(iter(given), "robot"))
            raise PegtubeError(f"--config replaces the link flags; remove {flag}")
        cell = load_cell(args.config)
        if cell.kind == "ros2":
            raise PegtubeError(f"{args.config}: a ROS 2 cell has no robot-side files (its driver is the "
                               "robot side)")
        kind, link = cell.kind, cell.robot
    else:
        if args.robot is None:
            raise PegtubeError("give --config CELL.toml or --robot kuka-rsi|ur-rtde")
        kind = args.robot
        mine = ("pc_ip", "port", "mode", "sentype", "period") if kind == "kuka-rsi" else ("frequency",)
        script = [d for d in ("start_timeout", "watchdog") if getattr(args, d) is not None]
        other = [d for d in (*given, *(script if kind == "kuka-rsi" else ())) if d not in mine]
        if other:
            raise PegtubeError(f"{_flag(other[0])} is not a setting of --robot {kind}")
        if kind == "kuka-rsi" and "pc_ip" not in given:
            raise PegtubeError("--robot kuka-rsi needs --pc-ip: this PC's address on the robot network "
                               "(the ETHERNET object's IP_NUMBER; bind_host in a cell file), or --config")
        table = {link_flags[d]: v for d, v in given.items()}
        link = (RsiConfig if kind == "kuka-rsi" else RtdeConfig).from_mapping(table, "flags: [robot]")
    paths = write_robot_files(kind, args.out, rsi=link if isinstance(link, RsiConfig) else None,
                              rtde=link if isinstance(link, RtdeConfig) else None,
                              start_timeout_s=args.start_timeout, watchdog_s=args.watchdog)
    for path in paths:
        print(f"written {path}")
    return 0


def cmd_ros2_serve(args: argparse.Namespace) -> int:
    from pegtube.robots.ros2_action import main as serve

    ros: list[str] = []
    if args.params_file:
        if not Path(args.params_file).is_file():
            raise PegtubeError(f"--params-file {args.params_file}: no such file")
        ros += ["--params-file", args.params_file]
    for p in args.param:
        if ":=" not in p:
            raise PegtubeError(f"-p {p!r}: write NAME:=VALUE")
        ros += ["-p", p]
    argv = (["--max-seconds", str(args.max_seconds)] if args.max_seconds else []) + (
        ["--ros-args", *ros] if ros else []
    )
    return serve(argv)
