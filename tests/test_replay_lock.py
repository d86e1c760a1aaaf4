"""Results a new user can reproduce: the lock is what is installed, and a replay says what differs."""

import csv
import json
import math
import shutil
import subprocess
import sys
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

import pytest

from cli import pegtube_cli
from pegtube.campaign.compare import TOLERANCES, compare_rows, identical, version_differences

ROOT = Path(__file__).resolve().parent.parent


def cli(*args, fresh=False):
    """In this process (a replay is one episode, the same in any process), or ``fresh`` for a
    campaign (its Dask workers)."""
    return pegtube_cli(*args, fresh=fresh)


def test_the_installed_versions_are_the_lock():
    """make demo / make test install from constraints.txt: every pin is what this environment has."""
    sys.path.insert(0, str(ROOT / "scripts"))
    try:
        from lock import read_lock
    finally:
        sys.path.pop(0)
    lock = read_lock(ROOT / "constraints.txt")
    assert lock["mujoco"] == "4.0.1" and {"numpy", "scipy", "numba", "dask"} <= lock.keys()
    wrong = {}
    for name, pinned in lock.items():
        try:
            have = version(name)
        except PackageNotFoundError:
            have = "not installed"
        if have != pinned:
            wrong[name] = (pinned, have)
    assert not wrong, f"installed differs from constraints.txt (pinned, installed): {wrong}"


ROW = {"trial": 0, "strategy": "depth", "success": True, "outcome": "inserted", "searches": 1,
       "robot_time_s": 13.6, "peak_force_n": 16.9, "path_length_mm": 146.2, "hole_direction_deg": 43.5,
       "true_hole_direction_deg": math.nan, "wall_s": 5.0}


def test_fields_compare_within_physical_tolerances_and_name_what_differs():
    assert identical(dict(ROW), ROW) and not compare_rows(dict(ROW), ROW)
    near = {**ROW, "peak_force_n": 16.9 + 0.4e-3, "path_length_mm": 146.2 + 0.5e-6, "wall_s": 9.0}
    assert not identical(near, ROW) and compare_rows(near, ROW) == []  # within; wall time never counts
    far = {**ROW, "peak_force_n": 16.9 + 2e-3, "outcome": "jammed"}
    diffs = {d.field: d for d in compare_rows(far, ROW)}
    assert set(diffs) == {"peak_force_n", "outcome"}
    assert "differs by 0.002, tolerance 0.001" in diffs["peak_force_n"].describe()
    assert diffs["outcome"].describe() == "outcome: stored 'inserted', replayed 'jammed'"
    assert compare_rows({**ROW, "true_hole_direction_deg": 10.0}, ROW)  # nan is a value: it must stay nan
    plate = {**ROW, "outer_radius_mm": math.inf}
    assert identical(dict(plate), plate)  # a plate's outer radius is inf, and equal to itself
    assert compare_rows({**plate, "outer_radius_mm": 12.65}, plate)[0].field == "outer_radius_mm"
    assert TOLERANCES["robot_time_s"] == 1e-6 and TOLERANCES["peak_force_n"] == 1e-3
    assert TOLERANCES["path_length_mm"] == 1e-6


def test_version_differences_name_the_package():
    now = {"mujoco": "4.0.1", "numpy": "2.4.6", "cpu": "A"}
    assert version_differences([dict(now)], now) == []
    lines = version_differences([{**now, "mujoco": "4.1.0"}], now)
    assert "mujoco: stored with 4.1.0, now 4.0.1" in lines
    assert version_differences([], now) == [
        "the campaign recorded no environment (it was run before pegtube recorded one)"]


@pytest.fixture(scope="module")
def stored(tmp_path_factory):
    out = tmp_path_factory.mktemp("campaign") / "one.csv"
    proc = cli("campaign", "--out", str(out), "--trials", "1", "--strategies", "force", "--offset-frac",
               "0.5", "--workers", "1", "--no-progress", fresh=True)
    assert proc.returncode == 0, proc.stderr
    return out


