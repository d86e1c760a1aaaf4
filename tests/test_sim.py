"""The MuJoCo cell: fidelity against the exact geometry, the sensor pipeline, and real episodes."""

import json
from pathlib import Path

import numpy as np
import pytest

import pegtube as pt
from cli import pegtube_cli
from pegtube.control import ToolPose
from pegtube.sim import CellConfig, Imperfections, SimCell, run_episode

ROOT = Path(__file__).resolve().parents[1]

PEG, TUBE = pt.Peg(9.42), pt.Tube(9.70, 12.65)
FIG5 = (-7.53, -7.2)


def _profile_error(res, offset):
    a = np.asarray(res.profile["alpha_deg"])
    d = np.asarray(res.profile["depth_mm"])
    exact = pt.depth_at(PEG, TUBE, 7.5, offset, a)[0]
    return d - exact


def _profile_at_measured_pose(res):
    """The profile's angles and depths, and the measured (x, y) of the cap at each sample."""
    a = np.asarray(res.profile["alpha_deg"])
    d = np.asarray(res.profile["depth_mm"])
    t_all = np.round(np.asarray(res.trace["time_s"]), 6)
    idx = np.searchsorted(t_all, np.round(np.asarray(res.profile["time_s"]), 6))
    xy = np.stack([np.asarray(res.trace["x_mm"])[idx], np.asarray(res.trace["y_mm"])[idx]], -1)
    return a, d, xy


def test_ideal_cell_profile_matches_exact_geometry_with_friction():
    """Every imperfection off but friction 0.3: <= 5 um RMS (the issue's bar)."""
    res = run_episode(PEG, TUBE, FIG5, seed=0, cell=CellConfig(friction=0.3).ideal())
    assert res.success
    err = _profile_error(res, FIG5)
    assert np.sqrt(np.mean(err**2)) < 0.005
    assert np.max(np.abs(err)) < 0.01
    # the rolling wrist keeps contact all the way round: the force never drops out
    rot = next(p for p in res.phases if p.name == "rotate")
    t = np.asarray(res.trace["time_s"])
    fz = np.asarray(res.trace["fz_filtered_n"])[(t > rot.start_s + 0.1) & (t <= rot.end_s)]
    assert fz.min() > 2.0 and abs(fz.mean() - 5.0) < 0.3


def test_paper_imperfections_shift_and_roughen_the_profile_but_keep_its_shape():
    res = run_episode(PEG, TUBE, FIG5, seed=4)
    err = _profile_error(res, res.true_offset_mm)
    bias = np.median(err)
    assert 0.0 < abs(bias) < 0.15  # hidden repeatability error + gripper compliance
    assert np.sqrt(np.mean((err - bias) ** 2)) < 0.04


def test_force_sensor_pipeline_noise_resolution_and_filter_lag():
    cell = SimCell(PEG, TUBE, (20.0, 0.0, 5.0), CellConfig(), seed=1)
    raw, filt = [], []
    for _ in range(400):
        cell.command(ToolPose(20.0, 0.0, 5.0))
        cell.cycle()
        raw.append(cell.read_wrench(False).fz_n)
        filt.append(cell.read_wrench(True).fz_n)
    raw, filt = np.array(raw), np.array(filt)
    assert 0.035 < raw.std() < 0.07  # 1 sigma 0.05 N: the paper's +-0.15 N is 3 sigma
    np.testing.assert_allclose(raw * 16, np.round(raw * 16), atol=1e-9)  # 1/16 N resolution
    ideal = SimCell(PEG, TUBE, (20.0, 0.0, 5.0), CellConfig().ideal(), seed=1)
    ideal.cycle()
    assert ideal.read_wrench(False).fz_n == pytest.approx(0.0, abs=1e-6)


