"""Campaigns end to end: on a Dask cluster over TCP, then the report; resume after a kill, replay."""

import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from cli import pegtube_cli
from pegtube.campaign import CampaignSpec, ResultStore, make_trials

TINY = ["--trials", "2", "--strategies", "depth", "spiral", "--offset-frac", "0.1", "0.35",
        "--no-progress"]


def cli(*args, fresh=False):
    """In this process (a refusal, a report, a replay), or ``fresh`` for a campaign (its Dask workers)."""
    return pegtube_cli(*args, fresh=fresh)


def keys(path):
    return [(r["trial"], r["strategy"]) for r in ResultStore(path).rows()]


def test_trials_are_the_same_for_every_strategy_and_deterministic():
    spec = CampaignSpec(trials=5, seed=3)
    a, b = make_trials(spec), make_trials(spec)
    assert a == b and len(a) == 5 * 4
    for i in range(5):
        same = [t for t in a if t.trial == i]
        assert len({(t.seed, t.offset_x_mm, t.offset_y_mm, t.peg_radius_mm) for t in same}) == 1
    assert max(t.offset_mm / t.peg_radius_mm for t in a) <= 1.2
    noisy = make_trials(CampaignSpec(trials=20, seed=3, force_noise_n=(0.0, 0.2), clearance_mm=(0.05, 0.3)))
    assert all(0.0 <= t.force_noise_n <= 0.2 and 0.05 <= t.inner_radius_mm - t.peg_radius_mm <= 0.3
               for t in noisy)
    assert len({t.force_noise_n for t in noisy}) == 20  # one draw per trial, shared by strategies


def test_tiny_campaign_on_a_dask_cluster_over_tcp_then_report(tmp_path):
    """Two Dask workers behind a scheduler on 127.0.0.1 (``--scheduler``); a LocalCluster that
    pegtube starts itself (``--workers N``) runs the resume below and tests/test_replay_lock.py."""
    from dask.distributed import LocalCluster

    out = tmp_path / "r.csv"
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                      scheduler_port=0, dashboard_address=None, silence_logs=40,
                      scheduler_kwargs={"dashboard_address": "127.0.0.1:0"}) as cluster:
        addr = cluster.scheduler_address
        assert addr.startswith("tcp://127.0.0.1:")
        proc = cli("campaign", "--out", str(out), "--scheduler", addr, *TINY, fresh=True)
    assert proc.returncode == 0, proc.stderr
    assert len(keys(out)) == 4  # each trial once
    assert sorted(keys(out)) == [(0, "depth"), (0, "spiral"), (1, "depth"), (1, "spiral")]
    rows = ResultStore(out).rows()
    assert all(r["success"] is True for r in rows), [r["outcome"] for r in rows]
    html = tmp_path / "report.html"
    rep = cli("report", str(out), "--html", str(html), "--out", str(tmp_path / "fig"))
    assert rep.returncode == 0, rep.stderr
    assert "| depth | 2 | 100.0 %" in rep.stdout
    # what the rows were made with: recorded at the start, shown in the report
    import mujoco

    from pegtube._machine import cpu_model
    from pegtube.campaign.store import read_environments

    (env,) = read_environments(out)
    assert env["started"] == "start" and env["mujoco"] == mujoco.__version__ and env["cpu"] == cpu_model()
    assert f"| {mujoco.__version__} |" in rep.stdout.split("## Environment")[1]
    # the report says when and with what it was made, the command, false successes, the true force
    assert "report made 20" in rep.stdout and "by pegtube " in rep.stdout
    assert env["command"].startswith("pegtube campaign --out ") and env["command"] in rep.stdout
    header = next(line for line in rep.stdout.splitlines() if line.startswith("| strategy | trials"))
    assert "true force max" in header and "reported inserted but not inserted" in header
    assert "| **0** |" in rep.stdout
    assert "<h2>environment</h2><table>" in html.read_text()
    assert html.read_text().count("data:image/png;base64") == 3
    assert (tmp_path / "fig" / "success_vs_offset.png").stat().st_size > 10_000
    # an existing results file is never overwritten by accident
    again = cli("campaign", "--out", str(out), *TINY)  # refused before it starts
    assert again.returncode == 2 and "--resume" in again.stderr
    assert len(read_environments(out)) == 1  # a refused start records nothing
    assert sorted(keys(out)) == [(0, "depth"), (0, "spiral"), (1, "depth"), (1, "spiral")]


