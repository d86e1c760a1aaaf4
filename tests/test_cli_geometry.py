"""The profile and safe-offset commands, run as a user runs them."""

import json

import numpy as np
import pytest

import pegtube as pt
from cli import pegtube_cli

PARTS = ["--peg-radius", "9.42", "--inner-radius", "9.70", "--outer-radius", "12.65"]


def run(*args, check=True):
    proc = pegtube_cli(*args)
    if check:
        assert proc.returncode == 0, proc.stderr
    return proc


def test_profile_json_matches_api():
    out = run("profile", *PARTS, "--tilt", "7.5", "--offset", "-7.53", "-7.2", "--step", "1",
              "--json")
    data = json.loads(out.stdout)
    assert set(data) == {"alpha_deg", "depth_mm", "contact"}
    p = pt.depth_profile(pt.Peg(9.42), pt.Tube(9.70, 12.65), 7.5, (-7.53, -7.2), step_deg=1.0)
    np.testing.assert_allclose(data["depth_mm"], p.depth_mm)
    assert data["contact"] == p.contact.tolist()


def test_profile_csv_and_plot(tmp_path):
    csv, png = tmp_path / "p.csv", tmp_path / "p.png"
    out = run("profile", *PARTS, "--tilt", "7.5", "--offset", "-7.53", "-7.2", "--csv", str(csv),
              "--plot", str(png), "--overlay-paper", "--model", "exact")
    assert out.stdout.splitlines() == [f"written {csv}", f"written {png}"]  # says what it wrote
    lines = csv.read_text().splitlines()
    assert lines[0] == "alpha_deg,depth_mm,contact" and len(lines) == 721
    assert png.stat().st_size > 20_000 and png.read_bytes()[:4] == b"\x89PNG"


def test_a_tilt_in_radians_and_radii_in_metres_are_pointed_out():
    """--tilt 0.1309 (7.5 deg in radians) ran with exit 0 and a nonsense profile, silently."""
    out = run("safe-offset", *PARTS, "--tilt", "0.1309", "--json")
    assert "warning: --tilt 0.1309: tilts are in degrees; 0.1309 rad would be 7.50 deg" in out.stderr
    out = run("safe-offset", "--peg-radius", "0.00942", "--inner-radius", "0.0097", "--outer-radius",
              "0.01265", "--tilt", "7.5", "--json", check=False)
    assert out.returncode == 0 and "Traceback" not in out.stderr  # warned, not refused (once an IndexError)
    assert json.loads(out.stdout)["exact_mm"] == pytest.approx(8.6503e-3, rel=1e-4)  # the geometry scales
    assert "--peg-radius 0.00942: radii are in millimetres; 0.00942 m would be 9.42 mm" in out.stderr
    assert "--outer-radius 0.01265" in out.stderr
    quiet = run("safe-offset", *PARTS, "--tilt", "7.5", "--json")
    assert "warning" not in quiet.stderr  # the paper's values: nothing to say


def test_safe_offset_json():
    data = json.loads(run("safe-offset", *PARTS, "--tilt", "7.5", "--json").stdout)
    assert data["paper_mm"] == pytest.approx(8.6503, abs=1e-4)
    assert data["exact_mm"] == pytest.approx(8.6503, abs=1e-3)


@pytest.mark.parametrize("args,needle", [
    (["--tilt", "7.5", "--offset", "0", "0"], None),
    (["--tilt", "50", "--offset", "0", "0"], "tilt_deg=50.0"),
    (["--tilt", "abc", "--offset", "0", "0"], "'abc' is not a number"),
    (["--tilt", "inf", "--offset", "0", "0"], "not a finite number"),
    (["--offset", "0", "0"], "required: --tilt"),
    (["--tilt", "7.5", "--offset", "0"], "--offset"),
    (["--tilt", "7.5", "--offset", "0", "0", "--chamfer", "3"], "chamfer_mm=3 does not fit the wall"),
    (["--tilt", "7.5", "--offset", "0", "0", "--chamfer", "0.5", "--chamfer-angle", "60"],
     "chamfer_angle_deg=60"),
])
def test_bad_input_is_one_line_exit_2(args, needle):
    parts = list(PARTS)
    if needle is None:  # r >= R1
        parts[1] = "9.8"
        needle = "radius_mm=9.8"
    proc = run("profile", *parts, *args, check=False)
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1
    assert needle in proc.stderr


def test_bad_input_keeps_existing_csv(tmp_path):
    csv = tmp_path / "keep.csv"
    csv.write_text("precious\n")
    proc = run("profile", *PARTS, "--tilt", "60", "--offset", "0", "0", "--csv", str(csv),
               check=False)
    assert proc.returncode == 2 and csv.read_text() == "precious\n"


def _write_profile(path, rows, header="alpha_deg,depth_mm"):
    path.write_text(header + "\n" + "".join(f"{r}\n" for r in rows))
    return str(path)


def test_locate_csv_json_and_plot(tmp_path):
    rng = np.random.default_rng(1)
    s = pt.synthetic_profile(pt.Peg(9.42), pt.Tube(9.70, 12.65), 7.5, (-7.53, -7.2), rng)
    f = _write_profile(tmp_path / "p.csv", [f"{a},{d},junk" for a, d in zip(s.alpha_deg, s.depth_mm,
                                                                             strict=True)],
                       header="alpha_deg,depth_mm,note")
    png = tmp_path / "l.png"
    out = run("locate", f, *PARTS, "--tilt", "7.5", "--json", "--plot", str(png))
    est = json.loads(out.stdout)
    assert out.stderr.strip() == f"written {png}"  # stdout stays JSON
    assert est["success"] and est["method"] == "auto:fit"
    assert abs((est["hole_direction_deg"] - pt.hole_direction_deg(s.true_offset_mm) + 180) % 360 - 180) < 1
    assert png.stat().st_size > 20_000


@pytest.mark.parametrize("content,needle", [
    ("", "is empty"),
    ("alpha_deg,depth\n1,2\n", "missing column 'depth_mm'"),
    ("alpha_deg,depth_mm\n1,2\n3,abc\n", "line 3: depth_mm='abc' is not a number"),
    ("alpha_deg,depth_mm\n1,2\n2,nan\n", "line 3: depth_mm='nan' is not finite"),
    ("alpha_deg,depth_mm\n", "no data rows"),
])
def test_locate_malformed_csv_is_one_line_exit_2(tmp_path, content, needle):
    f = tmp_path / "bad.csv"
    f.write_text(content)
    proc = run("locate", str(f), *PARTS, "--tilt", "7.5", check=False)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1 and needle in proc.stderr


def test_profile_of_a_chamfered_tube_matches_api():
    out = run("profile", *PARTS, "--tilt", "7.5", "--offset", "-1.0", "0.5", "--step", "2",
              "--chamfer", "0.6", "--json")
    data = json.loads(out.stdout)
    p = pt.depth_profile(pt.Peg(9.42), pt.Tube(9.70, 12.65, chamfer_mm=0.6), 7.5, (-1.0, 0.5), step_deg=2.0)
    np.testing.assert_allclose(data["depth_mm"], p.depth_mm)
    assert "rim-chamfer" in data["contact"] and "chamfer-edge" in data["contact"]
