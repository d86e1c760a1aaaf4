"""The motion primitives one at a time, on scripted readings: no robot and no physics.

A primitive is a generator that yields set-points and receives readings
(:mod:`pegtube.control.primitives`), so a test can feed it exactly the readings a case needs (a
spike, a bounce, a jam) and check its decision. :func:`drive` plays the part of
:meth:`pegtube.control.cycle.Cycle.run`, without its checks: the world is a function of the
commanded pose.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

import pegtube as pt
from fakes import FakeRobot
from pegtube.control import Abort, FaultKind, InsertionConfig, Motions, ToolPose
from pegtube.control.envelope import contact_envelope
from pegtube.control.primitives import TOUCH_CYCLES
from pegtube.control.primitives.advance import advance
from pegtube.control.primitives.descend import guarded_descent
from pegtube.control.primitives.drop import drop_count, dropped
from pegtube.control.primitives.insert import insert
from pegtube.control.primitives.retract import _back_out
from pegtube.control.primitives.rotate import rotate_record
from pegtube.control.primitives.sideways import (
    YIELD_FROM_N,
    YIELD_MAX_MM,
    YIELD_MAX_MM_S,
    YIELD_MM_S_PER_N,
    yield_sideways,
)
from pegtube.control.primitives.walls import verify_walls
from pegtube.control.primitives.wedge import (
    WEDGE_FROM_NM,
    WEDGE_MAX_DEG,
    WEDGE_MAX_S,
    WEDGE_NOISE_SIGMAS,
    WEDGE_WINDOW_S,
    WedgeTurn,
)
from pegtube.control.reading import Reading
from pegtube.control.robot import tool_axis

PEG, TUBE = pt.Peg(9.42), pt.Tube(9.70, 12.65)
CFG = InsertionConfig(surface_z_mm=0.0)


def episode(start=(0.0, 0.0, 3.0, 0.0, 0.0), cfg=CFG, tube=TUBE, peg=PEG) -> Motions:
    m = Motions(FakeRobot(peg, tube, start[:3]), peg, tube, cfg)
    m.start_episode()
    m.cycle.cmd = m.cycle.last = ToolPose(*start)
    return m


def reading(pose: ToolPose, fz: float = 0.0, lateral=(0.0, 0.0), guarded_fz: float | None = None,
            moment=(0.0, 0.0, 0.0)) -> Reading:
    f = np.array([lateral[0], lateral[1], fz, *moment])
    g = f.copy()
    if guarded_fz is not None:
        g[2] = guarded_fz
    return Reading(pose, f, g, f.copy(), 0.0)


def drive(m: Motions, motion, world, max_cycles: int = 20000):
    """Run ``motion``: each set-point goes to ``world(k, target)``, which returns the reading."""
    c = m.cycle
    target = next(motion)
    for k in range(max_cycles):
        r = world(k, target)
        c.cmd, c.last = target, r.pose
        try:
            target = motion.send(r)
        except StopIteration as done:
            return done.value
    raise AssertionError(f"the primitive did not end within {max_cycles} cycles")


# --- the guarded descent -------------------------------------------------------------------------------
def _env(tilt_deg: float, m: Motions):
    return contact_envelope(PEG, TUBE, tilt_deg, m.prior_radius_mm(), CFG.drop_depth_mm)


def test_contact_is_declared_after_two_readings_above_the_touch_force_and_not_on_one():
    """A one-cycle spike above the touch force is not a contact; TOUCH_CYCLES readings in a row
    are, at the height where they began, with the geometry's range beside it."""
    m = episode()
    env = _env(0.0, m)
    h_contact = env.hi_mm - 0.2
    seen = []

    def world(k, target):
        seen.append(target.z_mm)
        if k == 5:  # one spike in free space
            return reading(target, fz=3.0)
        return reading(target, fz=4.0 if target.z_mm <= h_contact else 0.0)

    assert drive(m, guarded_descent(m, tilted=False), world) is True
    contact = m.evidence.surface_contact
    assert contact is not None and contact.z_mm <= h_contact
    first_below = next(i for i, z in enumerate(seen) if z <= h_contact)
    assert len(seen) == first_below + TOUCH_CYCLES  # it stopped on the second reading, not later
    assert contact.expected_mm == (env.lo_mm, env.hi_mm) and contact.tilt_deg == 0.0
    assert m.cycle.phase.value == "descend"


def test_a_contact_above_what_the_geometry_allows_is_a_bad_contact():
    m = episode(start=(0.0, 0.0, 6.0, 0.0, 0.0))
    env = _env(0.0, m)
    too_high = env.hi_mm + CFG.surface_tolerance_mm + 0.5  # something else is in the way
    with pytest.raises(Abort) as exc:
        drive(m, guarded_descent(m, tilted=False),
              lambda k, t: reading(t, fz=4.0 if t.z_mm <= too_high else 0.0))
    assert exc.value.kind is FaultKind.BAD_CONTACT and "outside" in str(exc.value)


