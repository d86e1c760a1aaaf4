"""A partial rotation: localization from an arc, and the rule that stops the turn once fits agree."""

import math

import numpy as np
import pytest

import pegtube as pt
from fakes import FakeRobot
from pegtube.control import InsertionConfig, InsertionController
from pegtube.control.arcstop import ArcStop
from pegtube.estimation import clean_profile, locate_arc


def wall_clock(test):
    """A test against a robot on its own clock: one at a time (one worker runs them all), the loop
    at real-time priority as ``pegtube insert`` runs it (``realtime_harness``). At normal priority
    the off-loop worker yields to the loop at nice 10, and beside three CPU-bound processes the new
    worker of the killed-worker test took more than 30 s to load its kernels."""
    return pytest.mark.xdist_group("realtime")(pytest.mark.usefixtures("realtime_harness")(test))


PEG, TUBE = pt.Peg(9.42), pt.Tube(9.70, 12.65)


def arc_profile(offset, start_deg, arc_deg, seed, noise_mm=0.004, n_turn=500):
    a = start_deg + np.linspace(0.0, arc_deg, round(n_turn * arc_deg / 360.0), endpoint=False)
    z = pt.depth_profile(PEG, TUBE, 7.5, offset, a % 360.0).depth_mm
    return a % 360.0, z + 0.01 + np.random.default_rng(seed).normal(0.0, noise_mm, a.size)


def test_an_arc_is_cleaned_in_recording_order_and_a_gap_inside_it_is_refused():
    a, z = arc_profile((-3.0, 2.0), 300.0, 180.0, 0)  # crosses 0 deg
    assert isinstance(clean_profile(a, z), str)  # as a whole turn: half the circle is missing
    p = clean_profile(a, z, closed=False)
    assert not isinstance(p, str) and p.alpha_deg[0] == pytest.approx(300.0) and p.max_gap_deg < 1.0
    keep = (a < 20.0) | (a > 60.0)  # 40 deg missing inside the arc
    assert "a gap of" in clean_profile(a[keep], z[keep], closed=False)


@pytest.mark.parametrize("offset", [(-7.53, -7.2), (4.0, 1.0), (-1.0, -6.0), (0.0, 8.8)])
def test_half_a_turn_locates_the_hole_to_a_fraction_of_the_clearance(offset):
    """Half a turn from an arbitrary start, 4 um noise: the fitted offset is within 0.05 mm."""
    a, z = arc_profile(offset, 77.0, 180.0, 1)
    est = locate_arc(a, z, PEG, TUBE, 7.5, max_offset_mm=15.0)
    assert est and est.method == "arc:fit"
    assert math.dist(est.offset_mm, offset) < 0.05, est.offset_mm


def _est(x, y, confidence=1.0, sigma=0.02, direction=90.0):
    return pt.HoleEstimate(True, direction, "arc:fit", offset_mm=(x, y), offset_sigma_mm=sigma,
                           confidence=confidence)


def test_the_turn_stops_only_on_two_confident_tight_fits_in_a_row_that_agree():
    stop = ArcStop(fit=None, sigma_mm=0.1)  # type: ignore[arg-type]
    assert not stop.offer(_est(1.0, 1.0), 120)  # the first: nothing to agree with
    assert not stop.offer(_est(1.3, 1.0), 150)  # 0.3 mm apart
    assert not stop.offer(_est(1.32, 1.0, confidence=0.9), 180)  # agrees, not confident
    assert not stop.offer(_est(1.32, 1.0, sigma=0.2), 210)  # agrees with nothing kept, too loose
    assert not stop.offer(_est(1.32, 1.0), 240)
    assert stop.offer(_est(1.35, 1.02), 270) and stop.estimate.offset_mm == (1.35, 1.02)
    assert [f["ok"] for f in stop.fits] == [1.0, 1.0, 0.0, 0.0, 1.0, 1.0]


