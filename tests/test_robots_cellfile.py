"""The cell file's schema: one definition, default and validation of every link setting, the link
limits as ``[robot.limits]``, and the same life cycle for every link. No robot, no simulator."""

import inspect
import math
import textwrap

import pytest

from pegtube.config_schema import default_of, to_mapping
from pegtube.control.robot import RobotError, ToolPose
from pegtube.errors import PegtubeError
from pegtube.robots import GuardLimits, Ros2Config, Ros2Error, Ros2Robot, RtdeConfig, RtdeError, RtdeRobot
from pegtube.robots.cellfile import LINK_CONFIGS, cell_from_mapping, load_cell, make_link
from pegtube.robots.guard import LinkGuard

PARTS = {"peg_radius_mm": 9.42, "inner_radius_mm": 9.70, "outer_radius_mm": 12.65}
SEARCH = {"tilt_deg": 7.5, "surface_z_mm": 0.0}
ROBOT = {"kuka-rsi": {"bind_host": "127.0.0.1"}, "ur-rtde": {"host": "127.0.0.1"}, "ros2": {}}


def cell(kind, robot=None, **tables):
    data = {"robot": {"kind": kind, **ROBOT[kind], **(robot or {})}, "parts": dict(PARTS),
            "search": dict(SEARCH), **tables}
    return cell_from_mapping(data, "cell.toml")


@pytest.mark.parametrize("kind", list(ROBOT))
def test_every_link_reads_its_limits_from_robot_limits(kind, tmp_path):
    f = tmp_path / "cell.toml"
    f.write_text(textwrap.dedent(f"""\
        [robot]
        kind = "{kind}"
        [robot.limits]
        max_step_mm = 0.25
        workspace_mm = 30.0
        track_lag_s = 0.1
        [parts]
        peg_radius_mm = 9.42
        inner_radius_mm = 9.70
        outer_radius_mm = 12.65
        [search]
        tilt_deg = 7.5
        surface_z_mm = 0.0
        """))
    c = load_cell(f)
    assert c.robot.limits == GuardLimits(max_step_mm=0.25, workspace_mm=30.0, track_lag_s=0.1)
    assert cell(kind).robot.limits == GuardLimits()  # no table: the one set of defaults


@pytest.mark.parametrize("kind", list(ROBOT))
@pytest.mark.parametrize("key,value,needle", [
    ("max_step_mm", 0.3, "cell.toml: [robot]: max_step_mm has moved: set max_step_mm in [robot.limits]"),
    ("track_lag_cycles", 5, "track_lag_cycles has moved: set track_lag_s in [robot.limits], in seconds "
                            "(cycles x the link's period)"),
    ("track_cycles", 3, "track_cycles has moved: set track_grace_s in [robot.limits], in seconds"),
])
def test_the_old_flat_limit_keys_say_where_they_moved(kind, key, value, needle):
    with pytest.raises(PegtubeError) as exc:
        cell(kind, {key: value})
    assert needle in str(exc.value) and "\n" not in str(exc.value)


@pytest.mark.parametrize("limits,needle", [
    ({"max_step_mm": -1.0}, "cell.toml: [robot.limits]: max_step_mm=-1.0 is out of range; allowed: a finite "
                            "number with 0 < value <= 10000"),
    ({"max_tilt_deg": 60}, "max_tilt_deg=60 is out of range; allowed: a finite number with 0 < value <= 45"),
    ({"track_grace_s": 0}, "track_grace_s=0 is out of range; allowed: a finite number with 0 < value <= 1"),
    ({"track_lag_s": "0.06"}, "track_lag_s='0.06' is not a number"),
    ({"max_stp_mm": 1}, "cell.toml: [robot.limits]: unknown keys ['max_stp_mm']; allowed: max_speed_mm_s, "),
])
def test_a_bad_limit_is_one_line_naming_the_value_and_the_range(limits, needle):
    for kind in ROBOT:
        with pytest.raises(PegtubeError) as exc:
            cell(kind, {"limits": limits})
        assert needle in str(exc.value)


@pytest.mark.parametrize("period_s,lag,count",
                         [(0.012, 5, 3), (0.008, 8, 4), (0.004, 15, 8), (0.002, 30, 16)])
def test_the_tracking_times_are_whole_cycles_of_the_links_period(period_s, lag, count):
    """12 ms (RSI's IPO) and 8 ms (RTDE at 125 Hz) keep the counts the links had (5 / 3 and 8 / 4);
    at 2 ms (an e-Series at 500 Hz) the robot may lag as long as at 8 ms, not 4 times less."""
    assert GuardLimits().tracking_cycles(period_s) == (lag, count)
    start = ToolPose(0.0, 0.0, 0.0)
    guard = LinkGuard(start, GuardLimits(), period_s, RobotError)
    off = ToolPose(3.0, 0.0, 0.0)  # 3 mm from every set-point, still: off track, no runaway
    n = 0
    with pytest.raises(RobotError, match="does not follow"):
        while n < 100:
            n += 1
            guard.next_setpoint(start, start)
            guard.measured(off, off)
    assert n == count and n * period_s >= GuardLimits().track_grace_s > (n - 1) * period_s