def test_no_contact_where_the_geometry_needs_one_is_a_sensor_or_tube_fault():
    """Tilted 20 deg, the peg's cross-section (r / cos(tilt) by r) is wider than the bore: it must
    touch. A sensor that never sees the contact stops the descent a tolerance below the lowest
    first contact, not at the floor."""
    m = episode(start=(-7.53, -7.2, 6.0, 20.0, 0.0))
    env = _env(20.0, m)
    assert not env.hole_entry_possible
    lowest = []
    with pytest.raises(Abort) as exc:
        drive(m, guarded_descent(m, tilted=True, tilt_deg=20.0),
              lambda k, t: (lowest.append(t.z_mm), reading(t))[1])
    assert exc.value.kind is FaultKind.NO_CONTACT
    assert min(lowest) >= env.lo_mm - CFG.surface_tolerance_mm - CFG.descent_speed_mm_s * m.cycle.period_s


def test_a_peg_that_fits_and_never_touches_is_in_the_hole_below_the_floor():
    m = episode()
    env = _env(0.0, m)
    assert env.hole_entry_possible
    assert drive(m, guarded_descent(m, tilted=False), lambda k, t: reading(t)) is False
    assert m.cycle.last.z_mm < env.floor_mm and m.evidence.surface_contact is None


# --- the force drop ------------------------------------------------------------------------------------
def test_a_bounce_off_the_face_is_not_the_drop_but_sinking_with_the_force_gone_is():
    m = episode(start=(0.0, 0.0, 0.0, 0.0, 0.0))
    low = 0.1 * CFG.contact_force_n
    face = ToolPose(0.0, 0.0, 0.0)
    below, z_on = 0, 0.0
    for _ in range(3 * m.drop_cycles):  # the force gone, the peg where it was: a bounce
        below, z_on = drop_count(m, reading(face, fz=low), below, z_on)
        assert not dropped(m, reading(face, fz=low), below, z_on, 0.0)
    sunk = ToolPose(0.0, 0.0, -0.06)  # the same, the peg 0.06 mm lower: over the hole
    assert dropped(m, reading(sunk, fz=low), below, z_on, 0.0)
    assert not dropped(m, reading(sunk, fz=low), m.drop_cycles - 1, z_on, 0.0)  # not for long enough
    deep = ToolPose(0.0, 0.0, -CFG.drop_depth_mm - 0.01)  # sinking the drop depth counts on its own
    assert dropped(m, reading(deep, fz=CFG.contact_force_n), 0, z_on, 0.0)


def test_a_held_back_spike_does_not_fake_the_drop():
    """The guard may hold a low value through a jump while the real force is back: both must be low."""
    m = episode(start=(0.0, 0.0, 0.0, 0.0, 0.0))
    r = reading(ToolPose(0.0, 0.0, 0.0), fz=CFG.contact_force_n, guarded_fz=0.0)
    below, _ = drop_count(m, r, 0, 0.0)
    assert below == 0


def test_on_a_chamfer_sliding_down_the_cone_is_not_the_drop():
    tube = pt.Tube(9.70, 12.65, chamfer_mm=0.6)
    m = episode(start=(0.0, 0.0, 0.0, 0.0, 0.0), tube=tube)
    on_cone = ToolPose(0.0, 0.0, -0.5 * tube.chamfer_depth_mm)
    assert not dropped(m, reading(on_cone), 10 * m.drop_cycles, 0.0, 0.0)
    past = ToolPose(0.0, 0.0, -tube.chamfer_depth_mm - 0.4)
    assert dropped(m, reading(past), 10 * m.drop_cycles, 0.0, 0.0)


# --- the rotation --------------------------------------------------------------------------------------
def test_the_rotation_stops_when_the_tube_is_gone_on_the_face():
    """Contact lost for 0.3 s while the cap is still above the face: the tube moved."""
    m = episode(start=(-7.53, -7.2, 1.0, 7.5, 0.0))
    with pytest.raises(Abort) as exc:
        drive(m, rotate_record(m), lambda k, t: reading(t.moved(z_mm=1.0), fz=5.0 if k < 50 else 0.0))
    assert exc.value.kind is FaultKind.NO_CONTACT and "lost the tube" in str(exc.value)


