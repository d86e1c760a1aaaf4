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
    assert res.success and res.evidence["proven"], res.outcome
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
    assert res.success and res.evidence["proven"], res.outcome
    assert res.searches == 2
    assert {p.name for p in res.phases} >= {"spiral", "rotate"}


def test_campaigns_can_give_every_strategy_the_prior():
    spec = CampaignSpec(trials=4, seed=1, strategies=("adaptive", "depth"), offset_frac=(0.1, 0.25),
                        peg_radius_mm=9.42, prior_from_offsets=True)
    for t in make_trials(spec):
        assert t.extra["start_uncertainty_mm"] == pytest.approx(0.25 * 9.42 + 0.5)
    assert all(not t.extra for t in make_trials(CampaignSpec(trials=2)))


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
