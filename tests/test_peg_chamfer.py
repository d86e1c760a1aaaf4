"""A peg with a chamfer on its bottom edge: the exact geometry against the brute-force reference
(which tests each tube point against the chamfered peg's cone, shares no code with pegtube), and
what the chamfer does to the profile."""

import math

import numpy as np
import pytest

import pegtube as pt
from reference import brute_depth

TUBE = pt.Tube(9.70, 12.65, 40.0)


def _case(rng, k, tube_chamfer):
    r = rng.uniform(1.5, 20)
    pw = rng.uniform(0.05, min(1.5, 0.5 * r))
    pdeg = float(rng.choice([45.0, 30.0, rng.uniform(10, 60)]))
    r1 = r + rng.uniform(0.02, 1.0)
    w = rng.uniform(0.05, 1.5) if tube_chamfer else 0.0
    beta = float(rng.choice([45.0, 30.0, rng.uniform(5, 45)]))
    plate = k % 3 == 0
    r2 = np.inf if plate else r1 + w + rng.uniform(0.5, 5)
    # the reference needs the tilt below 90 deg - the chamfer's angle (a vertical line then
    # leaves the peg's cone downward only); the cell's tilts are far below
    tilt = float(rng.choice([rng.uniform(2, 15), rng.uniform(0, min(30, 89 - pdeg)), 0.0]))
    th = math.radians(tilt)
    # over the bore near its edge (the chamfer on the edge), near the capture range, anywhere
    base = rng.choice([rng.uniform(0, r1 + w - r + 0.5), r1 + r * np.cos(th), rng.uniform(0, 2 * (r1 + r))])
    d = abs(base + rng.normal(0, 0.05))
    ph = rng.uniform(0, 2 * np.pi)
    a = float(rng.choice([ph, ph + np.pi, rng.uniform(0, 2 * np.pi)]))
    peg = pt.Peg(r, chamfer_mm=pw, chamfer_angle_deg=pdeg)
    tube = pt.Tube(r1, None if plate else r2, 40.0, chamfer_mm=w, chamfer_angle_deg=beta)
    ref_args = (d * np.cos(ph), d * np.sin(ph), a, th, r, r1, r2, 40.0)
    ref_kw = {"chamfer": w, "chamfer_deg": beta, "peg_chamfer": pw, "peg_chamfer_deg": pdeg}
    return peg, tube, tilt, (d * np.cos(ph), d * np.sin(ph)), a, ref_args, ref_kw


@pytest.mark.parametrize("tube_chamfer", [False, True], ids=["sharp-tube", "chamfered-tube"])
def test_a_chamfered_peg_matches_brute_force(tube_chamfer):
    rng = np.random.default_rng(2412 + tube_chamfer)
    seen = set()
    for k in range(80):
        peg, tube, tilt, off, a, ref_args, ref_kw = _case(rng, k, tube_chamfer)
        got = pt.depth_profile(peg, tube, tilt, off, [np.rad2deg(a)])
        ref = brute_depth(*ref_args, **ref_kw)
        assert abs(got.depth_mm[0] - ref) < 1e-6, (peg, tube, tilt, off, a, got.depth_mm[0], ref)
        seen.add(str(got.contact[0]))
    # the chamfer itself was the first contact in some cases, on an edge of the tube
    assert "peg-chamfer-edge" in seen, seen
    assert ({"rim-chamfer", "chamfer-edge"} if tube_chamfer else {"rim-inner-edge", "rim-face"}) <= seen, seen


