"""A parameter sweep over seeded simulated episodes: the engine of cycle_time.py, cycle_levers.py and
spiral_pitch.py.

Each setting of a sweep is a pegtube campaign (:class:`pegtube.campaign.CampaignSpec`: the paper's
Fig. 5 tube and imperfections, friction 0.3, the same seeded starts for every setting, the setting
in ``search`` and ``strategy_options``), stored in ``docs/cycle_time/<sweep>/<label>_<value>.csv``
with its spec and environment beside it. So an interrupted sweep resumes where it stopped, any row
replays alone (``pegtube replay docs/cycle_time/cycle_levers/levers_13.csv --trial 3 --strategy
depth``), ``make verify-docs`` samples it like every stored campaign, and ``--summarize`` rebuilds
the table and the figure from the CSVs alone. ``--scheduler tcp://HOST:PORT`` runs it on a Dask
cluster.
"""

from __future__ import annotations

import argparse
import math
import re
import sys
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from pegtube.campaign import CampaignSpec, ResultStore, run_campaign
from pegtube.report.campaign_report import wilson_interval

#: the sweeps' campaign seed: every setting of every sweep runs the same starts
SEED = 2026
#: the paper's Fig. 5 tube: r 9.42, R1 9.70, R2 12.65 mm
PEG_RADIUS_MM, CLEARANCE_MM, WALL_MM = 9.42, 0.28, 2.95


@dataclass(frozen=True)
class Setting:
    """One point of the sweep: a label (its x value), InsertionConfig and strategy options."""

    value: float
    insertion: dict[str, Any] = field(default_factory=dict)
    strategy: str = "depth"
    options: dict[str, Any] = field(default_factory=dict)

    def campaign(self, trials: int, max_offset_mm: float) -> CampaignSpec:
        """This setting's campaign: starts uniform in distance from 0 to ``max_offset_mm``."""
        return CampaignSpec(
            trials=trials, seed=SEED, strategies=(self.strategy,), peg_radius_mm=PEG_RADIUS_MM,
            clearance_mm=CLEARANCE_MM, wall_mm=WALL_MM, tilt_deg=7.5,
            offset_frac=(0.0, max_offset_mm / PEG_RADIUS_MM), friction=0.3, max_search_time_s=0.0,
            search=dict(self.insertion),
            strategy_options={self.strategy: dict(self.options)} if self.options else {})


def starts(trials: int, max_offset_mm: float, seed: int = SEED) -> list[tuple[int, float, float]]:
    """(seed, cx, cy): distances uniform in [0, max_offset_mm], random directions (insert_speed.py)."""
    rng = np.random.default_rng(seed)
    out = []
    for i in range(trials):
        d, ph = rng.uniform(0.0, max_offset_mm), rng.uniform(0.0, 2 * math.pi)
        out.append((i, d * math.cos(ph), d * math.sin(ph)))
    return out


def results_path(out: Path, name: str, label: str, setting: Setting) -> Path:
    """Where one setting's campaign is stored: ``out/name/<label>_<value>.csv``."""
    slug = re.sub(r"[^a-z0-9]+", "_", label.lower()).strip("_")
    return out / name / f"{slug}_{setting.value:g}.csv"


def run(settings: Sequence[Setting], trials: int, max_offset_mm: float, paths: Sequence[Path],
        workers: int, scheduler: str | None) -> None:
    """Run (or resume) every setting's campaign on one Dask cluster; rows are saved as they finish."""
    from dask.distributed import LocalCluster

    cluster = None
    if scheduler is None:
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, host="127.0.0.1",
                               dashboard_address=None, silence_logs=40)
        scheduler = cluster.scheduler_address
    try:
        for s, path in zip(settings, paths, strict=True):
            print(f"{path.parent.name}/{path.name}: {s.insertion or s.options or 'the defaults'}",
                  file=sys.stderr)
            run_campaign(s.campaign(trials, max_offset_mm), path, scheduler=scheduler,
                         resume=path.exists())
    finally:
        if cluster is not None:
            cluster.close()


def read(settings: Sequence[Setting], paths: Sequence[Path]) -> list[dict[str, float]]:
    """Every stored row, with its setting's value."""
    rows: list[dict[str, float]] = []
    for s, path in zip(settings, paths, strict=True):
        rows += [{**r, "value": s.value} for r in ResultStore(path).rows()]
    return rows


