"""The adaptive strategy: the faster of a short spiral and the depth search, from the prior."""

import math

import pytest

import pegtube as pt
from pegtube.campaign import CampaignSpec, make_trials
from pegtube.control import InsertionConfig, make_strategy

PEG, TUBE = pt.Peg(9.42), pt.Tube(9.70, 12.65)


@pytest.mark.parametrize("prior_mm,choice",
                         [(1.5, "spiral"), (2.8, "spiral"), (4.0, "depth"), (9.0, "depth")])
def test_the_choice_follows_the_expected_times(prior_mm, choice):
    from pegtube.sim import run_episode

    off = (0.6 * prior_mm / math.sqrt(2), -0.6 * prior_mm / math.sqrt(2))
    res = run_episode(PEG, TUBE, off, tilt_deg=7.5, seed=1, strategy=make_strategy("adaptive"),
                      insertion=InsertionConfig(start_uncertainty_mm=prior_mm))
    assert res.extra["adaptive_choice"] == choice
    assert res.success and res.evidence.proven, res.outcome
    # the expected times the choice came from, recomputed independently: pi R^2 / (3 p v) for the
    # spiral (p = 1.5 c, v = min(2c / 72 ms, the budget's 3.46 mm/s)), rotation + straighten + 1.5 s
    c = 0.28
    v = min(2 * c / 0.072, 3.4643)
    t_spiral = math.pi * prior_mm**2 / (3 * 1.5 * c * v)
    line = next(entry for entry in res.log if "adaptive:" in entry)
    assert f"{t_spiral:.1f} s by spiral" in line and "8.1 s by depth" in line


def test_a_missed_spiral_is_followed_by_the_depth_search():
    """A prior that is wrong (the start is 5 mm out, the prior says 1.5 mm): the short spiral
    misses, and the second search is the depth search, which finds the hole."""
    from pegtube.sim import run_episode

    res = run_episode(PEG, TUBE, (-4.0, 3.0), tilt_deg=7.5, seed=2, strategy=make_strategy("adaptive"),
                      insertion=InsertionConfig(start_uncertainty_mm=1.5))
    assert res.success and res.evidence.proven, res.outcome
    assert res.searches == 2
    assert {p.name for p in res.phases} >= {"spiral", "rotate"}


def test_campaigns_can_give_every_strategy_the_prior():
    spec = CampaignSpec(trials=4, seed=1, strategies=("adaptive", "depth"), offset_frac=(0.1, 0.25),
                        peg_radius_mm=9.42, prior_from_offsets=True)
    for t in make_trials(spec):
        assert t.extra["start_uncertainty_mm"] == pytest.approx(0.25 * 9.42 + 0.5)
    assert all("start_uncertainty_mm" not in t.extra for t in make_trials(CampaignSpec(trials=2)))


def test_one_strategy_object_chooses_afresh_for_every_episode():
    """A controller inserting several pegs reuses its strategy: a missed spiral in one episode must
    not make the next one skip the spiral."""
    from pegtube.sim import run_episode

    strategy = make_strategy("adaptive")
    cfg = InsertionConfig(start_uncertainty_mm=1.5)
    first = run_episode(PEG, TUBE, (-4.0, 3.0), tilt_deg=7.5, seed=2, strategy=strategy, insertion=cfg)
    assert first.searches == 2  # the spiral missed, the depth search found it
    second = run_episode(PEG, TUBE, (0.5, 0.4), tilt_deg=7.5, seed=3, strategy=strategy, insertion=cfg)
    assert second.extra["adaptive_choice"] == "spiral" and second.success


def test_the_ring_covers_sqrt3_reach_and_starts_nearest_the_estimate():
    """Independently of the strategy: every point within sqrt(3) x the reach of the centre lies
    within the reach of the centre or of one of the six ring points."""
    import numpy as np

    from pegtube.control.strategies import hex_ring

    reach = 3.6
    ring = np.array(hex_ring((1.0, -2.0), reach, 100.0))
    assert ring.shape == (6, 2)
    assert np.allclose(np.hypot(ring[:, 0] - 1.0, ring[:, 1] + 2.0), reach)
    first = math.degrees(math.atan2(ring[0, 1] + 2.0, ring[0, 0] - 1.0))
    assert abs(pt.estimation.angle_diff_deg(first, 100.0)) < 1e-9
    rng = np.random.default_rng(5)
    pts = np.array([1.0, -2.0]) + rng.uniform(-1, 1, (20000, 2)) * math.sqrt(3) * reach
    pts = pts[np.hypot(pts[:, 0] - 1.0, pts[:, 1] + 2.0) <= math.sqrt(3) * reach * 0.999]
    centres = np.vstack([[1.0, -2.0], ring])
    d = np.min(np.hypot(pts[:, None, 0] - centres[None, :, 0], pts[:, None, 1] - centres[None, :, 1]), axis=1)
    assert d.max() <= reach + 1e-9
    # and a bit further out some points are not covered: the bound is tight
    far = np.array([1.0, -2.0]) + 1.05 * math.sqrt(3) * reach * np.array([math.cos(math.radians(130)),
                                                                      math.sin(math.radians(130))])
    assert np.min(np.hypot(*(centres - far).T)) > reach


