"""A real cell in one file: the robot link, the parts, the procedure and every limit.

``pegtube insert --config cell.toml`` and ``pegtube check --config cell.toml`` read it (their
flags build the same tables: ``--print-config`` prints them); it is validated on load, with
one-line errors that name the table and key::

    [robot]                       # the link: kind plus any RsiConfig / RtdeConfig / Ros2Config field
    kind = "kuka-rsi"             # or "ur-rtde", "ros2"
    bind_host = "192.168.1.10"    # RSI: this PC on the robot network (the ETHERNET IP_NUMBER)
    bind_port = 49152
    mode = "absolute"             # RSI_ON(#ABSOLUTE) in the KRL
    [robot.limits]                # optional: any GuardLimits field, the same for every link
    max_step_mm = 0.5

    [parts]
    peg_radius_mm = 9.42
    inner_radius_mm = 9.70
    outer_radius_mm = 12.65       # or plate = true: a hole in a plate (no outer rim)
    # chamfer_mm = 0.5            # a chamfer on the inner edge (radial width), chamfer_angle_deg = 45
    # peg_chamfer_mm = 0.5        # one on the peg's bottom edge, peg_chamfer_angle_deg = 45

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

Every table is read by :func:`pegtube.config_schema.from_mapping` into its dataclass, whose
defaults are the only ones. :func:`open_robot` turns a cell into a connected robot; a dry run
(the same link against the simulated cell) is the simulation's (``open_dry_run`` in
``sim/dryrun.py``, which calls :func:`open_robot`).
"""

from __future__ import annotations

import contextlib
import importlib
import tomllib
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import Any

from pegtube.config_schema import from_mapping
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
#: each kind's configuration, and its link (module, class: imported when a cell is opened)
LINK_CONFIGS: dict[str, type[RsiConfig] | type[RtdeConfig] | type[Ros2Config]] = {
    "kuka-rsi": RsiConfig, "ur-rtde": RtdeConfig, "ros2": Ros2Config}
LINKS = {"kuka-rsi": ("pegtube.robots.kuka_rsi", "RsiRobot"),
         "ur-rtde": ("pegtube.robots.ur_rtde", "RtdeRobot"),
         "ros2": ("pegtube.robots.ros2", "Ros2Robot")}


@dataclass(frozen=True)
class CellTables:
    """The tables of a cell file (each read into its own dataclass by :func:`cell_from_mapping`)."""

    robot: dict[str, Any]
    parts: dict[str, Any]
    search: dict[str, Any]
    ft: dict[str, Any] | None = None


@dataclass(frozen=True)
class PartsTable:
    """The ``[parts]`` table: the peg and the tube, or a hole in a plate. Lengths mm, angles deg.

    The defaults are :class:`pegtube.geometry.Peg`'s and :class:`pegtube.geometry.Tube`'s.
    """

    peg_radius_mm: float
    inner_radius_mm: float
    outer_radius_mm: float | None = None
    plate: bool = False
    tube_height_mm: float = Tube.height_mm
    chamfer_mm: float = Tube.chamfer_mm
    chamfer_angle_deg: float = Tube.chamfer_angle_deg
    peg_chamfer_mm: float = Peg.chamfer_mm
    peg_chamfer_angle_deg: float = Peg.chamfer_angle_deg

    def __post_init__(self) -> None:
        plate = check_bool("plate", self.plate)
        if plate and self.outer_radius_mm is not None:
            raise PegtubeError("plate = true has no outer rim: remove outer_radius_mm")
        if not plate and self.outer_radius_mm is None:
            raise PegtubeError("outer_radius_mm is required (or plate = true)")
        for k in ("peg_radius_mm", "inner_radius_mm", *(() if plate else ("outer_radius_mm",))):
            check_number(k, getattr(self, k), lo=0.0, lo_open=True)
        check_cell_parts(*self.peg_and_tube())

    def peg_and_tube(self) -> tuple[Peg, Tube]:
        """The parts (validated: a 100 m peg is a unit mistake, :func:`check_cell_parts`)."""
        outer = None if self.plate else self.outer_radius_mm
        peg = Peg(self.peg_radius_mm, self.peg_chamfer_mm, self.peg_chamfer_angle_deg)
        return peg, Tube(self.inner_radius_mm, outer, self.tube_height_mm, chamfer_mm=self.chamfer_mm,
                         chamfer_angle_deg=self.chamfer_angle_deg)


@dataclass(frozen=True)
class SearchKeys:
    """The keys of ``[search]`` that are the cell file's own (the rest is :class:`InsertionConfig`).

    Attributes:
        strategy: the search strategy (:data:`pegtube.control.strategies.STRATEGIES`).
        strategy_options: its keyword options (a sub-table).
        touch_off: find the surface by a guarded touch-off instead of ``surface_z_mm``.
    """

    strategy: str = "depth"
    strategy_options: dict[str, Any] = field(default_factory=dict)
    touch_off: bool = False

    def __post_init__(self) -> None:
        check_choice("strategy", self.strategy, tuple(STRATEGIES))
        check_bool("touch_off", self.touch_off)


