"""Hole localization: cleaning, each method's behaviour, failures, and the paper's claims."""

import math

import numpy as np
import pytest

import pegtube as pt
from pegtube.estimation import ProfileNoise, angle_diff_deg, clean_profile

PEG, TUBE, TILT = pt.Peg(9.42), pt.Tube(9.70, 12.65), 7.5
FIG5 = (-7.53, -7.2)


def ideal(offset, n=360):
    a = np.arange(n) * 360.0 / n
    return a, pt.depth_profile(PEG, TUBE, TILT, offset, a).depth_mm


def test_clean_profile_drops_nan_rejects_spikes_and_wraps():
    a, d = ideal(FIG5)
    d = d.copy()
    d[[10, 200]] += [0.8, -0.6]
    d[50] = np.nan
    c = clean_profile(a + 720.0, d)
    assert not isinstance(c, str)
    assert c.dropped == 1 and c.spikes == 2 and c.alpha_deg.size == 357
    assert np.all(np.diff(c.alpha_deg) > 0) and c.alpha_deg.max() < 360


def test_clean_profile_reports_gaps_and_too_few_samples():
    a, d = ideal(FIG5)
    keep = (a < 100) | (a > 150)
    assert "gap of" in clean_profile(a[keep], d[keep])
    assert "too few samples" in clean_profile(a[:20], d[:20])
    with pytest.raises(pt.PegtubeError, match="equal length"):
        clean_profile(a, d[:-1])


def test_beyond_safe_offset_argmin_points_away_cusp_and_fit_find_the_hole():
    a, d = ideal(FIG5)
    hole = pt.hole_direction_deg(FIG5)
    arg = pt.locate(a, d, PEG, TUBE, TILT, "argmin")
    assert abs(angle_diff_deg(arg.hole_direction_deg, hole)) > 170  # the paper's failure mode
    assert abs(angle_diff_deg(arg.rejected_direction_deg, hole)) < 1.0
    # ... and it says so: its choice is the smooth minimum, the sharp one is elsewhere
    assert arg.confidence < 0.05 and "beyond the safe offset" in arg.reason
    near = pt.locate(*ideal((-4.0, -3.0)), PEG, TUBE, TILT, "argmin")  # within the safe offset
    assert abs(angle_diff_deg(near.hole_direction_deg, pt.hole_direction_deg((-4.0, -3.0)))) < 1.0
    assert near.confidence > 0.95 and not near.reason
    cusp = pt.locate(a, d, PEG, TUBE, TILT, "cusp")
    assert abs(angle_diff_deg(cusp.hole_direction_deg, hole)) < 0.5
    fit = pt.locate(a, d, PEG, TUBE, TILT, "fit")
    assert abs(angle_diff_deg(fit.hole_direction_deg, hole)) < 0.01
    np.testing.assert_allclose(fit.offset_mm, FIG5, atol=1e-4)
    assert fit.confidence > 0.999 and abs(fit.depth_bias_mm) < 1e-4
    assert abs(angle_diff_deg(fit.rejected_direction_deg, hole)) > 150


def test_fit_recovers_offset_and_bias_with_uncertainty():
    rng = np.random.default_rng(11)
    errs, sig = [], []
    for _ in range(30):
        d = rng.uniform(2, 9)
        ph = rng.uniform(0, 2 * np.pi)
        s = pt.synthetic_profile(PEG, TUBE, TILT, (d * np.cos(ph), d * np.sin(ph)), rng)
        e = pt.locate(s.alpha_deg, s.depth_mm, PEG, TUBE, TILT, "fit")
        assert e, e.reason
        errs.append(np.hypot(*(np.array(e.offset_mm) - s.true_offset_mm)))
        sig.append(e.offset_sigma_mm)
        assert abs(e.depth_bias_mm - s.depth_bias_mm) < 0.02
    errs, sig = np.array(errs), np.array(sig)
    assert np.median(errs) < 0.05
    # the stated sigma is the rms radial error, calibrated (benchmarks/eval_sigma.py): about 63 %
    # of errors within 1 sigma and 98 % within 2 (30 trials: a binomial band around those)
    assert 0.40 <= np.mean(errs <= sig) <= 0.85 and np.mean(errs <= 2 * sig) >= 0.85


