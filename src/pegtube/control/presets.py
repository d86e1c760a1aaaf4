"""Named sets of procedure settings: what ``[search] preset = NAME`` stands for."""

from __future__ import annotations

from typing import Any

#: Named sets of procedure settings (``[search] preset = "fast"``, ``pegtube simulate --preset``):
#:
#: * ``paper``: the defaults, the paper's procedure (a 6 s turn; 13.2 s median on the paper's tube);
#: * ``fast``: the thirteen cycle-time levers of docs/cycle_time.md, the proof and every safety
#:   check kept. Measured on 200 seeded starts from 0 to r with the paper's imperfections:
#:   200/200 inserted with proof, median 4.78 s, at most 35.0 N true (22.5 N median with the
#:   defaults, 30.4 N here: the 2 s turn presses the rim harder); under the 17 fault classes
#:   (docs/campaigns/faults_fast.toml) 0 false successes in 340.
PRESETS: dict[str, dict[str, Any]] = {
    "paper": {},
    "fast": {"rotation_time_s": 2.0, "rotation_stop": "confident", "fast_descent": True,
             "descent_speed_mm_s": 3.4, "wall_speed_mm_s": 3.0, "tare_time_s": 0.1, "settle_time_s": 0.1,
             "approach_turn_deg_s": 90.0, "insert_speed_mm_s": 12.0, "prove_while_inserting": True,
             "straighten_time_s": 0.3, "advance_speed_mm_s": 3.0},
}
