"""The insertion controller against a scripted fake robot: the nominal path, every failure branch,
and every injected fault. The fake's true force (its contact spring) is checked against the
budget in each case: the limit plus 25 %.
"""

import json
import math

import numpy as np
import pytest

import pegtube as pt
from fakes import FakeRobot
from pegtube.control import (
    FaultKind,
    InsertionConfig,
    InsertionController,
    Robot,
    SafetyConfig,
    ToolPose,
)
from pegtube.control.phase import PHASE_IDS
from pegtube.sim.faults import Faults, FaultyRobot

PEG, TUBE = pt.Peg(9.42), pt.Tube(9.70, 12.65)
CFG = InsertionConfig(rotation_time_s=3.0, surface_z_mm=0.0)
BUDGET_N = 1.25 * CFG.safety.force_limit_n
FIG5 = (-7.53, -7.2, 3.0)


def run(robot, cfg=CFG, **kw):
    ctrl = InsertionController(robot, PEG, TUBE, cfg, **kw)
    return ctrl, ctrl.run()


def test_fake_satisfies_the_protocol():
    assert isinstance(FakeRobot(PEG, TUBE, (0, 0, 3)), Robot)


def test_nominal_search_and_insert_beyond_the_safe_offset_with_evidence():
    robot = FakeRobot(PEG, TUBE, FIG5)
    ctrl, res = run(robot)
    assert res.success and res.outcome == "inserted" and res.searches == 1 and res.fault is None
    # the fake's only compliance is the contact spring: the kinematic depth lags the force
    assert abs(res.hole_direction_deg - pt.hole_direction_deg(FIG5[:2])) < 0.5
    assert np.hypot(*robot.xy) < TUBE.inner_radius_mm - PEG.radius_mm
    assert robot.pose.z_mm == pytest.approx(-CFG.insert_depth_mm, abs=0.1)
    names = [p.name for p in res.phases]
    assert names == ["tare", "approach", "tare", "descend", "settle", "rotate", "locate", "straighten",
                     "advance", "insert", "verify"]
    ev = res.evidence
    assert ev.surface_contact is not None and ev.walls is not None
    lo, hi = ev.surface_contact.expected_mm
    assert lo <= ev.surface_contact.height_mm <= hi + 1e-9
    assert ev.depth_below_surface_mm is not None and ev.depth_below_surface_mm >= CFG.insert_depth_mm - 0.1
    assert ev.walls.ok and ev.proven
    # two walls, 2 x 0.28 mm apart plus the deflection at the 2 N threshold (50 N/mm: 0.04 mm a side)
    assert ev.walls.span_mm == pytest.approx(0.56 + 0.08, abs=0.08)
    assert len(res.profile["alpha_deg"]) == round(3.0 / robot.period_s)
    assert json.loads(json.dumps(res.to_dict()))["success"] is True
    assert ctrl.known_hole_xy_mm is not None
    assert res.calibration["tare"]["force_noise_n"] == pytest.approx(0.05, rel=0.5)
    assert robot.peak_true_force_n < BUDGET_N


def test_stiffness_compensated_depth_removes_the_compliance_skew():
    cfg = InsertionConfig(rotation_time_s=3.0, surface_z_mm=0.0, tool_stiffness_n_per_mm=200.0)
    plain = run(FakeRobot(PEG, TUBE, FIG5))[1]
    comp = run(FakeRobot(PEG, TUBE, FIG5), cfg)[1]
    true = pt.hole_direction_deg(FIG5[:2])
    assert abs(comp.hole_direction_deg - true) < 0.1 < abs(plain.hole_direction_deg - true)
    np.testing.assert_allclose(comp.estimated_offset_mm, FIG5[:2], atol=0.03)


def test_remembered_hole_is_used_for_the_next_peg_and_rechecked_with_a_guarded_move():
    robot = FakeRobot(PEG, TUBE, FIG5)
    ctrl, first = run(robot)
    assert first.success
    robot.pose = ToolPose(5.0, 4.0, 3.0)  # the next peg, picked up elsewhere
    second = ctrl.run()
    assert second.success and second.used_known_hole and second.searches == 0, second.outcome
    assert second.evidence.walls.ok
    # a wrong memory: the guarded move hits the surface and the search runs instead
    ctrl.known_hole_xy_mm = (4.0, 4.0)
    robot.pose = ToolPose(5.0, 4.0, 3.0)
    third = ctrl.run()
    assert third.success and not third.used_known_hole and third.searches == 1
    assert any("hit the tube surface" in line for line in third.log)


