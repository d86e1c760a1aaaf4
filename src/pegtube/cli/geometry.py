"""``pegtube profile`` and ``pegtube safe-offset``: the contact geometry."""

from __future__ import annotations

import argparse
import json
import math
from typing import Any

from pegtube._io import atomic_write_text
from pegtube.cli._common import add_parts, finite, output_path, parts, say_written
from pegtube.errors import PegtubeError

MIN_STEP_DEG = 0.01


def register(sub: Any) -> None:
    p = sub.add_parser("profile", help="depth profile of one revolution (exact or the paper's model)")
    add_parts(p)
    p.add_argument("--offset", type=finite, nargs=2, required=True, metavar=("CX", "CY"),
                   help="cap-centre offset from the tube axis [mm]")
    p.add_argument("--step", type=finite, default=0.5, metavar="DEG",
                   help=f"angle step of the revolution, >= {MIN_STEP_DEG} deg")
    p.add_argument("--model", choices=("exact", "paper"), default="exact",
                   help="exact geometry or the paper's Algorithm III.1")
    out = p.add_mutually_exclusive_group()
    out.add_argument("--json", action="store_true", help="print the profile as JSON")
    out.add_argument("--csv", metavar="FILE", help="write alpha_deg,depth_mm,contact to FILE")
    p.add_argument("--plot", metavar="FILE.png", help="draw the profile (cartesian and polar)")
    p.add_argument("--overlay-paper", action="store_true",
                   help="overlay the paper's model on the plot (needs --plot)")
    p.set_defaults(func=cmd_profile)

    s = sub.add_parser("safe-offset", help="safe offset: the paper's eq. (20) and the exact value")
    add_parts(s)
    s.add_argument("--json", action="store_true", help="print the result as JSON")
    s.set_defaults(func=cmd_safe_offset)


def cmd_profile(args: argparse.Namespace) -> int:
    import numpy as np

    from pegtube.geometry import depth_profile, hole_direction_deg

    if args.step < MIN_STEP_DEG or args.step > 90.0:
        raise PegtubeError(f"--step {args.step:g}: allowed {MIN_STEP_DEG} to 90 deg")
    if args.overlay_paper and not args.plot:
        raise PegtubeError("--overlay-paper draws on the plot: give --plot FILE.png too")
    csv_path = output_path(args.csv, (".csv",), "--csv")
    plot_path = output_path(args.plot, (".png", ".pdf", ".svg"), "--plot")
    peg, tube = parts(args)
    p = depth_profile(peg, tube, args.tilt, args.offset, step_deg=args.step, model=args.model)
    centred = math.hypot(*args.offset) < 1e-12
    hole = None if centred else float(hole_direction_deg(args.offset))
    if csv_path:
        lines = ["alpha_deg,depth_mm,contact"]
        lines += [f"{a:.6f},{d:.9f},{c}" for a, d, c in zip(p.alpha_deg, p.depth_mm, p.contact, strict=True)]
        atomic_write_text(csv_path, "\n".join(lines) + "\n")
    if plot_path:
        from pegtube.report.plots import profile_figure, save

        other = None
        if args.overlay_paper or args.model == "paper":
            other = depth_profile(peg, tube, args.tilt, args.offset, step_deg=args.step, model="paper")
        exact = p if args.model == "exact" else depth_profile(peg, tube, args.tilt, args.offset,
                                                              step_deg=args.step)
        title = (f"r={peg.radius_mm:g} mm, {tube.describe()}, tilt {args.tilt:g}°, "
                 f"offset ({args.offset[0]:g}, {args.offset[1]:g}) mm")
        save(profile_figure(exact, other, title=title, hole_direction_deg=hole), plot_path)
    if args.json:
        print(json.dumps({"alpha_deg": p.alpha_deg.tolist(),
                          "depth_mm": [None if not np.isfinite(d) else float(d) for d in p.depth_mm],
                          "contact": p.contact.tolist()}))
    elif not csv_path:
        where = ("undefined (the peg is centred on the axis)" if hole is None else f"{hole:.2f} deg")
        print(f"model={p.model}  samples={p.alpha_deg.size}  true hole direction={where}")
        for rank, i in enumerate(p.minima()[:2]):
            print(f"  minimum {rank + 1}: alpha={p.alpha_deg[i]:.2f} deg  depth={p.depth_mm[i]:.4f} mm  "
                  f"({p.contact[i]})")
    say_written(args, csv_path, plot_path)
    return 0


def cmd_safe_offset(args: argparse.Namespace) -> int:
    from pegtube.geometry import safe_offset

    peg, tube = parts(args)
    s = safe_offset(peg, tube, args.tilt)
    if args.json:  # null where there is no such offset (JSON has no NaN)
        print(json.dumps({k: (v if math.isfinite(v) else None) for k, v in
                          (("paper_mm", s.paper_mm), ("exact_mm", s.exact_mm))} | {"plate": tube.is_plate}))
    elif tube.is_plate:
        print("safe offset, paper eq. (20): none (it needs an outer rim; a plate has one minimum)")
        print(f"capture range, exact model:  {s.exact_mm:.4f} mm (beyond it the profile is flat)")
    else:
        print("safe offset, paper eq. (20): none (the paper's model has no chamfer)" if tube.chamfer_mm > 0
              else f"safe offset, paper eq. (20): {s.paper_mm:.4f} mm")
        print(f"safe offset, exact model:    {s.exact_mm:.4f} mm")
    return 0
