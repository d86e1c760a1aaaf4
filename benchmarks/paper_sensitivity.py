"""The paper's Sec. IV-B sensitivity claims, recomputed with the exact model and with its own.

Fig. 6 setup: radial clearance 0.28 mm, peg centre on the tube's mean radius, tilt 7.5 deg.
The paper reports a depth difference of the two minima of 0.526 mm (r = 9.42) and 1.516 mm
(r = 24; its Fig. 6 caption says 28), and a direction error of 6 deg and 2 deg per 0.1 mm of depth
error. The wall of the larger tube is not given, so three walls are shown.

Run: .venv/bin/python benchmarks/paper_sensitivity.py   (quoted in docs/localization.md)
"""

import numpy as np

import pegtube as pt


def main() -> None:
    print(f"{'peg r':>6s} {'R2':>6s} {'model':6s} {'hole min':>9s} {'outer min':>10s} {'difference':>11s} "
          f"{'0.1 mm ->':>10s} {'miss at d=r':>12s}")
    for r, wall in [(9.42, 2.95), (24.0, 2.95), (24.0, 3.72), (28.0, 2.95)]:
        r1 = r + 0.28
        r2 = r1 + wall
        peg, tube = pt.Peg(r), pt.Tube(r1, r2)
        c = ((r1 + r2) / 2, 0.0)  # the hole lies at alpha = 180 deg
        for model in ("exact", "paper"):
            p = pt.depth_profile(peg, tube, 7.5, c, step_deg=0.01, model=model)
            a, d = p.alpha_deg, p.depth_mm
            i_h = int(np.argmin(np.where(np.abs(a - 180.0) < 30, d, np.inf)))
            i_o = int(np.argmin(np.where(np.abs(a - 180.0) > 90, d, np.inf)))
            z0 = d[i_h]
            step = next(k for k in range(1, a.size) if d[(i_h + k) % a.size] > z0 + 0.1)
            err = step * 0.01
            diff = abs(d[i_h] - d[i_o])
            print(f"{r:6.2f} {r2:6.2f} {model:6s} {d[i_h]:8.4f}  {d[i_o]:9.4f}  {diff:10.3f}  "
                  f"{err:8.2f}°  {r * np.sin(np.radians(err)):10.3f} mm")
    print("paper: difference 0.526 mm (r 9.42) and 1.516 mm (r 24); 6° and 2° per 0.1 mm; "
          "misses 0.984 and 0.977 mm")


if __name__ == "__main__":
    main()