def test_peg_that_enters_without_touching_is_inserted_only_with_the_walls_as_evidence():
    # a loose tube: the tilted peg's whole cap gets below the surface before its side touches
    loose = pt.Tube(10.5, 13.5)
    robot = FakeRobot(PEG, loose, (0.05, 0.0, 3.0))
    res = InsertionController(robot, PEG, loose, CFG).run()
    assert res.success and res.entered_without_touching and res.searches == 0, res.outcome
    assert "rotate" not in [p.name for p in res.phases]
    assert res.evidence.walls.span_mm == pytest.approx(2 * (10.5 - 9.42) + 0.08, abs=0.1)
    assert res.evidence.surface_contact is None and "entered without touching" in res.outcome


def test_touch_off_finds_the_surface_when_it_is_not_given():
    robot = FakeRobot(PEG, TUBE, (-7.53, -7.2, 6.0))
    ctrl, res = run(robot, InsertionConfig(rotation_time_s=3.0))  # surface_z_mm=None
    assert res.success, res.outcome
    assert "touch-off" in [p.name for p in res.phases]
    assert res.evidence.touch_off_surface_z_mm == pytest.approx(0.0, abs=0.05)
    assert ctrl.motion.state.surface_z_mm == pytest.approx(0.0, abs=0.05)
    assert robot.peak_true_force_n < BUDGET_N


def test_touch_off_over_nothing_gives_up_within_its_travel():
    robot = FakeRobot(PEG, TUBE, (-7.53, -7.2, 6.0), tube_present=False)
    _, res = run(robot, InsertionConfig(rotation_time_s=3.0, touch_off_travel_mm=8.0))
    assert not res.success and res.fault == FaultKind.NO_CONTACT
    assert "no surface within 8 mm" in res.outcome
    assert robot.pose.z_mm > -2.5  # it stopped at the end of its travel, then backed off


def test_wrong_surface_height_is_caught_by_the_geometry_before_any_force():
    # told the surface is 2.5 mm lower than it is: the approach itself runs into the face, slowly
    robot = FakeRobot(PEG, TUBE, (-7.53, -7.2, 6.0))
    _, res = run(robot, InsertionConfig(rotation_time_s=3.0, surface_z_mm=-2.5))
    assert not res.success and res.fault in (FaultKind.BAD_CONTACT, FaultKind.NO_CONTACT), res.outcome
    assert robot.peak_true_force_n < BUDGET_N


def test_a_tube_that_is_not_there_is_never_reported_inserted():
    robot = FakeRobot(PEG, TUBE, FIG5, tube_present=False)
    _, res = run(robot)
    assert not res.success and res.fault == FaultKind.NOT_PROVEN
    assert "no wall" in res.outcome


def test_force_limit_retracts_and_reports():
    robot = FakeRobot(PEG, TUBE, FIG5, force_spike_at_s=2.0)
    _, res = run(robot)
    assert not res.success and res.fault == FaultKind.FORCE_LIMIT and res.outcome.startswith("force limit")
    assert res.phases[-1].name == "retract" and robot.pose.z_mm > CFG.approach_height_mm


def test_a_robot_that_ignores_its_commands_is_stopped_by_the_tracking_check():
    robot = FakeRobot(PEG, TUBE, FIG5, frozen=True)
    _, res = run(robot)
    assert not res.success and res.fault == FaultKind.TRACKING
    assert "does not follow its commands" in res.outcome
    assert res.robot_time_s < 1.5  # within a few cycles of the first move, not after a timeout


def test_hole_not_found_within_the_radius_searches_again_then_gives_up():
    robot = FakeRobot(PEG, TUBE, FIG5, plugged=True)
    _, res = run(robot, InsertionConfig(rotation_time_s=2.0, max_searches=2, surface_z_mm=0.0))
    assert not res.success and res.outcome == "hole not found after 2 searches"
    assert res.searches == 2  # what the outcome says (the third touch-down searched nothing)
    assert res.fault == FaultKind.NOT_FOUND
    assert sum("searching again" in line for line in res.log) == 2
    assert [p.name for p in res.phases].count("rotate") == 2


def test_workspace_limit():
    robot = FakeRobot(PEG, TUBE, FIG5, plugged=True)
    cfg = InsertionConfig(rotation_time_s=2.0, surface_z_mm=0.0,
                          safety=SafetyConfig(workspace_radius_mm=5.0))
    _, res = run(robot, cfg)
    assert not res.success and res.fault == FaultKind.WORKSPACE and "workspace limit" in res.outcome