def test_the_rotation_records_one_revolution_of_depths():
    m = episode(start=(-7.53, -7.2, 1.0, 7.5, 0.0))
    prof = drive(m, rotate_record(m),
                 lambda k, t: reading(t.moved(z_mm=1.0 + 0.1 * math.sin(k / 40)), fz=5.0))
    n = round(CFG.rotation_time_s / m.cycle.period_s)
    assert len(prof["alpha_deg"]) == n and m.res.profile is prof
    turned = np.unwrap(np.radians(prof["alpha_deg"]))
    assert math.degrees(turned[-1] - turned[0]) == pytest.approx(360.0 * (n - 1) / n, abs=1e-6)
    assert not m.state.entered_hole


def test_the_sideways_yield_follows_the_force_above_its_threshold_and_no_further_than_its_bound():
    """Worked by hand: 10 N above the threshold along (0.6, -0.8) moves the set-point
    10 x YIELD_MM_S_PER_N mm/s that way (capped at YIELD_MAX_MM_S); at the threshold nothing moves;
    the shift never leaves YIELD_MAX_MM."""
    pose = ToolPose(0.0, 0.0, 0.0)
    dt = 0.012
    at = (0.6 * YIELD_FROM_N, -0.8 * YIELD_FROM_N)
    none = yield_sideways(np.zeros(2), reading(pose, fz=5.0, lateral=at), dt)
    assert np.array_equal(none, np.zeros(2))
    side = YIELD_FROM_N + 10.0
    step = yield_sideways(np.zeros(2), reading(pose, fz=5.0, lateral=(0.6 * side, -0.8 * side)), dt)
    v = min(YIELD_MAX_MM_S, 10.0 * YIELD_MM_S_PER_N)
    assert step == pytest.approx([0.6 * v * dt, -0.8 * v * dt], abs=1e-12)
    for bad in ((math.nan, 0.0), (math.inf, 0.0)):  # a dead or overflowing channel moves nothing
        moved = yield_sideways(np.zeros(2), reading(pose, fz=5.0, lateral=bad), dt)
        assert np.array_equal(moved, np.zeros(2))
    far = np.array([YIELD_MAX_MM, 0.0])
    capped = yield_sideways(far, reading(pose, fz=5.0, lateral=(side, 0.0)), dt)
    assert float(np.linalg.norm(capped)) == pytest.approx(YIELD_MAX_MM, abs=1e-12)


def test_the_turn_yields_sideways_to_the_edge_pushing_a_stiff_tool_and_records_how_far():
    """A stiff tool's rim pressed against the edge: the turn's set-points move along the push
    while it is above YIELD_FROM_N, and stay put once it is below; the turn goes on."""
    start = (-7.53, -7.2, 1.0, 7.5, 0.0)
    m = episode(start=start)
    side = YIELD_FROM_N + 10.0
    xs = []

    def world(k, t):
        xs.append((t.x_mm, t.y_mm))
        push = side if 50 <= k < 80 else 0.0  # the rim on the edge for 30 cycles
        return reading(t.moved(z_mm=1.0), fz=5.0, lateral=(push, 0.0))

    prof = drive(m, rotate_record(m), world)
    moved = np.array(xs) - np.array(start[:2])
    v = min(YIELD_MAX_MM_S, 10.0 * YIELD_MM_S_PER_N)
    assert moved[50] == pytest.approx([0.0, 0.0], abs=1e-12)  # nothing before the push
    way = 30 * v * m.cycle.period_s
    assert way < YIELD_MAX_MM
    assert moved[-1] == pytest.approx([way, 0.0], abs=1e-9)
    assert m.res.extra["turn_yield_mm"] == pytest.approx(way, abs=1e-9)
    assert len(prof["alpha_deg"]) == round(CFG.rotation_time_s / m.cycle.period_s)


def test_a_frozen_sideways_reading_moves_the_turn_half_a_millimetre_and_no_further():
    """A sensor stuck at a sideways 21 N (whole counts, as a real one's quantised reading can be)
    for the whole turn: the yield runs to YIELD_MAX_MM and stops there; the turn goes on."""
    start = (-7.53, -7.2, 1.0, 7.5, 0.0)
    m = episode(start=start)
    xs = []

    def world(k, t):
        xs.append((t.x_mm, t.y_mm))
        return reading(t.moved(z_mm=1.0), fz=5.0, lateral=(0.0, 21.0))

    prof = drive(m, rotate_record(m), world)
    moved = np.linalg.norm(np.array(xs) - np.array(start[:2]), axis=1)
    assert moved.max() == pytest.approx(YIELD_MAX_MM, abs=1e-12)
    assert m.res.extra["turn_yield_mm"] == pytest.approx(YIELD_MAX_MM, abs=1e-12)
    assert len(prof["alpha_deg"]) == round(CFG.rotation_time_s / m.cycle.period_s)


