"""Holes in plates (no outer rim): localization, the simulated cell, the CLI, campaigns, cell files.

The exact geometry of a plate is checked against the brute-force reference in
``test_geometry_exact.py``; here, what a user of plates runs.
"""

import json

import numpy as np
import pytest

import pegtube as pt
from cli import pegtube_cli
from pegtube.campaign import CampaignSpec, ResultStore, make_trials

PEG, PLATE = pt.Peg(9.42), pt.Tube.plate(9.70, 40.0)
PARTS = ["--peg-radius", "9.42", "--inner-radius", "9.70", "--plate"]


def cli(*args, fresh=False):
    """In this process, or ``fresh`` for a campaign (its Dask workers)."""
    return pegtube_cli(*args, fresh=fresh)


@pytest.mark.parametrize("frac", [0.3, 1.0, 1.5])
def test_locate_finds_the_hole_in_a_plate_beyond_the_tubes_safe_offset(frac):
    """One minimum, the hole's, out to the capture range: 1.5 r is far beyond a tube's 0.92 r."""
    rng = np.random.default_rng(int(frac * 100))
    reach = 1.6 * PEG.radius_mm
    for _ in range(8):
        ph = rng.uniform(0, 2 * np.pi)
        off = (frac * PEG.radius_mm * np.cos(ph), frac * PEG.radius_mm * np.sin(ph))
        s = pt.synthetic_profile(PEG, PLATE, 7.5, off, rng)
        for method in ("argmin", "auto"):
            est = pt.locate(s.alpha_deg, s.depth_mm, PEG, PLATE, tilt_deg=7.5, method=method,
                            max_offset_mm=reach)
            err = abs((est.hole_direction_deg - pt.hole_direction_deg(off) + 180) % 360 - 180)
            assert est and err < 3.5, (method, off, err)


def test_a_plate_episode_inserts_beyond_the_tubes_safe_offset_with_proof():
    from pegtube.sim import run_episode

    off = (-12.5, 5.0)  # 1.43 r; on the paper's tube this start is beyond the outer-rim minimum
    res = run_episode(PEG, PLATE, off, tilt_deg=7.5, seed=3)
    assert res.success and res.evidence.proven, res.outcome
    assert res.extra["truly_inserted"] and not res.extra["false_success"]
    assert abs((res.hole_direction_deg - res.true_hole_direction_deg + 180) % 360 - 180) < 3.0
    assert res.peak_force_n < 40.0


def test_cli_profile_safe_offset_and_bad_combinations():
    p = cli("profile", *PARTS, "--tilt", "7.5", "--offset", "-15", "0", "--step", "1", "--json")
    assert p.returncode == 0, p.stderr
    data = json.loads(p.stdout)
    assert not any("outer" in c for c in data["contact"])
    a = np.asarray(data["alpha_deg"])
    assert a[int(np.argmin(data["depth_mm"]))] in (0.0, 359.0, 1.0)  # the hole lies at 0 deg
    s = cli("safe-offset", *PARTS, "--tilt", "7.5", "--json")
    assert s.returncode == 0, s.stderr
    so = json.loads(s.stdout)
    assert so["exact_mm"] == pytest.approx(9.70 + 9.42 * np.cos(np.deg2rad(7.5)), abs=1e-9)
    both = cli("safe-offset", *PARTS, "--outer-radius", "12.65", "--tilt", "7.5")
    assert both.returncode == 2 and "not allowed with" in both.stderr and "Traceback" not in both.stderr
    camp = cli("campaign", "--out", "x.csv", "--plate", "--wall", "3")
    assert camp.returncode == 2 and "--plate has no outer rim" in camp.stderr


def test_a_plate_campaign_stores_inf_and_reports(tmp_path):
    spec = CampaignSpec(trials=3, seed=5, strategies=("depth",), plate=True, peg_radius_mm=9.42,
                        clearance_mm=0.28, offset_frac=(0.2, 1.4))
    trials = make_trials(spec)
    assert all(t.outer_radius_mm == float("inf") for t in trials)
    out = tmp_path / "plate.csv"
    p = cli("campaign", "--out", str(out), "--plate", "--trials", "2", "--strategies", "depth",
            "--peg-radius", "9.42", "--inner-radius", "9.70", "--offset-frac", "1.1", "1.4",
            "--workers", "0", "--no-progress")  # in this process, without Dask
    assert p.returncode == 0, p.stderr
    rows = ResultStore(out).rows()
    assert len(rows) == 2 and all(r["outer_radius_mm"] == float("inf") for r in rows)
    assert all(r["success"] and not r["false_success"] for r in rows), [r["outcome"] for r in rows]
    rep = cli("report", str(out), "--html", str(tmp_path / "r.html"))
    assert rep.returncode == 0, rep.stderr
    assert "plate" in (tmp_path / "r.html").read_text()