def test_particle_sigma_is_calibrated_over_the_evaluation_mix():
    """The calibration's own mix (benchmarks/eval_sigma.py): three geometries, 0-1.3 r."""
    rng = np.random.default_rng(21)
    errs, sig = [], []
    for r, r1, r2 in ((9.42, 9.70, 12.65), (9.0, 9.10, 12.0), (24.0, 24.28, 27.23)):
        peg, tube = pt.Peg(r), pt.Tube(r1, r2)
        for _ in range(6):
            d, ph = rng.uniform(0, 1.3) * r, rng.uniform(0, 2 * np.pi)
            s = pt.synthetic_profile(peg, tube, TILT, (d * np.cos(ph), d * np.sin(ph)), rng)
            e = pt.locate(s.alpha_deg, s.depth_mm, peg, tube, TILT, "particle", rng=rng)
            if abs(angle_diff_deg(e.hole_direction_deg, pt.hole_direction_deg(s.true_offset_mm))) < 90:
                errs.append(float(np.hypot(*(np.array(e.offset_mm) - s.true_offset_mm))))
                sig.append(e.offset_sigma_mm)
    errs, sig = np.array(errs), np.array(sig)
    assert errs.size >= 14
    assert 0.35 <= np.mean(errs <= sig) <= 0.95 and np.mean(errs <= 2 * sig) >= 0.7
    assert np.all(sig >= 0.04 - 1e-12)  # the floor: never a spread of a few um


@pytest.mark.parametrize("scale,tilt,needle", [
    (1e-3, TILT, "metres?"),  # depths in metres
    (1e3, TILT, "give the depths in mm and the tilt in degrees"),  # in micrometres
    (1.0, math.radians(TILT), "was it given in radians"),  # tilt in radians
])
def test_a_profile_that_cannot_be_mm_at_this_tilt_is_an_error(scale, tilt, needle):
    a, d = ideal(FIG5)
    with pytest.raises(pt.PegtubeError, match=needle.replace("?", r"\?")):
        pt.locate(a, d * scale, PEG, TUBE, tilt)


def test_the_scale_check_accepts_every_real_profile():
    rng = np.random.default_rng(5)
    for noise in (ProfileNoise(), ProfileNoise(depth_sigma_mm=0.05)):
        for d in (0.2, 3.0, 9.0, 13.0):
            s = pt.synthetic_profile(PEG, TUBE, TILT, (d, 0.0), rng, noise)
            pt.locate(s.alpha_deg, s.depth_mm, PEG, TUBE, TILT)  # never raises


def test_failures_are_falsy_with_a_reason():
    a = np.linspace(0, 360, 200, endpoint=False)
    flat = np.full_like(a, 9.42 * math.sin(math.radians(7.5)))
    est = pt.locate(a, flat, PEG, TUBE, TILT, "fit")
    assert not est and "flat" in est.reason and math.isnan(est.hole_direction_deg)
    est = pt.locate(a[:10], flat[:10], PEG, TUBE, TILT)
    assert not est and "too few samples" in est.reason
    with pytest.raises(pt.PegtubeError, match="allowed: auto, argmin, cusp, fit, particle"):
        pt.locate(a, flat, PEG, TUBE, TILT, "magic")
    assert est.to_dict()["hole_direction_deg"] is None


def _direction_success(e, true_offset, clearance):
    d = float(np.hypot(*true_offset))
    err = abs(angle_diff_deg(e.hole_direction_deg, float(pt.hole_direction_deg(true_offset))))
    return bool(e) and (d < clearance or (err < 90 and d * math.sin(math.radians(err)) < clearance))


