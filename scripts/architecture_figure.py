"""Draw docs/img/architecture.png: the cycle loop, the primitives, the checks, the robot links.

Run: ``.venv/bin/python scripts/architecture_figure.py`` (matplotlib only; no data).
"""

from __future__ import annotations

import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
from matplotlib.patches import FancyArrowPatch, FancyBboxPatch

OUT = Path(__file__).resolve().parents[1] / "docs" / "img" / "architecture.png"


def box(ax, x, y, w, h, title, body="", colour="#e8eef7"):
    ax.add_patch(FancyBboxPatch((x, y), w, h, boxstyle="round,pad=0.02,rounding_size=0.08",
                                fc=colour, ec="#445", lw=1.0))
    ax.text(x + 0.12, y + h - 0.12, title, ha="left", va="top", fontsize=9.5, weight="bold")
    if body:
        ax.text(x + 0.12, y + h - 0.42, body, ha="left", va="top", fontsize=7.6, family="monospace",
                linespacing=1.35)


def arrow(ax, a, b, text="", style="-|>", rad=0.0):
    ax.add_patch(FancyArrowPatch(a, b, arrowstyle=style, mutation_scale=11, lw=1.0, color="#334",
                                 connectionstyle=f"arc3,rad={rad}"))
    if text:
        ax.text((a[0] + b[0]) / 2 + 0.08, (a[1] + b[1]) / 2, text, fontsize=7.4, color="#334",
                va="center", style="italic")


def main() -> int:
    fig, ax = plt.subplots(figsize=(11.0, 8.6))
    ax.set_xlim(0, 11)
    ax.set_ylim(0, 8.6)
    ax.axis("off")

    box(ax, 0.2, 7.35, 4.6, 1.05, "InsertionController  (insertion.py)",
        "Algorithm III.2: tare, approach, descend,\nsettle, strategy.find_hole, insert, prove")
    box(ax, 5.2, 7.35, 5.6, 1.05, "SearchStrategy  (strategies/, one a file)",
        "depth  spiral  force  particle  adaptive\nplan(m)  find_hole(m) -> bool  (Abort: give up)")
    box(ax, 0.2, 5.55, 10.6, 1.35, "Motions(Episode)  (motions.py, episode.py)",
        "Episode: peg, tube, cfg, cycle, state: EpisodeState, evidence: Evidence, budget,\n"
        "         geometry (prior_radius_mm, profile_reach_mm, near_axis), envelope(), compute()\n"
        "Motions: one method a primitive: m.rotate()  m.locate(fn)  m.straighten()  m.advance() ...",
        colour="#eef5e8")
    box(ax, 0.2, 3.35, 6.1, 1.75, "primitives/  (one a file, each a generator)",
        "def rotate_record(m, stop) -> Motion[dict]:\n"
        "    c.begin(PHASE)            # declares its phase\n"
        "    t_end = c.time_budget(T)  # and nominal time\n"
        "    r = yield pose            # set-point out,\n"
        "    ...                       # checked Reading in\n"
        "composed with  yield from",
        colour="#fff6e0")
    box(ax, 6.7, 3.35, 4.1, 1.75, "off-loop worker  (offloop.py)",
        "fits, envelopes, particle filter\nrun in a nice-10 process while\nCycle.hold_while holds the\n"
        "set-point every cycle", colour="#f3f3f3")
    box(ax, 0.2, 0.95, 6.1, 2.0, "Cycle  (cycle.py): the one owner of the robot",
        "step(target):\n"
        " 1 CommandLimits  finite, speed, tilt, box\n"
        " 2 send: command, cycle()   LoopTimer\n"
        " 3 ClockMonitor, WallDeadline\n"
        " 4 pose finite, TrackingMonitor, inside\n"
        " 5 wrench finite, WrenchAge, FrozenDetector,\n"
        "   tare/gravity bias, SpikeGuard\n"
        " 6 trace, ForceLimit, SearchBudget",
        colour="#fbe9e9")
    box(ax, 6.7, 0.95, 4.1, 2.0, "Robot protocol  (robot.py)",
        "period_s  time_s()  cycle()\nread_pose()  read_wrench(filtered)\ncommand(pose)  stop()\n"
        "simulated_time: clock waits for us\n\nlinks: SimCell (MuJoCo), RsiRobot,\n"
        "RtdeRobot, Ros2Robot, your link")
    ax.text(0.2, 0.45, "Imports run downward only (0 circles). A new primitive: one file in primitives/, one "
            "method on Motions, one test in tests/test_primitives.py.\nA new robot link: a class with the "
            "Robot protocol's seven members, its limits in a GuardLimits, connect(); nothing in control/ "
            "changes.", fontsize=7.8, va="top")

    arrow(ax, (4.8, 7.85), (5.2, 7.85), "")
    arrow(ax, (2.5, 7.35), (2.5, 6.9), "m.approach(), m.insert() ...")
    arrow(ax, (8.0, 7.35), (8.0, 6.9), "m.rotate(), m.advance() ...")
    arrow(ax, (3.2, 5.55), (3.2, 5.1), "cycle.run(primitive)")
    arrow(ax, (8.7, 5.55), (8.7, 5.1), "compute / locate")
    arrow(ax, (3.2, 3.35), (3.2, 2.95), "each set-point")
    arrow(ax, (6.3, 1.95), (6.7, 1.95), "")
    arrow(ax, (6.7, 1.55), (6.3, 1.55), "")
    arrow(ax, (6.7, 3.9), (6.3, 3.9), "")
    OUT.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(OUT, dpi=110, bbox_inches="tight")
    print(f"wrote {OUT}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
