"""The public benchmark: round pegs of the NIST assembly task board and the paper's tube.

Protocol (written out in docs/benchmark.md, which this script regenerates):

* Geometries: the four round peg/hole pairs of the NIST task board as dimensioned in the
  IndustReal assets (``assets/industreal/yaml/industreal_asset_info_pegs.yaml`` of
  isaac-sim/IsaacGymEnvs: peg and hole diameters, a 23 mm deep hole, simulated as a hole in a
  plate), and the paper's Fig. 5 tube.
* Start errors: x and y Gaussian with 1 mm and with 2 mm standard deviation (a vision system's
  error), one campaign per geometry and sigma, 60 seeded trials each; every strategy runs on the
  same trials (same start, same seed of the cell's imperfections). Every strategy is told the
  prior: 99 % of the starts lie within 3.03 sigma (+ 0.5 mm) of the axis.
* The paper's imperfections (F/T noise 0.05 N, 40 Hz filter, 0.1 mm repeatability, gripper
  compliance, a tube or plate top that is not flat), friction 0.3, tilt 7.5 deg.
* A cycle-time budget of 60 s of robot time for the search (then: a failure, "timeout").
* Success = inserted 12 mm deep *and* proven by the controller's evidence (walls found across
  the bore); the simulator's truth is recorded beside it (false successes are counted).

The IndustReal protocol beside it (the same page): IndustReal's real-robot insert task
(``NVlabs/industreallib``, ``src/industreallib/tasks/instance_configs/insert_pegs.yaml``: the peg
started 10 mm off in x and y at most, known to the robot through the hole's observation, whose
noise is +-2 mm per axis; 20 s for the task) on the four NIST round pegs, at the asset file's
dimensions and at the simulation collision meshes' (a bore 1.0 mm wider, 25 mm deep, a 1 mm x 45
deg chamfer at the top), each with the paper's procedure and with ``preset = "fast"``. The start
error is the observation noise, uniform +-2 mm per axis; the search budget 20 s; "within 20 s"
counts the successes whose whole episode took at most 20 s.

Run: ``make benchmark`` (or ``python benchmarks/public_benchmark.py``). Campaign files go to
docs/benchmark/ and are resumed if interrupted; ``--summarize`` only rewrites the report.
"""

from __future__ import annotations

import argparse
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
OUT = ROOT / "docs" / "benchmark"
DOC = ROOT / "docs" / "benchmark.md"
STRATEGIES = ("depth", "adaptive", "spiral")
SIGMAS_MM = (1.0, 2.0)
TRIALS = 60
BUDGET_S = 60.0
SOURCE = ("isaac-sim/IsaacGymEnvs, assets/industreal/yaml/industreal_asset_info_pegs.yaml "
          "(commit 030a8b1)")


@dataclass(frozen=True)
class Geometry:
    """A peg and its hole: diameters [mm] as published; a plate (no outer rim) or a tube."""

    name: str
    peg_diameter_mm: float
    hole_diameter_mm: float
    depth_mm: float
    outer_diameter_mm: float | None = None  # None: a hole in a plate

    @property
    def clearance_mm(self) -> float:
        return 0.5 * (self.hole_diameter_mm - self.peg_diameter_mm)


GEOMETRIES = (
    Geometry("paper_fig5_tube", 18.84, 19.40, 40.0, 25.30),
    Geometry("nist_round_16mm", 15.983, 16.5, 23.0),
    Geometry("nist_round_12mm", 11.983, 12.2, 23.0),
    Geometry("nist_round_8mm", 7.986, 8.1, 23.0),
    Geometry("nist_round_4mm", 3.988, 4.1, 23.0),
)


#: IndustReal's protocol: the observation noise (uniform, per axis), the task's time, trials
INDUSTREAL_NOISE_MM = 2.0
INDUSTREAL_TIME_S = 20.0
INDUSTREAL_TRIALS = 40
INDUSTREAL_SOURCE = ("NVlabs/industreallib, src/industreallib/tasks/instance_configs/insert_pegs.yaml "
                     "(goals.guide: xy_perturbation 0.010 m; motion.duration 20 s) and the README's "
                     "+-2 mm hole observation noise")
