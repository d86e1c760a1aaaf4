"""The exact depth model against the independent brute-force reference, and its invariants."""

import numpy as np
import pytest

import pegtube as pt
from pegtube.geometry import _kernels as K
from reference import brute_depth

PAPER_PEG = pt.Peg(9.42)
PAPER_TUBE = pt.Tube(9.70, 12.65, 40.0)


def _random_case(rng):
    r = rng.uniform(2, 50)
    r1 = r + rng.uniform(0.01, 3)
    r2 = r1 + rng.uniform(0.5, 15)
    h = rng.uniform(1, 60)
    tilt = rng.choice([0.0, rng.uniform(0, 30), rng.uniform(0, 30), rng.uniform(0, 2)])
    d = rng.uniform(0, r2 + r + 3)
    ph = rng.uniform(0, 2 * np.pi)
    return r, r1, r2, h, np.deg2rad(tilt), d * np.cos(ph), d * np.sin(ph), rng.uniform(0, 2 * np.pi)


def test_random_domain_matches_brute_force_to_1um():
    rng = np.random.default_rng(20261212)
    seen = set()
    worst = 0.0
    for _ in range(500):
        r, r1, r2, h, th, cx, cy, a = _random_case(rng)
        d, code = K.exact_depth(cx, cy, a, th, r, r1, r2, h)
        ref = brute_depth(cx, cy, a, th, r, r1, r2, h)
        worst = max(worst, abs(d - ref))
        assert abs(d - ref) <= 1e-3 * 1e-3 * 1e3, (r, r1, r2, h, th, cx, cy, a, d, ref)
        seen.add(int(code))
    # every contact state that can be a first contact occurs in the sample
    expected = {K.FACE, K.INNER_RIM, K.INNER_SIDE, K.OUTER_RIM, K.OUTER_CAP, K.OUTER_SIDE,
                K.TABLE, K.CAP_FACE}
    assert expected <= seen
    assert worst < 1e-6


@pytest.mark.parametrize("tilt_deg", [0.0, 2.0, 7.5, 30.0])
def test_aligned_and_symmetric_poses_match_brute_force(tilt_deg):
    """Offsets on the axes and angles on multiples of 45 deg: the degenerate, symmetric cases."""
    r, r1, r2, h = 9.42, 9.70, 12.65, 40.0
    th = np.deg2rad(tilt_deg)
    offsets = [(0, 0), (-10, 0), (0, 10), (5, 0), (-7.53, -7.2), (0, -r2 - r - 0.5),
               (0, r2 + r - 0.5), (11.175, 0)]
    for cx, cy in offsets:
        for a_deg in range(0, 360, 45):
            a = np.deg2rad(a_deg)
            d, _ = K.exact_depth(cx, cy, a, th, r, r1, r2, h)
            assert abs(d - brute_depth(cx, cy, a, th, r, r1, r2, h)) < 1e-6, (cx, cy, a_deg)


def test_flat_face_and_hole_values():
    lead = 11.175 - 9.42 * np.cos(np.deg2rad(7.5))  # lowest rim point on the mean radius
    p = pt.depth_profile(PAPER_PEG, PAPER_TUBE, 7.5, (lead, 0.0), alpha_deg=[0.0])
    assert p.depth_mm[0] == pytest.approx(9.42 * np.sin(np.deg2rad(7.5)), abs=1e-12)
    assert p.contact[0] == "rim-face"
    # centred, tilted peg: it enters the hole, but deep down its leaning body shifts sideways
    # (depth x tan t) and its curved side catches the inner edge before the cap reaches the table
    p = pt.depth_profile(PAPER_PEG, PAPER_TUBE, 7.5, (0.0, 0.0), alpha_deg=[10.0])
    assert p.contact[0] == "side-inner-edge"
    ref = brute_depth(0.0, 0.0, np.deg2rad(10.0), np.deg2rad(7.5), 9.42, 9.70, 12.65, 40.0)
    assert p.depth_mm[0] == pytest.approx(ref, abs=1e-6)
    # in a short tube it reaches the table first
    short = pt.Tube(9.70, 12.65, 2.0)
    p = pt.depth_profile(PAPER_PEG, short, 7.5, (0.0, 0.0), alpha_deg=[10.0])
    assert p.contact[0] == "rim-table"
    assert p.depth_mm[0] == pytest.approx(-2 + 9.42 * np.sin(np.deg2rad(7.5)), abs=1e-12)
    # vertical peg straddling the rim: the cap sits flat
    p = pt.depth_profile(PAPER_PEG, PAPER_TUBE, 0.0, (3.0, 0.0), alpha_deg=[0.0, 90.0])
    assert np.all(p.depth_mm == 0.0) and set(p.contact) == {"cap-face"}


