"""Regenerate every figure the README and docs/ show, from the code and the stored campaign results.

* ``docs/img/symbols.png``: the sketch defining r, R1, R2, H, theta, alpha, the offset and the frame;
* ``docs/img/episode.png``: the demo's simulated episode (Fig. 5 case, seed 0);
* ``docs/reproduce/``: ``pegtube reproduce`` (Figs. 5-7, the sensitivity, the 40-peg experiment);
* ``docs/campaigns/<name>_figures/`` and ``<name>_report.html`` for every stored campaign CSV
  there, and ``docs/img/time_to_insert.png`` from the strategy comparison.

The campaigns themselves are not re-run (that takes tens of minutes): run the commands in the
README first when the code they measure has changed.

Run: make figures   (or .venv/bin/python scripts/docs_figures.py [--quick])
"""

from __future__ import annotations

import argparse
import shutil
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
DOCS = ROOT / "docs"


def symbols_figure() -> None:
    """A side section and a top view of the paper's Fig. 5 case, each symbol drawn where it is."""
    import math

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Arc, Circle, Polygon, Rectangle

    r, r1, r2, h, tilt = 9.42, 9.70, 12.65, 16.0, 20.0  # the tilt drawn larger than 7.5 deg to be seen
    fig, (side, top) = plt.subplots(1, 2, figsize=(10.0, 4.6), layout="constrained")
    # side section through the hole direction: tube walls, the tilted peg resting on the rim
    for x0 in (-r2, r1):
        side.add_patch(Rectangle((x0, -h), r2 - r1, h, color="0.75"))
    side.plot([-r2 - 6, r2 + 6], [-h, -h], color="0.3", lw=1)
    t = math.radians(tilt)
    cx, cz = -3.5, r * math.sin(t)  # the cap centre: the low rim rests on the wall
    ax_dir = (math.sin(-t), math.cos(t))  # the peg leans away from the hole: its low rim faces it
    across = (math.cos(t), math.sin(t))
    corners = [(cx - r * across[0], cz - r * across[1]), (cx + r * across[0], cz + r * across[1])]
    top_pts = [(x + 22 * ax_dir[0], z + 22 * ax_dir[1]) for x, z in corners[::-1]]
    side.add_patch(Polygon(corners + top_pts, closed=True, color="tab:blue", alpha=0.35))
    side.plot(*zip(*corners, strict=True), color="tab:blue", lw=2)
    side.plot([cx, cx + 20 * ax_dir[0]], [cz, cz + 20 * ax_dir[1]], "--", color="tab:blue", lw=1)
    side.plot([cx, cx], [cz, cz + 14], ":", color="0.3", lw=1)
    side.add_patch(Arc((cx, cz), 18, 18, theta1=90, theta2=90 + tilt, color="k"))
    side.text(cx - 2.6, cz + 10.5, "θ", fontsize=13)
    side.plot(cx, cz, "ko", ms=4)
    side.annotate("cap centre: its height\nc_z(α) is the depth", (cx, cz), (4.0, 9.0),
                  arrowprops={"arrowstyle": "->", "lw": 0.8}, fontsize=9)
    side.annotate("", corners[1], (cx, cz), arrowprops={"arrowstyle": "<->", "lw": 0.8})
    side.text(cx + 2.5, cz + 2.8, "r", fontsize=12)
    side.plot([0, 0], [-h - 2, 22], "-.", color="0.5", lw=0.8)
    side.text(0.4, -h - 2.6, "tube axis z", fontsize=9, color="0.3")
    for radius, y, name in ((r1, -h + 4.5, "R1"), (r2, -h + 1.5, "R2")):
        side.annotate("", (radius, y), (0, y), arrowprops={"arrowstyle": "<->", "lw": 0.8})
        side.text(radius / 2 - 1, y + 0.6, name, fontsize=11)
    side.annotate("", (r2 + 3, 0), (r2 + 3, -h), arrowprops={"arrowstyle": "<->", "lw": 0.8})
    side.text(r2 + 3.6, -h / 2, "H", fontsize=11)
    side.text(r2 + 1, 0.6, "face z = 0", fontsize=9, color="0.3")
    side.set_title("side: the peg tilted by θ rests on the tube", fontsize=10)
    side.set_xlim(-r2 - 7, r2 + 9)
    side.set_ylim(-h - 4, 25)
    # top view: the rings, the offset, the hole direction and the turning angle alpha
    top.add_patch(Circle((0, 0), r2, color="0.75"))
    top.add_patch(Circle((0, 0), r1, color="white"))
    ox, oy = -7.53, -7.2
    top.add_patch(Circle((ox, oy), r, fill=False, color="tab:blue", lw=1.5))
    top.plot([0], [0], "k+", ms=10)
    top.plot([ox], [oy], "o", color="tab:blue", ms=4)
    top.annotate("", (ox, oy), (0, 0), arrowprops={"arrowstyle": "->", "lw": 1.0})
    top.text(-2.5, -7.5, "offset c = (cx, cy),\nunknown to the robot", fontsize=9)
    top.annotate("", (ox + 6.5, oy + 6.2), (ox, oy), arrowprops={"arrowstyle": "->", "color": "tab:red"})
    top.text(ox + 0.6, oy + 3.9, "hole direction", color="tab:red", fontsize=8, rotation=44)
    a = math.radians(300.0)
    low = (ox + r * math.cos(a), oy + r * math.sin(a))
    top.plot([ox, low[0]], [oy, low[1]], color="tab:blue", lw=1)
    top.plot(*low, "v", color="tab:blue", ms=7)
    top.add_patch(Arc((ox, oy), 7, 7, theta1=0, theta2=300, color="k", lw=0.8))
    top.plot([ox, ox + 5], [oy, oy], color="k", lw=0.8)
    top.text(ox - 5.8, oy + 0.5, "α", fontsize=13)
    top.text(low[0] + 0.8, low[1] - 1.2, "lowest rim point", fontsize=9, color="tab:blue")
    top.annotate("x", (16, 0), (12.0, 0), arrowprops={"arrowstyle": "->"}, fontsize=9, va="center")
    top.annotate("y", (0, 16), (0, 12.0), arrowprops={"arrowstyle": "->"}, fontsize=9, ha="center")
    top.set_title("top: one turn of α from 0 to 360°, the depth recorded", fontsize=10)
    top.set_xlim(-20, 17)
    top.set_ylim(-20, 17)
    for ax in (side, top):
        ax.set_aspect("equal")
        ax.set_xticks([])
        ax.set_yticks([])
    fig.suptitle("the paper's Fig. 5 case: r 9.42, R1 9.70, R2 12.65 mm, offset (-7.53, -7.2) mm "
                 "(θ drawn at 20°; the paper uses 7.5°)", fontsize=10)
    fig.savefig(DOCS / "img" / "symbols.png", dpi=110)
    print("docs/img/symbols.png")