# --- injected faults: each stops safely, within the force budget, and is never "inserted" -------
@pytest.mark.parametrize("faults,kind,needle", [
    (Faults(ft_nan_at_s=0.0), FaultKind.SENSOR, "not finite"),
    (Faults(ft_nan_at_s=2.5), FaultKind.SENSOR, "not finite"),
    (Faults(ft_freeze_at_s=0.0), FaultKind.SENSOR, "no noise at all"),
    (Faults(ft_zero=True), FaultKind.SENSOR, "no noise at all"),
    (Faults(ft_freeze_at_s=1.3, ft_freeze_for_s=0.5), FaultKind.SENSOR, "frozen"),
    (Faults(ft_freeze_at_s=2.5, ft_freeze_for_s=0.5), FaultKind.SENSOR, "frozen"),
    (Faults(ft_raise_at_s=2.5), FaultKind.ROBOT_ERROR, "F/T driver error"),
    (Faults(clock_stop_at_s=2.5), FaultKind.CLOCK, "clock did not advance"),
    (Faults(stall_at_s=1.2), FaultKind.TRACKING, "does not follow"),
    (Faults(partial_motion=0.5), FaultKind.TRACKING, "does not follow"),
    (Faults(ft_dropout_prob=1.0, ft_dropout_cycles=20), FaultKind.SENSOR, "ms old"),
])
def test_injected_fault_stops_safely(faults, kind, needle):
    fake = FakeRobot(PEG, TUBE, FIG5)
    _, res = run(FaultyRobot(fake, faults, seed=1))
    assert not res.success and res.fault == kind, res.outcome
    assert needle in res.outcome
    assert fake.peak_true_force_n < BUDGET_N
    assert res.robot_time_s < 8.0  # it stopped, it did not run into a timeout


@pytest.mark.parametrize("faults", [Faults(ft_spike_prob=0.01, ft_spike_n=30.0),
                                    Faults(ft_dropout_prob=0.01, ft_dropout_cycles=3)])
def test_spikes_and_short_dropouts_are_ridden_out(faults):
    fake = FakeRobot(PEG, TUBE, FIG5)
    _, res = run(FaultyRobot(fake, faults, seed=3))
    assert res.success, res.outcome
    assert fake.peak_true_force_n < BUDGET_N


def test_a_sensor_that_raises_mid_rotation_ends_in_a_retract_and_a_result():
    fake = FakeRobot(PEG, TUBE, FIG5)
    _, res = run(FaultyRobot(fake, Faults(ft_raise_at_s=2.5), seed=0))
    assert res.fault == FaultKind.ROBOT_ERROR and "phase rotate" in res.outcome
    assert res.phases[-1].name == "retract" and fake.pose.z_mm > CFG.approach_height_mm


def test_a_frozen_clock_cannot_hang_the_episode():
    fake = FakeRobot(PEG, TUBE, FIG5)
    _, res = run(FaultyRobot(fake, Faults(clock_stop_at_s=2.5), seed=0))
    assert res.fault == FaultKind.CLOCK
    assert fake.t < 3.0  # a handful of cycles after the clock stopped


def test_a_non_finite_pose_stops_without_moving():
    fake = FakeRobot(PEG, TUBE, (math.nan, 0.0, 3.0))
    _, res = run(fake)
    assert not res.success and res.fault == FaultKind.POSE and fake.commands == 0


# --- configuration -------------------------------------------------------------------------------
@pytest.mark.parametrize("kwargs,needle", [
    ({"advance_speed_mm_s": 0}, "advance_speed_mm_s=0 is out of range"),
    ({"method": "fancy"}, "method='fancy' is unknown"),
    ({"tilt_deg": 50}, "tilt_deg=50 is out of range"),
    ({"touch_force_n": 6.0}, "touch_force_n=6 must be smaller than contact_force_n=5"),
    ({"insert_force_n": 30.0}, "insert_force_n=30 must be smaller than the jam_force_n=25"),
    ({"max_searches": 1.5}, "max_searches=1.5 is not an integer"),
    ({"surface_z_mm": float("nan")}, "surface_z_mm=nan"),
    ({"use_offset": "yes"}, "use_offset='yes' is not a boolean"),
    ({"rotation_stop": "early"}, "rotation_stop='early' is unknown"),
    ({"fast_descent": 1}, "fast_descent=1 is not a boolean"),
    ({"settle_time_s": -0.1}, "settle_time_s=-0.1 is out of range"),
    ({"approach_turn_deg_s": 400.0}, "approach_turn_deg_s=400 exceeds safety.max_turn_deg_s=180"),
])
def test_bad_config_is_refused_on_construction(kwargs, needle):
    with pytest.raises(pt.PegtubeError, match=needle):
        InsertionConfig(**kwargs)