def test_beyond_the_reach_of_one_depth_search_the_ring_finds_the_hole():
    """Trial 2 of the public benchmark's NIST 4 mm peg at sigma 2 mm: a hole in a plate 2.3 peg
    radii from the start. The depth search alone fails ("hole not found after 2 searches"); the
    adaptive strategy's ring of depth searches finds and inserts it."""
    from pegtube.sim import CellConfig, run_episode

    peg, plate = pt.Peg(1.994), pt.Tube.plate(2.05, 23.0)
    start = (-4.630269716561829, -0.41224399064470774)
    ins = InsertionConfig(start_uncertainty_mm=6.569708517540586, start_sigma_mm=2.0, max_search_time_s=60.0)
    alone = run_episode(peg, plate, start, tilt_deg=7.5, seed=468886862, cell=CellConfig(friction=0.3),
                        insertion=ins)
    assert not alone.success and alone.fault == "hole-not-found"
    res = run_episode(peg, plate, start, tilt_deg=7.5, seed=468886862, cell=CellConfig(friction=0.3),
                      strategy=make_strategy("adaptive"), insertion=ins)
    assert res.extra["adaptive_choice"] == "depth + pattern"
    assert res.extra["pattern_points"] >= 1 and res.searches >= 2
    assert res.success and res.evidence.proven and res.extra["truly_inserted"], res.outcome
    assert res.extra["peak_true_force_n"] < 30.0


def test_a_search_budget_ends_the_search_with_a_timeout_and_retracts():
    from pegtube.sim import run_episode

    res = run_episode(PEG, TUBE, (-4.0, 3.0), tilt_deg=7.5, seed=3, strategy=make_strategy("spiral"),
                      insertion=InsertionConfig(max_search_time_s=8.0))
    assert not res.success and res.fault == "timeout" and "search budget of 8 s" in res.outcome
    assert 8.0 <= res.robot_time_s < 12.0  # the budget, then the retract
    assert res.extra["peak_true_force_n"] < 25.0


def test_gaussian_start_errors_in_a_campaign_spec():
    import numpy as np

    spec = CampaignSpec(trials=3000, seed=8, strategies=("depth",), peg_radius_mm=4.0, clearance_mm=0.05,
                        offset_sigma_mm=2.0, prior_from_offsets=True)
    ts = make_trials(spec)
    xy = np.array([[t.offset_x_mm, t.offset_y_mm] for t in ts])
    assert np.allclose(xy.std(axis=0), 2.0, rtol=0.05) and np.allclose(xy.mean(axis=0), 0.0, atol=0.12)
    prior = ts[0].extra["start_uncertainty_mm"]
    assert prior == pytest.approx(math.sqrt(2 * math.log(100)) * 2.0 + 0.5)
    inside = np.mean(np.hypot(xy[:, 0], xy[:, 1]) <= prior - 0.5)
    assert 0.985 < inside < 0.995  # the 99 % radius
    # every other draw of a trial is the one it has without Gaussian offsets
    plain = make_trials(CampaignSpec(trials=3000, seed=8, strategies=("depth",), peg_radius_mm=4.0,
                                     clearance_mm=0.05))
    assert [t.seed for t in ts] == [t.seed for t in plain]
    with pytest.raises(pt.PegtubeError, match="offset_sigma_mm"):
        CampaignSpec(offset_sigma_mm=-1.0)


@pytest.mark.parametrize("insertion,choice", [
    ({"start_sigma_mm": 1.0}, "spiral"),  # E[d^2] = 2 mm^2: the spiral expects 4.3 s
    ({"start_uncertainty_mm": 3.53}, "depth"),  # the same 99 % radius as uniform: 9.0 s > 8.1 s
])
def test_a_gaussian_prior_expects_the_spiral_sooner(insertion, choice):
    from pegtube.sim import run_episode

    cfg = InsertionConfig(**insertion)
    assert cfg.prior_radius_mm(9.42) == pytest.approx(3.53, abs=0.01)
    res = run_episode(PEG, TUBE, (0.8, -0.6), tilt_deg=7.5, seed=4, strategy=make_strategy("adaptive"),
                      insertion=cfg)
    assert res.extra["adaptive_choice"] == choice
    assert res.success and res.evidence.proven, res.outcome


def test_a_profile_without_a_hole_edge_is_no_estimate_and_the_pattern_goes_on():
    """Trial 27 of the public benchmark's NIST 4 mm peg at sigma 2 mm. The second search starts
    beyond the reach of the hole's edge: its profile is noise and the gripper's sway. The fit
    explained it as flat with the peg 11.2 mm out, at confidence 1, and the advance moved fast
    toward that, across the hole: 38.4 N true at the far wall. Now such a fit is no estimate, the
    pattern goes on, and the true force stays far below the limit."""
    from pegtube.sim import CellConfig, run_episode

    peg, plate = pt.Peg(1.994), pt.Tube.plate(2.05, 23.0)
    ins = InsertionConfig(start_uncertainty_mm=6.569708517540586, start_sigma_mm=2.0, max_search_time_s=60.0)
    res = run_episode(peg, plate, (0.23512833438024797, -4.464436677841774), tilt_deg=7.5, seed=1600580276,
                      cell=CellConfig(friction=0.3), strategy=make_strategy("adaptive"), insertion=ins)
    assert any("the profile shows no hole edge" in line for line in res.log)
    assert res.success and res.evidence.proven and res.extra["truly_inserted"], res.outcome
    assert res.extra["peak_true_force_n"] < 20.0
