"""``make demo``: the paper's Fig. 5 case, computed, then simulated as one insertion.

Writes into the output folder (default ``demo-output/``):

* ``fig5_profile.png``: exact vs paper depth profile of the Fig. 5 case;
* ``episode.png``: the simulated episode (profile vs exact, force, phases, path);
* ``episode.mp4``: a video of the episode (offscreen MuJoCo rendering);
* ``episode.json``: the full result record.

Run: python -m pegtube.demo --out demo-output [--no-video]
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
    print(f"  hole direction              {hole:7.2f} deg  (from the commanded offset {PAPER_OFFSET_MM} mm)")
    for rank, i in enumerate(mins):
        print(f"  profile minimum {rank + 1}           {exact.alpha_deg[i]:7.2f} deg  "
              f"depth {exact.depth_mm[i]:.4f} mm  {exact.contact[i]}")
    print(f"  safe offset eq. (20) / exact {so.paper_mm:.3f} / {so.exact_mm:.3f} mm "
          f"(this offset: {abs(complex(*PAPER_OFFSET_MM)):.2f} mm, beyond it)")
    print(f"  figure                      {path}")
    return path


def simulation_demo(out: Path, video: bool = True, seed: int = 0) -> bool:
    """One simulated search-and-insert of the Fig. 5 case with the paper's imperfections."""
    import sys
    import time

    from pegtube.report.episode import episode_summary, plot_episode
    from pegtube.sim import run_episode

    print("\nsimulating the paper's experiment in MuJoCo (imperfections on, friction 0.3) ...")
    t0 = time.perf_counter()

    tty = sys.stdout.isatty()

    def progress(t: float) -> None:
        msg = f"  robot time {t:5.1f} s, wall {time.perf_counter() - t0:5.1f} s"
        if tty:
            sys.stdout.write("\r" + msg)
            sys.stdout.flush()
        elif round(t) % 3 == 0:
            print(msg, flush=True)

    from contextlib import nullcontext

    from pegtube.logs import EpisodeLog, logging_available

    logged = logging_available()  # the demo's set-up has the MCAP libraries; a library install may not
    with EpisodeLog(out / "episode.mcap", PAPER_PEG.radius_mm) if logged else nullcontext() as log:
        res = run_episode(PAPER_PEG, PAPER_TUBE, PAPER_OFFSET_MM, tilt_deg=PAPER_TILT_DEG, seed=seed,
                          video=out / "episode.mp4" if video else None, progress=progress, recorder=log)
    wall = time.perf_counter() - t0
    if tty:
        sys.stdout.write("\r" + " " * 50 + "\r")
    res.save(out / "episode.json")
    plot_episode(res, PAPER_PEG, PAPER_TUBE, PAPER_TILT_DEG, str(out / "episode.png"))
    print(episode_summary(res))
    print(f"wall time          {wall:.1f} s (real-time factor {res.robot_time_s / wall:.1f}"
          f"{' incl. video rendering' if video else ''})")
    written = ["episode.png", "episode.json"] + (["episode.mp4"] if video and "video_skipped" not in res.extra
                                                 else []) + (["episode.mcap"] if logged else [])
    print(f"written            {', '.join(str(out / w) for w in written)}")
    if logged:
        print("                   (episode.mcap: every cycle in ROS 2 types, for Foxglove, PlotJuggler or "
              "ros2 bag; docs/logs.md)")
    return res.success


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m pegtube.demo", description=__doc__)
    parser.add_argument("--out", type=Path, default=Path("demo-output"))
    parser.add_argument("--no-video", action="store_true", help="skip rendering the video")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    geometry_demo(args.out)
    ok = simulation_demo(args.out, video=not args.no_video, seed=args.seed)
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