def test_speeds_beyond_the_force_budget_are_refused_with_the_budget_named():
    cfg = InsertionConfig(surface_z_mm=0.0, descent_speed_mm_s=10.0)
    with pytest.raises(pt.PegtubeError, match="descent_speed_mm_s=10 exceeds the force budget"):
        InsertionController(FakeRobot(PEG, TUBE, FIG5), PEG, TUBE, cfg)


@pytest.mark.parametrize("kwargs,needle", [
    ({"admittance_damping_n_s_per_mm": 1.0},
     r"admittance_damping_n_s_per_mm=1 makes the force loop unstable at 200 N/mm and a 12\.0 ms cycle "
     r"\(loop gain k dt / B = 2\.40, must be < 2\): allowed > 1\.2"),
    ({"insert_speed_mm_s": 20.0},
     r"insert_speed_mm_s=20 with insert_force_n=16 makes the insertion's force loop unstable .* "
     r"allowed insert_speed_mm_s < 13\.3"),
])
def test_an_unstable_force_loop_is_refused_with_the_bound_named(kwargs, needle):
    """k dt / B < 2 or the contact force error grows every cycle (the simulated peg bounced at
    B = 0.5): the bound depends on the robot's cycle, so it is checked when the controller is built."""
    cfg = InsertionConfig(surface_z_mm=0.0, **kwargs)
    with pytest.raises(pt.PegtubeError, match=needle):
        InsertionController(FakeRobot(PEG, TUBE, FIG5), PEG, TUBE, cfg)


@pytest.mark.slow
def test_the_force_loop_bound_is_real_in_the_simulated_cell():
    """Inside the bound (B = 1.5 > 1.2 N s/mm) the rim is held at a steady 5 N; beyond it (B = 0.8,
    checked with the guard bypassed) the loop rings in the turn (the force's s.d. 1.6 against
    4.7 N, measured) and the true force rises (17.4 against 26.2 N; 43.0 N before the flat-face
    loops stopped pushing on into a rise the spike guard holds back, which now also holds a
    ringing loop's worst pushes: docs/design-notes.md#held-rise)."""
    from pegtube.control.phase import PHASE_IDS
    from pegtube.control.safety import ForceBudget
    from pegtube.sim import run_episode

    def episode(b):
        res = run_episode(PEG, TUBE, FIG5[:2], tilt_deg=7.5, seed=1,
                          insertion=InsertionConfig(admittance_damping_n_s_per_mm=b, rotation_time_s=3.0))
        fz, ph = np.asarray(res.trace["fz_filtered_n"]), np.asarray(res.trace["phase"])
        return res.extra["peak_true_force_n"], float(fz[ph == PHASE_IDS["rotate"]].std())

    ok_peak, ok_std = episode(1.5)
    real = ForceBudget.check_loops
    try:
        ForceBudget.check_loops = lambda self, cfg: None  # type: ignore[method-assign]
        bad_peak, bad_std = episode(0.8)
    finally:
        ForceBudget.check_loops = real  # type: ignore[method-assign]
    assert ok_peak < 25.0 and bad_peak > 1.3 * ok_peak and bad_std > 2.0 * ok_std


def test_config_from_a_mapping_names_the_table_and_key():
    cfg = InsertionConfig.from_mapping({"tilt_deg": 5.0, "safety": {"force_limit_n": 30.0}})
    assert cfg.tilt_deg == 5.0 and cfg.safety.force_limit_n == 30.0
    with pytest.raises(pt.PegtubeError, match=r"search\.safety: unknown keys \['force_limt_n'\]"):
        InsertionConfig.from_mapping({"safety": {"force_limt_n": 30.0}}, "search")
    with pytest.raises(pt.PegtubeError, match=r"tilt_deg='7\.5' is not a number"):
        InsertionConfig.from_mapping({"tilt_deg": "7.5"})


