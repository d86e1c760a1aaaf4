"""The safety checks one by one: each catches its fault and lets normal readings through."""

import math

import numpy as np
import pytest

import pegtube as pt
from pegtube.control import Abort, FaultKind, ForceBudget, InsertionConfig, SafetyConfig, ToolPose, Wrench
from pegtube.control.calibration import GravityModel, tare_from_samples
from pegtube.control.envelope import contact_envelope
from pegtube.control.robot import rot_from_tool
from pegtube.control.safety import (
    ClockMonitor,
    CommandLimits,
    FrozenDetector,
    SpikeGuard,
    TrackingMonitor,
    check_wrench_finite,
)


def test_spike_guard_rejects_one_and_two_reading_spikes_but_passes_real_steps():
    g = SpikeGuard(jump_n=8.0, hold_cycles=2)
    base = np.zeros(6)
    seq = [0.0, 0.1, 30.0, 0.2, 0.1, 30.0, 30.0, 0.0, 0.1]
    out = [g.filter(base + np.r_[0, 0, v, 0, 0, 0])[2] for v in seq]
    assert max(out) < 1.0 and g.rejected == 2
    # a real step persists and is accepted after the hold
    g = SpikeGuard(jump_n=8.0, hold_cycles=2)
    out = [g.filter(np.r_[0, 0, v, 0, 0, 0])[2] for v in [0.0, 20.0, 20.0, 20.0, 20.0]]
    assert out == [0.0, 0.0, 0.0, 20.0, 20.0]
    # a steep real ramp is never held for more than two readings
    g = SpikeGuard(jump_n=8.0, hold_cycles=2)
    ramp = np.arange(0, 200, 10.0)
    out = np.array([g.filter(np.r_[0, 0, v, 0, 0, 0])[2] for v in ramp])
    assert np.all(ramp - out <= 30.0 + 1e-9)
    # gradual changes pass untouched
    g = SpikeGuard(jump_n=8.0)
    grad = np.linspace(0, 40, 50)
    assert np.allclose([g.filter(np.r_[0, 0, v, 0, 0, 0])[2] for v in grad], grad)


def test_spike_guard_lets_a_chattering_contact_through_after_three_jumps_in_four_readings():
    """A stiff contact that chatters (measured in MuJoCo: 24, 3, 26, 32 N with one reading back
    between the jumps) is real: the third jump within four readings is accepted, not held as a
    train of spikes. Two spikes two readings apart are still rejected (the test above)."""
    g = SpikeGuard(jump_n=8.0, hold_cycles=2)
    out = [g.filter(np.r_[0, 0, v, 0, 0, 0])[2] for v in [2.0, 24.2, 3.3, 26.4, 32.4]]
    assert out == [2.0, 2.0, 3.3, 3.3, 32.4]
    g = SpikeGuard(jump_n=8.0, hold_cycles=2)
    out = [g.filter(np.r_[0, 0, v, 0, 0, 0])[2] for v in [2.0, 24.2, 3.3, 2.9, 26.4, 3.1]]
    assert max(out) < 4.0  # two jumps in four readings: spikes


def test_frozen_detector_counts_identical_fresh_readings_only_when_armed():
    d = FrozenDetector(samples=4)
    w = Wrench((0.1, 0.2, 0.3), (0.0, 0.0, 0.0))
    for _ in range(10):
        d.update(w, 0.012)  # not armed: a noiseless sensor cannot be judged
    d = FrozenDetector(samples=4)
    d.armed = True
    for _ in range(3):
        d.update(w, 0.012)
    with pytest.raises(Abort, match="frozen: 4 identical readings") as exc:
        d.update(w, 0.012)
    assert exc.value.kind == FaultKind.SENSOR
    # a stale sample that says so is the age check's business, not a freeze
    d = FrozenDetector(samples=4)
    d.armed = True
    for _ in range(10):
        d.update(Wrench(w.force_n, w.torque_nm, age_s=0.024), 0.012)