def test_a_chamfer_never_raises_the_profile_and_lowers_the_face_by_its_width():
    """The chamfered peg lies inside the sharp one, so it never touches higher; on the face its
    cap rim (radius r - c) touches, c sin(tilt) lower; where the rim is over the bore the chamfer
    lets the peg sink further (the hole-ward cusp deepens and still points at the hole)."""
    sharp, cham = pt.Peg(9.42), pt.Peg(9.42, chamfer_mm=0.5)
    a = np.arange(0.0, 360.0, 0.5)
    for d in (2.0, 6.0, 10.4):
        p0 = pt.depth_profile(sharp, TUBE, 7.5, (-d, 0.0), a)
        p1 = pt.depth_profile(cham, TUBE, 7.5, (-d, 0.0), a)
        assert np.all(p1.depth_mm <= p0.depth_mm + 1e-12)
        face = (p0.contact == "rim-face") & (p1.contact == "rim-face")
        assert face.any()
        np.testing.assert_allclose(p0.depth_mm[face] - p1.depth_mm[face], 0.5 * math.sin(math.radians(7.5)),
                                   atol=1e-12)
    p0 = pt.depth_profile(sharp, TUBE, 7.5, (-2.0, 0.0), a)
    p1 = pt.depth_profile(cham, TUBE, 7.5, (-2.0, 0.0), a)
    k = int(np.argmin(p1.depth_mm))
    assert min(a[k], 360.0 - a[k]) < 1.0 and p0.depth_mm[k] - p1.depth_mm[k] > 0.05


def test_the_lowest_point_moves_to_the_chamfers_top_circle_beyond_its_angle():
    peg = pt.Peg(5.0, chamfer_mm=1.0, chamfer_angle_deg=20.0)
    for tilt in (10.0, 30.0):
        th = math.radians(tilt)
        out, below = peg.lowest_point_mm(th)
        if tilt < 20.0:
            assert (out, below) == pytest.approx((4.0 * math.cos(th), 4.0 * math.sin(th)))
        else:  # the cone now falls away from the cap: its top circle is lowest
            up = math.tan(math.radians(20.0))
            assert (out, below) == pytest.approx((5.0 * math.cos(th) + up * math.sin(th),
                                                  5.0 * math.sin(th) - up * math.cos(th)))
        # on a flat face (the peg far out on a plate) the cap centre rests exactly that high
        plate = pt.Tube.plate(5.5)
        z = pt.depth_profile(peg, plate, tilt, (-30.0, 0.0), [0.0, 90.0, 200.0]).depth_mm
        np.testing.assert_allclose(z, below, atol=1e-12)


def test_the_papers_model_sees_the_cap_rim_and_the_safe_offset_moves():
    cham = pt.Peg(9.42, chamfer_mm=0.5)
    a = np.arange(0.0, 360.0, 1.0)
    paper = pt.depth_profile(cham, TUBE, 7.5, (-3.0, 1.0), a, model="paper").depth_mm
    rim = pt.depth_profile(pt.Peg(8.92), TUBE, 7.5, (-3.0, 1.0), a, model="paper").depth_mm
    np.testing.assert_array_equal(paper, rim)
    so = pt.safe_offset(cham, TUBE, 7.5)
    assert so.paper_mm == pytest.approx(pt.safe_offset(pt.Peg(8.92), TUBE, 7.5).paper_mm)
    # the exact safe offset: the two minima equally deep there (an independent dense check)
    z = pt.depth_profile(cham, TUBE, 7.5, (-so.exact_mm, 0.0), np.arange(0.0, 360.0, 0.05)).depth_mm
    aa = np.arange(0.0, 360.0, 0.05)
    assert abs(z[(aa < 60) | (aa > 300)].min() - z[(aa > 90) & (aa < 270)].min()) < 2e-4
    plate = pt.safe_offset(cham, pt.Tube.plate(9.70), 7.5)
    assert plate.exact_mm == pytest.approx(9.70 + 8.92 * math.cos(math.radians(7.5)), abs=1e-12)


@pytest.mark.parametrize(("kw", "match"), [
    ({"chamfer_mm": -0.1}, "peg chamfer_mm=-0.1"),
    ({"chamfer_mm": 9.42}, r"peg chamfer_mm=9.42 is out of range; allowed: .*0 <= value < 9.42"),
    ({"chamfer_mm": 0.5, "chamfer_angle_deg": 75.0}, "peg chamfer_angle_deg=75.0"),
    ({"chamfer_mm": 0.5, "chamfer_angle_deg": 0.0}, "peg chamfer_angle_deg=0.0"),
])
def test_a_bad_peg_chamfer_is_named(kw, match):
    with pytest.raises(pt.PegtubeError, match=match):
        pt.Peg(9.42, **kw)