def test_stepping_off_a_burr_on_the_face_is_not_the_hole():
    """Off a 0.12 mm raised band the peg hangs in the air for longer than the drop's debounce.

    The force is gone as it would be over the hole, but the peg does not sink below the face: the
    advance goes on to the real hole and the insertion is proven.
    """
    fake = FakeRobot(PEG, TUBE, FIG5, burr=(5.0, 6.5, 0.12))
    ctrl, res = run(fake)
    assert res.success, res.outcome
    xy = res.evidence.hole_found.xy_mm
    assert math.hypot(*xy) < TUBE.inner_radius_mm - PEG.radius_mm + 0.05
    low = [f for f, ph in zip(res.trace["fz_filtered_n"], res.trace["phase"], strict=True)
           if ph == PHASE_IDS["advance"] and f < CFG.drop_force_frac * CFG.contact_force_n]
    assert len(low) >= 2 * ctrl.motion.drop_cycles  # the test did lift the peg off for long enough


def _advance_speeds_mm_s(res):
    """Lateral speeds of the commanded path between cycles of the advance phase [mm/s]."""
    t, x, y, ph = (np.asarray(res.trace[k]) for k in ("time_s", "x_mm", "y_mm", "phase"))
    sel = np.flatnonzero(ph == PHASE_IDS["advance"])
    sel = sel[np.diff(sel, append=-1) == 1]  # consecutive advance cycles
    return np.hypot(x[sel + 1] - x[sel], y[sel + 1] - y[sel]) / (t[sel + 1] - t[sel])


@pytest.mark.parametrize("confidence,fast", [(1.0, True), (0.6, False)])
def test_the_advance_moves_fast_only_toward_a_confident_estimate(monkeypatch, confidence, fast):
    """Fast across the face toward the fitted position only if the estimate is trusted: a wrong
    one's path can cross the hole, where the peg drops in and meets the far wall at that speed."""
    import pegtube.control.strategies.depth as depth

    real = depth.locate

    def with_confidence(*a, **kw):
        est = real(*a, **kw)
        return pt.HoleEstimate(**{**est.__dict__, "confidence": confidence})

    monkeypatch.setattr(depth, "locate", with_confidence)
    _, res = run(FakeRobot(PEG, TUBE, FIG5))
    assert res.success, res.outcome
    top = float(np.max(_advance_speeds_mm_s(res)))
    if fast:
        assert top == pytest.approx(CFG.move_speed_mm_s, rel=0.05) and "slow_advances" not in res.extra
    else:
        assert top <= CFG.advance_speed_mm_s * 1.05 and res.extra["slow_advances"] == 1


def test_a_fast_descent_moves_at_the_descent_speed_in_free_space_and_touches_down_in_budget():
    """The force loop alone descends at F_desired / B (1.67 mm/s); ``fast_descent`` at the
    descent speed, which the force budget bounds, until the touch force."""
    def descent(cfg):
        fake = FakeRobot(PEG, TUBE, FIG5)
        _, res = run(fake, cfg)
        t, z, ph = (np.asarray(res.trace[k]) for k in ("time_s", "z_mm", "phase"))
        sel = np.flatnonzero(ph == PHASE_IDS["descend"])
        v = -np.diff(z[sel]) / np.diff(t[sel])
        return res, float(np.max(v)), float(t[sel[-1]] - t[sel[0]])

    _, slow_v, slow_t = descent(CFG)
    fast_cfg = InsertionConfig(rotation_time_s=3.0, surface_z_mm=0.0, fast_descent=True,
                               descent_speed_mm_s=3.4)
    fast_res, fast_v, fast_t = descent(fast_cfg)
    assert slow_v == pytest.approx(CFG.contact_force_n / CFG.admittance_damping_n_s_per_mm, rel=0.05)
    assert fast_v == pytest.approx(3.4, rel=0.02) and fast_t < 0.7 * slow_t
    assert fast_res.success and fast_res.peak_force_n < BUDGET_N
    lo, hi = fast_res.evidence.surface_contact.expected_mm
    assert lo - 0.05 <= fast_res.evidence.surface_contact.height_mm <= hi + 0.05


PROVE_IN = InsertionConfig(rotation_time_s=3.0, surface_z_mm=0.0, prove_while_inserting=True)