def test_one_default_for_every_link_setting():
    """The settings the CLI and the cell file used to default differently, and the peers' defaults."""
    from pegtube.robots.robot_files import rsi_ethernet_config
    from pegtube.sim.peers import RsiControllerEmulator, RtdeControllerEmulator

    rsi = cell("kuka-rsi").robot
    assert rsi.sentype == "PEGTUBE" and f"<SENTYPE>{rsi.sentype}</SENTYPE>" in rsi_ethernet_config(rsi)
    assert rsi.vertical_abc_deg == (0.0, 180.0, 0.0)  # a tool pointing down, as the other links'
    assert all(cfg().timeout_s == 0.5 for cfg in LINK_CONFIGS.values())
    assert cell("ur-rtde").robot.vertical_rotvec == (math.pi, 0.0, 0.0)
    assert cell("ros2").robot.vertical_quat_xyzw == (1.0, 0.0, 0.0, 0.0)
    krc = inspect.signature(RsiControllerEmulator).parameters
    assert [krc[k].default for k in ("vertical_abc_deg", "mode", "sentype")] == [
        rsi.vertical_abc_deg, rsi.mode, rsi.sentype]
    ur = inspect.signature(RtdeControllerEmulator).parameters
    assert ur["vertical_rotvec"].default == default_of(RtdeConfig, "vertical_rotvec")


def test_a_cell_is_its_configuration_wherever_it_was_read_from():
    a = cell("kuka-rsi")
    b = cell_from_mapping({"robot": {"kind": "kuka-rsi", **to_mapping(a.robot)}, "parts": dict(PARTS),
                           "search": dict(SEARCH)}, "another.toml")
    assert a == b and a.source != b.source


@pytest.mark.parametrize("parts,needle", [
    ({"inner_radius_mm": 9.7, "outer_radius_mm": 12.65}, "cell.toml: [parts]: peg_radius_mm is required"),
    ({**PARTS, "plate": True}, "plate = true has no outer rim: remove outer_radius_mm"),
    ({"peg_radius_mm": 9.42, "inner_radius_mm": 9.7}, "outer_radius_mm is required (or plate = true)"),
    ({**PARTS, "chamfer_mm": "0.5"}, "chamfer_mm='0.5' is not a number"),
    ({**PARTS, "colour": "red"}, "cell.toml: [parts]: unknown keys ['colour']; allowed: chamfer_angle_deg"),
])
def test_parts_table_errors(parts, needle):
    with pytest.raises(PegtubeError) as exc:
        cell_from_mapping({"robot": {"kind": "ros2"}, "parts": parts, "search": dict(SEARCH)}, "cell.toml")
    assert needle in str(exc.value)


def test_tables_missing_or_unknown_and_empty_strings_for_none():
    with pytest.raises(PegtubeError, match=r"^cell.toml: \[parts\] is missing$"):
        cell_from_mapping({"robot": {"kind": "ros2"}, "search": dict(SEARCH)}, "cell.toml")
    with pytest.raises(PegtubeError, match=r"unknown keys \['rbot'\]; allowed: ft, parts, robot, search"):
        cell_from_mapping({"rbot": {}, "robot": {"kind": "ros2"}, "parts": PARTS, "search": SEARCH}, "c")
    c = cell("kuka-rsi", {"controller_host": "", "stop_tag": ""},
             ft={"kind": "onrobot", "counts_per_force": 1e4, "counts_per_torque": 1e5,
                 "filter_cutoff_hz": ""})
    assert c.robot.controller_host is None and c.robot.stop_tag is None and c.ft.filter_cutoff_hz is None
    assert c.robot.force_tag is None  # the force comes from [ft]


def test_every_link_is_configured_by_construction_and_connects_with_connect():
    """Construction does nothing on the network; connect() does the handshake; a failed connect
    closes the link; a link is used only while connected."""
    rtde = make_link(cell("ur-rtde", {"port": 1, "timeout_s": 0.5}), simulated_time=True)
    ros2 = make_link(cell("ros2"), simulated_time=True)
    assert isinstance(rtde, RtdeRobot) and isinstance(ros2, Ros2Robot)  # nothing reached, nothing raised
    for robot, error in ((rtde, RtdeError), (ros2, Ros2Error)):
        with pytest.raises(error, match="not connected: call connect"):
            robot.read_pose()
    with pytest.raises(RtdeError, match="cannot reach the RTDE server"):
        rtde.connect()
    with pytest.raises(RtdeError, match="the RTDE link is closed"):
        rtde.connect()
    ros2.close()  # never connected: nothing to end
    with pytest.raises(Ros2Error, match="closed"):
        ros2.connect()


def test_a_goal_gets_the_nodes_robot_with_its_limits():
    from pegtube.robots.ros2_action import cell_from_goal

    node = Ros2Config(rate_hz=100.0, limits=GuardLimits(max_step_mm=0.2))
    c = cell_from_goal("[parts]\npeg_radius_mm = 9.42\ninner_radius_mm = 9.70\nouter_radius_mm = 12.65\n"
                       "[search]\ntilt_deg = 7.5\nsurface_z_mm = 0.0\n", node)
    assert c.robot == node