def test_rotation_and_mirror_invariance():
    """The tube is axisymmetric: rotating offset and alpha together, or mirroring, changes nothing."""
    rng = np.random.default_rng(7)
    off = rng.uniform(-15, 15, size=(50, 2))
    alpha = rng.uniform(0, 360, size=40)
    base = pt.depth_profile(PAPER_PEG, PAPER_TUBE, 7.5, off, alpha).depth_mm
    b = np.deg2rad(33.0)
    rot = np.array([[np.cos(b), -np.sin(b)], [np.sin(b), np.cos(b)]])
    turned = pt.depth_profile(PAPER_PEG, PAPER_TUBE, 7.5, off @ rot.T, alpha + 33.0).depth_mm
    np.testing.assert_allclose(turned, base, atol=1e-9)
    mirrored = pt.depth_profile(PAPER_PEG, PAPER_TUBE, 7.5, off * [1, -1], -alpha).depth_mm
    np.testing.assert_allclose(mirrored, base, atol=1e-9)


def test_batch_matches_single_and_shapes():
    off = np.stack(np.meshgrid(np.linspace(-12, 12, 5), np.linspace(-12, 12, 4)), -1)
    alpha = np.arange(0, 360, 30.0)
    batch = pt.depth_profile(PAPER_PEG, PAPER_TUBE, 7.5, off, alpha)
    assert batch.depth_mm.shape == (4, 5, 12) and batch.contact.shape == (4, 5, 12)
    for i in range(4):
        for j in range(5):
            single = pt.depth_profile(PAPER_PEG, PAPER_TUBE, 7.5, off[i, j], alpha)
            np.testing.assert_array_equal(single.depth_mm, batch.depth_mm[i, j])


def test_profile_is_continuous_where_the_peg_stays_on_the_tube():
    """Kinks are allowed, jumps are not: depth moves by at most (slope bound) x step."""
    alpha = np.arange(0, 360, 0.01)
    for off in [(-7.53, -7.2), (0, 11.175), (3.0, 1.0), (-12.0, 4.0)]:
        d = pt.depth_profile(PAPER_PEG, PAPER_TUBE, 7.5, off, alpha).depth_mm
        if np.any(d < -30):  # table contacts jump by the tube height, by design
            continue
        # |d c_z / d alpha| <= |c| tan(theta) / cos... bounded well below 1 mm per degree here
        assert np.max(np.abs(np.diff(d))) < 0.01 * 1.0


def test_paper_fig5_case_two_minima_and_hole_direction():
    p = pt.depth_profile(PAPER_PEG, PAPER_TUBE, 7.5, (-7.53, -7.2), step_deg=0.1)
    mins = p.minima()
    hole = pt.hole_direction_deg((-7.53, -7.2))
    assert hole == pytest.approx(43.72, abs=0.01)
    deep, second = p.alpha_deg[mins[0]], p.alpha_deg[mins[1]]
    # beyond the safe offset the deeper minimum points away from the hole
    assert abs((deep - hole + 180) % 360 - 180) > 170
    assert abs((second - hole + 180) % 360 - 180) < 0.2
    assert p.contact[mins[1]] == "rim-inner-edge"


def test_near_critical_offsets_tiny_tilts_and_tight_clearances_match_brute_force():
    """Offsets near the radii where the contact state changes; tilts near 0; 10 um clearances."""
    rng = np.random.default_rng(4242)
    for _ in range(200):
        r = rng.uniform(2, 50)
        r1 = r + rng.choice([0.01, rng.uniform(0.01, 0.05), rng.uniform(0.01, 3)])
        r2 = r1 + rng.uniform(0.5, 15)
        th = np.deg2rad(rng.choice([rng.uniform(1e-4, 0.5), rng.uniform(25, 30), rng.uniform(0, 30)]))
        base = rng.choice([r1 - r, r1 + r * np.cos(th), r2 - r * np.cos(th), r2 + r, 0.0])
        d = abs(base + rng.normal(0, 0.05))
        ph = rng.uniform(0, 2 * np.pi)
        a = rng.choice([ph, ph + np.pi, rng.uniform(0, 2 * np.pi)])
        cx, cy = d * np.cos(ph), d * np.sin(ph)
        got, _ = K.exact_depth(cx, cy, a, th, r, r1, r2, 40.0)
        assert abs(got - brute_depth(cx, cy, a, th, r, r1, r2, 40.0)) < 1e-6, (r, r1, r2, th, cx, cy, a)