@pytest.mark.parametrize("lo,hi,trials,target", [(0.0, 1.0, 200, 0.99), (1.0, 1.3, 100, 0.95)])
def test_auto_meets_the_direction_targets_on_the_paper_geometry(lo, hi, trials, target):
    """sigma = 0.02 mm and every robot imperfection of ProfileNoise: >= 99 % up to r, >= 95 % to 1.3 r.

    Success = the straight advance along the estimate passes within the clearance of the axis.
    """
    rng = np.random.default_rng([7, int(lo * 10)])
    ok = 0
    for _ in range(trials):
        d = rng.uniform(lo, hi) * PEG.radius_mm
        ph = rng.uniform(0, 2 * np.pi)
        s = pt.synthetic_profile(PEG, TUBE, TILT, (d * np.cos(ph), d * np.sin(ph)), rng,
                                 ProfileNoise(depth_sigma_mm=0.02))
        e = pt.locate(s.alpha_deg, s.depth_mm, PEG, TUBE, TILT, "auto")
        ok += _direction_success(e, s.true_offset_mm, TUBE.inner_radius_mm - PEG.radius_mm)
    assert ok / trials >= target


def test_paper_sensitivity_claims_recomputed():
    """Sec. IV-B: minima depth difference and direction error per 0.1 mm (paper: 0.526 / 6 deg)."""
    c = ((9.70 + 12.65) / 2, 0.0)
    p = pt.depth_profile(PEG, TUBE, TILT, c, step_deg=0.01)
    a, d = p.alpha_deg, p.depth_mm
    i_h = int(np.argmin(np.where(np.abs(a - 180) < 30, d, np.inf)))
    i_o = int(np.argmin(np.where(np.abs(a - 180) > 90, d, np.inf)))
    assert a[i_h] == pytest.approx(180.0, abs=0.01)
    assert d[i_h] - d[i_o] == pytest.approx(0.507, abs=0.002)
    step = next(k for k in range(1, a.size) if d[(i_h + k) % a.size] > d[i_h] + 0.1) * 0.01
    assert step == pytest.approx(5.9, abs=0.1)


@pytest.mark.parametrize("method,lo,hi,trials,target", [
    ("argmin", 0.0, 0.6, 40, 0.95),   # the paper's method works inside its safe offset ...
    ("cusp", 0.0, 1.0, 40, 0.95),     # ... the shape classifier up to the radius ...
    ("fit", 0.5, 1.3, 40, 0.99),      # ... the model fit beyond it ...
    ("particle", 0.5, 1.0, 8, 0.75),  # ... and the slow baseline of ref. [3]
])
def test_each_method_on_the_paper_geometry(method, lo, hi, trials, target):
    """Share of trials whose direction leads to insertion, with direction and position errors."""
    rng = np.random.default_rng([13, int(hi * 10)])
    ok, dir_err, pos_err = 0, [], []
    for _ in range(trials):
        d = rng.uniform(lo, hi) * PEG.radius_mm
        ph = rng.uniform(0, 2 * np.pi)
        s = pt.synthetic_profile(PEG, TUBE, TILT, (d * np.cos(ph), d * np.sin(ph)), rng)
        e = pt.locate(s.alpha_deg, s.depth_mm, PEG, TUBE, TILT, method, rng=rng)
        assert not e or e.method == method
        good = _direction_success(e, s.true_offset_mm, TUBE.inner_radius_mm - PEG.radius_mm)
        ok += good
        if e:
            dir_err.append(abs(angle_diff_deg(e.hole_direction_deg, pt.hole_direction_deg(s.true_offset_mm))))
            if e.offset_mm is not None:
                pos_err.append(np.hypot(*(np.array(e.offset_mm) - s.true_offset_mm)))
    assert ok / trials >= target
    assert np.median(dir_err) < {"argmin": 1.5, "cusp": 0.6, "fit": 0.2, "particle": 2.0}[method]
    if method in ("fit", "particle"):
        assert np.median(pos_err) < {"fit": 0.05, "particle": 0.4}[method]


