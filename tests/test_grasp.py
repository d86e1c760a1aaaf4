"""A peg held crooked: tilted from the tool axis and off the tool point, unknown to the controller.

The cell places the peg geom by the grasp (checked against MuJoCo's own frames, not the code that
built them), the truth follows the real peg, a campaign's grasps come from a stream of their own,
and a crooked peg on the paper's tube still inserts with proof.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from pegtube.campaign import CampaignSpec, make_trials
from pegtube.demo import PAPER_OFFSET_MM, PAPER_PEG, PAPER_TILT_DEG, PAPER_TUBE
from pegtube.errors import PegtubeError

mujoco = pytest.importorskip("mujoco")

from pegtube.control import ToolPose  # noqa: E402
from pegtube.sim import CellConfig, Grasp, SimCell, run_episode  # noqa: E402


def _frames(cell: SimCell) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(tool point, tool axis, peg axis, peg bottom-cap centre) in the world, from MuJoCo [mm]."""
    d, m = cell.data, cell.model
    body = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "gripper")
    geom = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "peg")
    tool_axis = d.xmat[body].reshape(3, 3)[:, 2]
    peg_axis = d.geom_xmat[geom].reshape(3, 3)[:, 2]
    half = m.geom_size[geom][1]
    cap = d.geom_xpos[geom] - half * peg_axis
    return d.xpos[body] * 1e3, tool_axis, peg_axis, cap * 1e3


@pytest.mark.parametrize("tool_tilt, tool_azimuth", [(0.0, 0.0), (7.5, 30.0), (7.5, 250.0)])
def test_the_held_peg_is_turned_and_moved_by_the_grasp_in_the_tool_frame(tool_tilt, tool_azimuth):
    grasp = Grasp(1.5, 60.0, (0.4, -0.3))
    cell = SimCell(PAPER_PEG, PAPER_TUBE, (2.0, 1.0, 5.0), CellConfig(grasp=grasp).ideal())
    for _ in range(150):  # let the servo reach a tilted pose
        cell.command(ToolPose(2.0, 1.0, 5.0, tool_tilt, tool_azimuth))
        cell.cycle()
    tool, tool_axis, peg_axis, cap = _frames(cell)
    angle = math.degrees(math.acos(np.clip(tool_axis @ peg_axis, -1, 1)))
    assert angle == pytest.approx(1.5, abs=1e-9)
    R = cell.data.xmat[mujoco.mj_name2id(cell.model, mujoco.mjtObj.mjOBJ_BODY, "gripper")].reshape(3, 3)
    # the tilt's direction, in the tool frame: toward azimuth 60 deg
    lean = R.T @ peg_axis
    assert math.degrees(math.atan2(lean[1], lean[0])) == pytest.approx(60.0, abs=1e-6)
    np.testing.assert_allclose(R.T @ (cap - tool), [0.4, -0.3, 0.0], atol=1e-9)
    np.testing.assert_allclose(cell.true_tcp_mm(), cap, atol=1e-9)  # the truth is the real peg


def test_a_perfect_grasp_builds_the_cell_it_always_built():
    from pegtube.sim.scene import SceneConfig, build_mjcf

    xml = build_mjcf(PAPER_PEG, PAPER_TUBE, SceneConfig())
    assert 'pos="0 0 0.03"' in xml and "axisangle=\"-" not in xml.split('name="peg"')[1][:200]


def test_bad_grasps_are_one_line_errors():
    for kw, needle in [({"tilt_deg": 12.0}, "tilt_deg=12.0"), ({"offset_mm": (3.0, 0.0)}, "offset_mm"),
                       ({"offset_mm": (0.1,)}, "allowed (x, y)")]:
        with pytest.raises(PegtubeError, match=needle.replace("(", r"\(").replace(")", r"\)")):
            Grasp(**kw)
    with pytest.raises(PegtubeError, match="grasp_tilt_deg"):
        CampaignSpec(grasp_tilt_deg=9.0)


