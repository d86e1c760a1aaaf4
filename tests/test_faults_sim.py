"""Every fault of the controller-safety issue, in the MuJoCo cell, against the true force.

The cell records the true force at the sensor's mount after every physics step, whatever the
controller reads. In every case the true force must stay within the budget (force limit + 25 %)
and the episode must never be reported inserted unless the peg is in the hole.
"""

import math
from dataclasses import replace

import numpy as np
import pytest

import pegtube as pt
from pegtube.control import FaultKind, InsertionConfig
from pegtube.sim import CellConfig, Faults, Imperfections, fault_class, run_episode

pytestmark = pytest.mark.slow

PEG, TUBE = pt.Peg(9.42), pt.Tube(9.70, 12.65)
FIG5 = (-7.53, -7.2)
BUDGET_N = 1.25 * InsertionConfig().safety.force_limit_n


def episode(faults=None, offset=FIG5, seed=0, **kw):
    cell = kw.pop("cell", CellConfig())
    if faults is not None:
        cell = replace(cell, faults=faults)
    res = run_episode(PEG, TUBE, offset, seed=seed, cell=cell, **kw)
    assert not res.extra["false_success"], res.outcome
    assert res.extra["peak_true_force_n"] < BUDGET_N, res.extra["peak_true_force_n"]
    return res


@pytest.mark.parametrize("name,kind", [
    ("ft-nan", FaultKind.SENSOR), ("ft-nan-mid-rotation", FaultKind.SENSOR),
    ("ft-frozen", FaultKind.SENSOR), ("ft-zero", FaultKind.SENSOR),
    ("ft-raises", FaultKind.ROBOT_ERROR), ("clock-stops", FaultKind.CLOCK),
    ("stall", FaultKind.TRACKING), ("partial-motion", FaultKind.TRACKING),
])
def test_dead_sensor_or_robot_stops_within_the_budget(name, kind):
    res = episode(fault_class(name))
    assert not res.success and res.fault == kind, res.outcome


@pytest.mark.parametrize("freeze_at_s", [1.50, 1.62, 1.66, 1.70, 2.2])
def test_sensor_freezing_around_the_contact_is_caught_before_the_force_grows(freeze_at_s):
    # the contact of this case comes at about 1.66 s: freeze just before, at and after it
    res = episode(Faults(ft_freeze_at_s=freeze_at_s, ft_freeze_for_s=0.5))
    assert not res.success and res.fault == FaultKind.SENSOR and "frozen" in res.outcome


@pytest.mark.parametrize("name", ["ft-spikes", "ft-dropouts", "ft-offset", "ft-drift", "tool-gravity"])
def test_survivable_sensor_faults_still_insert(name):
    res = episode(fault_class(name))
    assert res.success, res.outcome


@pytest.mark.parametrize("shift_at_s", [0.0, 6.0, 9.0, 9.6])
def test_a_tube_moved_away_is_never_reported_inserted(shift_at_s):
    # from the start, during the rotation, the straightening and the advance (moving the tube
    # while the peg is inside it would be the environment pushing, not the controller)
    res = episode(Faults(tube_shift_mm=(20.0, 0.0), tube_shift_at_s=shift_at_s))
    assert not res.success and res.fault is not None and not res.extra["truly_inserted"], res.outcome


def test_no_tube_and_a_peg_three_radii_away_are_never_reported_inserted():
    for res in (episode(fault_class("tube-absent")), episode(offset=(3 * 9.42, 0.0))):
        assert not res.success and res.fault in (FaultKind.NOT_PROVEN, FaultKind.NO_CONTACT), res.outcome


def test_absurd_offsets_are_errors_not_successes():
    with pytest.raises(pt.PegtubeError, match="beyond the simulated cell"):
        run_episode(PEG, TUBE, (1e308, 1e308))
    with pytest.raises(pt.PegtubeError, match="not finite"):
        run_episode(PEG, TUBE, (math.nan, 0.0))


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_a_tube_tilted_3_deg_is_fitted_and_the_peg_inserted_along_its_axis(seed):
    rng = np.random.default_rng(seed)
    d, ph = rng.uniform(3, 9), rng.uniform(0, 2 * np.pi)
    cell = CellConfig(imperfections=replace(Imperfections(), tube_tilt_deg=3.0))
    res = episode(offset=(d * np.cos(ph), d * np.sin(ph)), seed=seed, cell=cell)
    assert res.success, res.outcome
    assert res.estimate["details"]["tube_tilt_deg"] == pytest.approx(3.0, abs=0.2)


