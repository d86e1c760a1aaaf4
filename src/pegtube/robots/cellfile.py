"""A real cell in one file: the robot link, the parts, the procedure and every limit.

``pegtube insert --config cell.toml`` and ``pegtube check --config cell.toml`` read it; it is
validated on load, with one-line errors that name the table and key::

    [robot]                       # the link: kind plus any RsiConfig / RtdeConfig field
    kind = "kuka-rsi"             # or "ur-rtde"
    bind_host = "192.168.1.10"    # RSI: this PC on the robot network (the ETHERNET IP_NUMBER)
    bind_port = 49152
    mode = "absolute"             # RSI_ON(#ABSOLUTE) in the KRL
    sentype = "PEGTUBE"
    vertical_abc_deg = [0.0, 180.0, 0.0]

    [parts]
    peg_radius_mm = 9.42
    inner_radius_mm = 9.70
    outer_radius_mm = 12.65       # or plate = true: a hole in a plate (no outer rim)
    # chamfer_mm = 0.5            # a chamfer on the inner edge (radial width), chamfer_angle_deg = 45

    [search]                      # the procedure: any InsertionConfig field, plus strategy and touch_off
    strategy = "depth"
    tilt_deg = 7.5
    surface_z_mm = 412.3          # or touch_off = true: never a silent 0
    [search.safety]
    force_limit_n = 40.0

    [ft]                          # optional: an external F/T sensor instead of the robot's own
    kind = "ati"                  # ATI Net F/T, or "onrobot" (OnRobot HEX / OptoForce)
    host = "192.168.1.1"
    rate_hz = 1000.0

:func:`open_robot` turns it into a connected robot, or, with ``dry_run``, into the same link on
127.0.0.1 against pegtube's controller peer driving the simulated cell (and, with ``[ft]``, an
emulated sensor box streaming the cell's force).
"""

from __future__ import annotations

import contextlib
import tomllib
from collections.abc import Iterator
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from pegtube.control.config import InsertionConfig
from pegtube.control.robot import Robot
from pegtube.control.strategies import STRATEGIES, SearchStrategy, make_strategy
from pegtube.errors import PegtubeError, check_bool, check_choice, check_number
from pegtube.geometry import Peg, Tube
from pegtube.geometry.parts import check_cell_parts
from pegtube.robots.kuka_rsi import RsiConfig
from pegtube.robots.ros2 import Ros2Config
from pegtube.robots.ur_rtde import RtdeConfig
from pegtube.sensors.netft import FtSensorConfig

ROBOT_KINDS = ("kuka-rsi", "ur-rtde", "ros2")


@dataclass(frozen=True)
class CellFile:
    """A validated cell description.

    Attributes:
        kind: ``"kuka-rsi"``, ``"ur-rtde"`` or ``"ros2"``.
        robot: the link's settings.
        peg, tube: the parts.
        insertion: the procedure and its limits (``surface_z_mm`` None means touch-off, which the
            file must ask for explicitly).
        strategy: the search strategy's name; ``strategy_options`` its keyword options.
        ft: an external F/T sensor (the link then reads no force of its own), or None.
        source: where it was read from (for messages).
    """

    kind: str
    robot: RsiConfig | RtdeConfig | Ros2Config
    peg: Peg
    tube: Tube
    insertion: InsertionConfig
    strategy: str = "depth"
    strategy_options: tuple[tuple[str, Any], ...] = ()
    ft: FtSensorConfig | None = None
    source: str = "<flags>"

    def make_strategy(self) -> SearchStrategy:
        opts = dict(self.strategy_options)
        if self.strategy == "depth":
            opts.setdefault("method", self.insertion.method)
            opts.setdefault("fit_tube_tilt", self.insertion.align_to_tube)
        return make_strategy(self.strategy, **opts)


def _table(data: dict[str, Any], name: str, where: str, required: bool = True) -> dict[str, Any]:
    t = data.get(name)
    if t is None:
        if required:
            raise PegtubeError(f"{where}: the [{name}] table is missing")
        return {}
    if not isinstance(t, dict):
        raise PegtubeError(f"{where}: [{name}] must be a table, got {t!r}")
    return dict(t)