# --- the advance ------------------------------------------------------------------------------------
@pytest.mark.parametrize("behind", [False, True])
def test_the_advance_backs_off_an_edge_ahead_but_not_a_wall_behind(behind):
    """A sideways push above edge_catch_force_n against the slide is an edge ahead: the peg backs
    off and gives the line up. The same push along the slide comes from a wall behind it (a
    stiff tool's cap already in the bore's mouth): backing off would press into that wall, so the
    slide goes on (docs/design-notes.md#stiff-yield)."""
    m = episode(start=(-2.0, 0.0, 0.0, 0.0, 0.0))
    push = (1.0 if behind else -1.0) * (CFG.edge_catch_force_n + 5.0)
    xs = []

    def world(k, t):
        xs.append(t.x_mm)
        return reading(t, fz=5.0, lateral=(push, 0.0) if k < 20 else (0.0, 0.0))

    found = drive(m, advance(m, 0.0), world)
    backed = any(b < a for a, b in itertools.pairwise(xs))
    assert backed is not behind
    assert found is behind  # backing off gives the line up; going on, the slide ends over the hole
    assert (m.res.extra.get("edge_catches", 0) > 0) is not behind


def test_the_advance_does_not_push_on_into_a_rise_the_spike_guard_holds_back():
    """A stiff tool meets an edge: the reading jumps (fz 15 N, 12 N sideways) and the spike guard
    holds its last value (4 N, nothing sideways) for two readings. On the held value the loop
    would push down and slide on, and the real force would grow (30.5 N true, measured); it holds
    its height and its place instead, then, once the guard lets the rise through, it lifts and
    backs off the edge."""
    m = episode(start=(-2.0, 0.0, 0.0, 0.0, 0.0))
    sets = []

    def world(k, t):
        sets.append(t)
        if 30 <= k < 32:  # the rise, held back by the guard
            f = reading(t, fz=15.0, lateral=(-12.0, 0.0))
            return Reading(t, f.force, np.array([0.0, 0.0, 4.0, 0.0, 0.0, 0.0]), f.raw, 0.0)
        if 32 <= k < 40:  # let through
            return reading(t, fz=15.0, lateral=(-12.0, 0.0))
        return reading(t, fz=5.0)

    drive(m, advance(m, 0.0), world)
    before, held = sets[30], sets[31:33]
    assert sets[29].x_mm < before.x_mm  # it was sliding
    assert all(h.z_mm == before.z_mm and h.x_mm == before.x_mm for h in held)  # on 4 N: no lower
    assert sets[34].z_mm > before.z_mm and sets[34].x_mm < before.x_mm  # then lifts and backs off


def test_the_admittance_holds_its_height_on_a_rise_held_back_and_moves_on_a_fall():
    """Guarded below the target and the reading above: no lower, and the integral waits. A reading
    below the target (a drop the guard holds back) or a guarded force above it moves as before."""
    from pegtube.control import Admittance

    a, b = Admittance(), Admittance()
    assert a.dz_mm(1.0, 0.012, 15.0) == 0.0
    assert a.dz_mm(1.0, 0.012) == b.dz_mm(1.0, 0.012) < 0.0  # the integral did not move while held
    assert Admittance().dz_mm(1.0, 0.012, 0.0) == Admittance().dz_mm(1.0, 0.012) < 0.0
    assert Admittance().dz_mm(9.0, 0.012, 15.0) == Admittance().dz_mm(9.0, 0.012) > 0.0
    with pytest.raises(ValueError):
        Admittance().dz_mm(math.nan, 0.012, 15.0)


def test_a_sensor_frozen_on_a_push_along_the_slide_does_not_make_the_advance_endless():
    """A sideways reading stuck at a whole 15 N along the slide for the whole advance (above
    edge_catch_force_n, from behind): no back-off, and the advance still ends within its travel
    bound, the peg radius."""
    m = episode(start=(-2.0, 0.0, 0.0, 0.0, 0.0))
    push = float(math.ceil(CFG.edge_catch_force_n) + 5)
    xs = []

    def world(k, t):
        xs.append(t.x_mm)
        return reading(t, fz=5.0, lateral=(push, 0.0))

    drive(m, advance(m, 0.0), world, max_cycles=5000)
    assert all(b >= a for a, b in itertools.pairwise(xs))
    assert max(xs) - (-2.0) <= PEG.radius_mm + 1e-9


# --- the insertion -------------------------------------------------------------------------------------
def test_the_insertion_stops_on_a_jam_force():
    m = episode(start=(0.0, 0.0, 0.0, 0.0, 0.0))
    m.state.measured_surface_z_mm = 0.0
    jam = CFG.safety.jam_force_n + 1.0
    with pytest.raises(Abort) as exc:
        drive(m, insert(m), lambda k, t: reading(t, fz=jam if t.z_mm < -2.0 else 1.0))
    assert exc.value.kind is FaultKind.JAM and "force along the axis" in str(exc.value)


