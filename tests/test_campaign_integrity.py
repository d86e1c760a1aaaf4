"""Campaign result files cannot be corrupted: one writer at a time, validated rows, no half-made
files, one-line errors for every bad input (the new-user issue's measured cases)."""

import errno
import json
import subprocess
import sys
import time

import pytest

from cli import pegtube_cli
from pegtube.campaign import CampaignSpec, ResultStore
from pegtube.campaign.store import read_environments, spec_path
from pegtube.campaign.trial import COLUMNS
from pegtube.errors import PegtubeError

#: the trials in the campaign's own process (--workers 0): the store and its lock are what these
#: tests are about, not Dask (tests/test_campaign.py runs campaigns on Dask)
FAST = ["--strategies", "depth", "--offset-frac", "0.3", "--workers", "0", "--no-progress"]


def cli(*args):
    """In this process: every command here ends in a refusal or a report, before any trial runs."""
    return pegtube_cli(*args)


def popen(*args):
    return subprocess.Popen([sys.executable, "-m", "pegtube.cli", *args], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)


def one_line(proc, needle, code=2):
    assert proc.returncode == code, (proc.stdout, proc.stderr)
    err = proc.stderr.strip().splitlines()
    assert len(err) == 1 and "Traceback" not in proc.stderr, proc.stderr
    assert needle in proc.stderr, proc.stderr


def fake_row(trial, strategy="depth", fault="none", success=True):
    row = {c: 0.0 for c in COLUMNS}
    row.update({"trial": trial, "strategy": strategy, "fault": fault, "seed": 7, "ideal": False,
                "method": "auto", "success": success, "outcome": "inserted" if success else "jam: x",
                "fault_kind": "" if success else "jam", "reported_success": success,
                "truly_inserted": success, "false_success": False, "entered_without_touching": False,
                "searches": 1, "peg_radius_mm": 9.42, "inner_radius_mm": 9.7, "outer_radius_mm": 12.65,
                "tilt_deg": 7.5, "offset_frac": 0.5, "offset_mm": 4.7, "robot_time_s": 12.0})
    return row


def stored(tmp_path, n=4, spec=None):
    """A results file made by ResultStore itself, with n good rows."""
    out = tmp_path / "r.csv"
    store = ResultStore(out)
    store.start(spec or CampaignSpec(trials=n, strategies=("depth",)), resume=False)
    for i in range(n):
        store.append(fake_row(i))
    return out


def test_a_second_writer_is_refused_fresh_or_resuming(tmp_path):
    out = tmp_path / "two.csv"
    args = ["campaign", "--out", str(out), "--trials", "3", "--peg-radius", "9.42", "--inner-radius", "9.70",
            "--outer-radius", "12.65", *FAST]
    a, b = popen(*args), popen(*args)  # started together on a fresh file
    ra, rb = (p.communicate(timeout=600) for p in (a, b))
    codes = sorted([a.returncode, b.returncode])
    assert codes == [0, 2], (ra, rb)
    loser = ra if a.returncode == 2 else rb
    assert "already exists" in loser[1] or "being written by another campaign" in loser[1], loser
    rows = ResultStore(out).rows()
    assert sorted(r["trial"] for r in rows) == [0, 1, 2] and not ResultStore(out).problems
    spec = json.loads(spec_path(out).read_text())  # --inner/--outer-radius became clearance and wall
    assert spec["clearance_mm"] == pytest.approx([0.28, 0.28]) and spec["wall_mm"] == pytest.approx(2.95)
    # resuming while another resume runs: refused, never a duplicate
    bigger = ["campaign", "--out", str(out), "--trials", "3", "--peg-radius", "9.42", "--inner-radius",
              "9.70", "--outer-radius", "12.65", *FAST, "--resume"]
    lines = out.read_text().splitlines()
    out.write_text("\n".join(lines[:2]) + "\n")  # as if interrupted after one trial
    a = popen(*bigger)
    deadline = time.time() + 60
    # a holds the lock once it has recorded its resume (the store starts under the lock; the lock
    # file itself stays from the first writers above, so it tells nothing)
    while time.time() < deadline and [e["started"] for e in read_environments(out)] != ["start", "resume"]:
        time.sleep(0.05)
    assert [e["started"] for e in read_environments(out)] == ["start", "resume"] and a.poll() is None
    b = cli(*bigger)
    a.communicate(timeout=600)
    assert a.returncode == 0
    one_line(b, "being written by another campaign")
    assert sorted(r["trial"] for r in ResultStore(out).rows()) == [0, 1, 2]
    assert len(out.read_text().splitlines()) == 4  # header + 3: nothing twice