def test_a_hole_in_a_plate_matches_brute_force_and_has_no_outer_contact():
    """Tube(R1, None): the exact kernel at R2 = inf against the reference without an outer edge."""
    rng = np.random.default_rng(1212)
    seen = set()
    for _ in range(200):
        r = rng.uniform(2, 50)
        r1 = r + rng.uniform(0.01, 3)
        th = np.deg2rad(rng.choice([0.0, rng.uniform(0, 30), rng.uniform(0, 2)]))
        # near the axis, near the capture range R1 + r cos(t), and anywhere out to twice it
        base = rng.choice([0.0, r1 - r, r1 + r * np.cos(th), rng.uniform(0, 2 * (r1 + r))])
        d = abs(base + rng.normal(0, 0.05))
        ph = rng.uniform(0, 2 * np.pi)
        a = rng.choice([ph, ph + np.pi, rng.uniform(0, 2 * np.pi)])
        cx, cy = d * np.cos(ph), d * np.sin(ph)
        tube = pt.Tube(r1, None, 40.0)
        got = pt.depth_profile(pt.Peg(r), tube, np.rad2deg(th), (cx, cy), [np.rad2deg(a)])
        ref = brute_depth(cx, cy, a, th, r, r1, np.inf, 40.0)
        assert abs(got.depth_mm[0] - ref) < 1e-6, (r, r1, th, cx, cy, a)
        seen.add(got.contact[0])
    assert not {s for s in seen if "outer" in s}
    assert {"rim-face", "rim-inner-edge", "side-inner-edge"} <= seen


def test_plate_profile_has_one_minimum_pointing_to_the_hole_up_to_the_capture_range():
    peg, plate = PAPER_PEG, pt.Tube.plate(9.70, 40.0)
    assert plate.is_plate and plate.outer_radius_mm is None and pt.Tube(9.7, float("inf")).is_plate
    so = pt.safe_offset(peg, plate, 7.5)
    assert np.isnan(so.paper_mm)
    assert so.exact_mm == pytest.approx(9.70 + 9.42 * np.cos(np.deg2rad(7.5)), abs=1e-12)
    a = np.arange(0.0, 360.0, 0.25)
    for d in (1.0, 9.42, 15.0, so.exact_mm - 0.05):  # beyond R2 + r of the paper's tube: a plate goes on
        z = pt.depth_profile(peg, plate, 7.5, (-d, 0.0), a).depth_mm  # the hole lies at alpha = 0
        k = int(np.argmin(z))
        assert min(abs(a[k]), abs(a[k] - 360.0)) < 0.3, d
        assert z.max() - z[k] > 1e-4
    flat = pt.depth_profile(peg, plate, 7.5, (-(so.exact_mm + 0.05), 0.0), a).depth_mm
    assert np.ptp(flat) < 1e-12  # beyond the capture range it says nothing
    # the same peg on the paper's tube at 15 mm: the deepest point is the outer rim's, not the hole's
    z = pt.depth_profile(peg, PAPER_TUBE, 7.5, (-15.0, 0.0), a).depth_mm
    assert abs(a[int(np.argmin(z))] - 180.0) < 30.0


def test_a_chamfered_inner_edge_matches_brute_force_over_the_cone():
    """Tube(..., chamfer_mm=w, chamfer_angle_deg=beta): the kernel against the reference that
    samples the chamfer's whole cone in two dimensions (plus its two edge circles and the rim)."""
    rng = np.random.default_rng(4545)
    seen = set()
    for k in range(120):
        r = rng.uniform(1.5, 20)
        r1 = r + rng.uniform(0.02, 1.0)
        w = rng.uniform(0.05, 1.5)
        beta = rng.choice([45.0, 30.0, rng.uniform(5, 45)])
        plate = k % 3 == 0
        r2 = np.inf if plate else r1 + w + rng.uniform(0.5, 5)
        th = np.deg2rad(rng.choice([rng.uniform(2, 15), rng.uniform(0, 30), 0.0]))
        # near the bore (peg on the chamfer), near the capture range, and anywhere
        base = rng.choice([rng.uniform(0, r1 + w - r + 0.3), r1 + r * np.cos(th),
                           rng.uniform(0, 2 * (r1 + r))])
        d = abs(base + rng.normal(0, 0.05))
        ph = rng.uniform(0, 2 * np.pi)
        a = rng.choice([ph, ph + np.pi, rng.uniform(0, 2 * np.pi)])
        cx, cy = d * np.cos(ph), d * np.sin(ph)
        tube = pt.Tube(r1, None if plate else r2, 40.0, chamfer_mm=w, chamfer_angle_deg=beta)
        got = pt.depth_profile(pt.Peg(r), tube, np.rad2deg(th), (cx, cy), [np.rad2deg(a)])
        ref = brute_depth(cx, cy, a, th, r, r1, r2, 40.0, chamfer=w, chamfer_deg=beta)
        assert abs(got.depth_mm[0] - ref) < 1e-6, (r, r1, r2, w, beta, th, cx, cy, a, got.depth_mm[0], ref)
        seen.add(got.contact[0])
    assert {"rim-chamfer", "chamfer-edge", "rim-inner-edge"} <= seen, seen