def test_resume_after_kill_loses_nothing_and_runs_nothing_twice(tmp_path):
    out = tmp_path / "k.csv"
    args = ["campaign", "--out", str(out), "--trials", "6", "--strategies", "depth", "--offset-frac",
            "0.2", "0.6", "--no-progress"]
    # killed while its trials run in its own process (--workers 0); resumed on a Dask worker
    proc = subprocess.Popen([sys.executable, "-m", "pegtube.cli", *args, "--workers", "0"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    deadline = time.time() + 300
    while time.time() < deadline:
        if out.exists() and len(out.read_text().splitlines()) >= 3:  # header + 2 finished trials
            break
        time.sleep(0.2)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    before = out.read_text().splitlines()
    assert 3 <= len(before) < 7
    done_before = keys(out)
    res = cli(*args, "--workers", "1", "--resume", fresh=True)
    assert res.returncode == 0, res.stderr
    after = keys(out)
    assert sorted(after) == [(i, "depth") for i in range(6)]  # none lost, none twice
    assert after[: len(done_before)] == done_before  # what was saved stays as it was
    with open(out, newline="") as fh:
        assert len(list(csv.reader(fh))) == 7
    from pegtube.campaign.store import read_environments

    assert [e["started"] for e in read_environments(out)] == ["start", "resume"]
    # a resume with nothing left to run runs nothing, starts no cluster and records no resume
    from pegtube.campaign import run_campaign
    from pegtube.campaign.runner import load_spec

    assert run_campaign(load_spec(out), out, resume=True, progress=False, scheduler="tcp://127.0.0.1:1") == 0
    assert [e["started"] for e in read_environments(out)] == ["start", "resume"]


def test_replaying_a_trial_gives_the_same_result(tmp_path):
    out = tmp_path / "p.csv"
    # in this process, without Dask (--workers 0); a row made by a Dask worker is replayed in
    # tests/test_replay_lock.py
    assert cli("campaign", "--out", str(out), "--trials", "1", "--strategies", "force", "--offset-frac",
               "0.5", "--workers", "0", "--no-progress").returncode == 0
    rep = cli("replay", str(out), "--trial", "0", "--strategy", "force", "--json")
    assert rep.returncode == 0, rep.stderr
    data = json.loads(rep.stdout)
    assert data["replayed"]["robot_time_s"] == data["stored"]["robot_time_s"]
    assert data["replayed"]["hole_direction_deg"] == pytest.approx(data["stored"]["hole_direction_deg"],
                                                                   abs=1e-12)


@pytest.mark.parametrize("args,needle", [
    (["--strategies", "magic"], "unknown ['magic']"),
    (["--trials", "0"], "trials=0"),
    (["--offset-frac", "1", "0.5"], "offset_frac=[1, 0.5]: low > high"),
    (["--workers", "1000"], "workers=1000 is out of range"),
    (["--workers", "0", "--scheduler", "tcp://127.0.0.1:1"], "workers=0 runs the trials in this process"),
    (["--peg-radius", "9", "--inner-radius", "8.5"], "--inner-radius 8.5 must be larger"),
    (["--clearance", "0.2", "--inner-radius", "9.5"], "not both"),
    (["--resume"], "does not exist yet"),
])
def test_bad_campaign_input_is_one_line_exit_2(tmp_path, args, needle):
    proc = cli("campaign", "--out", str(tmp_path / "x.csv"), "--no-progress", *args)
    assert proc.returncode == 2 and needle in proc.stderr and "Traceback" not in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1


def test_bad_toml_config(tmp_path):
    cfg = tmp_path / "c.toml"
    cfg.write_text("[campaign]\ntrials = 2\ncolour = 'red'\n")
    proc = cli("campaign", str(cfg), "--out", str(tmp_path / "x.csv"))
    assert proc.returncode == 2 and "unknown campaign keys ['colour']" in proc.stderr


def test_a_search_table_sets_the_procedure_of_every_trial(tmp_path):
    """``[campaign.search]``: any InsertionConfig setting for every trial (the cycle-time levers),
    stored with the spec (a resume with other settings is refused); one-line errors."""
    from pegtube.campaign.trial import run_trial

    spec = CampaignSpec(trials=1, seed=5, strategies=("depth",), offset_frac=(0.6, 0.6))
    fast = CampaignSpec.from_mapping({**json.loads(spec.to_json()),
                                      "search": {"rotation_time_s": 3.0, "safety": {"force_limit_n": 38.0}}})
    assert fast != spec and CampaignSpec.from_mapping(json.loads(fast.to_json())) == fast
    old = json.loads(spec.to_json())
    del old["search"]  # a spec stored before the table existed is the same spec
    assert CampaignSpec.from_mapping(old) == spec
    slow_row, fast_row = run_trial(make_trials(spec)[0]), run_trial(make_trials(fast)[0])
    assert slow_row["success"] and fast_row["success"], (slow_row["outcome"], fast_row["outcome"])
    assert fast_row["robot_time_s"] < slow_row["robot_time_s"] - 2.5  # the 3 s turn
    for table, needle in (("method = 'fit'", "set by the campaign itself"),
                          ("rotation_time_s = -1", "rotation_time_s"),
                          ("colour = 'red'", "unknown keys ['colour']")):
        refused_in_one_line(tmp_path, f"[campaign]\ntrials = 1\n[campaign.search]\n{table}\n", needle)


def refused_in_one_line(tmp_path, toml_text, needle):
    """The campaign CLI refuses the config in one line naming ``needle``, exit 2, no file made."""
    cfg = tmp_path / "c.toml"
    cfg.write_text(toml_text)
    proc = cli("campaign", str(cfg), "--out", str(tmp_path / "x.csv"), "--no-progress")
    assert proc.returncode == 2 and needle in proc.stderr and "Traceback" not in proc.stderr, proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1 and not (tmp_path / "x.csv").exists()


def test_strategy_options_reach_the_strategy_of_every_trial_and_bad_ones_are_named(tmp_path):
    """``[campaign.strategy_options.spiral]``: the spiral pitch sweep of docs/cycle_time.md is a
    campaign; the options are part of the stored spec and of each replayable trial."""
    from pegtube.campaign.trial import strategy_for

    base = CampaignSpec(trials=2, seed=5, strategies=("depth", "spiral"))
    wide = CampaignSpec.from_mapping({**json.loads(base.to_json()),
                                      "strategy_options": {"spiral": {"pitch_factor": 2.0}}})
    assert wide != base and CampaignSpec.from_mapping(json.loads(wide.to_json())) == wide
    old = json.loads(base.to_json())
    del old["strategy_options"]  # a spec stored before the table existed is the same spec
    assert CampaignSpec.from_mapping(old) == base
    assert make_trials(CampaignSpec.from_mapping(old)) == make_trials(base)
    by_strategy = {t.strategy: strategy_for(t) for t in make_trials(wide)}
    assert by_strategy["spiral"].pitch_factor == 2.0
    assert by_strategy["depth"].method == "auto"  # only the spiral's trials get the options
    assert [strategy_for(t).pitch_factor for t in make_trials(base) if t.strategy == "spiral"] == [1.5, 1.5]
    for table, needle in (("[campaign.strategy_options.spiral]\npitch = 2", "'pitch'"),
                          ("[campaign.strategy_options.force]\nx = 1", "'force' is not one of this campaign"),
                          ("[campaign.strategy_options.depth]\nmethod = 'fit'", "set by the campaign itself"),
                          ("[campaign.strategy_options]\nspiral = 2", "a table of tables")):
        refused_in_one_line(tmp_path, f"[campaign]\ntrials = 1\nstrategies = ['depth', 'spiral']\n{table}\n",
                            needle)


def test_campaigns_have_a_search_budget_by_default_and_stored_specs_keep_theirs(tmp_path):
    """Without a budget one spiral trial searched for 803 s and 4 trials took 9 min: a campaign now
    gives up a search after 120 s of robot time unless told otherwise (0: none). A spec stored
    before the default existed had no budget, and still has none."""
    from pegtube.campaign.spec import DEFAULT_SEARCH_BUDGET_S
    from pegtube.campaign.store import read_spec, spec_path

    assert CampaignSpec().max_search_time_s == DEFAULT_SEARCH_BUDGET_S == 120.0
    assert all(t.extra["max_search_time_s"] == 120.0 for t in make_trials(CampaignSpec(trials=2)))
    unbudgeted = make_trials(CampaignSpec(trials=2, max_search_time_s=0))
    assert all("max_search_time_s" not in t.extra for t in unbudgeted)
    old = json.loads(CampaignSpec(trials=3).to_json())
    del old["max_search_time_s"]
    results = tmp_path / "old.csv"
    results.write_text("")
    spec_path(results).write_text(json.dumps(old))
    assert read_spec(results).max_search_time_s == 0.0
    # the stored campaigns in docs/ and their TOML files agree (they were run without a budget)
    docs = Path(__file__).parents[1] / "docs" / "campaigns"
    for name in ("compare", "plate", "faults", "chamfer"):
        assert CampaignSpec.from_toml(docs / f"{name}.toml") == read_spec(docs / f"{name}.csv"), name
    proc = cli("campaign", "--out", str(tmp_path / "x.csv"), "--max-search-time", "-1", "--no-progress")
    assert proc.returncode == 2 and "max_search_time_s" in proc.stderr and "Traceback" not in proc.stderr


def test_campaign_help_names_every_strategy():
    from pegtube.control.strategies import STRATEGIES

    out = cli("campaign", "--help")
    line = " ".join(out.stdout.split())  # argparse wraps the help
    assert out.returncode == 0 and f"any of {' '.join(STRATEGIES)}" in line


def test_uniform_start_errors_per_axis_leave_every_other_draw_as_it_was():
    """``offset_uniform_mm`` (IndustReal's observation noise): x and y uniform in the square, drawn
    last; the prior told is the square's corner; not together with ``offset_sigma_mm``."""
    import math

    import numpy as np

    from pegtube.errors import PegtubeError

    base = dict(trials=300, strategies=("depth",), plate=True, peg_radius_mm=4.0)
    square = make_trials(CampaignSpec(**base, offset_uniform_mm=2.0))
    plain = make_trials(CampaignSpec(**base))
    xy = np.array([(t.offset_x_mm, t.offset_y_mm) for t in square])
    assert np.all(np.abs(xy) <= 2.0) and np.all(np.abs(xy).max(axis=0) > 1.95)
    assert abs(float(np.mean(np.abs(xy)))) == pytest.approx(1.0, abs=0.1)  # uniform: mean |x| = h / 2
    assert [(t.seed, t.force_noise_n, t.tilt_deg) for t in square] == \
        [(t.seed, t.force_noise_n, t.tilt_deg) for t in plain]
    spec = CampaignSpec(**base, offset_uniform_mm=2.0, prior_from_offsets=True)
    assert spec.prior_radius_mm(4.0) == pytest.approx(2.0 * math.sqrt(2.0) + 0.5)
    with pytest.raises(PegtubeError, match="give one start error"):
        CampaignSpec(**base, offset_uniform_mm=2.0, offset_sigma_mm=1.0)
