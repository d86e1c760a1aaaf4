"""Where and by how much the paper's Algorithm III.1 and eq. (20) depart from the exact model.

Run: .venv/bin/python benchmarks/paper_vs_exact.py   (numbers quoted in docs/geometry.md)
"""

import numpy as np

import pegtube as pt


def main() -> None:
    peg, tube = pt.Peg(9.42), pt.Tube(9.70, 12.65)
    off = (-7.53, -7.2)
    e = pt.depth_profile(peg, tube, 7.5, off, step_deg=0.1)
    p = pt.depth_profile(peg, tube, 7.5, off, step_deg=0.1, model="paper")
    d = p.depth_mm - e.depth_mm
    i = int(np.nanargmax(np.abs(d)))
    print(f"Fig. 5 case: max |paper - exact| {abs(d[i]):.4f} mm at {e.alpha_deg[i]:.1f} deg "
          f"({e.contact[i]}), rms {np.sqrt(np.nanmean(d**2)):.4f} mm")
    for st in np.unique(e.contact):
        m = e.contact == st
        print(f"   exact state {st:16s} max |diff| {np.nanmax(np.abs(d[m])):.4f} mm over {m.sum()} angles")
    me, mp = e.minima()[:2], p.minima()[:2]
    print(f"   minima exact  {e.alpha_deg[me]} deg, {np.round(e.depth_mm[me], 4)} mm")
    print(f"   minima paper  {p.alpha_deg[mp]} deg, {np.round(p.depth_mm[mp], 4)} mm")

    rng = np.random.default_rng(1)
    print("paper geometry, 400 random offsets |c| < 13.5 mm, 1 deg steps, |paper - exact|:")
    for tilt in (2.0, 7.5, 15.0, 30.0):
        offs = rng.uniform(-1, 1, (400, 2)) * 14
        offs = offs[np.hypot(*offs.T) < 13.5]
        e = pt.depth_profile(peg, tube, tilt, offs, step_deg=1.0)
        p = pt.depth_profile(peg, tube, tilt, offs, step_deg=1.0, model="paper")
        shallow = e.depth_mm > -5  # table and deep side contacts are outside the paper's model
        dd = np.abs(p.depth_mm - e.depth_mm)[shallow]
        print(f"  tilt {tilt:4.1f}: median {np.nanmedian(dd) * 1e3:7.2f} um, "
              f"p95 {np.nanpercentile(dd, 95) * 1e3:7.1f} um, max {np.nanmax(dd) * 1e3:7.1f} um, "
              f"paper undefined {np.isnan(p.depth_mm).mean() * 100:.1f} %")

    for r, r1, r2, tilt in [(9.42, 9.70, 12.65, 7.5), (9.42, 9.70, 12.65, 2.0), (9.42, 9.70, 12.65, 15.0),
                            (24.0, 24.28, 30.0, 7.5), (9.0, 9.10, 10.0, 7.5), (5.0, 5.5, 20.0, 10.0)]:
        s = pt.safe_offset(pt.Peg(r), pt.Tube(r1, r2), tilt)
        print(f"safe offset r={r} R1={r1} R2={r2} tilt={tilt}: eq. (20) {s.paper_mm:.4f} mm, "
              f"exact {s.exact_mm:.4f} mm")


if __name__ == "__main__":
    main()
