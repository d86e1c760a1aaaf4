"""The insertion speed against the force at a bore that is shallower than the insertion depth.

The insertion is a force loop along the tube's axis whose damping is insert_force_n /
insert_speed_mm_s: it slides in at the insertion speed and settles at insert_force_n against a
resistance. Its stability bound (k dt / B < 2 at 200 N/mm and 12 ms) caps the speed at 13.3 mm/s
for 16 N. What a faster push costs shows where it meets something head-on: here a bore 8 mm
deep for the 12 mm insertion, so the peg bottoms out on the table (the controller stops it: a
jam, no progress while pushing). Each speed runs on the same seeded starts (0 to r, the paper's
Fig. 5 tube, imperfections, friction 0.3, the 3 s partial turn) in the 40 mm bore (the
insertion's time) and in the 8 mm one (the largest true force at the sensor after every physics
step).

Run: .venv/bin/python benchmarks/insert_speed.py [--trials 12] [--workers 2]
"""

from __future__ import annotations

import argparse
import math
from concurrent.futures import ProcessPoolExecutor

import numpy as np

import _sweep

SPEEDS_MM_S = (8.0, 10.0, 12.0, 13.0)
BASE = {"rotation_time_s": 3.0, "rotation_stop": "confident"}


def episode(job: tuple[float, float, int, float, float]) -> dict[str, float]:
    speed, height, seed, cx, cy = job
    import pegtube as pt
    from pegtube.control import InsertionConfig
    from pegtube.sim import run_episode

    res = run_episode(pt.Peg(9.42), pt.Tube(9.70, 12.65, height_mm=height), (cx, cy), tilt_deg=7.5,
                      seed=seed, insertion=InsertionConfig(**BASE, insert_speed_mm_s=speed))
    return {"speed": speed, "height": height, "success": float(res.success),
            "fault": res.fault or "", "insert_s": res.phase_times_s().get("insert", math.nan),
            "peak_true_force_n": res.extra["peak_true_force_n"]}


def main() -> int:
    from pegtube._machine import machine_line

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--trials", type=int, default=12, help="seeded starts per speed and bore")
    ap.add_argument("--workers", type=int, default=2, help="worker processes")
    a = ap.parse_args()
    print(machine_line())
    jobs = [(v, h, i, cx, cy) for v in SPEEDS_MM_S for h in (40.0, 8.0)
            for i, cx, cy in _sweep.starts(a.trials, 9.42)]
    with ProcessPoolExecutor(a.workers) as pool:
        rows = list(pool.map(episode, jobs, chunksize=2))
    print(f"{a.trials} seeded starts per speed and bore")
    print("insert speed   40 mm bore: inserted  insertion median   8 mm bore: stopped as a jam  "
          "true force median / max")
    for v in SPEEDS_MM_S:
        deep = [r for r in rows if r["speed"] == v and r["height"] == 40.0]
        flat = [r for r in rows if r["speed"] == v and r["height"] == 8.0]
        ins = np.median([r["insert_s"] for r in deep if r["success"]])
        jams = sum(r["fault"] == "jam" for r in flat)
        f = np.array([r["peak_true_force_n"] for r in flat])
        print(f"{v:8.0f} mm/s   {int(sum(r['success'] for r in deep)):8d}/{len(deep):<3d} {ins:10.2f} s"
              f"          {jams:12d}/{len(flat):<3d}            {np.median(f):5.1f} / {f.max():5.1f} N")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
