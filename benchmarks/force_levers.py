"""The fast preset's force: what its turn and its force loop cost in newtons and in seconds.

The fast preset (``preset = "fast"``, docs/cycle_time.md) inserts 200/200 in a median 4.78 s, but
119 of the 200 episodes pressed above 30 N true, most of them in the 2 s turn where the rim crosses
the bore's edge. Each setting below is the fast preset with one or two of its settings changed, on
the same 40 seeded starts (the paper's Fig. 5 tube, starts 0 to r, the paper's imperfections,
friction 0.3):

1. the fast preset as it is (a 2 s turn, admittance damping B = 3.0 N s/mm);
2. the turn in 2.25 s;
3. the turn in 2.5 s;
4. B = 2.5 (a quicker force loop: less margin for a force reading that lags, docs/robots.md);
5. the turn in 2.25 s and B = 2.5;
6. the turn in 2.5 s and B = 2.5;
7. F_desired 3.5 N instead of 5 N in the turn (a lighter press).

Prints the table and the CPU; each setting is a campaign in ``docs/cycle_time/force_levers/``
(rows saved as they finish, resumed if interrupted, each replayable with ``pegtube replay``), the
plot ``docs/cycle_time/force_levers.png``. Nothing here changes the preset: it measures what a
change would cost.

Run: .venv/bin/python benchmarks/force_levers.py [--trials 40] [--workers 2] [--summarize]
"""

from __future__ import annotations

import sys

import _sweep

FAST = {"preset": "fast"}
LEVERS: list[dict[str, object]] = [
    {},
    {"rotation_time_s": 2.25},
    {"rotation_time_s": 2.5},
    {"admittance_damping_n_s_per_mm": 2.5},
    {"rotation_time_s": 2.25, "admittance_damping_n_s_per_mm": 2.5},
    {"rotation_time_s": 2.5, "admittance_damping_n_s_per_mm": 2.5},
    {"contact_force_n": 3.5},
]
SETTINGS = [_sweep.Setting(float(k + 1), {**FAST, **lever}) for k, lever in enumerate(LEVERS)]
TITLE = "the fast preset's force levers ({trials} starts, 0 to r, the paper's tube)"

if __name__ == "__main__":
    sys.exit(_sweep.main(__doc__ or "", "force_levers", SETTINGS, 40, 9.42, "setting", "", TITLE))