def cell_from_mapping(data: dict[str, Any], where: str = "<cell>") -> CellFile:
    """Validate a cell description (a parsed TOML document)."""
    if not isinstance(data, dict):
        raise PegtubeError(f"{where}: not a table")
    unknown = sorted(set(data) - {"robot", "parts", "search", "ft"})
    if unknown:
        raise PegtubeError(f"{where}: unknown tables {unknown}; allowed: robot, parts, search, ft")
    robot = _table(data, "robot", where)
    kind = check_choice(f"{where}: [robot] kind", robot.pop("kind", None), ROBOT_KINDS)
    link: RsiConfig | RtdeConfig | Ros2Config
    if kind == "kuka-rsi":
        link = RsiConfig.from_mapping(robot, f"{where}: [robot]")
    elif kind == "ur-rtde":
        link = RtdeConfig.from_mapping(robot, f"{where}: [robot]")
    else:
        link = Ros2Config.from_mapping(robot, f"{where}: [robot]")
    parts = _table(data, "parts", where)
    bad = sorted(set(parts) - {"peg_radius_mm", "inner_radius_mm", "outer_radius_mm", "plate",
                               "tube_height_mm", "chamfer_mm", "chamfer_angle_deg"})
    if bad:
        raise PegtubeError(f"{where}: [parts] unknown keys {bad}; allowed: peg_radius_mm, inner_radius_mm, "
                           "outer_radius_mm or plate, tube_height_mm, chamfer_mm, chamfer_angle_deg")
    try:
        plate = check_bool("[parts] plate", parts.get("plate", False))
        if plate and "outer_radius_mm" in parts:
            raise PegtubeError("[parts] plate = true has no outer rim: remove outer_radius_mm")
        for k in ("peg_radius_mm", "inner_radius_mm", *(() if plate else ("outer_radius_mm",))):
            if k not in parts:
                alt = " (or plate = true)" if k == "outer_radius_mm" else ""
                raise PegtubeError(f"[parts] {k} is required{alt}")
            check_number(f"[parts] {k}", parts[k], lo=0.0, lo_open=True)
        peg = Peg(parts["peg_radius_mm"])
        tube = Tube(parts["inner_radius_mm"], None if plate else parts["outer_radius_mm"],
                    parts.get("tube_height_mm", 40.0), chamfer_mm=parts.get("chamfer_mm", 0.0),
                    chamfer_angle_deg=parts.get("chamfer_angle_deg", 45.0))
        check_cell_parts(peg, tube)
    except PegtubeError as exc:
        raise PegtubeError(f"{where}: {exc}") from None
    search = _table(data, "search", where)
    strategy = search.pop("strategy", "depth")
    check_choice(f"{where}: [search] strategy", strategy, tuple(STRATEGIES))
    options = search.pop("strategy_options", {})
    if not isinstance(options, dict):
        raise PegtubeError(f"{where}: [search] strategy_options must be a table")
    touch_off = check_bool(f"{where}: [search] touch_off", search.pop("touch_off", False))
    if "surface_z_mm" in search and touch_off:
        raise PegtubeError(f"{where}: [search] give surface_z_mm or touch_off = true, not both")
    if "surface_z_mm" not in search and not touch_off:
        raise PegtubeError(f"{where}: [search] needs surface_z_mm (the tube top's height in the robot base "
                           "frame) or touch_off = true; pegtube never assumes a surface height")
    ins = InsertionConfig.from_mapping(search, f"{where}: [search]")
    ft = None
    if "ft" in data:
        if isinstance(link, Ros2Config):
            raise PegtubeError(
                f"{where}: [ft] with kind = ros2: the wrench comes from the wrench_topic "
                "(publish the sensor there, e.g. with its ROS driver)"
            )
        ft = FtSensorConfig.from_mapping(_table(data, "ft", where), f"{where}: [ft]")
        # the force comes from the sensor: the link must not expect (or invent) its own
        link = (replace(link, force_tag=None, force_filtered_tag=None) if isinstance(link, RsiConfig)
                else replace(link, force_source="none"))
    cell = CellFile(kind, link, peg, tube, ins, strategy, tuple(sorted(options.items())), ft, where)
    try:
        cell.make_strategy()
    except (TypeError, PegtubeError) as exc:
        raise PegtubeError(f"{where}: [search] strategy_options: {exc}") from None
    return cell


def load_cell(path: str | Path) -> CellFile:
    """Read and validate a cell file."""
    p = Path(path)
    try:
        with open(p, "rb") as fh:
            data = tomllib.load(fh)
    except IsADirectoryError:
        raise PegtubeError(f"{p} is a directory, not a cell file") from None
    except OSError as exc:
        raise PegtubeError(f"cannot read {p}: {exc.strerror}") from None
    except tomllib.TOMLDecodeError as exc:
        raise PegtubeError(f"{p}: not valid TOML ({exc})") from None
    except UnicodeDecodeError:
        raise PegtubeError(f"{p}: not a text file") from None
    return cell_from_mapping(data, str(p))


