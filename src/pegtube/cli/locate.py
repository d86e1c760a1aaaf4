"""``pegtube locate``: hole direction and position from a measured profile CSV."""

from __future__ import annotations

import argparse
import json
from typing import Any

from pegtube.cli._common import add_parts, nonneg_int, output_path, parts, say_written


def register(sub: Any) -> None:
    lp = sub.add_parser("locate", help="hole direction and position from a measured profile CSV")
    lp.add_argument("profile", metavar="PROFILE.csv",
                    help="CSV with a header and columns alpha_deg,depth_mm (others ignored)")
    add_parts(lp)
    lp.add_argument("--method", choices=("auto", "argmin", "cusp", "fit", "particle"), default="auto",
                    help="localization method")
    lp.add_argument("--seed", type=nonneg_int, default=0, help="seed for the particle filter")
    lp.add_argument("--tube-tilt", action="store_true",
                    help="also fit the tilt of the tube's axis (fit and auto)")
    lp.add_argument("--json", action="store_true", help="print the estimate as JSON")
    lp.add_argument("--plot", metavar="FILE.png", help="measured profile, fitted model, choice")
    lp.set_defaults(func=cmd_locate)


def cmd_locate(args: argparse.Namespace) -> int:
    from pegtube.estimation import locate
    from pegtube.estimation.profile_csv import read_profile_csv
    from pegtube.geometry import depth_profile

    plot_path = output_path(args.plot, (".png", ".pdf", ".svg"), "--plot")
    peg, tube = parts(args)
    alpha, depth = read_profile_csv(args.profile)
    est = locate(alpha, depth, peg, tube, args.tilt, args.method, rng=args.seed, fit_tube_tilt=args.tube_tilt)
    if plot_path:
        from pegtube.report.plots import locate_figure, save

        model = None
        if est and est.offset_mm is not None:
            model = depth_profile(peg, tube, args.tilt, est.offset_mm, step_deg=0.5)
            model = type(model)(model.alpha_deg, model.depth_mm + (est.depth_bias_mm or 0.0),
                                model.contact_code, model.model)
        save(locate_figure(alpha, depth, est, model, title=f"{args.profile}: {est.method}"), plot_path)
    if args.json:
        print(json.dumps(est.to_dict()))
    elif est:
        print(f"hole direction {est.hole_direction_deg:.2f} deg  (method {est.method}, "
              f"confidence {est.confidence:.3f})")
        if est.offset_mm is not None:
            sig = est.offset_sigma_mm if est.offset_sigma_mm is not None else float("nan")
            print(f"peg offset     ({est.offset_mm[0]:.3f}, {est.offset_mm[1]:.3f}) mm "
                  f"+- {sig:.3f} mm; move by ({-est.offset_mm[0]:.3f}, {-est.offset_mm[1]:.3f}) mm")
        if est.rejected_direction_deg is not None:
            print(f"rejected       {est.rejected_direction_deg:.2f} deg")
        if est.reason:
            print(f"notes          {est.reason}")
    else:
        print(f"no estimate: {est.reason}")
    say_written(args, plot_path)
    return 0 if est else 1
