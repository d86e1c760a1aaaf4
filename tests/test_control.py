"""The insertion controller against a scripted fake robot: the nominal path and every failure branch."""

import json

import numpy as np
import pytest

import pegtube as pt
from fakes import FakeRobot
from pegtube.control import InsertionConfig, InsertionController, Robot, ToolPose

PEG, TUBE = pt.Peg(9.42), pt.Tube(9.70, 12.65)
CFG = InsertionConfig(rotation_time_s=3.0)


def run(robot, cfg=CFG):
    ctrl = InsertionController(robot, PEG, TUBE, cfg)
    return ctrl, ctrl.run()


def test_fake_satisfies_the_protocol():
    assert isinstance(FakeRobot(PEG, TUBE, (0, 0, 3)), Robot)


def test_nominal_search_and_insert_beyond_the_safe_offset():
    robot = FakeRobot(PEG, TUBE, (-7.53, -7.2, 3.0))
    ctrl, res = run(robot)
    assert res.success and res.outcome == "inserted" and res.searches == 1
    # the fake's only compliance is the contact spring: the kinematic depth lags the force
    assert abs(res.hole_direction_deg - pt.hole_direction_deg((-7.53, -7.2))) < 0.5
    assert np.hypot(*robot.xy) < TUBE.inner_radius_mm - PEG.radius_mm
    assert robot.pose.z_mm == pytest.approx(-CFG.insert_depth_mm, abs=0.06)
    names = [p.name for p in res.phases]
    assert names[:4] == ["approach", "descend", "settle", "rotate"] and names[-1] == "insert"
    assert len(res.profile["alpha_deg"]) == round(3.0 / robot.period_s)
    assert json.loads(json.dumps(res.to_dict()))["success"] is True
    assert ctrl.known_hole_xy_mm is not None


def test_stiffness_compensated_depth_removes_the_compliance_skew():
    cfg = InsertionConfig(rotation_time_s=3.0, tool_stiffness_n_per_mm=200.0)
    plain = run(FakeRobot(PEG, TUBE, (-7.53, -7.2, 3.0)))[1]
    comp = run(FakeRobot(PEG, TUBE, (-7.53, -7.2, 3.0)), cfg)[1]
    true = pt.hole_direction_deg((-7.53, -7.2))
    assert abs(comp.hole_direction_deg - true) < 0.05 < abs(plain.hole_direction_deg - true)
    np.testing.assert_allclose(comp.estimated_offset_mm, (-7.53, -7.2), atol=0.02)


def test_remembered_hole_is_used_for_the_next_peg_and_rechecked_with_a_guarded_move():
    robot = FakeRobot(PEG, TUBE, (-7.53, -7.2, 3.0))
    ctrl, first = run(robot)
    assert first.success
    robot.pose = ToolPose(5.0, 4.0, 3.0)  # the next peg, picked up elsewhere
    second = ctrl.run()
    assert second.success and second.used_known_hole and second.searches == 0
    # a wrong memory: the guarded move hits the surface and the search runs instead
    ctrl.known_hole_xy_mm = (4.0, 4.0)
    robot.pose = ToolPose(5.0, 4.0, 3.0)
    third = ctrl.run()
    assert third.success and not third.used_known_hole and third.searches == 1
    assert any("hit the tube surface" in line for line in third.log)


def test_peg_that_enters_without_touching_is_released_without_search():
    # a loose tube: the tilted peg's whole cap gets below the surface before its side touches
    # (in the paper's 0.28 mm tube a 7.5 deg peg always touches the edge first)
    loose = pt.Tube(10.5, 13.5)
    robot = FakeRobot(PEG, loose, (0.05, 0.0, 3.0))
    res = InsertionController(robot, PEG, loose, CFG).run()
    assert res.success and res.entered_without_touching and res.searches == 0
    assert "rotate" not in [p.name for p in res.phases]


def test_force_limit_retracts_and_reports():
    robot = FakeRobot(PEG, TUBE, (-7.53, -7.2, 3.0), force_spike_at_s=2.0)
    _, res = run(robot)
    assert not res.success and res.outcome.startswith("force limit")
    assert res.phases[-1].name == "retract" and robot.pose.z_mm > CFG.approach_height_mm


def test_timeout_when_the_robot_does_not_move():
    robot = FakeRobot(PEG, TUBE, (-7.53, -7.2, 3.0), frozen=True)
    _, res = run(robot)
    assert not res.success and res.outcome.startswith("timeout in phase")


def test_hole_not_found_within_the_radius_searches_again_then_gives_up():
    robot = FakeRobot(PEG, TUBE, (-7.53, -7.2, 3.0), plugged=True)
    _, res = run(robot, InsertionConfig(rotation_time_s=2.0, max_searches=2))
    assert not res.success and res.outcome == "hole not found after 2 searches"
    assert sum("searching again" in line for line in res.log) == 2
    assert [p.name for p in res.phases].count("rotate") == 2


def test_workspace_limit():
    robot = FakeRobot(PEG, TUBE, (-7.53, -7.2, 3.0), plugged=True)
    _, res = run(robot, InsertionConfig(rotation_time_s=2.0, workspace_radius_mm=5.0))
    assert not res.success and res.outcome.startswith("workspace limit")