def test_the_insertion_stops_when_pushing_makes_no_progress():
    """The peg held at 2 mm in (the measured pose stops) while the push goes on: a jam after
    jam_time_s, not an endless push."""
    m = episode(start=(0.0, 0.0, 0.0, 0.0, 0.0))
    m.state.measured_surface_z_mm = 0.0
    cycles = []

    def world(k, t):
        cycles.append(k)
        stuck = t.moved(z_mm=max(t.z_mm, -2.0))
        return reading(stuck, fz=CFG.insert_force_n if t.z_mm < -2.0 else 0.5)

    with pytest.raises(Abort) as exc:
        drive(m, insert(m), world)
    assert exc.value.kind is FaultKind.JAM and "no progress" in str(exc.value)
    stuck_at = 2.0 / CFG.insert_speed_mm_s / m.cycle.period_s
    assert len(cycles) <= stuck_at + 2 * CFG.jam_time_s / m.cycle.period_s + 5


def _angle_deg(a, b) -> float:
    return math.degrees(math.acos(min(1.0, float(a @ b) / float(np.linalg.norm(a) * np.linalg.norm(b)))))


@pytest.mark.parametrize("sign", [1.0, -1.0], ids=["the wall's couple", "a couple the wrong way"])
def test_a_wedged_peg_turns_about_its_cap_with_the_moment_and_goes_in(sign):
    """A scripted wedge: the bore's axis is 0.6 deg off the insertion's (azimuth 77 deg); 6 mm in,
    a peg more than 0.3 deg off it is held, pressing, and the wall's two pushes make a couple
    about the cap that would turn it toward the bore's axis (24 N m/rad, 0.25 N m at 0.6 deg, as
    measured in a MuJoCo wedge). Yielding to it, the peg turns about its cap (the commanded cap
    stays where the push has come) and goes in to the depth. A couple the wrong way turns it
    away, by at most WEDGE_MAX_DEG, and then it is a jam."""
    m = episode(start=(0.0, 0.0, 0.0, 0.0, 0.0))
    m.state.measured_surface_z_mm = 0.0
    bore = tool_axis(0.6, 77.0)
    axes, caps = [], []

    def world(k, t):
        a = tool_axis(t.tilt_deg, t.azimuth_deg)
        axes.append(a)
        caps.append((t.x_mm, t.y_mm, t.z_mm))
        if _angle_deg(a, bore) > 0.3 and t.z_mm < -6.0:
            across = np.cross(a, bore)
            couple = sign * 24.0 * across / np.linalg.norm(across) * math.radians(_angle_deg(a, bore))
            return reading(t.moved(z_mm=-6.0), fz=CFG.insert_force_n, moment=tuple(couple))
        return reading(t, fz=1.0)

    if sign < 0:
        with pytest.raises(Abort, match="after turning"):
            drive(m, insert(m), world)
        assert _angle_deg(axes[-1], np.array([0.0, 0.0, 1.0])) == pytest.approx(WEDGE_MAX_DEG, abs=0.05)
        return
    drive(m, insert(m), world)
    assert m.cycle.last.z_mm == pytest.approx(-CFG.insert_depth_mm, abs=0.06)
    assert _angle_deg(axes[-1], bore) <= 0.3  # turned toward the bore's axis, 0.6 deg off at first
    up = np.array([0.0, 0.0, 1.0])
    turning = [c for c, a in zip(caps, axes, strict=True) if _angle_deg(a, up) > 1e-6 and c[2] > -6.1]
    assert turning and max(math.hypot(x, y) for x, y, _ in turning) < 1e-9  # about the cap, not the wrist
    # then the push goes on along the turned axis: the cap 6 mm further drifts with it
    x, y, z = caps[-1]
    drift_deg = math.degrees(math.atan2(math.hypot(x, y), -6.0 - z))
    assert drift_deg == pytest.approx(_angle_deg(axes[-1], up), abs=0.05)


def test_a_moment_that_crosses_the_dead_band_now_and_then_holds_the_jam_off_no_longer_than_its_window():
    """Stuck 6 mm in, pressing, with a moment just above the dead band one reading in twenty (a
    flickering contact): each turning cycle starts the stall window again, but the turn stops
    WEDGE_WINDOW_S after the stall, and then it is a jam (it took 41 s before the window)."""
    m = episode(start=(0.0, 0.0, 0.0, 0.0, 0.0))
    m.state.measured_surface_z_mm = 0.0
    cycles = []

    def world(k, t):
        cycles.append(k)
        if t.z_mm < -6.0:
            flick = (0.08, 0.0, 0.0) if k % 20 == 0 else (0.0, 0.0, 0.0)
            return reading(t.moved(z_mm=-6.0), fz=CFG.insert_force_n, moment=flick)
        return reading(t, fz=1.0)

    with pytest.raises(Abort, match="no progress"):
        drive(m, insert(m), world)
    period = m.cycle.period_s
    stuck_at = 6.0 / CFG.insert_speed_mm_s / period
    assert len(cycles) <= stuck_at + (WEDGE_WINDOW_S + 3 * CFG.jam_time_s) / period + 5