def test_a_chamfer_deepens_the_hole_ward_cusp_and_keeps_its_direction():
    """The chamfer lowers the profile toward the hole (by up to w tan(beta) over the bore) and
    nowhere else; the deepest hole-ward point still points at the hole."""
    peg, sharp = PAPER_PEG, PAPER_TUBE
    cham = pt.Tube(9.70, 12.65, chamfer_mm=0.5)
    a = np.arange(0.0, 360.0, 0.5)
    for d in (2.0, 6.0, 9.0):
        z0 = pt.depth_profile(peg, sharp, 7.5, (-d, 0.0), a).depth_mm
        z1 = pt.depth_profile(peg, cham, 7.5, (-d, 0.0), a).depth_mm
        assert np.all(z1 <= z0 + 1e-12) and np.min(z1 - z0) >= -0.5 - 1e-12
        k = int(np.argmin(z1))
        assert min(abs(a[k]), abs(a[k] - 360.0)) < 1.0, d
        assert z0[k] - z1[k] > 1e-3  # the chamfer shows where the hole is


def test_chamfer_validation():
    with pytest.raises(pt.PegtubeError, match=r"chamfer_mm=3.*does not fit the wall"):
        pt.Tube(9.7, 12.65, chamfer_mm=3.0)
    with pytest.raises(pt.PegtubeError, match="chamfer_angle_deg"):
        pt.Tube(9.7, 12.65, chamfer_mm=0.5, chamfer_angle_deg=60.0)
    with pytest.raises(pt.PegtubeError, match="chamfer_mm"):
        pt.Tube(9.7, 12.65, chamfer_mm=-0.1)
    with pytest.raises(pt.PegtubeError, match="paper's model has no chamfer"):
        pt.depth_profile(PAPER_PEG, pt.Tube(9.7, 12.65, chamfer_mm=0.5), 7.5, (-2.0, 0.0), model="paper")


def test_safe_offset_and_capture_range_with_a_chamfer():
    """A chamfer moves the edge the rim must reach out to R1 + w: the plate's capture range grows
    by w; the tube's exact safe offset is where the outer minimum (unchanged) becomes as deep as
    the (deepened) hole-ward cusp, so it grows too; the paper's model has no chamfer."""
    w = 0.5
    plate = pt.safe_offset(PAPER_PEG, pt.Tube.plate(9.70, 40.0), 7.5)
    plate_ch = pt.safe_offset(PAPER_PEG, pt.Tube(9.70, None, 40.0, chamfer_mm=w), 7.5)
    assert plate_ch.exact_mm == pytest.approx(plate.exact_mm + w, abs=1e-12)
    sharp = pt.safe_offset(PAPER_PEG, PAPER_TUBE, 7.5)
    ch = pt.safe_offset(PAPER_PEG, pt.Tube(9.70, 12.65, 40.0, chamfer_mm=w), 7.5)
    assert np.isnan(ch.paper_mm) and ch.exact_mm > sharp.exact_mm
    # at the chamfered safe offset the two minima are equally deep (an independent dense check)
    tube = pt.Tube(9.70, 12.65, 40.0, chamfer_mm=w)
    a = np.arange(0.0, 360.0, 0.05)
    z = pt.depth_profile(PAPER_PEG, tube, 7.5, (-ch.exact_mm, 0.0), a).depth_mm
    hole_side = z[(a < 60) | (a > 300)].min()
    rim_side = z[(a > 90) & (a < 270)].min()
    assert abs(hole_side - rim_side) < 2e-4
