"""The paper's Algorithm III.1 and equation (20), against the exact model and the brute force."""

import numpy as np
import pytest

import pegtube as pt
from reference import brute_depth

PEG = pt.Peg(9.42)
TUBE = pt.Tube(9.70, 12.65, 40.0)


def test_paper_model_is_close_to_exact_on_fig5_case():
    exact = pt.depth_profile(PEG, TUBE, 7.5, (-7.53, -7.2), step_deg=0.25)
    paper = pt.depth_profile(PEG, TUBE, 7.5, (-7.53, -7.2), step_deg=0.25, model="paper")
    diff = paper.depth_mm - exact.depth_mm
    assert np.all(np.isfinite(paper.depth_mm))
    # the paper's composite tilt (eq. 5) and swapped ellipse axes (eq. 6) cost ~10 um here
    assert 1e-3 < np.max(np.abs(diff)) < 0.03
    # on the flat face both give r sin(theta)
    face = exact.contact == "rim-face"
    np.testing.assert_allclose(paper.depth_mm[face & (paper.contact == "rim-face")],
                               9.42 * np.sin(np.deg2rad(7.5)))


def test_paper_model_agrees_exactly_at_alpha_on_axes_for_rim_contact():
    """At alpha = 0 and 90 deg eq. (5) is exact, so the face value matches exactly there."""
    lead = 11.175 - 9.42 * np.cos(np.deg2rad(7.5))
    for a in (0.0, 90.0, 180.0, 270.0):
        off = lead * np.array([np.cos(np.deg2rad(a)), np.sin(np.deg2rad(a))])
        e = pt.depth_profile(PEG, TUBE, 7.5, off, [a])
        p = pt.depth_profile(PEG, TUBE, 7.5, off, [a], model="paper")
        assert e.contact[0] == p.contact[0] == "rim-face"
        assert p.depth_mm[0] == pytest.approx(e.depth_mm[0], abs=1e-12)


def test_paper_safe_offset_equation_20():
    s = pt.safe_offset(PEG, TUBE, 7.5)
    # (3 - tan^2) c^2 - 2 R2 (1 - tan^2) c + (r^2 - R2^2 tan^2 - R1^2) = 0, positive root
    t2 = np.tan(np.deg2rad(7.5)) ** 2
    roots = np.roots([3 - t2, -2 * 12.65 * (1 - t2), 9.42**2 - 12.65**2 * t2 - 9.70**2])
    assert s.paper_mm == pytest.approx(max(roots), abs=1e-9)
    assert s.paper_mm == pytest.approx(8.6503, abs=1e-4)


@pytest.mark.parametrize("r,r1,r2,tilt", [(9.42, 9.70, 12.65, 7.5), (9.0, 9.10, 12.0, 5.0),
                                          (24.0, 24.28, 30.0, 7.5)])
def test_exact_safe_offset_is_where_the_minima_swap(r, r1, r2, tilt):
    """Checked with the brute-force reference on both sides of the computed offset."""
    s = pt.safe_offset(pt.Peg(r), pt.Tube(r1, r2, 40.0), tilt)
    th = np.deg2rad(tilt)
    assert np.isfinite(s.exact_mm)
    for d, hole_deeper in ((s.exact_mm - 0.02, True), (s.exact_mm + 0.02, False)):
        cusp = brute_depth(-d, 0.0, 0.0, th, r, r1, r2, 40.0)
        outer = min(brute_depth(-d, 0.0, a, th, r, r1, r2, 40.0)
                    for a in np.deg2rad(np.arange(150.0, 210.01, 0.5)))
        assert (cusp < outer) == hole_deeper, (d, cusp, outer)
