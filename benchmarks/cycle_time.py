"""The cycle-time trade-off: success, direction error and true peak force against robot time.

The lever measured is the tilted rotation's duration (6 s in the paper; the phase that costs most),
on the same seeded starts for every setting: the paper's Fig. 5 tube (r 9.42, R1 9.70, R2 12.65 mm),
tilt 7.5 deg, the paper's imperfections, friction 0.3, starts uniform in distance from 0 to r in a
random direction. Everything else is the controller's default (force loop, proof, safety layer).
2 s is the fastest the safety layer allows (``max_turn_deg_s`` = 180 deg/s).

Prints a table and the CPU; writes ``docs/cycle_time/cycle_time.csv`` (one row per episode, saved
as it finishes) and ``docs/cycle_time/cycle_time.png``; see docs/cycle_time.md.

Run: .venv/bin/python benchmarks/cycle_time.py [--trials 40] [--workers 2] [--summarize]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import _sweep
from pegtube._machine import machine_line

OUT = Path(__file__).resolve().parent.parent / "docs" / "cycle_time"
ROTATION_S = (6.0, 4.0, 3.0, 2.5, 2.0)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--trials", type=int, default=40, help="seeded starts per setting")
    ap.add_argument("--workers", type=int, default=2, help="worker processes")
    ap.add_argument("--summarize", action="store_true", help="only redraw the table and plot from the CSV")
    a = ap.parse_args()
    csv_path = OUT / "cycle_time.csv"
    if a.summarize:
        rows = _sweep.read(csv_path)
    else:
        print(machine_line())
        print(f"{a.trials} seeded starts x {len(ROTATION_S)} rotation times, {a.workers} workers")
        settings = [_sweep.Setting(t, {"rotation_time_s": t}) for t in ROTATION_S]
        rows = _sweep.run(settings, a.trials, 9.42, csv_path, a.workers)
    summary = _sweep.summarize(rows, "rotation", "s")
    trials = len(rows) // len(ROTATION_S)
    _sweep.plot(summary, "rotation [s]", f"cycle time against the rotation's duration ({trials} starts, "
                "0 to r, the paper's tube)", OUT / "cycle_time.png")
    print(f"written {csv_path} and {OUT / 'cycle_time.png'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