def test_a_cell_file_takes_plate_true(tmp_path):
    from pegtube.robots.cellfile import load_cell

    base = '[robot]\nkind = "ur-rtde"\nhost = "127.0.0.1"\n[search]\ntilt_deg = 7.5\nsurface_z_mm = 0.0\n'
    f = tmp_path / "cell.toml"
    f.write_text(base + "[parts]\npeg_radius_mm = 9.42\ninner_radius_mm = 9.70\nplate = true\n")
    cell = load_cell(f)
    assert cell.tube.is_plate
    f.write_text(base + "[parts]\npeg_radius_mm = 9.42\ninner_radius_mm = 9.70\nplate = true\n"
                 "outer_radius_mm = 12.65\n")
    with pytest.raises(pt.PegtubeError, match="plate = true has no outer rim"):
        load_cell(f)
    f.write_text(base + "[parts]\npeg_radius_mm = 9.42\ninner_radius_mm = 9.70\n")
    with pytest.raises(pt.PegtubeError, match=r"outer_radius_mm is required \(or plate = true\)"):
        load_cell(f)


def test_the_spiral_keeps_the_true_force_in_budget_when_the_peg_drops_in():
    """A plate-campaign spiral that met the far wall at 7.8 mm/s: 56 N at the sensor (limit 40 N,
    budget 50 N). The spiral's speed is now capped by the safety layer's contact speed."""
    from pegtube.control import make_strategy
    from pegtube.sim import run_episode

    res = run_episode(PEG, PLATE, (1.3188194487361153, 2.9142542354297603), tilt_deg=7.5, seed=218479360,
                      strategy=make_strategy("spiral"))
    assert res.success and res.evidence.proven, res.outcome
    speed = [line for line in res.log if "spiral: pitch" in line]
    assert speed and float(speed[0].split("speed ")[1].split(" mm/s")[0]) <= 3.47
    assert res.extra["peak_true_force_n"] <= 50.0


def test_a_spiral_that_catches_the_holes_edge_lifts_off_it_and_stays_in_budget():
    """Trial 103 of the strategy comparison: sliding back over the bore's sharp edge, the flat cap
    caught it and the lateral force reached 41 N at the sensor (55-59 N on other trials); the
    spiral now stands and lifts until the force eases, and goes on."""
    from pathlib import Path

    from pegtube.campaign import CampaignSpec, make_trials
    from pegtube.campaign.trial import run_trial

    spec = CampaignSpec.from_toml(Path(__file__).parent.parent / "docs" / "campaigns" / "compare.toml")
    t = next(t for t in make_trials(spec) if t.trial == 103 and t.strategy == "spiral")
    row = run_trial(t)
    assert row["success"] and not row["false_success"], row["outcome"]
    assert row["peak_true_force_n"] < 30.0


def test_an_advance_beside_a_tight_hole_backs_off_and_spirals_around_the_fit(monkeypatch):
    """NIST's 8 mm peg at 0.057 mm clearance: the line to the fitted position passed 0.07 mm beside
    the axis, the rim (of a peg turned to a fitted 0.16 deg tube tilt) caught the bore's far edge and
    the lateral force rose to 41.5 N (the force limit stopped it). Now the advance backs off at 10 N
    and a short spiral around the fitted position finds the hole. (The controller now keeps such a
    peg vertical, since 0.16 deg is below what it resolves; the tilt is forced here to replay it.)"""
    import pegtube.control.strategies.depth as depth
    from pegtube.control import InsertionConfig
    from pegtube.sim import CellConfig, run_episode

    monkeypatch.setattr(depth, "TILT_SIGNAL_MIN_MM", 0.0)

    peg, plate = pt.Peg(3.993), pt.Tube.plate(4.05, 23.0)
    res = run_episode(peg, plate, (-4.214963002840549, 1.9200896769167217), tilt_deg=7.5, seed=1238692222,
                      cell=CellConfig(friction=0.3), insertion=InsertionConfig(start_uncertainty_mm=8.486))
    assert res.extra["edge_catches"] >= 1 and res.extra["local_spirals"] == 1
    assert res.success and res.evidence.proven and res.extra["truly_inserted"], res.outcome
    assert res.extra["peak_true_force_n"] < 20.0 and res.searches == 1