#: the sets: the asset file's dimensions, the collision meshes' (bore 1.0 mm wider, 25 mm deep, a
#: 1 mm x 45 deg chamfer), each with the paper's procedure and with ``preset = "fast"`` (the 20 s
#: task leaves the paper's 6 s turn no time for a second search)
#: a set: (its dimensions, "asset" or "mesh"; its procedure, the ``[search] preset``)
INDUSTREAL_SETS: dict[str, tuple[str, str]] = {
    "asset": ("asset", "paper"), "mesh": ("mesh", "paper"),
    "asset-fast": ("asset", "fast"), "mesh-fast": ("mesh", "fast"),
}


def industreal_geometry(g: Geometry, which: str) -> tuple[Geometry, float]:
    """A NIST peg under IndustReal's protocol: the geometry and the chamfer width [mm]."""
    if INDUSTREAL_SETS[which][0] == "asset":
        return g, 0.0
    return Geometry(g.name, g.peg_diameter_mm, g.hole_diameter_mm + 1.0, 25.0), 1.0


def industreal_spec(g: Geometry, which: str, trials: int):  # pegtube imported lazily
    from pegtube.campaign import CampaignSpec

    geo, chamfer = industreal_geometry(g, which)
    preset = INDUSTREAL_SETS[which][1]
    search = {} if preset == "paper" else {"search": {"preset": preset}}
    return CampaignSpec.from_mapping({**search,
        "trials": trials, "seed": 2020, "strategies": list(STRATEGIES), "plate": True,
        "peg_radius_mm": geo.peg_diameter_mm / 2, "clearance_mm": geo.clearance_mm,
        "tube_height_mm": geo.depth_mm, "chamfer_mm": chamfer, "chamfer_angle_deg": 45.0,
        "tilt_deg": 7.5, "friction": 0.3, "offset_uniform_mm": INDUSTREAL_NOISE_MM,
        "prior_from_offsets": True, "max_search_time_s": INDUSTREAL_TIME_S})


def industreal_path(g: Geometry, which: str) -> Path:
    return OUT / f"industreal_{which.replace('-', '_')}_{g.name}.csv"


NIST = tuple(g for g in GEOMETRIES if g.name.startswith("nist"))


def spec_for(g: Geometry, sigma_mm: float, trials: int):  # pegtube imported lazily
    from pegtube.campaign import CampaignSpec

    tube = ({"plate": True} if g.outer_diameter_mm is None
            else {"wall_mm": 0.5 * (g.outer_diameter_mm - g.hole_diameter_mm)})
    return CampaignSpec.from_mapping({
        "trials": trials, "seed": 1000 + round(10 * sigma_mm), "strategies": list(STRATEGIES),
        "peg_radius_mm": g.peg_diameter_mm / 2, "clearance_mm": g.clearance_mm,
        "tube_height_mm": g.depth_mm, "tilt_deg": 7.5, "friction": 0.3, "offset_sigma_mm": sigma_mm,
        "prior_from_offsets": True, "max_search_time_s": BUDGET_S, **tube})


def csv_path(g: Geometry, sigma_mm: float) -> Path:
    return OUT / f"{g.name}_sigma{sigma_mm:g}mm.csv"


def run_all(trials: int, workers: int) -> None:
    from pegtube.campaign import run_campaign

    OUT.mkdir(parents=True, exist_ok=True)
    for g in GEOMETRIES:
        for s in SIGMAS_MM:
            path = csv_path(g, s)
            print(f"{g.name}, sigma {s:g} mm -> {path.relative_to(ROOT)}", flush=True)
            run_campaign(spec_for(g, s, trials), path, workers=workers, resume=path.exists(),
                         progress=True)
    for which in INDUSTREAL_SETS:
        for g in NIST:
            path = industreal_path(g, which)
            print(f"IndustReal protocol, {which} set, {g.name} -> {path.relative_to(ROOT)}", flush=True)
            run_campaign(industreal_spec(g, which, INDUSTREAL_TRIALS), path, workers=workers,
                         resume=path.exists(), progress=True)


