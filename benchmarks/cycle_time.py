"""The cycle-time trade-off: success, direction error and true peak force against robot time.

The lever measured is the tilted rotation's duration (6 s in the paper; the phase that costs most),
on the same seeded starts for every setting: the paper's Fig. 5 tube (r 9.42, R1 9.70, R2 12.65 mm),
tilt 7.5 deg, the paper's imperfections, friction 0.3, starts uniform in distance from 0 to r in a
random direction. Everything else is the controller's default (force loop, proof, safety layer).
2 s is the fastest the safety layer allows (``max_turn_deg_s`` = 180 deg/s).

Prints a table and the CPU; each setting is a campaign in ``docs/cycle_time/cycle_time/`` (one row
per episode, saved as it finishes, replayable with ``pegtube replay``), the plot
``docs/cycle_time/cycle_time.png``; see docs/cycle_time.md.

Run: .venv/bin/python benchmarks/cycle_time.py [--trials 40] [--workers 2] [--summarize]
"""

from __future__ import annotations

import sys

import _sweep

ROTATION_S = (6.0, 4.0, 3.0, 2.5, 2.0)

SETTINGS = [_sweep.Setting(t, {"rotation_time_s": t}) for t in ROTATION_S]
TITLE = "cycle time against the rotation's duration ({trials} starts, 0 to r, the paper's tube)"

if __name__ == "__main__":
    sys.exit(_sweep.main(__doc__ or "", "cycle_time", SETTINGS, 40, 9.42, "rotation", "s", TITLE))