def test_filter_lags_a_force_step():
    """Pressing down onto the face: the filtered force rises after the raw one (the filter's lag)."""
    cell = SimCell(PEG, TUBE, (11.175, 0.0, 0.2), CellConfig(imperfections=Imperfections(
        force_noise_n=0.0, force_resolution_n=0.0, repeatability_mm=0.0, drift_mm=0.0,
        compliance_n_per_mm=None, tube_tilt_deg=0.0, flatness_mm=0.0)), seed=0)
    raw, filt = [], []
    for k in range(60):
        cell.command(ToolPose(11.175, 0.0, 0.2 - 0.01 * k))
        cell.cycle()
        raw.append(cell.read_wrench(False).fz_n)
        filt.append(cell.read_wrench(True).fz_n)
    raw, filt = np.array(raw), np.array(filt)
    ramp = (raw > 2.0) & (raw < raw.max() - 2.0)  # pressing at constant speed: force rises linearly
    slope = np.median(np.diff(raw)[ramp[1:]])
    delay = np.mean((raw - filt)[ramp]) / slope  # in samples
    # 4th-order Butterworth, 40 Hz, run at 1 kHz: 10.3 ms group delay (0.86 control periods) for
    # a smooth ramp; the set-point here is a 12 ms staircase, whose period-end samples lead less
    assert slope > 0.5 and 0.25 < delay < 1.2


@pytest.mark.parametrize("clearance,distance,seed", [(0.10, 4.5, 1), (0.10, 9.0, 2), (0.28, 6.0, 3),
                                                     (0.28, 9.0, 4)])
def test_paper_18mm_pegs_insert_at_offsets_up_to_the_radius(clearance, distance, seed):
    rng = np.random.default_rng(seed)
    ph = rng.uniform(0, 2 * np.pi)
    peg, tube = pt.Peg(9.0), pt.Tube(9.0 + clearance, 12.0)
    res = run_episode(peg, tube, (distance * np.cos(ph), distance * np.sin(ph)), seed=seed)
    assert res.success, res.outcome
    assert res.extra["final_radial_error_mm"] < clearance + 0.01


def test_fig5_case_beyond_the_safe_offset_inserts_with_imperfections():
    res = run_episode(PEG, TUBE, FIG5, seed=11)
    assert res.success and res.searches == 1
    assert abs(pt.estimation.angle_diff_deg(res.hole_direction_deg, res.true_hole_direction_deg)) < 1.5
    assert res.robot_time_s < 15.0 and res.peak_force_n < 20.0


def test_a_stiff_tool_near_the_axis_yields_sideways_in_the_turn_and_inserts_below_30_n():
    """docs/campaigns/near_axis_stiff_c10.csv, trial 2 (stiff cell, r 9 mm, 0.10 mm clearance,
    0.09 mm from the axis): held where it was commanded, the rim was pressed against the bore's
    edge sideways until the force limit (40.2 N in the turn, before the yield,
    docs/design-notes.md#stiff-yield); yielding, it inserts with proof below 30 N."""
    from pegtube.campaign.runner import replay_episode

    rep = replay_episode(ROOT / "docs" / "campaigns" / "near_axis_stiff_c10.csv", 2, "depth")
    assert rep.row["success"] and rep.row["truly_inserted"], rep.row["outcome"]
    assert rep.row["peak_true_force_n"] <= 30.0
    assert 0.0 < rep.episode.extra["turn_yield_mm"] <= 0.5


def _cli(*args, fresh=False):
    return pegtube_cli(*args, fresh=fresh)


PARTS = ["--peg-radius", "9.42", "--inner-radius", "9.70", "--outer-radius", "12.65", "--tilt", "7.5"]


