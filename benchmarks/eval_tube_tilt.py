"""A tube whose axis is not square to the robot's z: fit with and without the tube-tilt unknowns.

Six MuJoCo episodes per tube tilt (paper geometry and imperfections, random offsets 3-10 mm).
Run: .venv/bin/python benchmarks/eval_tube_tilt.py   (quoted in docs/localization.md)
"""

from __future__ import annotations

import time
from dataclasses import replace

import numpy as np

import pegtube as pt
from pegtube.control import make_strategy
from pegtube.sim import CellConfig, Imperfections, run_episode

PEG, TUBE = pt.Peg(9.42), pt.Tube(9.70, 12.65)


def main() -> None:
    print(f"{'tube tilt':>9s} {'fit':14s} {'inserted':>8s} {'offset err p50':>14s} {'max':>6s} "
          f"{'fitted tilt':>24s} {'fit ms':>7s}")
    for tilt in (0.0, 0.5, 1.0):
        for fit_tilt in (False, True):
            errs, ok, fitted, ms = [], 0, [], []
            for seed in range(6):
                rng = np.random.default_rng(seed)
                d, ph = rng.uniform(3, 10), rng.uniform(0, 2 * np.pi)
                cell = CellConfig(imperfections=replace(Imperfections(), tube_tilt_deg=tilt))
                r = run_episode(PEG, TUBE, (d * np.cos(ph), d * np.sin(ph)), seed=seed, cell=cell,
                                strategy=make_strategy("depth", fit_tube_tilt=fit_tilt))
                ok += r.success
                if r.searches == 1 and r.estimated_offset_mm is not None:
                    errs.append(float(np.hypot(*(np.array(r.estimated_offset_mm) - r.true_offset_mm))))
                fitted.append((r.estimate or {}).get("details", {}).get("tube_tilt_deg", np.nan))
                t0 = time.perf_counter()
                pt.locate(r.profile["alpha_deg"], r.profile["depth_mm"], PEG, TUBE, 7.5, "fit",
                          fit_tube_tilt=fit_tilt)
                ms.append(1e3 * (time.perf_counter() - t0))
            e = np.array(errs) if errs else np.array([np.nan])
            print(f"{tilt:8.1f}° {'with tilt' if fit_tilt else 'plain (3 par.)':14s} {ok:5d}/6 "
                  f"{np.median(e):12.3f}mm {e.max():6.3f} {np.array2string(np.round(fitted, 2)):>24s} "
                  f"{np.median(ms):7.1f}")


if __name__ == "__main__":
    main()