def test_after_a_turned_insertion_the_retract_backs_out_along_the_turned_axis():
    """A jam after the wedge turn (a couple the wrong way, 1.5 deg): the retract pulls the peg out
    of the bore along the axis it now has, not the one it went in on (1.5 deg off would drag its
    side 0.3 mm sideways at 12 mm deep, five clearances of the NIST 4 mm peg)."""
    m = episode(start=(0.0, 0.0, 0.0, 0.0, 0.0))
    m.state.measured_surface_z_mm = m.state.surface_z_mm = 0.0
    bore = tool_axis(0.6, 77.0)

    def world(k, t):
        a = tool_axis(t.tilt_deg, t.azimuth_deg)
        if t.z_mm < -6.0:
            across = np.cross(a, bore)
            couple = -24.0 * across / np.linalg.norm(across) * math.radians(_angle_deg(a, bore))
            return reading(t.moved(z_mm=-6.0), fz=CFG.insert_force_n, moment=tuple(couple))
        return reading(t, fz=1.0)

    with pytest.raises(Abort, match="after turning"):
        drive(m, insert(m), world)
    turned = tool_axis(*m.state.insert_axis_deg)
    assert _angle_deg(turned, np.array([0.0, 0.0, 1.0])) == pytest.approx(WEDGE_MAX_DEG, abs=0.05)
    m.cycle.cmd = m.cycle.last = m.cycle.cmd.moved(z_mm=-6.0)
    back = _back_out(m)
    first = next(back)
    poses = [first]
    for _ in range(30):
        poses.append(back.send(poses[-1]))
    start = np.array([m.cycle.cmd.x_mm, m.cycle.cmd.y_mm, m.cycle.cmd.z_mm])
    way = np.array([poses[-1].x_mm, poses[-1].y_mm, poses[-1].z_mm]) - start
    assert _angle_deg(way, turned) < 1e-6


def test_the_wedge_turn_s_dead_band_grows_with_the_moment_noise_of_the_tare():
    """A link whose moments are noisy (a tare spread of 0.05 N m about x and y, 1 sigma): a
    0.25 N m moment is within four of its sigmas and turns nothing; on a quiet link it turns the
    peg; a tare whose noise is not a number turns nothing at all."""
    up = np.array([0.0, 0.0, 1.0])
    quiet, noisy, broken = WedgeTurn(up), WedgeTurn(up, (0.05, 0.05)), WedgeTurn(up, (math.nan, 0.0))
    assert noisy.dead_band_nm == pytest.approx(WEDGE_NOISE_SIGMAS * math.hypot(0.05, 0.05))
    for w in (quiet, noisy, broken):
        w.engage()
    moment = np.array([0.25, 0.0, 0.0])
    assert quiet.follow(moment, 0.012)
    assert not noisy.follow(moment, 0.012) and not broken.follow(moment, 0.012)
    assert noisy.follow(np.array([0.35, 0.0, 0.0]), 0.012)  # a wedge's couple above the noise still turns


def test_an_insertion_that_goes_in_never_turns():
    """No stall, no turn: every set-point has the insertion's axis, whatever the moment reads."""
    m = episode(start=(0.0, 0.0, 0.0, 0.0, 0.0))
    m.state.measured_surface_z_mm = 0.0
    tilts = []

    def world(k, t):
        tilts.append((t.tilt_deg, t.azimuth_deg))
        return reading(t, fz=1.0, moment=(0.4, -0.3, 0.0))

    drive(m, insert(m), world)
    assert set(tilts) == {(0.0, 0.0)}


def test_the_wedge_turn_ignores_a_moment_it_cannot_use_and_stops_at_its_bounds():
    """Before it is engaged, on a twist about the axis, below the dead band or not finite, it turns
    nothing; a sensor frozen on a moment in whole counts turns it at most WEDGE_MAX_DEG, for at
    most WEDGE_MAX_S."""
    up = np.array([0.0, 0.0, 1.0])
    w = WedgeTurn(up)
    assert not w.follow(np.array([0.3, 0.0, 0.0]), 0.012)  # not engaged
    w.engage()
    for bad in ([0.0, 0.0, 2.0], [WEDGE_FROM_NM * 0.9, 0.0, 0.0], [math.nan, 0.1, 0.0], [math.inf, 0.0, 0.0]):
        assert not w.follow(np.array(bad), 0.012)
    assert w.turned_deg == 0.0
    counts, per_nm = 300_000, 1_000_000  # an ATI box's torque counts and its counts per N m
    turning = [w.follow(np.array([counts / per_nm, 0.0, 0.0]), 0.012) for _ in range(2000)]
    assert 0 < sum(turning) * 0.012 <= WEDGE_MAX_S + 1e-9
    assert w.turned_deg == pytest.approx(WEDGE_MAX_DEG, abs=0.05)
    assert w.axis[1] < 0 and abs(w.axis[0]) < 1e-12  # a moment about +x turns the top toward -y