def test_cli_simulate_json_plot_and_video(tmp_path):
    png, mp4 = tmp_path / "e.png", tmp_path / "e.mp4"
    proc = _cli("simulate", *PARTS, "--offset", "-7.53", "-7.2", "--seed", "2", "--json",
                "--plot", str(png), "--video", str(mp4), "--video-fps", "5", fresh=True)
    assert proc.returncode == 0, proc.stderr
    rec = json.loads(proc.stdout)
    for key in ("success", "hole_direction_deg", "true_hole_direction_deg", "robot_time_s",
                "peak_force_n", "profile"):
        assert key in rec
    assert rec["success"] and len(rec["profile"]["alpha_deg"]) == len(rec["profile"]["depth_mm"]) > 400
    assert png.stat().st_size > 50_000
    assert mp4.stat().st_size > 50_000 and mp4.read_bytes()[4:8] == b"ftyp"
    from imageio_ffmpeg import count_frames_and_secs

    frames, seconds = count_frames_and_secs(str(mp4))  # one frame every 0.2 s of robot time, 5 a second
    assert abs(frames - rec["robot_time_s"] * 5) <= 2 and seconds == pytest.approx(frames / 5.0, abs=0.05)
    bad = _cli("simulate", *PARTS, "--offset", "0", "0", "--video", str(mp4), "--video-fps", "0")
    assert bad.returncode == 2 and bad.stderr.strip().splitlines() == [
        "pegtube: error: argument --video-fps: '0' frames per second is not allowed (1 to 60)"]


def test_cli_simulate_ideal_profile_compares_directly_with_depth_profile():
    proc = _cli("simulate", *PARTS, "--offset", "-7.53", "-7.2", "--ideal", "--json")
    rec = json.loads(proc.stdout)
    a, d = np.array(rec["profile"]["alpha_deg"]), np.array(rec["profile"]["depth_mm"])
    exact = pt.depth_at(PEG, TUBE, 7.5, FIG5, a)[0]
    assert np.sqrt(np.mean((d - exact) ** 2)) < 0.005


def test_the_summary_says_which_clearance_and_which_start_error_it_means():
    """The wall span is diametral, the README's clearance radial: the summary names both. With
    --ideal there is no hidden positioning error, and the summary does not invent one."""
    from pegtube.report.episode import episode_summary

    real = run_episode(PEG, TUBE, FIG5, seed=3)
    ideal = run_episode(PEG, TUBE, FIG5, seed=3, cell=CellConfig().ideal())
    s_real, s_ideal = episode_summary(real), episode_summary(ideal)
    assert "diametral clearance is 0.560 mm, radial 0.280" in s_real
    err = real.extra["start_error_mm"]
    assert 0.0 < err <= 0.1 + 1e-9 and f"hidden positioning error of {err:.3f} mm" in s_real
    assert ideal.extra["start_error_mm"] == 0.0
    assert "the commanded offset)" in s_ideal and "positioning error" not in s_ideal


def test_cli_simulate_with_the_fast_preset():
    """--preset fast: the thirteen measured settings in one word (docs/cycle_time.md)."""
    proc = _cli("simulate", *PARTS, "--offset", "-4", "-3", "--json", "--preset", "fast")
    assert proc.returncode == 0, proc.stderr
    rec = json.loads(proc.stdout)
    assert rec["success"] and rec["robot_time_s"] < 7.0 and rec["phase_times_s"]["rotate"] <= 2.0 + 1e-6
    bad = _cli("simulate", *PARTS, "--offset", "-4", "-3", "--preset", "quick")
    assert bad.returncode == 2 and "--preset" in bad.stderr and "fast" in bad.stderr


def test_the_force_spike_of_the_turn_is_where_the_rim_crosses_the_holes_edge():
    """The episode plot explains the turn's force transient (12-13 N read, unexplained before) as
    the rim passing the profile's cusp at the hole direction: the largest force of the turn comes
    within 0.1 s of that moment."""
    from pegtube.report.plots import _time_over_hole

    res = run_episode(PEG, TUBE, FIG5, seed=0)
    t_edge = _time_over_hole(res, res.trace)
    rot = next(ph for ph in res.phases if ph.name == "rotate")
    t = np.asarray(res.trace["time_s"])
    fz = np.asarray(res.trace["fz_filtered_n"])
    inside = (t >= rot.start_s + 0.2) & (t <= rot.end_s)  # after the settling's own transient
    assert t_edge is not None and rot.start_s < t_edge < rot.end_s
    assert abs(t[inside][np.argmax(fz[inside])] - t_edge) < 0.1