def summarize(rows: list[dict[str, float]], label: str, unit: str) -> list[dict[str, float]]:
    """Print one line per setting; returns the per-setting figures."""
    print(f"{label:>12}  success  false  robot time median / p95   direction error p95 / max   "
          "true force median / max")
    out = []
    for v in sorted({r["value"] for r in rows}, reverse=True):
        g = [r for r in rows if r["value"] == v]
        t = np.array([r["robot_time_s"] for r in g if r["success"]])
        e = np.array([r["direction_error_deg"] for r in g if math.isfinite(r["direction_error_deg"])])
        f = np.array([r["peak_true_force_n"] for r in g])
        ok, fs = int(sum(r["success"] for r in g)), int(sum(r["false_success"] for r in g))
        med = float(np.median(t)) if t.size else math.nan
        p95 = float(np.percentile(t, 95)) if t.size else math.nan
        err = (f"{np.percentile(e, 95):5.2f} / {e.max():5.2f} deg" if e.size else "      -        ")
        print(f"{v:>9g} {unit:<2}  {ok:3d}/{len(g):<3d}  {fs:4d}    {med:6.2f} / {p95:6.2f} s"
              f"           {err}              {np.median(f):5.1f} / {f.max():5.1f} N")
        out.append({"value": v, "success": ok / len(g), "median_s": med, "max_force_n": float(f.max())})
    print(f"\n{label:>12}  success, Wilson 95 %   median robot time, bootstrap 95 %   p10 / p90 / max")
    for v in sorted({r["value"] for r in rows}, reverse=True):
        g = [r for r in rows if r["value"] == v]
        t = np.array([r["robot_time_s"] for r in g if r["success"]])
        ok = int(sum(r["success"] for r in g))
        lo, hi = wilson_interval(ok, len(g))
        if t.size:
            boot = np.median(np.random.default_rng(0).choice(t, (2000, t.size)), axis=1)
            ci = f"{np.median(t):5.2f} s [{np.percentile(boot, 2.5):5.2f}, {np.percentile(boot, 97.5):5.2f}]"
            spread = f"{np.percentile(t, 10):5.2f} / {np.percentile(t, 90):5.2f} / {t.max():5.2f} s"
        else:
            ci, spread = f"{'-':>24s}", "-"
        print(f"{v:>9g} {unit:<2}  {100 * lo:5.1f}-{100 * hi:5.1f} %        {ci}         {spread}")
    return out


def plot(summary: list[dict[str, float]], label: str, title: str, path: Path) -> None:
    """Success and the largest true force against the median robot time, one point per setting."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7.5, 4.2), layout="constrained")
    xs = [s["median_s"] for s in summary]
    ax.plot(xs, [100 * s["success"] for s in summary], "o-", color="tab:blue")
    ax.set_xlabel("median robot time of a successful episode [s]")
    ax.set_ylabel("success [%]", color="tab:blue")
    ax.set_ylim(0, 105)
    ax2 = ax.twinx()
    ax2.plot(xs, [s["max_force_n"] for s in summary], "s--", color="tab:red")
    for i, s in enumerate(summary):  # alternate above and below: neighbouring points are close
        text = f"{s['value']:g}" if label == "levers" else f"{label} {s['value']:g}"
        ax2.annotate(text, (s["median_s"], s["max_force_n"]), textcoords="offset points",
                     xytext=(0, -16 if i % 2 else 9), ha="center", fontsize=8)
    if label == "levers":
        ax.axvline(5.0, color="0.4", lw=0.8, ls="--")
        ax.text(5.05, 4.0, "target 5 s", color="0.4", fontsize=8)
        ax.text(0.99, 0.02, "points: the levers applied so far (see the table)", transform=ax.transAxes,
                ha="right", fontsize=8, color="0.3")
    ax2.axhline(40.0, color="tab:red", lw=0.8, ls=":")
    ax2.text(max(xs), 41.0, "force limit 40 N", color="tab:red", fontsize=8, ha="right")
    ax2.set_ylabel("largest true force at the sensor [N]", color="tab:red")
    ax2.set_ylim(0, 60)
    span = max(xs) - min(xs)
    lo = min(min(xs), 5.0) if label == "levers" else min(xs)
    ax.set_xlim(lo - 0.08 * span - 0.5, max(xs) + 0.08 * span + 0.5)
    ax.set_title(title, fontsize=10)
    fig.savefig(path, dpi=120)


def main(doc: str, name: str, settings: Sequence[Setting], trials: int, max_offset_mm: float,
         label: str, unit: str, title: str) -> int:
    """The command line of a sweep script: run (or ``--summarize`` the CSVs), print, plot."""
    from pegtube._machine import machine_line
    from pegtube.errors import PegtubeError

    ap = argparse.ArgumentParser(description=doc, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--trials", type=int, default=trials, help="seeded starts per setting")
    ap.add_argument("--workers", type=int, default=2, help="local worker processes")
    ap.add_argument("--scheduler", help="tcp://HOST:PORT of a Dask scheduler (default: local workers)")
    ap.add_argument("--summarize", action="store_true", help="only redraw the table and plot from the CSVs")
    a = ap.parse_args()
    out = Path(__file__).resolve().parent.parent / "docs" / "cycle_time"
    paths = [results_path(out, name, label, s) for s in settings]
    try:
        if not a.summarize:
            print(machine_line())
            print(f"{a.trials} seeded starts x {len(settings)} settings, "
                  f"{a.scheduler or f'{a.workers} workers'}")
            run(settings, a.trials, max_offset_mm, paths, a.workers, a.scheduler)
        rows = read(settings, paths)
    except PegtubeError as exc:
        print(f"{Path(sys.argv[0]).name}: error: {exc}", file=sys.stderr)
        return 2
    summary = summarize(rows, label, unit)
    png = out / f"{name}.png"
    plot(summary, label, title.format(trials=len(rows) // len(settings)), png)
    print(f"written {paths[0].parent}/ and {png}")
    return 0
