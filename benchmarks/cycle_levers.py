"""The cycle-time levers, applied one after another, on the same seeded starts.

Lever 0 is the controller's default (the paper's 6 s rotation). Each further setting keeps the
previous ones and adds one:

1. the rotation in 3 s (measured alone in cycle_time.py);
2. the straightening in 0.3 s instead of 0.6 s;
3. the guarded descent at 3.4 mm/s, just under the force budget's contact speed of 3.46 mm/s;
4. the proof's wall probes at 3 mm/s instead of 1.5 mm/s (2 N + 3 mm/s x 200 N/mm x 46 ms
   = 30 N worst case, inside the 50 N budget);
5. the F/T tares 0.1 s long instead of 0.2 s.

Every other part is the default, including the proof of insertion and every check of the safety
layer. The paper's Fig. 5 tube, tilt 7.5 deg, the paper's imperfections, friction 0.3, starts
uniform in distance from 0 to r. Prints the table and the CPU; writes
``docs/cycle_time/cycle_levers.csv`` (rows saved as they finish) and ``cycle_levers.png``.

Run: .venv/bin/python benchmarks/cycle_levers.py [--trials 40] [--workers 2] [--summarize]
"""

from __future__ import annotations

import sys

import _sweep

LEVERS: list[dict[str, float]] = [
    {},
    {"rotation_time_s": 3.0},
    {"straighten_time_s": 0.3},
    {"descent_speed_mm_s": 3.4},
    {"wall_speed_mm_s": 3.0},
    {"tare_time_s": 0.1},
]


def settings() -> list[_sweep.Setting]:
    out, acc = [], {}
    for k, lever in enumerate(LEVERS):
        acc = {**acc, **lever}
        out.append(_sweep.Setting(float(k), dict(acc)))
    return out


TITLE = "cycle-time levers applied one after another ({trials} starts, 0 to r, the paper's tube)"

if __name__ == "__main__":
    sys.exit(_sweep.main(__doc__ or "", "cycle_levers", settings(), 40, 9.42, "levers", "", TITLE))