def test_tilt_in_tube_frame_geometry():
    from pegtube.geometry.profile import tilt_in_tube_frame

    a = np.deg2rad(np.array([0.0, 90.0, 180.0, 270.0]))
    th, az = tilt_in_tube_frame(np.deg2rad(7.5), a, 0.0, 0.0)
    np.testing.assert_allclose(np.rad2deg(th), 7.5)
    np.testing.assert_allclose(np.rad2deg(az) % 360, [0, 90, 180, 270], atol=1e-9)
    # the tube leans toward +x by 0.5 deg: a peg leaning +x is 0.5 deg less tilted relative to it
    th, az = tilt_in_tube_frame(np.deg2rad(7.5), a, np.deg2rad(0.5), 0.0)
    np.testing.assert_allclose(np.rad2deg(th[[0, 2]]), [7.0, 8.0], atol=1e-9)
    np.testing.assert_allclose(np.rad2deg(th[[1, 3]]), np.rad2deg(np.arccos(np.cos(np.deg2rad(7.5))
                                                                             * np.cos(np.deg2rad(0.5)))),
                               atol=1e-9)


def test_fitting_the_tube_tilt_removes_the_offset_bias_of_a_tilted_tube():
    """MuJoCo ground truth: a tube tilted 0.5 deg biases the 3-parameter fit; the 5-parameter one not."""
    from dataclasses import replace

    from pegtube.control import InsertionConfig, InsertionController
    from pegtube.sim import CellConfig, Imperfections, SimCell

    errs = {False: [], True: []}
    for k, start in enumerate([(6.0, -4.0), (-3.0, 7.5), (2.0, 4.0)]):
        cell = SimCell(PEG, TUBE, (*start, 3.0),
                       CellConfig(imperfections=replace(Imperfections(), tube_tilt_deg=0.5)), seed=k)
        rec = InsertionController(cell, PEG, TUBE, InsertionConfig(surface_z_mm=0.0)).measure_profile()
        true = np.asarray(start) + cell.start_error_mm[:2]
        for tube_tilt in (False, True):
            e = pt.locate(rec.profile["alpha_deg"], rec.profile["depth_mm"], PEG, TUBE, TILT, "fit",
                          fit_tube_tilt=tube_tilt)
            # the plain fit either refuses (the model cannot explain the profile) or is biased
            errs[tube_tilt].append(np.hypot(*(np.array(e.offset_mm) - true)) if e else np.inf)
            if tube_tilt:
                assert e.details["tube_tilt_deg"] == pytest.approx(0.5, abs=0.2)
    assert min(errs[False]) > 0.2 and max(errs[True]) < 0.2


def test_a_dent_in_the_plateau_is_not_a_candidate_minimum():
    """A profile with one deep, rounded minimum (a compliant small peg near the axis) and a dent of
    noise in its plateau: the dent has the sharper kink, but it is no minimum (it lies at the top of
    the profile); the cusp method must point to the deep one."""
    from pegtube.estimation.minima import candidate_minima, locate_cusp
    from pegtube.estimation.profile_data import clean_profile

    rng = np.random.default_rng(17)
    a = np.arange(0.0, 360.0, 0.72)
    z = 0.86 - 1.1 * np.exp(-0.5 * (((a - 95.0 + 180.0) % 360.0 - 180.0) / 35.0) ** 2)  # rounded
    z = np.minimum(z, 0.86)
    z[(a > 258) & (a < 266)] -= np.array([0.0, 0.006, 0.012, 0.018, 0.012, 0.006, 0.0, 0.0, 0.0,
                                          0.0, 0.0])[: int(np.sum((a > 258) & (a < 266)))]  # a sharp dent
    z = z + rng.normal(0, 0.002, a.size)
    p = clean_profile(a, z)
    cands = candidate_minima(p)
    assert all(abs(pt.estimation.angle_diff_deg(float(p.alpha_deg[i]), 95.0)) < 20 for i in cands)
    est = locate_cusp(p)
    assert est and abs(pt.estimation.angle_diff_deg(est.hole_direction_deg, 95.0)) < 5.0


