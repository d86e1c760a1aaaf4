"""The cycle-time levers, applied one after another, on the same seeded starts.

Lever 0 is the controller's default (the paper's 6 s rotation). Each further setting keeps the
previous ones and adds one:

1. the rotation in 3 s (measured alone in cycle_time.py);
2. the partial rotation: it stops once two fits of the arc agree (``rotation_stop``);
3. the guarded descent at 3.4 mm/s in free space (``fast_descent``; without it the force loop
   descends at F_desired / B = 1.67 mm/s whatever ``descent_speed_mm_s`` says), just under the
   force budget's contact speed of 3.46 mm/s;
4. the proof's wall probes at 3 mm/s instead of 1.5 mm/s (2 N + 3 mm/s x 200 N/mm x 46 ms
   = 30 N worst case, inside the 50 N budget);
5. the F/T tares 0.1 s long instead of 0.2 s;
6. the force loop's settling 0.15 s before the rotation and after the straightening (0.3, 0.25);
7. the tilt above the surface at 90 deg/s instead of 20 deg/s (free air, 2 mm up);
8. the insertion at 12 mm/s instead of 8 mm/s (the force loop's stability bound is 13.3 mm/s
   at 16 N; into a bore shallower than the insertion depth the push bottoms out at 37.7 N
   true, 32.3 N at 8 mm/s: measured, docs/cycle_time.md);
9. the proof's wall probes during the insertion, from 3 mm into the bore on
   (``prove_while_inserting``): across the axis while the push goes on along it;
10. the rotation in 2 s, the fastest the turn-rate limit allows: its price is force;
11. the straightening in 0.3 s instead of 0.6 s (a first run, with it fourth, jammed a start
   0.55 mm from the axis at 37-42 N true from then on: measured late, on its own);
12. the advance's creep at 3 mm/s instead of 2 mm/s (dropping in, the peg meets the far wall at
   it: 3 x 200 x 0.046 = 28 N with a healthy sensor, 42 N with one frozen at that moment, inside
   the 50 N budget, whose contact speed is 3.46 mm/s);
13. settling 0.1 s instead of 0.15 s.

The advance blended with the straightening was a lever too, and is not one any more: on 200
starts one confident but wrong arc fit slid the tilted peg into the bore's edge (49 N true, a
force-limit abort); see docs/cycle_time.md.

Every other part is the default, including the proof of insertion and every check of the safety
layer. The paper's Fig. 5 tube, tilt 7.5 deg, the paper's imperfections, friction 0.3, starts
uniform in distance from 0 to r. Prints the table and the CPU; each lever's setting is a campaign,
stored in ``docs/cycle_time/cycle_levers/levers_K.csv`` (rows saved as they finish, resumed if
interrupted, each replayable with ``pegtube replay``); the plot is ``cycle_levers.png``.
``--final N`` runs only lever 9 (all that keeps the 3 s turn rate and the 0.6 s straightening)
on N starts (``cycle_fast/levers_9.csv``); ``--final N --lever K`` lever K
(``cycle_lever_K/levers_K.csv``).

Run: .venv/bin/python benchmarks/cycle_levers.py [--trials 40] [--workers 2] [--summarize]
"""

from __future__ import annotations

import sys

import _sweep

LEVERS: list[dict[str, object]] = [
    {},
    {"rotation_time_s": 3.0},
    {"rotation_stop": "confident"},
    {"fast_descent": True, "descent_speed_mm_s": 3.4},
    {"wall_speed_mm_s": 3.0},
    {"tare_time_s": 0.1},
    {"settle_time_s": 0.15},
    {"approach_turn_deg_s": 90.0},
    {"insert_speed_mm_s": 12.0},
    {"prove_while_inserting": True},
    {"rotation_time_s": 2.0},
    {"straighten_time_s": 0.3},
    {"advance_speed_mm_s": 3.0},
    {"settle_time_s": 0.1},
]


def settings() -> list[_sweep.Setting]:
    out: list[_sweep.Setting] = []
    acc: dict[str, object] = {}
    for k, lever in enumerate(LEVERS):
        acc = {**acc, **lever}
        out.append(_sweep.Setting(float(k), dict(acc)))
    return out


TITLE = "cycle-time levers applied one after another ({trials} starts, 0 to r, the paper's tube)"

FINAL = 9  # every lever that keeps the 3 s turn rate and the straightening

if __name__ == "__main__":
    if "--final" in sys.argv:  # one lever's setting alone, on more starts: its success rate to +- 1 %
        i = sys.argv.index("--final")
        n = int(sys.argv[i + 1])
        del sys.argv[i:i + 2]
        lever, name = FINAL, "cycle_fast"
        if "--lever" in sys.argv:
            i = sys.argv.index("--lever")
            arg = sys.argv[i + 1] if i + 1 < len(sys.argv) else ""
            if not (arg.isdigit() and int(arg) < len(LEVERS)):
                print(f"cycle_levers.py: error: --lever {arg!r}: allowed 0-{len(LEVERS) - 1}",
                      file=sys.stderr)
                sys.exit(2)
            lever = int(arg)
            del sys.argv[i:i + 2]
            name = "cycle_fast" if lever == FINAL else f"cycle_lever_{lever}"
        sys.argv += ["--trials", str(n)] if "--trials" not in sys.argv else []
        sys.exit(_sweep.main(__doc__ or "", name, [settings()[lever]], n, 9.42, "levers", "",
                             f"the levers 1-{lever} together ({{trials}} starts, 0 to r, the paper's tube)"))
    sys.exit(_sweep.main(__doc__ or "", "cycle_levers", settings(), 40, 9.42, "levers", "", TITLE))
