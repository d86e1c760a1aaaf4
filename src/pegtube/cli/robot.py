"""``pegtube insert`` and ``pegtube check``: a real robot (KUKA RSI, UR RTDE), or a dry run of its link."""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Any

from pegtube.cli._common import add_parts, finite, nonneg_int, output_path, port, positive
from pegtube.errors import PegtubeError


def _link_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--config", metavar="CELL.toml",
                   help="the cell file (robot link, parts, procedure, limits); replaces the flags below")
    add_parts(p, required=False)
    g = p.add_argument_group("robot link")
    g.add_argument("--robot", choices=("kuka-rsi", "ur-rtde"), help="the controller's interface")
    g.add_argument("--host", help="RSI: this PC's address on the robot network (where RSI sends); "
                                  "RTDE: the controller's address")
    g.add_argument("--port", type=port, help="RSI: the ETHERNET object's PORT (default 49152); RTDE: 30004")
    g.add_argument("--controller-host", help="RSI: accept packets only from this address "
                                             "(default: the first sender)")
    g.add_argument("--mode", choices=("absolute", "relative"), default="absolute",
                   help="RSI correction mode: must match RSI_ON(#ABSOLUTE/#RELATIVE) in the KRL")
    g.add_argument("--sentype", default="PEGTUBE", help="RSI: the SENTYPE of the ethernet config")
    g.add_argument("--frequency", type=positive, default=125.0,
                   help="RTDE output rate [Hz] (at most 125 on CB3, 500 on e-Series)")
    g.add_argument("--vertical", type=finite, nargs=3, metavar="V",
                   help="TCP orientation with the peg vertical: KUKA A B C [deg] or UR rotation vector "
                        "[rad] (default: tool pointing down)")
    g.add_argument("--timeout", type=positive, default=1.0, help="longest wait for a packet [s]")
    g.add_argument("--surface-z", type=finite, metavar="MM",
                   help="height of the tube's top face in the robot base frame")
    g.add_argument("--touch-off", action="store_true",
                   help="find the surface by a guarded touch-off below the start instead")
    f = p.add_argument_group("external F/T sensor (instead of the robot's own force reading)")
    f.add_argument("--ft", choices=("robot", "ati", "netft", "onrobot"), default="robot",
                   help="where the force comes from: the robot link, an ATI Net F/T (ati or netft), an "
                        "OnRobot/OptoForce box")
    f.add_argument("--ft-host", default="192.168.1.1", help="the sensor box's address")
    f.add_argument("--ft-port", type=port, default=49152, help="the box's RDT port")
    f.add_argument("--ft-rate", type=positive, default=1000.0, help="the box's sample rate [Hz]")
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
    d.add_argument("--dry-run-offset", type=finite, nargs=2, default=(-7.53, -7.2), metavar=("CX", "CY"),
                   help="start offset of the simulated peg [mm]")
    d.add_argument("--seed", type=nonneg_int, default=0, help="seed of the simulated cell")


