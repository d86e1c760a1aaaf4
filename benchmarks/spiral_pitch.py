"""How the blind spiral's pitch sets its success and time: the sensitivity its advocates would ask for.

The spiral (``SpiralStrategy``) covers the plane with an Archimedean path of pitch
``pitch_factor`` x the radial clearance; the peg drops in when its centre passes within the
clearance of the hole's axis, so a pitch above 2 x clearance leaves gaps. Its speed is
2 x clearance / 6 control cycles, capped by the safety layer's contact speed (3.46 mm/s here).
Same seeded starts for every pitch: the paper's Fig. 5 tube and imperfections, friction 0.3,
starts uniform in distance from 0 to 0.5 r (the spiral's own range: beyond it the depth search
wins by far, see the README).

Writes ``docs/cycle_time/spiral_pitch.csv`` and ``.png``.

Run: .venv/bin/python benchmarks/spiral_pitch.py [--trials 24] [--workers 2] [--summarize]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import _sweep
from pegtube._machine import machine_line

OUT = Path(__file__).resolve().parent.parent / "docs" / "cycle_time"
PITCH = (0.75, 1.0, 1.5, 2.0, 3.0)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--trials", type=int, default=24, help="seeded starts per pitch")
    ap.add_argument("--workers", type=int, default=2, help="worker processes")
    ap.add_argument("--summarize", action="store_true", help="only redraw the table and plot from the CSV")
    a = ap.parse_args()
    csv_path = OUT / "spiral_pitch.csv"
    if a.summarize:
        rows = _sweep.read(csv_path)
    else:
        print(machine_line())
        print(f"{a.trials} seeded starts x {len(PITCH)} pitches, {a.workers} workers")
        settings = [_sweep.Setting(p, strategy="spiral", options={"pitch_factor": p}) for p in PITCH]
        rows = _sweep.run(settings, a.trials, 0.5 * 9.42, csv_path, a.workers)
    summary = _sweep.summarize(rows, "pitch/c", "")
    trials = len(rows) // len(PITCH)
    _sweep.plot(summary, "pitch", f"blind spiral: pitch (x clearance) against time ({trials} starts, "
                "0 to 0.5 r)", OUT / "spiral_pitch.png")
    print(f"written {csv_path} and {OUT / 'spiral_pitch.png'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
