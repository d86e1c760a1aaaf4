"""``make demo``: the paper's Fig. 5 case, computed and drawn.

Run: python -m pegtube.demo --out demo-output
"""

from __future__ import annotations

import argparse
from pathlib import Path

import pegtube as pt
from pegtube.report.plots import profile_figure, save

PAPER_PEG = pt.Peg(radius_mm=9.42)
PAPER_TUBE = pt.Tube(inner_radius_mm=9.70, outer_radius_mm=12.65, height_mm=40.0)
PAPER_TILT_DEG = 7.5
PAPER_OFFSET_MM = (-7.53, -7.2)


def geometry_demo(out: Path) -> Path:
    """Exact and paper profiles of the Fig. 5 case, plotted; returns the figure path."""
    exact = pt.depth_profile(PAPER_PEG, PAPER_TUBE, PAPER_TILT_DEG, PAPER_OFFSET_MM, step_deg=0.25)
    paper = pt.depth_profile(PAPER_PEG, PAPER_TUBE, PAPER_TILT_DEG, PAPER_OFFSET_MM, step_deg=0.25,
                             model="paper")
    hole = float(pt.hole_direction_deg(PAPER_OFFSET_MM))
    fig = profile_figure(exact, paper, hole_direction_deg=hole,
                         title="Fig. 5 case: r = 9.42, R1 = 9.70, R2 = 12.65 mm, tilt 7.5°, "
                               "offset (-7.53, -7.2) mm")
    path = save(fig, out / "fig5_profile.png")
    mins = exact.minima()[:2]
    so = pt.safe_offset(PAPER_PEG, PAPER_TUBE, PAPER_TILT_DEG)
    print("pegtube demo - the paper's Fig. 5 case")
    print(f"  true hole direction         {hole:7.2f} deg  (offset {PAPER_OFFSET_MM} mm)")
    for rank, i in enumerate(mins):
        print(f"  profile minimum {rank + 1}           {exact.alpha_deg[i]:7.2f} deg  "
              f"depth {exact.depth_mm[i]:.4f} mm  {exact.contact[i]}")
    print(f"  safe offset eq. (20) / exact {so.paper_mm:.3f} / {so.exact_mm:.3f} mm "
          f"(this offset: {abs(complex(*PAPER_OFFSET_MM)):.2f} mm, beyond it)")
    print(f"  figure                      {path}")
    return path


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m pegtube.demo", description=__doc__)
    parser.add_argument("--out", type=Path, default=Path("demo-output"))
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    geometry_demo(args.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