def test_nan_never_passes_a_limit():
    with pytest.raises(Abort, match="not finite") as exc:
        check_wrench_finite(Wrench((0.0, 0.0, math.nan), (0.0, 0.0, 0.0)))
    assert exc.value.kind == FaultKind.SENSOR
    from pegtube.control import Admittance

    with pytest.raises(ValueError, match="non-finite force"):
        Admittance().dz_mm(math.nan, 0.012)


def test_tracking_monitor_allows_lag_but_stops_stall_runaway_and_partial_motion():
    t = TrackingMonitor(tol_mm=0.5, tol_deg=0.5, lag_cycles=3, cycles=3)
    p = ToolPose(0, 0, 10)
    t.reset(p)
    # the robot follows a 10 mm/s set-point two cycles late: fine
    cmds = [p.moved(z_mm=10 - 0.12 * k) for k in range(30)]
    for k, c in enumerate(cmds):
        t.commanded(c)
        t.measured(cmds[max(0, k - 2)])
    # a runaway: the measured pose leaves the (constant) set-point
    t = TrackingMonitor(0.5, 0.5, 3, 3)
    t.reset(p)
    with pytest.raises(Abort, match="does not follow its commands") as exc:
        for k in range(20):
            t.commanded(p)
            t.measured(p.moved(z_mm=10 + 0.3 * k * k))
    assert exc.value.kind == FaultKind.TRACKING and not exc.value.retract
    # a tilt that is not applied
    t = TrackingMonitor(0.5, 0.5, 3, 3)
    t.reset(p)
    with pytest.raises(Abort):
        for k in range(20):
            t.commanded(p.moved(tilt_deg=0.25 * k))
            t.measured(p)


def test_clock_monitor():
    c = ClockMonitor(stall_cycles=3)
    for k in range(5):
        c.update(0.012 * k)
    c.update(0.048)
    c.update(0.048)
    with pytest.raises(Abort, match="clock did not advance for 3 cycles"):
        c.update(0.048)
    with pytest.raises(Abort, match="clock reads nan"):
        ClockMonitor(3).update(math.nan)


def test_command_limits_refuse_jumps_tilts_and_leaving_the_box():
    s = SafetyConfig(max_speed_mm_s=25.0, workspace_radius_mm=30.0, max_tilt_deg=20.0)
    lim = CommandLimits(s, ToolPose(0, 0, 10), floor_z_mm=-17.0, period_s=0.012)
    p = ToolPose(0, 0, 10)
    lim.check(p, p.moved(z_mm=9.8))  # 0.2 mm in 12 ms: 16.7 mm/s
    with pytest.raises(Abort, match=r"refusing a step of 1\.000 mm"):
        lim.check(p, p.moved(z_mm=9.0))
    with pytest.raises(Abort, match=r"refusing tilt 25\.00"):
        lim.check(p, p.moved(tilt_deg=25.0))
    with pytest.raises(Abort, match="refusing a non-finite set-point"):
        lim.check(p, p.moved(x_mm=math.nan))
    with pytest.raises(Abort, match="workspace limit"):
        lim.check(ToolPose(29.9, 0, 10), ToolPose(30.1, 0, 10))
    with pytest.raises(Abort, match="below the floor"):
        lim.check(ToolPose(0, 0, -16.9), ToolPose(0, 0, -17.1))


def test_force_budget_numbers_and_check():
    b = ForceBudget.of(InsertionConfig(), 0.012)
    assert b.allowed_n == pytest.approx(50.0)
    assert b.reaction_s == pytest.approx(0.010 + 3 * 0.012)
    assert b.frozen_reaction_s == pytest.approx(0.010 + 5 * 0.012)
    # the frozen-sensor case is the binding one: (50 - 1.5) / (200 x 0.070)
    assert b.contact_speed_mm_s == pytest.approx(48.5 / (200 * 0.070))
    assert b.peak_n(InsertionConfig().descent_speed_mm_s) < 50.0
    b.check(InsertionConfig())
    with pytest.raises(pt.PegtubeError, match="wall_speed_mm_s=5 exceeds the force budget"):
        b.check(InsertionConfig(wall_speed_mm_s=5.0))
    # a faster control cycle allows a faster approach
    assert ForceBudget.of(InsertionConfig(), 0.004).contact_speed_mm_s > b.contact_speed_mm_s