@pytest.mark.parametrize("peg", [pt.Peg(9.42, chamfer_mm=0.5), PEG], ids=["chamfered", "sharp"])
def test_a_chamfered_peg_yields_to_its_cone_into_the_bore_and_a_sharp_one_does_not(peg):
    """A stiff cell's scripted mouth of the bore: the peg 0.7 mm off the axis is held 0.3 mm down
    while it is more than the clearance (0.28 mm) out, its cone pushing it toward the axis with
    the insertion force, the push gone in the last 20 um (the cone's end on the edge). The
    chamfered peg yields, creeps the rest, and goes in to the depth; a sharp peg's force drops only
    inside the clearance, so it never yields: here it jams."""
    m = episode(start=(0.7, 0.0, 0.0, 0.0, 0.0), peg=peg)
    m.state.measured_surface_z_mm = 0.0
    seen = []

    def world(k, t):
        d = math.hypot(t.x_mm, t.y_mm)
        seen.append(d)
        if d > 0.28 and t.z_mm < -0.3:
            push = CFG.insert_force_n if d > 0.30 else 0.0
            return reading(t.moved(z_mm=-0.3), fz=CFG.insert_force_n,
                           lateral=(-push * t.x_mm / d, -push * t.y_mm / d))
        return reading(t, fz=0.5)

    if peg.chamfer_mm == 0:
        with pytest.raises(Abort, match="no progress"):
            drive(m, insert(m), world)
        assert min(seen) == pytest.approx(0.7)
        return
    drive(m, insert(m), world)
    assert m.cycle.last.z_mm == pytest.approx(-CFG.insert_depth_mm, abs=0.06)
    assert 0.2 < seen[-1] <= 0.28  # in the bore, not pushed across it


def test_a_frozen_lateral_reading_moves_a_chamfered_peg_no_further_than_the_chamfer_and_clearance():
    """A sensor that repeats the same counts (a lateral 3 N that never changes, an integer count
    times its scale) while the peg presses: the yield follows it, but never further than the
    chamfer's width plus the clearance."""
    peg = pt.Peg(9.42, chamfer_mm=0.5)
    m = episode(start=(0.0, 0.0, 0.0, 0.0, 0.0), peg=peg)
    m.state.measured_surface_z_mm = 0.0
    counts, per_n = 3_000_000, 1_000_000  # what an ATI box sends, and its counts per newton
    far = []

    def world(k, t):
        far.append(math.hypot(t.x_mm, t.y_mm))
        held = t.moved(z_mm=max(t.z_mm, -0.5 * k * m.cycle.period_s))  # pressing, sinking slowly
        return reading(held, fz=2.0, lateral=(counts / per_n, 0.0))

    drive(m, insert(m), world)
    bound = peg.chamfer_mm + (TUBE.inner_radius_mm - peg.radius_mm)
    assert max(far) == pytest.approx(bound, abs=1e-9)  # it yielded to the reading, up to the bound


# --- the proof -----------------------------------------------------------------------------------------
def test_no_wall_on_a_side_is_not_inserted():
    """Probes that never meet a wall (the peg beside the tube) end in 'not inserted', never proven."""
    m = episode(start=(0.0, 0.0, -CFG.insert_depth_mm, 0.0, 0.0))
    with pytest.raises(Abort) as exc:
        drive(m, verify_walls(m, 0.0), lambda k, t: reading(t))
    assert exc.value.kind is FaultKind.NOT_PROVEN and "no wall" in str(exc.value)
    assert m.evidence.walls is not None and m.evidence.walls.missing and not m.evidence.proven


def test_walls_at_the_clearance_prove_the_insertion():
    """A bore of radius R1 around the start: the probes meet it at the clearance on every side."""
    m = episode(start=(0.0, 0.0, -CFG.insert_depth_mm, 0.0, 0.0))
    clearance = TUBE.inner_radius_mm - PEG.radius_mm
    k_lat = 50.0  # N/mm

    def world(k, t):
        x, y = t.x_mm, t.y_mm
        rho = math.hypot(x, y)
        if rho <= clearance:
            return reading(t)
        push = k_lat * (rho - clearance)
        return reading(t.moved(x_mm=x * clearance / rho, y_mm=y * clearance / rho),
                       lateral=(-push * x / rho, -push * y / rho))

    proof = drive(m, verify_walls(m, 30.0), world)
    assert proof.ok and not proof.missing
    assert proof.span_mm == pytest.approx(2 * clearance, abs=0.1)