def test_a_peg_jammed_in_a_tight_bore_is_backed_out_slowly(monkeypatch):
    """NIST's 4 mm peg (0.056 mm clearance) straightened to a wrong 0.75 deg tube tilt jams 9 mm
    deep (with the wedge turn held off; with it, the peg turns with the moment and goes in).
    Pulled out at the free-move speed it broke loose with 50 N at the sensor; inside the bore the
    retract now backs out at the wall-probe speed and would stop above the jam force."""
    import pegtube.control.primitives.insert as insert
    import pegtube.control.strategies.depth as depth
    from pegtube.control import InsertionConfig
    from pegtube.control.primitives.wedge import WedgeTurn
    from pegtube.sim import CellConfig, run_episode

    monkeypatch.setattr(depth, "TILT_SIGNAL_MIN_MM", 0.0)  # follow the fitted tilt, as before
    peg, plate = pt.Peg(1.994), pt.Tube.plate(2.05, 23.0)

    def episode():
        return run_episode(peg, plate, (-0.3158511500942817, 0.0023266658055258313), tilt_deg=7.5,
                           seed=1712104667, cell=CellConfig(friction=0.3),
                           insertion=InsertionConfig(start_uncertainty_mm=3.53, start_sigma_mm=1.0))

    turned = episode()
    assert turned.success and any("turns about its cap" in line for line in turned.log), turned.outcome
    class NoTurn(WedgeTurn):  # the turn held off: the first stall is the jam, as it was
        def __init__(self, axis, *noise):
            super().__init__(axis, *noise)
            self.engaged, self.busy_s = True, float("inf")

    monkeypatch.setattr(insert, "WedgeTurn", NoTurn)
    res = episode()
    assert res.fault == "jam", res.outcome
    assert res.extra["peak_true_force_n"] < 40.0
    retract = next(p for p in res.phases if p.name == "retract")
    assert retract.end_s - retract.start_s > 5.0  # ~9 mm at 1.5 mm/s, then the free move


NIST12_NEAR_AXIS = {  # docs/benchmark/nist_round_12mm_sigma1mm.csv.campaign.json
    "clearance_mm": [0.1085, 0.1085], "faults": ["none"], "force_noise_n": [0.05, 0.05],
    "friction": 0.3, "ideal": False, "max_search_time_s": 60.0, "method": "auto",
    "offset_frac": [0.0, 1.2], "offset_sigma_mm": 1.0, "peg_radius_mm": [5.9915, 5.9915],
    "plate": True, "prior_from_offsets": True, "repeatability_mm": [0.1, 0.1], "seed": 1010,
    "strategies": ["depth", "adaptive", "spiral"], "tilt_deg": [7.5, 7.5], "trials": 60,
    "tube_height_mm": 23.0, "wall_mm": 3.0}


def test_auto_in_a_plate_takes_the_deepest_minimum_when_the_model_does_not_explain_the_profile():
    """tests/data/nist12_near_axis_profile.csv: the profile the MuJoCo cell recorded for NIST's
    12 mm peg 0.33 mm from the axis of its plate hole (the public benchmark's trial 24 at 1 mm),
    the hole toward 5.57 deg. The exact model does not explain it (the cap in the hole's mouth);
    the cusp test, made to tell a tube's hole from its outer rim, picks a sharper dent 157 deg
    off, and the trial failed twice. A plate has no outer rim: its deepest minimum is the hole's."""
    from pathlib import Path

    from pegtube.estimation import angle_diff_deg
    from pegtube.estimation.profile_csv import read_profile_csv

    a, z = read_profile_csv(Path(__file__).parent / "data" / "nist12_near_axis_profile.csv")
    peg, plate = pt.Peg(5.9915), pt.Tube.plate(6.1, 23.0)
    est = pt.locate(a, z, peg, plate, 7.5, "auto", fit_tube_tilt=True, max_offset_mm=8.99)
    assert est.method == "auto:argmin" and "fit failed" in est.reason
    assert abs(angle_diff_deg(est.hole_direction_deg, 5.57)) < 10.0
    assert abs(angle_diff_deg(pt.locate(a, z, peg, plate, 7.5, "cusp").hole_direction_deg, 5.57)) > 90
    # the paper's argmin in a plate is not marked down for an outer rim it does not have
    assert pt.locate(a, z, peg, plate, 7.5, "argmin").confidence > 0.9


@pytest.mark.slow
def test_the_near_axis_nist_12mm_trial_inserts_at_the_first_search():
    from pegtube.campaign.trial import run_trial

    t = next(t for t in make_trials(CampaignSpec.from_mapping(NIST12_NEAR_AXIS))
             if t.key == (24, "depth", "none"))
    row = run_trial(t)
    assert row["success"] and row["searches"] == 1 and not row["false_success"], row["outcome"]
    assert row["peak_true_force_n"] < 30.0
