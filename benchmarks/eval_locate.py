"""Monte-Carlo evaluation of the localization methods on synthetic robot profiles.

Each trial: a peg/tube geometry, a random commanded offset (distance uniform in a band, random
direction), a profile with the robot's imperfections (ProfileNoise defaults: depth noise
sigma 0.02 mm, bias +-0.1 mm, repeatability 0.1 mm, 1 % spikes, 2 % missing samples, 350-370 deg
coverage, uneven spacing, 1 um quantisation), then every method on the same profile.

Success ("leads to insertion"): the paper's advance moves the vertical peg in a straight line
along the estimated hole direction until the force drops. That happens when the peg centre comes
within the radial clearance R1 - r of the hole axis. The line passes the axis at d |sin(err)|, so
a trial succeeds when |err| < 90 deg and d |sin(err)| < R1 - r. For methods that also give the
offset, the position error |c_est - c_true| is reported as well.

Run: .venv/bin/python benchmarks/eval_locate.py [--trials N] [--sigma MM] [--methods ...]
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

import pegtube as pt
from pegtube.estimation import ProfileNoise, angle_diff_deg

GEOMETRIES = {
    "paper r9.42 c0.28": (9.42, 9.70, 12.65),
    "18mm c0.10": (9.0, 9.10, 12.0),
    "r24 c0.28": (24.0, 24.28, 27.23),
}
BANDS = [(0.0, 0.5), (0.5, 0.8), (0.8, 1.0), (1.0, 1.3)]  # offset / r


def run(trials: int, sigma: float, methods: list[str], tilt: float, seed: int) -> None:
    noise = ProfileNoise(depth_sigma_mm=sigma)
    for gname, (r, r1, r2) in GEOMETRIES.items():
        peg, tube = pt.Peg(r), pt.Tube(r1, r2)
        clear = r1 - r
        print(f"\n{gname}: r={r} R1={r1} R2={r2} mm, tilt {tilt} deg, depth sigma {sigma} mm, "
              f"{trials} trials per band")
        print(f"{'band (d/r)':12s} {'method':10s} {'success':>8s} {'dir err p50':>12s} "
              f"{'p95':>7s} {'pos err p50':>12s} {'p95':>7s} {'failed':>7s} {'ms/call':>8s}")
        for b, (lo, hi) in enumerate(BANDS):
            rng = np.random.default_rng([seed, b, int(r * 100)])
            stats: dict[str, dict[str, list[float]]] = {m: {"ok": [], "dir": [], "pos": [], "t": [],
                                                           "fail": []} for m in methods}
            for _ in range(trials):
                d = rng.uniform(lo, hi) * r
                ph = rng.uniform(0, 2 * math.pi)
                s = pt.synthetic_profile(peg, tube, tilt, (d * math.cos(ph), d * math.sin(ph)), rng,
                                         noise)
                true_c = s.true_offset_mm
                dtrue = float(np.hypot(*true_c))
                hole = float(pt.hole_direction_deg(true_c))
                for m in methods:
                    t0 = time.perf_counter()
                    e = pt.locate(s.alpha_deg, s.depth_mm, peg, tube, tilt, m, rng=rng)
                    stats[m]["t"].append(time.perf_counter() - t0)
                    if not e:
                        stats[m]["fail"].append(1.0)
                        stats[m]["ok"].append(0.0)
                        continue
                    err = abs(angle_diff_deg(e.hole_direction_deg, hole))
                    ok = dtrue < clear or (err < 90 and dtrue * math.sin(math.radians(err)) < clear)
                    stats[m]["ok"].append(float(ok))
                    stats[m]["dir"].append(err)
                    if e.offset_mm is not None:
                        stats[m]["pos"].append(float(np.hypot(*(np.array(e.offset_mm) - true_c))))
            for m in methods:
                st = stats[m]
                dir_ = np.array(st["dir"]) if st["dir"] else np.array([np.nan])
                pos = np.array(st["pos"]) if st["pos"] else np.array([np.nan])
                print(f"{lo:.1f}-{hi:.1f}{'':6s} {m:10s} {100 * np.mean(st['ok']):7.1f}% "
                      f"{np.median(dir_):11.2f}° {np.percentile(dir_, 95):6.2f}° "
                      f"{np.median(pos):10.3f}mm {np.percentile(pos, 95):6.3f} "
                      f"{int(np.sum(st['fail'])):7d} {1e3 * np.median(st['t']):8.1f}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--trials", type=int, default=100)
    ap.add_argument("--sigma", type=float, default=0.02)
    ap.add_argument("--tilt", type=float, default=7.5)
    ap.add_argument("--seed", type=int, default=2026)
    ap.add_argument("--methods", nargs="+", default=["argmin", "cusp", "fit", "particle", "auto"])
    a = ap.parse_args()
    run(a.trials, a.sigma, a.methods, a.tilt, a.seed)


if __name__ == "__main__":
    main()