def register(sub: Any) -> None:
    ip = sub.add_parser("insert", help="search and insert on a real robot (KUKA RSI or UR RTDE)")
    _link_args(ip)
    ip.add_argument("--strategy", choices=("depth", "spiral", "force", "particle", "adaptive"),
                    default="depth", help="search strategy")
    ip.add_argument("--method", choices=("auto", "argmin", "cusp", "fit", "particle"), default="auto",
                    help="localization method of the depth strategy")
    ip.add_argument("--json", action="store_true", help="print the result record as JSON")
    ip.add_argument("--plot", metavar="FILE.png", help="profile, force and phases over time")
    ip.add_argument("--save", metavar="FILE.json", help="save the full result record")
    ip.set_defaults(func=cmd_insert)

    ck = sub.add_parser("check", help="preflight: connect, hold still, report the link and the sensor; "
                                      "exits 1 if anything is off")
    _link_args(ck)
    ck.add_argument("--seconds", type=positive, default=2.0, help="how long to hold and watch [s]")
    ck.add_argument("--jog", action="store_true",
                    help="also move 1 mm up and tilt 1 deg about two axes, slowly, and check that the "
                         "robot follows (verifies the correction mode and the orientation rule)")
    ck.add_argument("--json", action="store_true", help="print the report as JSON")
    ck.set_defaults(func=cmd_check)

    rf = sub.add_parser("robot-files", help="write the robot-side files of a link (KRL and RSI ethernet "
                                            "config, or the URScript)")
    rf.add_argument("--robot", choices=("kuka-rsi", "ur-rtde"), required=True, help="the link")
    rf.add_argument("--out", required=True, metavar="DIR", help="output folder")
    rf.add_argument("--pc-ip", default="192.168.1.10", help="RSI: this PC's address on the robot network")
    rf.add_argument("--port", type=port, default=49152, help="RSI: the port pegtube listens on")
    rf.add_argument("--mode", choices=("absolute", "relative"), default="absolute",
                    help="RSI correction mode")
    rf.add_argument("--sentype", default="PEGTUBE", help="RSI: the SENTYPE")
    rf.add_argument("--start-timeout", type=positive, default=30.0,
                    help="UR: how long the script waits for pegtube's first set-point [s]")
    rf.add_argument("--watchdog", type=positive, default=0.1,
                    help="UR: the script stops the arm after this long without a new set-point [s]")
    rf.add_argument("--frequency", type=positive, default=125.0,
                    help="UR: the RTDE rate pegtube runs at [Hz] (servoj's time is its period)")
    rf.add_argument("--period", type=positive, default=0.012,
                    help="RSI: the sensor cycle [s]: 0.012 (#IPO) or 0.004 (#IPO_FAST)")
    rf.set_defaults(func=cmd_robot_files)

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


def cell_from_args(args: argparse.Namespace) -> Any:
    """The cell file, or the same built from the flags (validated the same way)."""
    from pegtube.robots.cellfile import cell_from_mapping, load_cell

    if args.config:
        used = [f for f in ("robot", "host", "peg_radius", "surface_z") if getattr(args, f, None) is not None]
        if used or args.touch_off:
            flag = used[0].replace("_", "-") if used else ""
            raise PegtubeError(f"--config replaces the link and part flags; remove --{flag}"
                               if used else "--config replaces --touch-off: set touch_off in the file")
        return load_cell(args.config)
    needed = ("robot", "peg_radius", "inner_radius", "tilt")
    missing = [f"--{f.replace('_', '-')}" for f in needed if getattr(args, f, None) is None]
    if args.outer_radius is None and not args.plate:
        missing.append("--outer-radius (or --plate)")
    if missing:
        raise PegtubeError(f"give --config CELL.toml, or the flags {', '.join(missing)}")
    if args.surface_z is None and not args.touch_off:
        raise PegtubeError("give --surface-z MM (the tube top's height in the robot base frame) or "
                           "--touch-off; pegtube never assumes a surface height")
    if args.surface_z is not None and args.touch_off:
        raise PegtubeError("give --surface-z or --touch-off, not both")
    if args.host is None and not args.dry_run:
        raise PegtubeError(f"--robot {args.robot} needs --host: "
                           + ("this PC's address on the robot network" if args.robot == "kuka-rsi"
                              else "the address of the UR controller"))
    robot: dict[str, Any] = {"kind": args.robot, "timeout_s": args.timeout}
    if args.robot == "kuka-rsi":
        robot.update(bind_host=args.host or "127.0.0.1", bind_port=args.port or 49152, mode=args.mode,
                     sentype=args.sentype, vertical_abc_deg=list(args.vertical or (0.0, 180.0, 0.0)))
        if args.controller_host:
            robot["controller_host"] = args.controller_host
    else:
        robot.update(host=args.host or "127.0.0.1", port=args.port or 30004, frequency_hz=args.frequency,
                     vertical_rotvec=list(args.vertical or (math.pi, 0.0, 0.0)))
    search: dict[str, Any] = {"tilt_deg": args.tilt}
    if getattr(args, "strategy", None):
        search.update(strategy=args.strategy, method=args.method)
    if args.touch_off:
        search["touch_off"] = True
    else:
        search["surface_z_mm"] = args.surface_z
    data: dict[str, Any] = {"robot": robot, "parts": {
        "peg_radius_mm": args.peg_radius, "inner_radius_mm": args.inner_radius,
        **({"plate": True} if args.plate else {"outer_radius_mm": args.outer_radius}),
        "tube_height_mm": args.tube_height, "chamfer_mm": args.chamfer,
        "chamfer_angle_deg": args.chamfer_angle}, "search": search}
    if args.ft != "robot":
        ft: dict[str, Any] = {"kind": "ati" if args.ft == "netft" else args.ft, "host": args.ft_host,
                              "port": args.ft_port, "rate_hz": args.ft_rate}
        if args.ft_counts_per_force:
            ft["counts_per_force"] = args.ft_counts_per_force
        if args.ft_counts_per_torque:
            ft["counts_per_torque"] = args.ft_counts_per_torque
        data["ft"] = ft
    return cell_from_mapping(data, "flags")