def test_the_turn_does_not_stop_before_it_has_passed_the_fitted_hole_direction():
    """Two confident, agreeing fits whose hole lies beyond the arc turned so far (the turn began
    at 100 deg): an arc without the hole-ward cusp can be explained 0.5-1 mm off, so it goes on."""
    stop = ArcStop(fit=None, sigma_mm=0.1)  # type: ignore[arg-type]
    stop.start(100.0)
    assert not stop.offer(_est(1.0, 1.0, direction=350.0), 150)  # 250 deg on from the start
    assert not stop.offer(_est(1.0, 1.0, direction=350.0), 240)
    assert not stop.offer(_est(1.0, 1.0, direction=350.0), 270)  # passed it at 250 deg: the first
    assert stop.offer(_est(1.0, 1.0, direction=350.0), 300)  # and the second that agrees


def test_the_turn_does_not_stop_on_a_hole_fitted_at_the_very_start_of_the_arc():
    """A fitted direction just after the start passes "turned past it" at once, but the arc holds
    none of its hole-ward flank (MuJoCo: a start 0.7 mm out fitted 3.4 mm off, 3.5 deg after the
    start): it must lie ARC_LEAD_MARGIN_DEG into the arc."""
    stop = ArcStop(fit=None, sigma_mm=0.1)  # type: ignore[arg-type]
    for turned in (120, 150, 180, 210, 240, 270, 300, 330):
        assert not stop.offer(_est(-3.39, -0.21, direction=3.5), turned)
    stop = ArcStop(fit=None, sigma_mm=0.1)  # type: ignore[arg-type]
    stop.start(300.0)  # the same direction 63.5 deg into the arc: a stop
    assert not stop.offer(_est(-3.39, -0.21, direction=3.5), 120)
    assert stop.offer(_est(-3.39, -0.21, direction=3.5), 150)


@pytest.mark.slow
def test_a_confident_partial_turn_inserts_with_proof_in_less_robot_time():
    from pegtube.sim import CellConfig, run_episode

    off = (-4.0, -3.0)  # the hole toward 36.9 deg: the turn (from 0 deg) passes it early
    full = run_episode(PEG, TUBE, off, tilt_deg=7.5, seed=5, cell=CellConfig(friction=0.3),
                       insertion=InsertionConfig(rotation_time_s=3.0))
    part = run_episode(PEG, TUBE, off, tilt_deg=7.5, seed=5, cell=CellConfig(friction=0.3),
                       insertion=InsertionConfig(rotation_time_s=3.0, rotation_stop="confident"))
    assert full.success and part.success and part.evidence.proven and part.extra["truly_inserted"]
    assert 120.0 <= part.extra["rotation_arc_deg"] < 360.0
    assert part.estimate["method"] == "arc:fit"
    assert math.dist(part.estimate["offset_mm"], off) < 0.15
    rot = lambda r: r.phase_times_s()["rotate"]  # noqa: E731
    assert rot(part) < 0.75 * rot(full) and part.robot_time_s < full.robot_time_s


@pytest.mark.slow
def test_a_near_centred_start_is_not_stopped_on_a_fit_at_the_start_of_the_arc():
    """cycle_levers.py --final 200, start 176 (0.73 mm out, the paper's imperfections): two arc
    fits put the hole 3.5 deg after the start, 3.4 mm away, with confidence 1; the turn stopped
    at 212 deg and the episode needed a second search (16 s). Now it turns on and inserts once."""
    from pegtube.sim import run_episode

    fast = dict(rotation_time_s=3.0, rotation_stop="confident", fast_descent=True,
                descent_speed_mm_s=3.4, wall_speed_mm_s=3.0, tare_time_s=0.1, settle_time_s=0.15,
                approach_turn_deg_s=90.0, insert_speed_mm_s=12.0)
    res = run_episode(PEG, TUBE, (-0.6184125389433045, 0.38028986135197346), tilt_deg=7.5, seed=176,
                      insertion=InsertionConfig(**fast))
    assert res.success and res.extra["truly_inserted"] and res.searches == 1, res.outcome
    assert res.robot_time_s < 9.0 and res.extra["peak_true_force_n"] < 30.0


class WallClockFake(FakeRobot):
    """The fake robot kept to the wall clock, as a real controller is: nothing may stall its loop."""

    simulated_time = False

    def cycle(self):
        import time

        super().cycle()
        self._next = max(getattr(self, "_next", time.perf_counter()) + self.period_s,
                         time.perf_counter() - self.period_s)
        time.sleep(max(0.0, self._next - time.perf_counter()))