def _copy(stored, tmp_path, nudge=None):
    out = tmp_path / "one.csv"
    for suffix in ("", ".campaign.json", ".environment.jsonl"):
        shutil.copy(str(stored) + suffix, str(out) + suffix)
    if nudge:
        with open(out, newline="") as fh:
            rows = list(csv.DictReader(fh))
        for field, by in nudge.items():
            rows[0][field] = repr(float(rows[0][field]) + by)
        with open(out, "w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=list(rows[0]))
            w.writeheader()
            w.writerows(rows)
    return out


def _replay(path):
    return cli("replay", str(path), "--trial", "0", "--strategy", "force")


def test_a_stored_row_replays_identically(stored, tmp_path):
    rep = _replay(_copy(stored, tmp_path))
    assert rep.returncode == 0, rep.stdout + rep.stderr
    assert "identical to the stored row" in rep.stdout


def test_a_replayed_trial_can_be_plotted_filmed_and_saved_and_stays_the_same(stored, tmp_path):
    """replay --plot/--video/--save: a failed trial looked at as an episode; filming it changes
    nothing (the row is still identical), and each file written is named."""
    png, mp4, js = tmp_path / "t.png", tmp_path / "t.mp4", tmp_path / "t.json"
    rep = cli("replay", str(_copy(stored, tmp_path)), "--trial", "0", "--strategy", "force",
              "--plot", str(png), "--video", str(mp4), "--video-fps", "4", "--save", str(js))
    assert rep.returncode == 0, rep.stdout + rep.stderr
    assert "identical to the stored row" in rep.stdout
    for f in (png, mp4, js):
        assert f"written {f}" in rep.stdout and f.stat().st_size > 10_000
    assert png.read_bytes()[:4] == b"\x89PNG" and mp4.read_bytes()[4:8] == b"ftyp"
    assert json.loads(js.read_text())["success"] is True
    bad = cli("replay", str(stored), "--trial", "0", "--strategy", "force", "--plot", str(tmp_path / "x.jpg"))
    assert bad.returncode == 2 and "--plot" in bad.stderr and ".png" in bad.stderr


def test_a_row_nudged_within_its_tolerance_is_the_same_and_past_it_is_named(stored, tmp_path):
    within = _replay(_copy(stored, tmp_path, {"peak_force_n": 0.4e-3}))
    assert within.returncode == 0, within.stdout + within.stderr
    assert "the same as the stored row within the tolerances" in within.stdout
    past = _replay(_copy(stored, tmp_path, {"peak_force_n": 2e-3}))
    assert past.returncode == 1
    assert "1 field(s) differ" in past.stdout and "peak_force_n: stored" in past.stdout
    assert "(differs by 0.002, tolerance 0.001)" in past.stdout
    assert past.stderr.strip() == "pegtube: replay differs from the stored result"


def test_a_row_made_with_another_mujoco_names_it(stored, tmp_path):
    out = _copy(stored, tmp_path, {"robot_time_s": 1.0})
    env_file = Path(str(out) + ".environment.jsonl")
    (rec,) = [json.loads(line) for line in env_file.read_text().splitlines()]
    env_file.write_text(json.dumps({**rec, "mujoco": "3.9.9"}) + "\n")
    rep = _replay(out)
    assert rep.returncode == 1
    assert f"versions: mujoco: stored with 3.9.9, now {version('mujoco')}" in rep.stdout
    assert "robot_time_s: stored" in rep.stdout


def verify_docs(*args):
    """``scripts/verify_docs.py ARGS`` in this process: its exit code and output."""
    import contextlib
    import io
    import runpy

    main = runpy.run_path(str(ROOT / "scripts" / "verify_docs.py"))["main"]
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main([str(a) for a in args])
    return subprocess.CompletedProcess(["verify_docs.py", *args], code, out.getvalue(), err.getvalue())


def test_verify_docs_replays_a_sample_and_tabulates_it(stored, tmp_path):
    out = _copy(stored, tmp_path)
    (tmp_path / "bad").mkdir()
    bad = _copy(stored, tmp_path / "bad", {"peak_force_n": 1.0})
    proc = verify_docs("--rows", "1", out)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    line = next(x for x in proc.stdout.splitlines() if x.strip().startswith(str(out)))
    assert line.split()[1:5] == ["1", "1", "0", "0"]  # rows, identical, within, different
    proc = verify_docs("--rows", "1", bad)
    assert proc.returncode == 1 and "peak_force_n: stored" in proc.stdout


def test_every_stored_result_in_docs_has_its_spec_and_loads():
    """Every CSV under docs/ is a campaign that `pegtube replay` and `make verify-docs` can run
    again (the cycle-time sweeps had no stored spec); each spec loads and names its rows' trials."""
    from pegtube.campaign import ResultStore, make_trials
    from pegtube.campaign.store import read_spec, row_key

    files = sorted((ROOT / "docs").rglob("*.csv"))
    assert len(files) >= 40
    for f in files:
        spec = read_spec(f)
        keys = {t.key for t in make_trials(spec)}
        rows = ResultStore(f).rows()
        assert rows and all(row_key(r) in keys for r in rows), f