@contextlib.contextmanager
def open_robot(cell: CellFile, *, dry_run: bool = False,
               dry_run_offset_mm: tuple[float, float] = (-7.53, -7.2), seed: int = 0) -> Iterator[Robot]:
    """The cell's robot, connected; closed (and RSI stopped cleanly) on exit.

    With ``dry_run`` the link talks its real protocol on 127.0.0.1 to pegtube's controller peer,
    which drives the simulated cell with the cell's parts; the peg starts above
    ``dry_run_offset_mm`` from the tube axis, its tube top at z = ``surface_z_mm`` (0 if touch-off).
    """
    peer: Any = None
    sim: Any = None
    emulator: Any = None
    sensor: Any = None
    realtime = cell.ft is not None  # a sensor streams on the wall clock: the cell must keep it too
    if dry_run:
        from pegtube.sim import SimCell

        z0 = 0.0
        sim = SimCell(cell.peg, cell.tube, (dry_run_offset_mm[0], dry_run_offset_mm[1], z0 + 3.0), seed=seed)
        if cell.insertion.surface_z_mm not in (None, 0.0):
            raise PegtubeError("--dry-run simulates a tube whose top is at z = 0: give surface_z_mm = 0 "
                               "or touch_off = true")
    robot: Any
    try:
        if cell.ft is not None:
            # the sensor first: once the link runs, the robot's watchdog (UR) or RSI's answer
            # deadline (KUKA) is counting, and connecting to a sensor box takes a while
            from pegtube.sensors import RdtSensorEmulator, open_sensor, sim_source

            ft = cell.ft
            if dry_run:
                scale = ft.scaling() or (1e6, 1e6)
                emulator = RdtSensorEmulator(sim_source(sim), rate_hz=ft.rate_hz, kind=ft.kind,
                                             counts_per_force=scale[0], counts_per_torque=scale[1],
                                             seed=seed).start()
                ft = replace(ft, host="127.0.0.1", port=emulator.address[1],
                             http_port=emulator.http_port or ft.http_port)
            sensor = open_sensor(ft)
        if cell.kind == "kuka-rsi":
            from pegtube.robots.kuka_rsi import RsiRobot
            from pegtube.robots.rsi_peer import RsiControllerEmulator

            cfg = cell.robot
            assert isinstance(cfg, RsiConfig)
            if dry_run:
                cfg = replace(cfg, bind_host="127.0.0.1", bind_port=0, controller_host=None,
                              period_s=sim.period_s)
            robot = RsiRobot(cfg, simulated_time=dry_run and not realtime)
            if dry_run:
                peer = RsiControllerEmulator(sim, robot.address, cfg.vertical_abc_deg, mode=cfg.mode,
                                             sentype=cfg.sentype, send_ft=cfg.force_tag is not None,
                                             realtime=realtime).start()
            try:
                robot.connect()
            except BaseException:
                robot.close()
                raise
        elif cell.kind == "ros2":
            from pegtube.robots.ros2 import Ros2Robot
            from pegtube.robots.ros2_peer import Ros2CellNode

            rcfg = cell.robot
            assert isinstance(rcfg, Ros2Config)
            if dry_run:
                rcfg = replace(rcfg, rate_hz=1.0 / sim.period_s)
                peer = Ros2CellNode(sim, rcfg).start()
            robot = Ros2Robot(rcfg, simulated_time=dry_run and not realtime)
        else:
            from pegtube.robots.rtde_peer import RtdeControllerEmulator
            from pegtube.robots.ur_rtde import RtdeRobot

            ucfg = cell.robot
            assert isinstance(ucfg, RtdeConfig)
            if dry_run:
                peer = RtdeControllerEmulator(sim, ucfg.vertical_rotvec, lockstep=not realtime).start()
                ucfg = replace(ucfg, host="127.0.0.1", port=peer.address[1], frequency_hz=1.0 / sim.period_s)
            robot = RtdeRobot(ucfg, simulated_time=dry_run and not realtime)
        try:
            robot.dry_run_cell = sim  # the simulator's truth, for a dry run's report
            if sensor is None:
                yield robot
            else:
                from pegtube.sensors import SensorRobot

                yield SensorRobot(robot, sensor)
        finally:
            robot.close()
    finally:
        if sensor is not None:
            sensor.close()
        if peer is not None:
            peer.stop()
        if emulator is not None:
            emulator.stop()
