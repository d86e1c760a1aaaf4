"""A parameter sweep over seeded simulated episodes: the engine of cycle_time.py and spiral_pitch.py.

Every setting runs on the same seeded starts (the paper's Fig. 5 tube and imperfections unless
told otherwise); each episode's row is appended to the CSV as it finishes, so an interrupted
sweep keeps what it ran, and ``summarize`` rebuilds the table and the figure from the CSV alone.
"""

from __future__ import annotations

import argparse
import csv
import math
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np


@dataclass(frozen=True)
class Setting:
    """One point of the sweep: a label (its x value), InsertionConfig and strategy options."""

    value: float
    insertion: dict[str, Any] = field(default_factory=dict)
    strategy: str = "depth"
    options: dict[str, Any] = field(default_factory=dict)


def starts(trials: int, max_offset_mm: float, seed: int = 2026) -> list[tuple[int, float, float]]:
    """(seed, cx, cy): distances uniform in [0, max_offset_mm], random directions."""
    rng = np.random.default_rng(seed)
    out = []
    for i in range(trials):
        d, ph = rng.uniform(0.0, max_offset_mm), rng.uniform(0.0, 2 * math.pi)
        out.append((i, d * math.cos(ph), d * math.sin(ph)))
    return out


def episode(job: tuple[Setting, int, float, float]) -> dict[str, float]:
    setting, seed, cx, cy = job
    import pegtube as pt
    from pegtube.control import InsertionConfig, make_strategy
    from pegtube.sim import run_episode

    res = run_episode(pt.Peg(9.42), pt.Tube(9.70, 12.65), (cx, cy), tilt_deg=7.5, seed=seed,
                      insertion=InsertionConfig(**setting.insertion),
                      strategy=make_strategy(setting.strategy, **setting.options))
    err = (abs((res.hole_direction_deg - res.true_hole_direction_deg + 180.0) % 360.0 - 180.0)
           if res.hole_direction_deg is not None and res.true_hole_direction_deg is not None else math.nan)
    return {"value": setting.value, "seed": seed, "offset_mm": math.hypot(cx, cy),
            "success": float(res.success), "false_success": float(res.extra["false_success"]),
            "robot_time_s": res.robot_time_s, "searches": float(res.searches),
            "direction_error_deg": err, "peak_force_n": res.peak_force_n,
            "peak_true_force_n": res.extra["peak_true_force_n"]}


def run(settings: Sequence[Setting], trials: int, max_offset_mm: float, csv_path: Path,
        workers: int) -> list[dict[str, float]]:
    """Run every setting on the same starts; rows are saved as they arrive."""
    jobs = [(s, i, cx, cy) for s in settings for i, cx, cy in starts(trials, max_offset_mm)]
    csv_path.parent.mkdir(parents=True, exist_ok=True)
    rows: list[dict[str, float]] = []
    with ProcessPoolExecutor(workers) as pool, open(csv_path, "w", newline="") as fh:
        w: csv.DictWriter | None = None
        for row in pool.map(episode, jobs, chunksize=2):
            if w is None:
                w = csv.DictWriter(fh, fieldnames=list(row))
                w.writeheader()
            w.writerow(row)
            fh.flush()
            rows.append(row)
    return rows


def read(csv_path: Path) -> list[dict[str, float]]:
    with open(csv_path, newline="") as fh:
        return [{k: float(v) for k, v in r.items()} for r in csv.DictReader(fh)]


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
    """The command line of a sweep script: run (or ``--summarize`` the CSV), print, plot."""
    from pegtube._machine import machine_line

    ap = argparse.ArgumentParser(description=doc, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--trials", type=int, default=trials, help="seeded starts per setting")
    ap.add_argument("--workers", type=int, default=2, help="worker processes")
    ap.add_argument("--summarize", action="store_true", help="only redraw the table and plot from the CSV")
    a = ap.parse_args()
    out = Path(__file__).resolve().parent.parent / "docs" / "cycle_time"
    csv_path, png = out / f"{name}.csv", out / f"{name}.png"
    if a.summarize:
        rows = read(csv_path)
    else:
        print(machine_line())
        print(f"{a.trials} seeded starts x {len(settings)} settings, {a.workers} workers")
        rows = run(settings, a.trials, max_offset_mm, csv_path, a.workers)
    summary = summarize(rows, label, unit)
    plot(summary, label, title.format(trials=len(rows) // len(settings)), png)
    print(f"written {csv_path} and {png}")
    return 0