def test_tare_is_robust_to_spikes_and_refuses_dead_sensors():
    rng = np.random.default_rng(0)
    raw = rng.normal(0, 0.05, (17, 6)) + np.r_[1.0, -2.0, 3.0, 0, 0, 0]
    raw[5, 2] += 30.0  # a spike during the tare
    t = tare_from_samples(raw, raw, SafetyConfig())
    assert t.bias[2] == pytest.approx(3.0, abs=0.05) and t.force_noise_n == pytest.approx(0.05, rel=0.5)
    with pytest.raises(Abort, match="no noise at all"):
        tare_from_samples(np.zeros((17, 6)), np.zeros((17, 6)), SafetyConfig())
    tare_from_samples(np.zeros((17, 6)), np.zeros((17, 6)), SafetyConfig(require_sensor_noise=False))
    with pytest.raises(Abort, match="non-finite"):
        tare_from_samples(np.full((17, 6), np.nan), raw, SafetyConfig())
    with pytest.raises(Abort, match=r"bias in free air is 500\.0 N"):
        big = raw.copy()
        big[:, 2] += 497.0
        tare_from_samples(big, big, SafetyConfig())


def test_gravity_model_recovers_offsets_mass_and_centre_of_mass():
    rng = np.random.default_rng(1)
    o_f, o_t = np.array([1.0, -0.5, 2.0]), np.array([0.01, 0.02, -0.01])
    m, c = 0.8, np.array([0.002, -0.001, 0.05])  # kg, m
    true = GravityModel(o_f, o_t, m, c * 1e3, True, 0.0)
    poses = [(0, 0)] + [(30.0, a) for a in (0, 90, 180, 270)]
    Rs = np.array([rot_from_tool(t, a) for t, a in poses])
    noise = rng.normal(0, 0.01, (len(poses), 6)) * np.r_[1, 1, 1, 0.01, 0.01, 0.01]
    W = np.array([true.predict(R) for R in Rs]) + noise
    g = GravityModel.fit(Rs, W)
    assert g.identifiable
    assert g.mass_kg == pytest.approx(m, rel=0.02)
    np.testing.assert_allclose(g.offset_force_n, o_f, atol=0.05)
    np.testing.assert_allclose(g.com_mm, c * 1e3, atol=1.0)
    R = rot_from_tool(12.0, 45.0)  # predicts an orientation it was not fitted on
    np.testing.assert_allclose(g.predict(R), true.predict(R), atol=0.05)


def test_contact_envelope_bounds_the_exact_first_contact_over_the_prior():
    peg, tube = pt.Peg(9.42), pt.Tube(9.70, 12.65)
    env = contact_envelope(peg, tube, 7.5, prior_radius_mm=14.0, drop_depth_mm=0.3)
    assert env.hi_mm == pytest.approx(9.42 * math.sin(math.radians(7.5)), abs=1e-6)  # rim on the face
    rng = np.random.default_rng(2)
    r = 14.0 * np.sqrt(rng.uniform(size=3000))
    a = rng.uniform(0, 2 * np.pi, 3000)
    off = np.stack([r * np.cos(a), r * np.sin(a)], -1)
    d, code = pt.depth_at(peg, tube, 7.5, off, rng.uniform(0, 360, 3000))
    touch = code != 7
    assert np.all(d[touch] >= env.lo_mm - 0.05) and np.all(d[touch] <= env.hi_mm + 1e-9)
    assert env.hole_entry_possible  # a start within the clearance sinks in
    vertical = contact_envelope(peg, tube, 0.0, 14.0, 0.3)
    assert (vertical.lo_mm, vertical.hi_mm) == (0.0, 0.0)


def test_spike_guard_primed_after_a_tare_rejects_a_spike_on_the_very_first_reading():
    g = SpikeGuard(jump_n=8.0)
    g.reset(np.zeros(6))
    out = [g.filter(np.r_[0, 0, v, 0, 0, 0])[2] for v in (30.0, 0.1, 0.0)]
    assert max(out) < 1.0