def ran_on(paths: list[Path]) -> str:
    """The CPUs, cores and MuJoCo these campaign files recorded when they were started or resumed
    (the process that ran the campaign: with a remote ``--scheduler`` the rows came from its
    workers)."""
    from pegtube.campaign.store import read_environments

    seen = sorted({f"{e.get('cpu', '?')}, {e.get('cores', '?')} cores, mujoco {e.get('mujoco', '?')}"
                   for p in paths if p.exists() for e in read_environments(p)})
    return "; ".join(seen) or "nothing yet"


def _rows(path: Path) -> list[dict[str, Any]]:
    from pegtube.campaign.store import ResultStore

    return ResultStore(path).rows() if path.exists() else []


def _stats(rs: list[dict[str, Any]], within_s: float = math.inf) -> dict[str, Any]:
    """One strategy's rows of one cell: counts, the Wilson interval of the successes within
    ``within_s``, times, forces."""
    from pegtube.report.campaign_report import wilson_interval

    n = len(rs)
    k = sum(bool(r["success"]) for r in rs)
    k_within = sum(bool(r["success"]) and float(r["robot_time_s"]) <= within_s for r in rs)
    lo, hi = wilson_interval(k_within, n) if n else (math.nan, math.nan)
    t_ok = np.array([float(r["robot_time_s"]) for r in rs if r["success"]], dtype=float)
    t_all = np.array([float(r["robot_time_s"]) for r in rs], dtype=float)
    true_f = np.array([float(r["peak_true_force_n"]) for r in rs], dtype=float)
    return {
        "n": n, "k": k, "k_within": k_within, "success": k / n if n else math.nan, "lo": lo, "hi": hi,
        "median_s": float(np.median(t_ok)) if t_ok.size else math.nan,
        "p90_s": float(np.percentile(t_ok, 90)) if t_ok.size else math.nan,
        "mean_all_s": float(np.mean(t_all)) if t_all.size else math.nan,
        "max_true_n": float(np.nanmax(true_f)) if true_f.size else math.nan,
        "false": sum(bool(r["false_success"]) for r in rs),
        "timeouts": sum(r["fault_kind"] == "timeout" for r in rs),
    }


def summarize() -> list[dict[str, Any]]:
    table = []
    for g in GEOMETRIES:
        for s in SIGMAS_MM:
            rows = _rows(csv_path(g, s))
            for strat in STRATEGIES:
                stats = _stats([r for r in rows if r["strategy"] == strat])
                table.append({"geometry": g.name, "sigma_mm": s, "strategy": strat, **stats})
    return table


def summarize_industreal() -> list[dict[str, Any]]:
    table = []
    for which in INDUSTREAL_SETS:
        for g in NIST:
            rows = _rows(industreal_path(g, which))
            for strat in STRATEGIES:
                stats = _stats([r for r in rows if r["strategy"] == strat], INDUSTREAL_TIME_S)
                table.append({"set": which, "geometry": g.name, "strategy": strat, **stats})
    return table


def plot(table: list[dict[str, Any]], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 2, figsize=(11, 7), sharex=True, constrained_layout=True)
    names = [g.name.replace("nist_round_", "NIST ").replace("paper_fig5_tube", "paper tube")
             for g in GEOMETRIES]
    x = np.arange(len(GEOMETRIES))
    width = 0.26
    colors = {"depth": "tab:blue", "adaptive": "tab:green", "spiral": "tab:orange"}
    for col, s in enumerate(SIGMAS_MM):
        for j, strat in enumerate(STRATEGIES):
            rows = [next(r for r in table if r["geometry"] == g.name and r["sigma_mm"] == s
                         and r["strategy"] == strat) for g in GEOMETRIES]
            succ = np.array([float(r["success"]) for r in rows]) * 100
            lo = np.array([float(r["lo"]) for r in rows]) * 100
            hi = np.array([float(r["hi"]) for r in rows]) * 100
            xs = x + (j - 1) * width
            axes[0, col].bar(xs, succ, width, color=colors[strat], label=strat)
            err = [np.maximum(succ - lo, 0.0), np.maximum(hi - succ, 0.0)]  # rounding at 0 / 100 %
            axes[0, col].errorbar(xs, succ, yerr=err, fmt="none", ecolor="k",
                                  capsize=2, lw=0.8)
            med = np.array([float(r["median_s"]) for r in rows])
            axes[1, col].bar(xs, med, width, color=colors[strat], label=strat)
        axes[0, col].set_title(f"start error sigma {s:g} mm per axis", fontsize=10)
        axes[0, col].set_ylim(0, 105)
        axes[0, col].set_ylabel("success [%] (95 % Wilson)")
        axes[1, col].set_ylabel("median robot time of successes [s]")
        axes[1, col].set_xticks(x, names, rotation=15)
        axes[1, col].axhline(BUDGET_S, color="0.5", lw=0.8, ls="--")
    axes[0, 0].legend(loc="lower left", fontsize=8)
    fig.savefig(path, dpi=110)