@pytest.mark.parametrize("d_mm", [14.0, 16.0, 18.0])
def test_the_shallow_hole_ward_cusp_beyond_the_safe_offset_stays_a_candidate(d_mm):
    """Beyond 1.45 r on the paper's tube the outer rim's minimum is deep and the hole-ward cusp dips
    less than 20 % of the span (0.07 mm at 18 mm): it must stay a candidate minimum, or the fit
    never starts toward the hole (a filter by fraction of the span lost 14 of 16 starts at 1.5-2 r)."""
    from pegtube.estimation.minima import candidate_minima
    from pegtube.estimation.profile_data import clean_profile

    a = np.arange(0.0, 360.0, 0.5)
    z = pt.depth_profile(pt.Peg(9.42), pt.Tube(9.70, 12.65), 7.5, (-d_mm, 0.0), a).depth_mm
    z = z + np.random.default_rng(2).normal(0.0, 0.003, a.size)
    p = clean_profile(a, z)
    dirs = [float(p.alpha_deg[i]) for i in candidate_minima(p)]
    assert any(abs(pt.estimation.angle_diff_deg(x, 0.0)) < 3.0 for x in dirs), dirs


@pytest.mark.parametrize("width_deg,edge", [(2.0, False), (5.0, True)])
def test_a_dip_the_exact_model_cannot_make_is_no_hole_edge(width_deg, edge):
    """A 0.03 mm dip on a flat plate profile (NIST 4 mm peg). 5 deg wide, it is the edge of the hole
    near the capture range, and the fit points to it. 2 deg wide (a burr, a transient) no offset of
    the exact model makes it: the best fit is flat within the noise, so the profile shows no hole,
    and auto must say so instead of handing the dip to the cusp or the argmin."""
    peg, plate = pt.Peg(1.994), pt.Tube.plate(2.05, 23.0)
    a = np.arange(0.0, 360.0, 0.72)
    dip = np.exp(-0.5 * (((a - 120.0 + 180.0) % 360.0 - 180.0) / width_deg) ** 2)
    z = 0.25 - 0.03 * dip + np.random.default_rng(0).normal(0.0, 0.004, a.size)
    est = pt.locate(a, z, peg, plate, 7.5, max_offset_mm=10.0)
    if edge:
        assert est and abs(angle_diff_deg(est.hole_direction_deg, 120.0)) < 3.0
    else:
        assert not est and est.method == "auto:fit" and "shows no hole edge" in est.reason


def test_a_flat_noisy_profile_gets_no_confidence():
    """No edge under the rim: noise only. It was 'auto:argmin, confidence 1.000' for a random
    direction; the deepest of 720 noisy samples is no dip."""
    rng = np.random.default_rng(1)
    a = np.arange(0.0, 360.0, 0.5)
    est = pt.locate(a, rng.normal(0.0, 0.01, a.size), PEG, TUBE, tilt_deg=TILT)
    assert est.method == "auto:argmin" and est.confidence < 0.05, (est.method, est.confidence)
    assert "no dip deeper than the noise" in est.reason
    near = pt.synthetic_profile(PEG, TUBE, TILT, (-3.0, 2.0), np.random.default_rng(0))  # within the
    plain = pt.locate(near.alpha_deg, near.depth_mm, PEG, TUBE, tilt_deg=TILT, method="argmin")  # safe offset
    assert plain.confidence > 0.9 and "noise" not in plain.reason  # a real dip keeps its confidence


def test_after_a_fit_the_model_cannot_make_the_fallback_is_not_confident():
    """The paper's profile located with a wrong tilt (3 deg for 7.5): the fit fails, the cusp test
    still picks the right minimum, but it may not say 'confidence 1.000' beside 'the exact model
    does not explain the profile'; it says what to check. With the right tilt: the fit, confident."""
    real = pt.synthetic_profile(PEG, TUBE, TILT, (-7.53, -7.2), np.random.default_rng(0))
    wrong = pt.locate(real.alpha_deg, real.depth_mm, PEG, TUBE, tilt_deg=3.0)
    assert wrong.method == "auto:cusp", wrong.method
    assert wrong.confidence <= 0.5 and "check the radii and the tilt" in wrong.reason
    assert "does not explain the profile" in wrong.reason
    right = pt.locate(real.alpha_deg, real.depth_mm, PEG, TUBE, tilt_deg=TILT)
    assert right.method == "auto:fit" and right.confidence > 0.9