class CuttingLink(FakeRobot):
    """A robot link whose guard cuts every set-point step to 0.5 mm and 0.5 deg a cycle."""

    step_limits = (0.5, 0.5)


@pytest.mark.parametrize("turn_deg_s,dx_mm,cycles", [(20.0, 30.0, 60), (90.0, 1.0, 15)])
def test_a_free_move_goes_no_faster_than_the_link_passes_and_gets_there(turn_deg_s, dx_mm, cycles):
    """The fast preset's 90 deg/s approach turn through a KUKA RSI link (0.5 deg a 12 ms cycle,
    41.7 deg/s) once lagged its own commands until the tracking check stopped it: each step now
    fits through the link, and the move still ends at its target."""
    from pegtube.control.primitives.move import move_to

    m = Motions(CuttingLink(PEG, TUBE, (0.0, 0.0, 3.0)), PEG, TUBE, CFG)
    m.start_episode()
    m.cycle.cmd = m.cycle.last = start = ToolPose(0.0, 0.0, 20.0, 0.0, 0.0)
    target = ToolPose(dx_mm, 0.0, 20.0, 7.5, 0.0)
    sent = [start]
    drive(m, move_to(m, target, turn_speed_deg_s=turn_deg_s, speed_mm_s=100.0),
          lambda k, p: sent.append(p) or reading(p))
    steps = [math.dist((a.x_mm, a.y_mm, a.z_mm), (b.x_mm, b.y_mm, b.z_mm))
             for a, b in itertools.pairwise(sent)]
    turns = [abs(b.tilt_deg - a.tilt_deg) for a, b in itertools.pairwise(sent)]
    assert max(steps) <= 0.5 + 1e-9 and max(turns) <= 0.5 + 1e-9
    # 100 mm/s became 41.7 mm/s (0.5 mm a cycle), 90 deg/s 41.7 deg/s: 60 cycles for 30 mm, 15 for 7.5 deg
    end = sent[-1]
    assert (end.x_mm, end.z_mm, end.tilt_deg) == pytest.approx((dx_mm, 20.0, 7.5), abs=1e-12)
    assert len(sent) - 1 == cycles
    said = [line for line in m.res.log if "the most the link passes" in line]
    assert len(said) == 1 and "not 100 mm/s" in said[0]
    m = episode(start=(0.0, 0.0, 20.0, 0.0, 0.0))  # the simulated cell cuts nothing: as planned
    sent = [m.cycle.cmd]
    drive(m, move_to(m, target, turn_speed_deg_s=turn_deg_s, speed_mm_s=100.0),
          lambda k, p: sent.append(p) or reading(p))
    assert len(sent) - 1 == math.ceil(max(dx_mm / 100.0, 7.5 / turn_deg_s) / 0.012 - 1e-9)
    assert not [line for line in m.res.log if "the most the link passes" in line]


def test_a_tilt_from_an_upright_pose_read_with_noise_turns_straight_toward_the_target():
    """A UR's rotation vector read back at rest gave the upright peg a tilt of 1e-4 deg at azimuth
    180: the approach's tilt toward azimuth 0 was interpolated in (tilt, azimuth) and swept the
    azimuth through 180 deg, each step turned the axis more than the link passes, and the fast
    preset's approach ended in a tracking fault. Upright within UPRIGHT_DEG, the azimuth is the
    target's from the first step: every step turns the axis at most the link's 0.5 deg."""
    from pegtube.control.primitives.move import move_to
    from pegtube.control.safety import axis_angle_deg

    m = Motions(CuttingLink(PEG, TUBE, (0.0, 0.0, 3.0)), PEG, TUBE, CFG)
    m.start_episode()
    m.cycle.cmd = m.cycle.last = start = ToolPose(0.0, 0.0, 20.0, 1e-4, 180.0)
    target = ToolPose(0.0, 0.0, 20.0, 7.5, 0.0)
    sent = [start]
    drive(m, move_to(m, target, turn_speed_deg_s=90.0), lambda k, p: sent.append(p) or reading(p))
    turns = [axis_angle_deg(a, b) for a, b in itertools.pairwise(sent)]
    assert max(turns) <= 0.5 + 2e-4  # the first: from 1e-4 deg on the far side of upright
    assert all(abs((p.azimuth_deg + 180.0) % 360.0 - 180.0) < 1e-9 for p in sent[1:])
    assert sent[-1].tilt_deg == pytest.approx(7.5, abs=1e-12) and len(sent) - 1 == 15