def test_cli_simulate_takes_procedure_settings():
    """--set KEY=VALUE reaches the controller: a partial turn of a 3 s rotation."""
    proc = _cli("simulate", *PARTS, "--offset", "-4", "-3", "--json", "--set", "rotation_stop=confident",
                "--set", "rotation_time_s=3")
    assert proc.returncode == 0, proc.stderr
    rec = json.loads(proc.stdout)
    assert rec["success"] and rec["extra"]["rotation_arc_deg"] < 360.0
    assert rec["phase_times_s"]["rotate"] < 3.0


@pytest.mark.parametrize("args,needle", [(["--tilt", "0"], "needs a tilt"),
                                         (["--tilt", "7.5", "--seed", "x"], "'x' is not an integer"),
                                         (["--tilt", "7.5", "--set", "rotation_stop=early"],
                                          "rotation_stop='early' is unknown; allowed: full, confident"),
                                         (["--tilt", "7.5", "--set", "rotationstop"], "expected KEY=VALUE"),
                                         (["--tilt", "7.5", "--set", "speed=3"], "unknown keys ['speed']")])
def test_cli_simulate_bad_input(args, needle):
    parts = PARTS[:-2]
    proc = _cli("simulate", *parts, *args, "--offset", "1", "1")
    assert proc.returncode == 2 and needle in proc.stderr and "Traceback" not in proc.stderr


def test_block_filter_matches_scipy_sosfilt():
    """pegtube's own Butterworth design and streaming filter against scipy.signal's."""
    from scipy.signal import butter, sosfilt

    from pegtube.filters import butter_lowpass_sos, sosfilt_block

    x = np.random.default_rng(0).normal(size=(240, 6))
    for order, fc, fs in ((4, 40.0, 1000.0), (3, 40.0, 1000.0), (2, 10.0, 83.33), (4, 100.0, 7000.0)):
        sos = butter_lowpass_sos(order, fc, fs)
        zi = np.zeros((sos.shape[0], 2, 6))
        last = [sosfilt_block(sos, x[i:i + 12], zi) for i in range(0, 240, 12)]
        ref = sosfilt(butter(order, fc, fs=fs, output="sos"), x, axis=0)
        np.testing.assert_allclose(np.array(last), ref[11::12], atol=1e-12)


def test_a_phantom_contact_of_the_collider_is_redone_not_simulated():
    """MuJoCo's multi-contact CCD put the rotating peg's edge contact at the tube's outer edge on
    the wrong face, 12.3 mm deep: 422 N at the sensor in one step, the peg thrown up 0.2 mm. The
    cell redoes such a step without multi-contact CCD (the real contact is 1.3 um deep)."""
    from pegtube.control import InsertionConfig

    res = run_episode(PEG, TUBE, (-4.030496389628057, 12.360634942429295), seed=612176793,
                      cell=CellConfig(friction=0.3), insertion=InsertionConfig(start_uncertainty_mm=19.34))
    assert res.extra["phantom_steps"] >= 1  # the configuration still provokes the collider
    assert res.extra["peak_true_force_n"] < 20.0
    assert res.extra["max_penetration_mm"] < 0.05
    assert res.success and res.extra["truly_inserted"]


def test_a_near_centred_tilted_peg_sinking_into_the_bore_during_the_rotation_is_inserted():
    """0.34 mm from the axis the tilted peg's cross-section (r / cos(tilt) by r) fits the bore: it
    sinks into the mouth during the rotation at the force loop's free-space speed. That used to be
    "lost the tube" (no force for 0.3 s while still within the edge's depth range)."""
    from pegtube.control import InsertionConfig

    res = run_episode(PEG, TUBE, (-0.04060043088551457, -0.3394041255597806), seed=1491789874,
                      cell=CellConfig(friction=0.3), insertion=InsertionConfig(start_uncertainty_mm=3.53))
    assert res.success and res.evidence.proven and res.extra["truly_inserted"], res.outcome
    assert res.evidence.entered_during_rotation