def test_a_campaigns_grasps_leave_every_other_draw_as_it_was():
    plain = make_trials(CampaignSpec(trials=40, strategies=("depth",)))
    crooked = make_trials(CampaignSpec(trials=40, strategies=("depth",), grasp_tilt_deg=1.0,
                                       grasp_offset_mm=0.5))
    for a, b in zip(plain, crooked, strict=True):
        g = b.extra.pop("grasp")
        assert a == b
        assert 0 <= g["tilt_deg"] <= 1.0 and math.hypot(*g["offset_mm"]) <= 0.5
    tilts = [t.extra["grasp"]["tilt_deg"] for t in make_trials(
        CampaignSpec(trials=40, strategies=("depth",), grasp_tilt_deg=1.0))]
    assert max(tilts) > 0.8 and min(tilts) < 0.2  # drawn over the range


@pytest.mark.slow
def test_a_crooked_peg_on_the_papers_tube_inserts_with_proof():
    res = run_episode(PAPER_PEG, PAPER_TUBE, PAPER_OFFSET_MM, tilt_deg=PAPER_TILT_DEG, seed=4,
                      cell=CellConfig(grasp=Grasp(1.0, 135.0, (0.35, 0.35))))
    assert res.success and res.evidence.proven and res.extra["truly_inserted"], res.outcome
    # the truth is where the real peg started: the grasp's offset included
    assert res.extra["grasp_offset_mm"] == [0.35, 0.35]


@pytest.mark.slow
def test_a_tube_tilt_a_grasp_offset_could_make_is_not_followed_when_the_cell_says_so():
    """docs/campaigns/grasp_nist8*.csv, trial 39 (grasp offset 0.36 mm, tilt 0.05 deg): the offset's
    first harmonic is fitted as a 0.75 deg tube tilt; followed, the NIST 8 mm peg stalls 8.9 mm in
    (a jam before the wedge turn) and goes in only once it has turned with the moment; with
    ``grasp_tolerance_mm = 0.5`` it stays vertical and inserts without stalling."""
    from pathlib import Path

    from pegtube.campaign.runner import replay_episode

    docs = Path(__file__).resolve().parent.parent / "docs" / "campaigns"
    told = replay_episode(docs / "grasp_nist8_tolerance.csv", 39, "depth")
    assert told.episode.success and told.episode.extra["truly_inserted"], told.episode.outcome
    assert any("within what a grasp offset of 0.5 mm makes" in line for line in told.episode.log)
    assert told.row["outcome"] == told.stored["outcome"] == "inserted"
    assert not any("turns about its cap" in line for line in told.episode.log)
    untold = replay_episode(docs / "grasp_nist8.csv", 39, "depth")
    assert any("tube axis tilted 0.75 deg" in line for line in untold.episode.log)
    stalled = [line for line in untold.episode.log if "turns about its cap" in line]
    assert stalled and "no progress at 8.9" in stalled[0], stalled
    assert untold.episode.success and untold.episode.extra["truly_inserted"], untold.episode.outcome


def _flat_turn_heights(grasp: Grasp, tilt_deg: float, r_mm: float, azimuths_deg: np.ndarray) -> np.ndarray:
    """Brute force: the tool point's height when the crooked peg's lowest rim point touches z = 0,
    for a turn at ``tilt_deg`` (the rim sampled every 0.002 deg)."""
    from pegtube.control.robot import rot_from_tool

    G = rot_from_tool(grasp.tilt_deg, grasp.tilt_azimuth_deg)  # the peg in the tool frame
    o = np.array([*grasp.offset_mm, 0.0])
    beta = np.radians(np.arange(0.0, 360.0, 0.002))
    rim = np.column_stack([np.cos(beta), np.sin(beta), 0 * beta]) * r_mm
    out = []
    for a in azimuths_deg:
        R = rot_from_tool(tilt_deg, a)
        lowest = np.min((R @ (o[:, None] + G @ rim.T))[2])
        out.append(-lowest)
    return np.array(out)