@wall_clock
@pytest.mark.slow
def test_on_a_real_time_robot_the_arc_is_fitted_in_another_process_while_the_turn_goes_on():
    """The fits run in a worker process (the loop is never blocked by them): their answers arrive
    while the peg keeps turning, and the episode inserts with proof."""
    from pegtube.control import offloop

    robot = WallClockFake(PEG, TUBE, (-7.53, -7.2, 3.0))
    cfg = InsertionConfig(rotation_time_s=6.0, surface_z_mm=0.0, rotation_stop="confident")
    res = InsertionController(robot, PEG, TUBE, cfg).run()
    worker = offloop.worker()
    assert res.success and res.evidence.proven, res.outcome
    assert worker is not None and worker.alive and worker.answered >= res.extra["arc_fits"] >= 1
    assert res.extra["rotation_arc_deg"] < 360.0 and res.estimate["method"] == "arc:fit"


class WorkerKiller(WallClockFake):
    """Kills the off-loop worker once the turn is under way (an OOM kill, a crash in a kernel)."""

    killed = None

    def cycle(self):
        from pegtube.control import offloop

        w = offloop.worker()
        if self.killed is None and w is not None and self.read_pose().azimuth_deg > 60.0:
            w._proc.kill()
            w._proc.wait()
            self.killed = w
        super().cycle()


@wall_clock
@pytest.mark.slow
def test_a_worker_killed_mid_turn_is_replaced_and_the_episode_inserts():
    """The localization after the turn goes to a new worker while the robot holds (not to a thread
    of the loop's process), and the episode inserts with proof."""
    import threading

    from pegtube.control import offloop

    robot = WorkerKiller(PEG, TUBE, (-7.53, -7.2, 3.0))
    cfg = InsertionConfig(rotation_time_s=3.0, surface_z_mm=0.0, rotation_stop="confident")
    res = InsertionController(robot, PEG, TUBE, cfg).run()
    new = offloop.worker()
    assert robot.killed is not None and new is not robot.killed and new is not None and new.alive
    assert res.success and res.evidence.proven, res.outcome
    assert new.answered >= 1
    assert not any(t.name.startswith("pegtube-offloop-thread") for t in threading.enumerate())


@wall_clock
def test_without_a_worker_process_a_real_time_robot_turns_the_whole_circle(monkeypatch):
    """If the worker subprocess cannot be started, the turn is whole and the episode the paper's
    (the localization then runs in a thread)."""
    import subprocess

    from pegtube.control import offloop

    def refuse(*a, **kw):
        raise OSError("no processes left")

    monkeypatch.setattr(subprocess, "Popen", refuse)
    assert offloop.start_worker() is None  # a worker that cannot start is None, not an error
    # this process's worker is set aside, not dropped: clearing the cache (as this test once did)
    # left a later episode in this process to start a new worker from inside its loop, and an
    # F/T episode run after it lost its samples for 104 ms (a sensor fault in an unrelated test)
    monkeypatch.setattr(offloop, "worker", lambda: None)
    robot = FakeRobot(PEG, TUBE, (-7.53, -7.2, 3.0))
    robot.simulated_time = False  # the real-robot path
    cfg = InsertionConfig(rotation_time_s=3.0, surface_z_mm=0.0, rotation_stop="confident")
    res = InsertionController(robot, PEG, TUBE, cfg).run()
    assert res.success and res.extra["rotation_arc_deg"] == 360.0 and res.extra["arc_fits"] == 0


def test_an_arc_the_fit_refuses_does_not_break_the_turn():
    """A fit that raises (a profile this peg on this tube cannot make, a numerical error) is no
    stop: the turn goes on, and the whole turn is judged as usual."""
    def refuse(a, d):
        raise pt.PegtubeError("depth_mm spans 40 mm")

    stop = ArcStop(fit=refuse, sigma_mm=0.1)  # type: ignore[arg-type]
    stop.start(0.0)
    assert not stop.poll(130.0, [0.0] * 50, [0.0] * 50)
    assert not stop.poll(170.0, [0.0] * 60, [0.0] * 60)
    assert len(stop.fits) == 2 and not any(f["ok"] for f in stop.fits) and stop.estimate is None