SEARCH_KEYS = tuple(f.name for f in fields(SearchKeys))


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
        source: where it was read from (for messages; not part of the configuration: a cell
            from flags equals the same cell from a file).
    """

    kind: str
    robot: RsiConfig | RtdeConfig | Ros2Config
    peg: Peg
    tube: Tube
    insertion: InsertionConfig
    strategy: str = "depth"
    strategy_options: tuple[tuple[str, Any], ...] = ()
    ft: FtSensorConfig | None = None
    source: str = field(default="<flags>", compare=False)

    def make_strategy(self) -> SearchStrategy:
        opts = dict(self.strategy_options)
        if self.strategy == "depth":
            opts.setdefault("method", self.insertion.method)
            opts.setdefault("fit_tube_tilt", self.insertion.align_to_tube)
        return make_strategy(self.strategy, **opts)


def cell_from_mapping(data: dict[str, Any], where: str = "<cell>") -> CellFile:
    """Validate a cell description (a parsed TOML document).

    Raises:
        PegtubeError: one line naming ``where``, the table, the key and what is allowed.
    """
    tables = from_mapping(CellTables, data, where)
    robot = dict(tables.robot)
    kind = check_choice(f"{where}: [robot] kind", robot.pop("kind", None), ROBOT_KINDS)
    link = LINK_CONFIGS[kind].from_mapping(robot, f"{where}: [robot]")
    peg, tube = from_mapping(PartsTable, tables.parts, f"{where}: [parts]").peg_and_tube()
    search = dict(tables.search)
    keys = from_mapping(SearchKeys, {k: search.pop(k) for k in SEARCH_KEYS if k in search},
                        f"{where}: [search]")
    if "surface_z_mm" in search and keys.touch_off:
        raise PegtubeError(f"{where}: [search] give surface_z_mm or touch_off = true, not both")
    if "surface_z_mm" not in search and not keys.touch_off:
        raise PegtubeError(f"{where}: [search] needs surface_z_mm (the tube top's height in the robot base "
                           "frame) or touch_off = true; pegtube never assumes a surface height")
    ins = InsertionConfig.from_mapping(search, f"{where}: [search]")
    ft = None
    if tables.ft is not None:
        if isinstance(link, Ros2Config):
            raise PegtubeError(
                f"{where}: [ft] with kind = ros2: the wrench comes from the wrench_topic "
                "(publish the sensor there, e.g. with its ROS driver)"
            )
        ft = FtSensorConfig.from_mapping(tables.ft, f"{where}: [ft]")
        # the force comes from the sensor: the link must not expect (or invent) its own
        link = (replace(link, force_tag=None, force_filtered_tag=None) if isinstance(link, RsiConfig)
                else replace(link, force_source="none"))
    cell = CellFile(kind, link, peg, tube, ins, keys.strategy, tuple(sorted(keys.strategy_options.items())),
                    ft, where)
    try:
        cell.make_strategy()
    except (TypeError, PegtubeError) as exc:
        raise PegtubeError(f"{where}: [search] strategy_options: {exc}") from None
    return cell


def load_cell(path: str | Path) -> CellFile:
    """Read and validate a cell file."""
    return cell_from_mapping(read_toml(path), str(path))


def read_toml(path: str | Path) -> dict[str, Any]:
    """A TOML file's tables, or a one-line error."""
    p = Path(path)
    try:
        with open(p, "rb") as fh:
            return tomllib.load(fh)
    except IsADirectoryError:
        raise PegtubeError(f"{p} is a directory, not a cell file") from None
    except OSError as exc:
        raise PegtubeError(f"cannot read {p}: {exc.strerror}") from None
    except tomllib.TOMLDecodeError as exc:
        raise PegtubeError(f"{p}: not valid TOML ({exc})") from None
    except UnicodeDecodeError:
        raise PegtubeError(f"{p}: not a text file") from None


def make_link(cell: CellFile, *, simulated_time: bool = False) -> Any:
    """The cell's link, configured and not yet connected (every link connects with ``connect()``)."""
    module, name = LINKS[cell.kind]
    link: Any = getattr(importlib.import_module(module), name)
    return link(cell.robot, simulated_time=simulated_time)


@contextlib.contextmanager
def open_robot(cell: CellFile, *, simulated_time: bool = False,
               before_connect: Callable[[Any], None] | None = None) -> Iterator[Robot]:
    """The cell's robot, connected; closed (and RSI stopped cleanly) on exit.

    With ``[ft]`` the sensor is opened first: once the link runs, the robot's watchdog (UR) or
    RSI's answer deadline (KUKA) is counting, and connecting to a sensor box takes a while.

    Args:
        simulated_time: the link talks to a lock-step peer whose clock waits (a dry run).
        before_connect: called with the link constructed and not yet connected (a dry run starts
            the RSI controller's peer there: it needs the address the link listens on).
    """
    sensor: Any = None
    try:
        if cell.ft is not None:
            from pegtube.sensors import open_sensor

            sensor = open_sensor(cell.ft)
        robot = make_link(cell, simulated_time=simulated_time)
        try:
            if before_connect is not None:
                before_connect(robot)
            robot.connect()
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