def test_two_flat_turns_give_the_grasp_back():
    """The first-harmonic model against the brute-force heights of a crooked peg on a flat face."""
    from pegtube.control.grasp import first_harmonic, solve_grasp

    grasp = Grasp(0.8, 125.0, (0.35, -0.25))
    a = np.arange(0.0, 360.0, 2.0)
    h = [first_harmonic(a, _flat_turn_heights(grasp, t, 3.993, a)) for t in (7.5, 15.0)]
    est = solve_grasp(h[0], 7.5, h[1], 15.0, 3.993)
    np.testing.assert_allclose(est.offset_mm, grasp.offset_mm, atol=0.01)  # first order in the tilts
    assert est.tilt_deg == pytest.approx(0.8, abs=0.02)
    assert est.tilt_azimuth_deg == pytest.approx(125.0, abs=1.0)


class _Echo:
    """A robot that is where it was told to be."""

    period_s = 0.012

    def __init__(self):
        self.pose = ToolPose(0.0, 0.0, 10.0)

    def command(self, pose):
        self.pose = pose

    def read_pose(self):
        return self.pose


def test_the_robot_shown_as_its_peg_gives_the_moment_about_the_peg_s_cap():
    """An upward 10 N push through the tool point, which is 1 mm on the cap's -x side (the cap
    held 1 mm along +x): about the cap it turns the peg about +y, 10 N x 1 mm = 0.01 N m (the
    right-hand rule), and the force is unchanged. A wrong sign of the shift would read -y."""
    from pegtube.control.grasp import GraspCorrected, GraspEstimate
    from pegtube.control.robot import Wrench

    class Pushed(_Echo):
        def read_wrench(self, filtered=True):
            return Wrench((0.0, 0.0, 10.0), (0.0, 0.0, 0.0))

    w = GraspCorrected(Pushed(), GraspEstimate((1.0, 0.0), 0.0, 0.0)).read_wrench()
    np.testing.assert_allclose(w.torque_nm, (0.0, 0.01, 0.0), atol=1e-12)
    assert w.force_n == (0.0, 0.0, 10.0)


@pytest.mark.parametrize("target", [ToolPose(1.0, -2.0, 3.0, 0.0, 0.0), ToolPose(1.0, -2.0, 3.0, 7.5, 200.0),
                                    ToolPose(-4.0, 0.5, 1.0, 15.0, 35.0)])
def test_the_robot_shown_as_its_peg_goes_where_the_peg_is_told(target):
    from pegtube.control.grasp import GraspCorrected, GraspEstimate
    from pegtube.control.robot import rot_from_tool, tool_axis

    est = GraspEstimate((0.4, -0.3), 1.0, 60.0)
    inner = _Echo()
    robot = GraspCorrected(inner, est)
    robot.command(target)
    # independently: the real peg of the tool pose sent, from the grasp's definition
    tool = inner.pose
    R = rot_from_tool(tool.tilt_deg, tool.azimuth_deg)
    cap = np.array([tool.x_mm, tool.y_mm, tool.z_mm]) + R @ np.array([0.4, -0.3, 0.0])
    axis = R @ tool_axis(1.0, 60.0)
    np.testing.assert_allclose(cap, [target.x_mm, target.y_mm, target.z_mm], atol=1e-9)
    np.testing.assert_allclose(axis, tool_axis(target.tilt_deg, target.azimuth_deg), atol=1e-6)
    back = robot.read_pose()
    assert back.tilt_deg == pytest.approx(target.tilt_deg, abs=1e-4)
    np.testing.assert_allclose([back.x_mm, back.y_mm, back.z_mm], [target.x_mm, target.y_mm, target.z_mm],
                               atol=1e-9)
    assert robot.period_s == 0.012  # the rest is the robot's own