def test_a_tight_prior_does_not_cost_the_fit_its_basin_near_the_axis():
    """1 mm from the axis with a 3.5 mm prior: the fit's bound was the prior and it failed (70 %
    inliers), the cusp took the mirror direction and two searches missed. The fit is now bounded
    by where the peg may be, but never tighter than the default 1.5 r."""
    from pegtube.control import InsertionConfig

    res = run_episode(PEG, TUBE, (-0.6000530506304393, 0.7591155448761273), seed=1115276697,
                      cell=CellConfig(friction=0.3), insertion=InsertionConfig(start_uncertainty_mm=3.53))
    assert res.success and res.searches == 1, res.outcome
    assert res.estimate["method"] == "auto:fit"


def test_ideal_cell_on_a_chamfered_tube_matches_the_exact_chamfered_geometry():
    """A 0.6 mm x 45 deg chamfer on the inner edge: the simulated profile against the exact
    chamfered kernel at the measured pose of each sample (<= 5 um RMS, as for the sharp edge),
    and the chamfer shows: the profile sinks toward the hole deeper than the sharp edge's would.

    At the nominal offset the error would be 32 um RMS: on the 45 deg cone the contact pushes the
    peg sideways by about 5 N / 200 N/mm (the servo's stiffness), and on the slope a lateral
    shift is a height change. The measured pose holds that shift; the exact kernel then agrees.
    """
    tube = pt.Tube(9.70, 12.65, chamfer_mm=0.6)
    off = (-1.0, 0.5)  # the tilted rim rests on the cone for half the turn
    res = run_episode(PEG, tube, off, seed=0, cell=CellConfig(friction=0.3).ideal())
    a, d, xy = _profile_at_measured_pose(res)
    assert np.max(np.hypot(*(xy - off).T)) < 0.1
    exact, code = pt.depth_at(PEG, tube, 7.5, xy, a)
    err = d - exact
    assert np.sqrt(np.mean(err**2)) < 0.005 and np.max(np.abs(err)) < 0.012
    on_chamfer = np.isin(code, [pt.ContactState.RIM_CHAMFER, pt.ContactState.CHAMFER_EDGE])
    assert on_chamfer.mean() > 0.05
    sharp = pt.depth_at(PEG, TUBE, 7.5, off, a)[0]
    assert d.min() < sharp.min() - 0.1
    assert res.success and res.extra["truly_inserted"], res.outcome


def test_ideal_cell_with_a_chamfered_peg_matches_the_exact_chamfered_geometry():
    """A peg with a 0.5 mm x 45 deg chamfer (a 256-facet mesh below a cylinder): the simulated
    profile against the exact kernel at the measured pose of each sample, <= 5 um RMS as for the
    sharp peg. Near the axis the chamfer's cone is what rests on the inner edge for part of the
    turn, and the peg sinks deeper toward the hole than a sharp one would; it inserts."""
    peg = pt.Peg(9.42, chamfer_mm=0.5)
    off = (-1.0, 0.5)
    res = run_episode(peg, TUBE, off, seed=0, cell=CellConfig(friction=0.3).ideal())
    a, d, xy = _profile_at_measured_pose(res)
    exact, code = pt.depth_at(peg, TUBE, 7.5, xy, a)
    err = d - exact
    assert np.sqrt(np.mean(err**2)) < 0.005 and np.max(np.abs(err)) < 0.012, (np.sqrt(np.mean(err**2)),
                                                                            np.abs(err).max())
    assert (code == pt.ContactState.PEG_CHAMFER_EDGE).mean() > 0.05
    sharp = pt.depth_at(PEG, TUBE, 7.5, xy, a)[0]
    assert d.min() < sharp.min() - 0.1
    assert res.success and res.extra["truly_inserted"], res.outcome