def episode_figure() -> None:
    from pegtube.demo import PAPER_OFFSET_MM, PAPER_PEG, PAPER_TILT_DEG, PAPER_TUBE
    from pegtube.report.episode import plot_episode
    from pegtube.sim import run_episode

    res = run_episode(PAPER_PEG, PAPER_TUBE, PAPER_OFFSET_MM, tilt_deg=PAPER_TILT_DEG, seed=0)
    plot_episode(res, PAPER_PEG, PAPER_TUBE, PAPER_TILT_DEG, str(DOCS / "img" / "episode.png"))
    print(f"docs/img/episode.png: {res.outcome}")


def campaign_reports() -> None:
    from pegtube.campaign import ResultStore
    from pegtube.campaign.runner import load_spec
    from pegtube.campaign.store import read_environments
    from pegtube.report.campaign_report import write_report

    for csv_path in sorted((DOCS / "campaigns").glob("*.csv")):
        name = csv_path.stem
        store = ResultStore(csv_path)
        rows = store.rows()
        write_report(rows, DOCS / "campaigns" / f"{name}_figures", DOCS / "campaigns" / f"{name}_report.html",
                     spec=load_spec(csv_path), problems=store.problems,
                     source=str(csv_path.relative_to(ROOT)), environments=read_environments(csv_path))
        print(f"docs/campaigns/{name}_figures, {name}_report.html: {len(rows)} rows"
              + (f", {len(store.problems)} skipped" if store.problems else ""))
    shutil.copy(DOCS / "campaigns" / "compare_figures" / "time_to_insert.png",
                DOCS / "img" / "time_to_insert.png")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="reproduce with 10 pegs instead of 40")
    ap.add_argument("--symbols", action="store_true", help="only the symbols sketch")
    a = ap.parse_args()
    from pegtube.report.reproduce import reproduce

    (DOCS / "img").mkdir(parents=True, exist_ok=True)
    symbols_figure()
    if a.symbols:
        return 0
    episode_figure()
    reproduce(DOCS / "reproduce", quick=a.quick)
    print("docs/reproduce/: Figs. 5-7, sensitivity, 40-peg experiment")
    campaign_reports()
    return 0


if __name__ == "__main__":
    sys.exit(main())
