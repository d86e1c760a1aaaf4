"""The UR RTDE adapter against a real protocol peer (RTDE v2 over TCP on 127.0.0.1)."""

import math

import numpy as np
import pytest

import pegtube as pt
from pegtube.control import InsertionController
from pegtube.robots import RtdeConfig, RtdeControllerEmulator, RtdeError, RtdeRobot
from pegtube.robots.ur_rtde import rot_from_rotvec, rotvec_from_rot
from pegtube.sim import CellConfig, SimCell

PEG, TUBE = pt.Peg(9.42), pt.Tube(9.70, 12.65)


def test_rotvec_round_trip_including_half_turns():
    rng = np.random.default_rng(1)
    for _ in range(300):
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        ang = rng.choice([rng.uniform(0, math.pi), math.pi - rng.uniform(0, 1e-8), 0.0])
        R = rot_from_rotvec(axis * ang)
        np.testing.assert_allclose(rot_from_rotvec(rotvec_from_rot(R)), R, atol=1e-7)


def test_full_episode_through_rtde():
    cell = SimCell(PEG, TUBE, (-7.53, -7.2, 3.0), CellConfig(), seed=5)
    peer = RtdeControllerEmulator(cell).start()
    try:
        with RtdeRobot(RtdeConfig(host="127.0.0.1", port=peer.address[1], frequency_hz=1 / 0.012,
                                  timeout_s=5.0, max_step_mm=1.0)) as robot:
            assert robot.read_pose().z_mm == pytest.approx(cell.read_pose().z_mm, abs=1e-6)
            res = InsertionController(robot, PEG, TUBE).run()
    finally:
        peer.stop()
    assert peer.error is None and peer.packages > 500
    assert res.success, res.outcome
    final = cell.true_tcp_mm()
    assert math.hypot(final[0], final[1]) < TUBE.inner_radius_mm - PEG.radius_mm + 0.05


def test_unreachable_controller():
    with pytest.raises(RtdeError, match="cannot reach the RTDE server"):
        RtdeRobot(RtdeConfig(host="127.0.0.1", port=1, timeout_s=0.5))


def _cli(*args):
    import subprocess
    import sys

    return subprocess.run([sys.executable, "-m", "pegtube.cli", *args], capture_output=True, text=True,
                          timeout=300)


PARTS = ["--peg-radius", "9.42", "--inner-radius", "9.70", "--outer-radius", "12.65", "--tilt", "7.5"]


@pytest.mark.parametrize("robot", ["kuka-rsi", "ur-rtde"])
def test_cli_insert_dry_run_matches_the_direct_simulation(robot):
    """The real protocol on loopback changes nothing: same episode as the simulator alone."""
    import json

    from pegtube.sim import run_episode

    proc = _cli("insert", "--robot", robot, "--dry-run", "--timeout", "5", "--json", *PARTS)
    assert proc.returncode == 0, proc.stderr
    rec = json.loads(proc.stdout)
    direct = run_episode(PEG, TUBE, (-7.53, -7.2), seed=0)
    assert rec["success"] and rec["searches"] == direct.searches
    assert rec["robot_time_s"] == pytest.approx(direct.robot_time_s, abs=0.05)
    assert rec["hole_direction_deg"] == pytest.approx(direct.hole_direction_deg, abs=0.05)


def test_cli_insert_link_errors_are_one_line():
    proc = _cli("insert", "--robot", "ur-rtde", "--host", "127.0.0.1", "--port", "1", *PARTS)
    assert proc.returncode == 1 and "robot link failed: cannot reach the RTDE server" in proc.stderr
    assert "Traceback" not in proc.stderr
    proc = _cli("insert", "--robot", "ur-rtde", *PARTS)
    assert proc.returncode == 2 and "needs --host" in proc.stderr
