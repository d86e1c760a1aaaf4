"""The KUKA RSI adapter against a real protocol peer (XML over UDP on 127.0.0.1).

The peer plays the controller: it streams <Rob> packets from a MuJoCo cell and applies the
adapter's absolute RKorr corrections. A whole search-and-insert episode runs through the link.
"""

import math

import numpy as np
import pytest

import pegtube as pt
from pegtube.control import InsertionController, ToolPose
from pegtube.control.robot import rot_from_tool, tool_from_rot
from pegtube.robots import RsiConfig, RsiControllerEmulator, RsiError, RsiRobot
from pegtube.robots.kuka_rsi import (
    abc_from_rot,
    format_sen,
    parse_rob,
    parse_sen,
    rot_from_abc,
)
from pegtube.sim import CellConfig, SimCell

PEG, TUBE = pt.Peg(9.42), pt.Tube(9.70, 12.65)
VERTICAL = (0.0, 180.0, 0.0)  # a tool pointing down, as on a real flange


def test_abc_round_trip_and_tool_orientation():
    rng = np.random.default_rng(0)
    for _ in range(200):
        a, b, c = rng.uniform(-180, 180), rng.uniform(-89, 89), rng.uniform(-180, 180)
        R = rot_from_abc(a, b, c)
        np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-12)
        np.testing.assert_allclose(rot_from_abc(*abc_from_rot(R)), R, atol=1e-9)
        tilt, az = rng.uniform(0.1, 40), rng.uniform(0, 360)
        t2, a2 = tool_from_rot(rot_from_tool(tilt, az))
        assert t2 == pytest.approx(tilt, abs=1e-9)
        assert (a2 - az + 180) % 360 - 180 == pytest.approx(0, abs=1e-9)
    # no spin: the tool's x axis stays in the vertical plane through the lean
    R = rot_from_tool(7.5, 90.0)
    assert R[:, 2] == pytest.approx([0, math.sin(math.radians(7.5)), math.cos(math.radians(7.5))])


def test_packet_formats():
    ist, fts, ftsf, ipoc = parse_rob('<Rob Type="KUKA"><RIst X="1" Y="2" Z="3" A="4" B="5" C="6"/>'
                                     '<FTS Fx="0.1" Fy="0" Fz="5.5" Tx="0" Ty="0" Tz="0"/>'
                                     "<IPOC>77</IPOC></Rob>")
    assert ist["Z"] == 3 and fts["Fz"] == 5.5 and ftsf is None and ipoc == 77
    korr, ipoc = parse_sen(format_sen((1, 2, 3, 0.1, 0.2, 0.3), 99).decode())
    assert korr == pytest.approx((1, 2, 3, 0.1, 0.2, 0.3)) and ipoc == 99
    with pytest.raises(RsiError, match="not an RSI robot packet"):
        parse_rob("<Rob><IPOC>1</IPOC></Rob>")


def test_full_episode_through_the_rsi_link():
    cell = SimCell(PEG, TUBE, (-7.53, -7.2, 3.0), CellConfig(), seed=3)
    with RsiRobot(RsiConfig(bind_host="127.0.0.1", bind_port=0, vertical_abc_deg=VERTICAL,
                            timeout_s=5.0, max_step_mm=1.0)) as robot:
        peer = RsiControllerEmulator(cell, robot.address, VERTICAL).start()
        try:
            robot.connect()
            assert robot.read_pose().z_mm == pytest.approx(cell.read_pose().z_mm, abs=1e-3)
            res = InsertionController(robot, PEG, TUBE).run()
        finally:
            peer.stop()
    assert peer.error is None and peer.packets > 500
    assert res.success, res.outcome
    final = cell.true_tcp_mm()
    assert math.hypot(final[0], final[1]) < TUBE.inner_radius_mm - PEG.radius_mm + 0.05
    assert res.robot_time_s == pytest.approx(cell.time_s(), abs=0.05)


def test_step_limit_and_missing_controller():
    cell = SimCell(PEG, TUBE, (20.0, 0.0, 5.0), CellConfig().ideal(), seed=0)
    with RsiRobot(RsiConfig(bind_host="127.0.0.1", bind_port=0, timeout_s=2.0, max_step_mm=0.1)) as robot:
        peer = RsiControllerEmulator(cell, robot.address).start()
        try:
            robot.connect()
            p = robot.read_pose()
            robot.command(ToolPose(p.x_mm, p.y_mm, p.z_mm + 10.0))  # a 10 mm jump requested
            for _ in range(5):
                robot.cycle()
            moved = robot.read_pose().z_mm - p.z_mm
        finally:
            peer.stop()
    assert 0.2 < moved < 0.5 + 1e-6  # at most 0.1 mm per cycle reached the robot
    with RsiRobot(RsiConfig(bind_host="127.0.0.1", bind_port=0, timeout_s=0.2)) as lonely, \
            pytest.raises(RsiError, match="no RSI packet within"):
        lonely.connect()