def say(args: argparse.Namespace, msg: str) -> None:
    """A progress line on stdout (none with --json, whose stdout is the record)."""
    if not getattr(args, "json", False):
        print(f"pegtube: {msg}", flush=True)


def prepare_link(cell: Any, args: argparse.Namespace) -> None:
    """Load everything the episode runs before the link connects (a robot on its own clock is
    answered every cycle from then on); a lock-step dry run's clock waits, nothing to prepare."""
    if args.dry_run and cell.ft is None:
        return
    from pegtube.control.warmup import prepare

    say(args, "loading the numeric kernels and the off-loop worker before connecting")
    rep = prepare(cell.peg, cell.tube, cell.insertion)
    say(args, rep.describe())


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
    from pegtube.control import InsertionController, RobotError
    from pegtube.robots.cellfile import open_robot

    plot = output_path(args.plot, (".png", ".pdf", ".svg"), "--plot")
    save = output_path(args.save, (".json",), "--save")
    cell = cell_from_args(args)
    if args.dry_run:
        from pegtube.cli._common import require_mujoco

        require_mujoco()
    prepare_link(cell, args)
    if not (args.dry_run and cell.ft is None):  # a lock-step dry run keeps no clock
        say(args, f"control loop: {loop_priority(cell, args)}")
    where = "dry run: on 127.0.0.1 against the simulated cell" if args.dry_run else describe_link(cell)
    say(args, f"connecting to the {cell.kind} link ({where})")
    try:
        with open_robot(cell, dry_run=args.dry_run, dry_run_offset_mm=tuple(args.dry_run_offset),
                        seed=args.seed) as robot:
            res = InsertionController(robot, cell.peg, cell.tube, cell.insertion,
                                      log=None if args.json else print, strategy=cell.make_strategy()).run()
            sim = getattr(robot, "dry_run_cell", None)
            if sim is not None:  # a dry run: the simulator knows the truth
                x, y, z = sim.tcp_in_tube_mm()
                inside = (z < -0.5 * cell.insertion.insert_depth_mm
                          and math.hypot(x, y) < cell.tube.inner_radius_mm)
                res.extra.update({"dry_run_truly_inserted": bool(inside),
                                  "peak_true_force_n": sim.peak_true_force_n})
    except RobotError as exc:
        sys.stderr.write(f"pegtube: robot link failed: {exc}\n")
        return 1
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
    return 0 if res.success else 1


def cmd_check(args: argparse.Namespace) -> int:
    from pegtube.control import RobotError
    from pegtube.robots.cellfile import open_robot
    from pegtube.robots.check import preflight

    cell = cell_from_args(args)
    if args.dry_run:
        from pegtube.cli._common import require_mujoco

        require_mujoco()
    prepare_link(cell, args)
    if not (args.dry_run and cell.ft is None):
        say(args, f"control loop: {loop_priority(cell, args)}")
    try:
        with open_robot(cell, dry_run=args.dry_run, dry_run_offset_mm=tuple(args.dry_run_offset),
                        seed=args.seed) as robot:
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
    from pegtube.robots.kuka_rsi import RsiConfig
    from pegtube.robots.robot_files import servo_time_for, write_robot_files

    rsi = RsiConfig(bind_host=args.pc_ip, bind_port=args.port, mode=args.mode, sentype=args.sentype,
                    period_s=args.period)
    for path in write_robot_files(args.robot, args.out, rsi=rsi, pc_ip=args.pc_ip,
                                  start_timeout_s=args.start_timeout, watchdog_s=args.watchdog,
                                  servo_time_s=servo_time_for(args.frequency)):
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