def test_resume_without_or_with_a_corrupt_spec_file_is_refused(tmp_path):
    out = stored(tmp_path)
    sp = spec_path(out)
    sp.write_text("{not json")
    one_line(cli("campaign", "--out", str(out), "--trials", "4", *FAST, "--resume"), "is corrupt")
    sp.unlink()
    one_line(cli("campaign", "--out", str(out), "--trials", "4", *FAST, "--resume"), "is missing")
    one_line(cli("replay", str(out), "--trial", "0", "--strategy", "depth"), "is missing")
    assert len(ResultStore(out).rows()) == 4  # nothing touched


def test_every_row_is_validated_and_the_report_says_what_it_skipped(tmp_path):
    out = stored(tmp_path, n=4)
    text = out.read_text().splitlines()
    bad = text[1].split(",")
    bad[COLUMNS.index("success")] = "Ture"
    text.append(",".join(bad))  # a corrupt success field
    text.append(text[2])  # a duplicate of trial 1
    text.append("3,depth,none,1,2")  # wrong field count
    out.write_text("\n".join(text) + "\n")
    store = ResultStore(out)
    rows = store.rows()
    assert sorted(r["trial"] for r in rows) == [0, 1, 2, 3]
    assert len(store.problems) == 3
    assert any("success='Ture'" in p for p in store.problems)
    assert any("a second row of trial 1" in p for p in store.problems)
    assert any("fields, expected" in p for p in store.problems)
    html = tmp_path / "rep.html"
    rep = cli("report", str(out), "--html", str(html))
    assert rep.returncode == 0, rep.stderr
    assert "3 line(s)" in rep.stderr and "3 line(s) of the results file were not used" in rep.stdout
    page = html.read_text()
    assert "were not used" in page and "peg_radius_mm" in page and "pegtube campaign report" in page
    assert "| depth | 4 | 100.0 %" in rep.stdout  # the corrupt row did not change the rate


def test_a_failed_start_leaves_no_files(tmp_path):
    out = tmp_path / "nothing.csv"
    # named at once by pegtube's probe (Dask itself retried for its 10 s timeout)
    one_line(cli("campaign", "--out", str(out), "--trials", "1", "--strategies", "depth", "--no-progress",
                 "--scheduler", "tcp://127.0.0.1:1"),
             "cannot reach the Dask scheduler at tcp://127.0.0.1:1: the connection was refused")
    assert not out.exists() and not spec_path(out).exists()


def test_a_full_disk_is_one_error_and_keeps_what_was_saved(tmp_path, monkeypatch):
    out = stored(tmp_path, n=2)
    import pegtube.campaign.store as st

    def full(fd):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(st.os, "fsync", full)
    with pytest.raises(PegtubeError, match="No space left on device; the trials already saved are kept"):
        ResultStore(out).append(fake_row(2))
    monkeypatch.undo()
    assert [r["trial"] for r in ResultStore(out).rows()][:2] == [0, 1]


@pytest.mark.parametrize("toml,needle", [
    ("trials = '3'", "trials='3' is not a number"),
    ("trials = true", "trials=True is not a number"),
    ("seed = 'abc'", "seed='abc' is not a number"),
    ("peg_radius_mm = [9, 'x']", "peg_radius_mm='x' is not a number"),
    ("friction = -1", "friction=-1 is out of range"),
    ("peg_radius_mm = 1e5", "peg_radius_mm=100000.0 is out of range"),
    ("strategies = 'depth'\nfaults = 3", "faults=(3,): a list of names"),
    ("offset_frac = [0, 3]\npeg_radius_mm = 60", "the simulated cell allows start offsets up to 150 mm"),
])
def test_wrong_types_and_sizes_in_toml_are_one_line_and_write_nothing(tmp_path, toml, needle):
    cfg = tmp_path / "c.toml"
    cfg.write_text("[campaign]\n" + toml + "\n")
    out = tmp_path / "x.csv"
    proc = cli("campaign", str(cfg), "--out", str(out), "--no-progress")
    one_line(proc, needle)
    assert str(cfg) in proc.stderr
    assert not out.exists() and not spec_path(out).exists()


def test_output_paths_that_cannot_be_files(tmp_path):
    one_line(cli("campaign", "--out", str(tmp_path), "--trials", "1", *FAST), "is a directory")
    blocker = tmp_path / "file"
    blocker.write_text("x")
    one_line(cli("campaign", "--out", str(blocker / "r.csv"), "--trials", "1", *FAST), "is not a directory")
    one_line(cli("report", str(tmp_path)), "is a directory")
    (tmp_path / "bin.csv").write_bytes(bytes(range(256)) * 4)
    one_line(cli("report", str(tmp_path / "bin.csv")), "not a text CSV file")