def write_doc(table: list[dict[str, Any]], machine: str) -> None:
    lines = [
        "# Public benchmark: NIST task-board round pegs and the paper's tube",
        "",
        "Regenerate: `make benchmark` (runs what is missing from the campaign files in",
        "`docs/benchmark/`, then rewrites this page; `python benchmarks/public_benchmark.py",
        "--summarize` only rewrites it).",
        "",
        "## Protocol",
        "",
        "| | |",
        "|---|---|",
        "| geometries | NIST assembly task board round pegs as dimensioned in the IndustReal assets "
        f"({SOURCE}): diameters below, hole 23 mm deep, simulated as a hole in a plate; and the "
        "paper's Fig. 5 tube |",
        f"| start errors | x and y Gaussian, sigma {' and '.join(f'{s:g}' for s in SIGMAS_MM)} mm "
        "(one campaign each) |",
        f"| trials | {TRIALS} per geometry and sigma; every strategy on the same seeded trials |",
        "| prior told to every strategy | 99 % radius of the start error, 3.03 sigma + 0.5 mm |",
        "| imperfections | the paper's: F/T noise 0.05 N (1 sigma), 1/16 N resolution, 40 Hz "
        "4th-order filter, 0.1 mm repeatability + drift, gripper compliance, top face not flat; "
        "friction 0.3 |",
        "| search | tilt 7.5 deg, rotation 6 s (the paper's defaults); the spiral's pitch 1.5 x clearance, "
        "speed within the force budget |",
        f"| cycle-time budget | {BUDGET_S:g} s of robot time before the insertion starts, then a failure |",
        "| success | inserted 12 mm and proven by the controller (walls found across the bore); "
        "false successes (reported but not true in the simulator) counted separately |",
        "",
        "| geometry | peg d [mm] | hole d [mm] | diametral clearance [mm] |",
        "|---|---|---|---|",
    ]
    for g in GEOMETRIES:
        lines.append(f"| {g.name} | {g.peg_diameter_mm:g} | {g.hole_diameter_mm:g} | "
                     f"{g.hole_diameter_mm - g.peg_diameter_mm:.3f} |")
    ran = ran_on([csv_path(g, s) for g in GEOMETRIES for s in SIGMAS_MM])
    lines += ["", "## Results", "", f"The rows were made on {ran} (this page written on {machine}).", "",
              "Times are robot time from the start of the episode (2 mm above the surface) to the end of the "
              "proof. *median* and *p90* are over the successes (for a strategy that often fails they "
              "describe only the lucky starts); *mean, all* is over every episode, failures at the time "
              "they took (a timeout: the 60 s budget plus the retract), the expected cost the adaptive "
              "strategy minimises.",
              "",
              "| geometry | sigma [mm] | strategy | n | success [95 % CI] | median time [s] | p90 [s] "
              "| mean, all [s] | timeouts | max true force [N] | false successes |",
              "|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in table:
        if not r["n"]:
            lines.append(f"| {r['geometry']} | {r['sigma_mm']:g} | {r['strategy']} | 0 | not run"
                         + " |" * 7)
            continue
        lines.append(
            f"| {r['geometry']} | {r['sigma_mm']:g} | {r['strategy']} | {r['n']} | "
            f"{100 * float(r['success']):.0f} % [{100 * float(r['lo']):.0f}, {100 * float(r['hi']):.0f}] | "
            f"{float(r['median_s']):.1f} | {float(r['p90_s']):.1f} | {float(r['mean_all_s']):.1f} | "
            f"{r['timeouts']} | "
            f"{float(r['max_true_n']):.1f} | {r['false']} |")
    lines += ["", "![success and time per geometry](benchmark/benchmark.png)", ""]
    lines += industreal_doc(summarize_industreal())
    DOC.write_text("\n".join(lines) + "\n")


def industreal_doc(table: list[dict[str, Any]]) -> list[str]:
    lines = [
        "## The IndustReal protocol",
        "",
        f"From {INDUSTREAL_SOURCE}. IndustReal perturbs the start by up to 10 mm in x and y, 10-20 mm "
        "above the hole and +-5 deg in yaw, and tells the robot where the hole is through an "
        f"observation with +-{INDUSTREAL_NOISE_MM:g} mm of noise per axis: what the robot does not know "
        f"is that noise. Here the start error is uniform in +-{INDUSTREAL_NOISE_MM:g} mm per axis "
        "(the prior told: the square's corner, + 0.5 mm); yaw does not matter for a round peg, and the "
        "10-20 mm above the hole add a free-air descent (under 0.5 s at the approach speed) that "
        "pegtube's episodes, which start 2 mm above the surface, do not include. The task's "
        f"{INDUSTREAL_TIME_S:g} s: the search budget, and *within {INDUSTREAL_TIME_S:g} s* counts the "
        f"successes whose whole episode took at most {INDUSTREAL_TIME_S:g} s. The real-robot config "
        "states no success criterion of its own: success is pegtube's (inserted 12 mm deep and proven "
        "by the walls). The sets: the asset file's dimensions (as above), and the simulation "
        "collision meshes' (a bore 1.0 mm wider, 25 mm deep, a 1 mm x 45 deg chamfer at the top), "
        "both with the paper's procedure (a 6 s turn); and both again with `preset = \"fast\"` "
        "(*asset-fast*, *mesh-fast*; docs/cycle_time.md: a 2 s turn that stops once the arc's fits "
        "agree, the faster moves and holds), for every strategy. With the paper's procedure a "
        "first localization off by more than the clearance leaves the second search no time inside "
        "the 20 s (asset, 8 mm, trial 7: 0.34 mm off, the second turn out of budget); with the fast one "
        "it does. "
        f"{INDUSTREAL_TRIALS} seeded trials per peg and set, every strategy on the same trials.",
        "",
        *(f"The *{w}* set's rows were made on {ran_on([industreal_path(g, w) for g in NIST])}."
          for w in INDUSTREAL_SETS),
        "",
        f"| set | geometry | strategy | n | inserted | within {INDUSTREAL_TIME_S:g} s [95 % CI] | "
        "median time [s] | max true force [N] | false successes |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in table:
        if not r["n"]:
            lines.append(f"| {r['set']} | {r['geometry']} | {r['strategy']} | 0 | not run" + " |" * 5)
            continue
        lines.append(
            f"| {r['set']} | {r['geometry']} | {r['strategy']} | {r['n']} | {r['k']} | "
            f"{100 * r['k_within'] / r['n']:.0f} % "
            f"[{100 * float(r['lo']):.0f}, {100 * float(r['hi']):.0f}] | "
            f"{float(r['median_s']):.1f} | {float(r['max_true_n']):.1f} | {r['false']} |")
    return [*lines, ""]


def main() -> int:
    from pegtube._machine import machine_line

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--trials", type=int, default=TRIALS, help="trials per geometry and sigma")
    ap.add_argument("--workers", type=int, default=2, help="worker processes")
    ap.add_argument("--summarize", action="store_true", help="only rewrite docs/benchmark.md from the CSVs")
    a = ap.parse_args()
    machine = machine_line()
    print(machine)
    if not a.summarize:
        run_all(a.trials, a.workers)
    table = summarize()
    OUT.mkdir(parents=True, exist_ok=True)
    plot(table, OUT / "benchmark.png")
    write_doc(table, machine)
    for r in table:
        print(f"{r['geometry']:18s} sigma {r['sigma_mm']:g}  {r['strategy']:9s} n={r['n']:3d}  "
              f"success {100 * float(r['success']):5.1f} %  median {float(r['median_s']):6.1f} s  "
              f"max true {float(r['max_true_n']):5.1f} N  false {r['false']}")
    print(f"written {DOC.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