def test_walls_probed_during_the_insertion_are_the_same_proof_in_less_time():
    """``prove_while_inserting``: the probes run across the axis while the push goes on along it;
    the same walls, the same span, judged the same way, and the proof's time is saved."""
    _, after = run(FakeRobot(PEG, TUBE, FIG5))
    fake = FakeRobot(PEG, TUBE, FIG5)
    _, during = run(fake, PROVE_IN)
    assert after.success and during.success, (after.outcome, during.outcome)
    a, d = after.evidence.walls, during.evidence.walls
    assert d is not None and a is not None
    assert d.during_insertion and not a.during_insertion and during.evidence.proven
    assert d.span_mm == pytest.approx(a.span_mm, abs=0.03)
    assert d.chord_mm == pytest.approx(a.chord_mm, abs=0.03)
    assert during.evidence.depth_below_surface_mm >= CFG.insert_depth_mm - 0.1
    assert np.hypot(*fake.xy) < TUBE.inner_radius_mm - PEG.radius_mm  # it ends centred, in the bore
    t = lambda r, *names: sum(r.phase_times_s().get(n, 0.0) for n in names)  # noqa: E731
    assert t(during, "insert", "verify") < t(after, "insert", "verify") - 0.5
    assert t(during, "verify") < 0.05 and "probed during the insertion" in during.log[-1]
    # the probes started only once the peg was 3 mm in
    z, ph = np.asarray(during.trace["z_mm"]), np.asarray(during.trace["phase"])
    x, y = np.asarray(during.trace["x_mm"]), np.asarray(during.trace["y_mm"])
    ins = np.flatnonzero(ph == PHASE_IDS["insert"])
    moved = ins[np.hypot(x[ins] - x[ins[0]], y[ins] - y[ins[0]]) > 0.01]
    assert moved.size and z[moved[0]] < -3.0 + 0.2
    assert fake.peak_true_force_n < BUDGET_N


def test_walls_probed_during_the_insertion_still_refuse_a_missing_tube():
    _, res = run(FakeRobot(PEG, TUBE, FIG5, tube_present=False), PROVE_IN)
    assert not res.success and res.fault == FaultKind.NOT_PROVEN and "no wall" in res.outcome
    assert res.evidence.walls.during_insertion and res.evidence.walls.missing


def test_a_quick_straightening_is_slowed_only_near_the_axis():
    """``straighten_time_s`` 0.3 s, but no quicker than 0.6 s where the estimate puts the peg within
    r / 4 of the axis (or gives no offset): there the rim drops into the bore's mouth as the peg
    turns upright (MuJoCo: 0.3 s jammed a start 0.79 mm out at 38.6 N, 1 in 200)."""
    quick = InsertionConfig(rotation_time_s=3.0, surface_z_mm=0.0, straighten_time_s=0.3)

    def tilt_back_s(res):
        t, ph, tilt = (np.asarray(res.trace[k]) for k in ("time_s", "phase", "tilt_deg"))
        sel = np.flatnonzero((ph == PHASE_IDS["straighten"]) & (tilt > 1e-6))
        return float(t[sel[-1]] - t[sel[0]]) + 0.012

    _, far = run(FakeRobot(PEG, TUBE, FIG5), quick)
    _, near = run(FakeRobot(PEG, TUBE, (0.8, 0.3, 3.0)), quick)
    assert far.success and near.success, (far.outcome, near.outcome)
    off = near.estimated_offset_mm
    assert off is None or math.hypot(*off) < 0.25 * PEG.radius_mm
    assert tilt_back_s(far) == pytest.approx(0.3, abs=0.03)
    assert tilt_back_s(near) == pytest.approx(0.6, abs=0.03)


@pytest.mark.parametrize("fault,kind,needle", [
    ({"ft_nan_at_s": 0.45}, FaultKind.SENSOR, "not finite"),
    ({"ft_freeze_at_s": 0.45, "ft_freeze_for_s": 0.5}, FaultKind.SENSOR, "frozen"),
    ({"stall_at_s": 0.45}, FaultKind.TRACKING, "does not follow"),
    ({"ft_raise_at_s": 0.45}, FaultKind.ROBOT_ERROR, "F/T driver error"),
])
def test_a_fault_while_the_walls_are_probed_during_the_insertion_stops_it(fault, kind, needle):
    """The probes run 0.37 s into the insertion on (3 mm at 8 mm/s): a fault 0.45 s in hits them."""
    _, clean = run(FakeRobot(PEG, TUBE, FIG5), PROVE_IN)
    t_insert = next(p.start_s for p in clean.phases if p.name == "insert")
    fake = FakeRobot(PEG, TUBE, FIG5)
    shifted = {k: (v + t_insert if k.endswith("_at_s") else v) for k, v in fault.items()}
    _, res = run(FaultyRobot(fake, Faults(**shifted), seed=1), PROVE_IN)
    assert not res.success and res.fault == kind and needle in res.outcome, res.outcome
    assert res.evidence.walls is None and not res.evidence.proven
    assert fake.peak_true_force_n < BUDGET_N