@pytest.mark.slow
def test_a_grasp_measured_on_the_plate_lets_the_crooked_nist_peg_in():
    """docs/campaigns/grasp_nist8*.csv, trial 1 (grasp tilt 0.65 deg, offset 0.05 mm): unmeasured, it
    stalls 11 mm in and goes in once it has turned with the moment (it jammed there before the
    wedge turn); measured first on the plate (two turns), the episode runs on the robot shown as
    its peg and inserts with proof without stalling, the estimate within 0.15 mm and 0.35 deg of
    the truth."""
    from pathlib import Path

    from pegtube.campaign.runner import find_trial, replay_episode

    docs = Path(__file__).resolve().parent.parent / "docs" / "campaigns"
    t = find_trial(docs / "grasp_nist8_calibrated.csv", 1, "depth")
    truth = t.extra["grasp"]
    rep = replay_episode(docs / "grasp_nist8_calibrated.csv", 1, "depth")
    res = rep.episode
    assert res.success and res.evidence.proven and res.extra["truly_inserted"], res.outcome
    assert rep.stored["success"] is True and rep.row["robot_time_s"] == rep.stored["robot_time_s"]
    est = res.extra["grasp_estimate"]
    assert math.dist(est["offset_mm"], truth["offset_mm"]) < 0.15
    from pegtube.control.robot import tool_axis

    err = math.degrees(math.acos(np.clip(tool_axis(est["tilt_deg"], est["tilt_azimuth_deg"])
                                         @ tool_axis(truth["tilt_deg"], truth["tilt_azimuth_deg"]), -1, 1)))
    assert err < 0.35
    assert res.extra["grasp_calibration_s"] > 10.0  # two turns, not counted in the episode's time
    assert not any("turns about its cap" in line for line in res.log)
    untold = replay_episode(docs / "grasp_nist8.csv", 1, "depth")
    stalled = [line for line in untold.episode.log if "turns about its cap" in line]
    assert stalled and "no progress at 11.0" in stalled[0], stalled
    assert untold.episode.success and untold.episode.extra["truly_inserted"], untold.episode.outcome


@pytest.mark.slow
def test_a_cell_file_measures_the_grasp_at_its_spot_through_a_robot_link(tmp_path):
    """``[search] grasp_calibration_xy_mm``: the dry run of a KUKA RSI cell on a plate measures the
    grasp there first (the simulated cell's is perfect) and inserts with proof."""
    import json
    import subprocess
    import sys

    cell = tmp_path / "cell.toml"
    cell.write_text('[robot]\nkind = "kuka-rsi"\nbind_host = "127.0.0.1"\n\n'
                    '[parts]\npeg_radius_mm = 3.993\ninner_radius_mm = 4.05\nplate = true\n'
                    'tube_height_mm = 23.0\n\n'
                    '[search]\ntilt_deg = 7.5\nsurface_z_mm = 0.0\ngrasp_calibration_xy_mm = [16.0, 0.0]\n')
    p = subprocess.run([sys.executable, "-m", "pegtube.cli", "insert", "--config", str(cell), "--dry-run",
                        "--dry-run-offset", "1.2", "-0.8", "--json"], capture_output=True, text=True,
                       timeout=600)
    assert p.returncode == 0, p.stderr + p.stdout[-2000:]
    rec = json.loads(p.stdout.splitlines()[-1])
    assert rec["success"] and rec["evidence"]["proven"] and rec["extra"]["dry_run_truly_inserted"]
    est = rec["extra"]["grasp_estimate"]
    # a perfect grasp, measured: the compliant gripper and the rim's friction, which the
    # first-order model lacks, leave up to about 0.15 mm and 0.4 deg (docs/design-notes.md)
    assert math.hypot(*est["offset_mm"]) < 0.2 and est["tilt_deg"] < 0.5
    assert rec["extra"]["grasp_calibration_s"] > 10.0