def test_a_jam_is_met_with_the_insertion_force_not_the_commanded_depth():
    # not aligned to a 3 deg tube, the straight peg cannot go in: the force-limited insertion
    # stops at its push force and reports the jam
    cell = CellConfig(imperfections=replace(Imperfections(), tube_tilt_deg=3.0))
    res = episode(offset=(5.0, 2.0), seed=1, cell=cell, insertion=InsertionConfig(align_to_tube=False))
    assert not res.success and res.fault in (FaultKind.JAM, FaultKind.NOT_PROVEN), res.outcome


def test_tool_weight_centre_of_mass_and_gauge_offsets_are_identified_in_free_air():
    import mujoco

    from pegtube.control import InsertionController, SafetyConfig
    from pegtube.sim import SimCell

    cell = SimCell(PEG, TUBE, (20.0, 0.0, 5.0),
                   CellConfig(faults=Faults(tool_gravity=True, ft_offset_n=(1.0, -0.5, 2.0))), seed=0)
    ctl = InsertionController(cell, PEG, TUBE, InsertionConfig(surface_z_mm=0.0,
                                                                safety=SafetyConfig(max_tilt_deg=30.0)))
    g = ctl.calibrate(25.0)
    m = cell.model
    body = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "gripper")
    assert g.identifiable
    assert g.mass_kg == pytest.approx(m.body_subtreemass[body], rel=0.02)
    np.testing.assert_allclose(g.offset_force_n, (1.0, -0.5, 2.0), atol=0.05)
    # the centre of mass sits half the peg length (60 mm) below the sensor site: 30 mm above the
    # tool point, which the moments are about
    assert g.com_mm == pytest.approx([0.0, 0.0, 30.0], abs=1.0)
    assert cell.peak_true_force_n < 5.0  # it touched nothing


FAST = InsertionConfig(fast_descent=True, descent_speed_mm_s=3.4)


@pytest.mark.parametrize("freeze_at_s", [1.30, 1.38, 1.42, 1.46, 2.0])
def test_a_sensor_freezing_around_a_fast_descents_contact_is_caught_within_the_budget(freeze_at_s):
    """The free-air descent at 3.4 mm/s (the budget's contact speed is 3.46): its contact comes at
    about 1.44 s; a sensor that freezes just before, at or after it still stops the peg with the
    true force in budget (the episode helper asserts it)."""
    res = episode(Faults(ft_freeze_at_s=freeze_at_s, ft_freeze_for_s=0.5), insertion=FAST)
    assert not res.success and res.fault == FaultKind.SENSOR and "frozen" in res.outcome


@pytest.mark.parametrize("name,kind", [("ft-zero", FaultKind.SENSOR), ("ft-nan", FaultKind.SENSOR),
                                       ("stall", FaultKind.TRACKING)])
def test_a_dead_sensor_or_robot_stops_a_fast_descent_within_the_budget(name, kind):
    res = episode(fault_class(name), insertion=FAST)
    assert not res.success and res.fault == kind, res.outcome


def test_walls_probed_during_the_insertion_prove_it_in_the_cell_and_refuse_what_is_not_a_bore():
    fast = InsertionConfig(prove_while_inserting=True, insert_speed_mm_s=12.0)
    ok = episode(insertion=fast)
    assert ok.success and ok.extra["truly_inserted"] and ok.evidence.walls.during_insertion
    assert ok.phase_times_s()["verify"] < 0.05
    for res in (episode(fault_class("tube-absent"), insertion=fast),
                episode(Faults(tube_shift_mm=(20.0, 0.0), tube_shift_at_s=9.6), insertion=fast)):
        assert not res.success and res.fault is not None and not res.extra["truly_inserted"], res.outcome
    cell = CellConfig(imperfections=replace(Imperfections(), tube_tilt_deg=3.0))
    jam = episode(offset=(5.0, 2.0), seed=1, cell=cell,
                  insertion=replace(fast, align_to_tube=False))
    assert not jam.success and jam.fault in (FaultKind.JAM, FaultKind.NOT_PROVEN), jam.outcome
