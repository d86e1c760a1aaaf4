"""The physical floor of the fast preset's sequence, beside what its episodes took.

For each of the first N insertions at one search of the fast preset's 200-start campaign
(``docs/cycle_time/cycle_lever_13/levers_13.csv``, the paper's tube, starts 0 to r, the paper's
imperfections), the episode is replayed and each phase's motion is timed again at the bound that
limits it, with every hold (tares, settles, the locate) left out:

* free moves (the approach, the straightening's tilt): the path at ``move_speed_mm_s`` and the
  tilt at ``SafetyConfig.max_turn_deg_s``, whichever takes longer;
* where the peg may touch (the descent, the advance's creep across the face, the wall probes): the
  path at the force budget's contact speed (``ForceBudget.contact_speed_mm_s``); the advance's
  fast cycles (its move toward a trusted estimate) at ``move_speed_mm_s``, and the drop into the
  bore left out (it is not a commanded motion);
* the insertion: its depth at the axial force loop's stability bound (13.3 mm/s at 16 N,
  docs/cycle_time.md);
* the turn: the shortest arc, from where the turn began, whose fit (``locate_arc``, the fit of a
  partial turn) puts the cap within the radial clearance of where it truly was, at the turn-rate
  limit (``max_turn_deg_s``). The arc is searched in 10 degree steps from 60 degrees; where no arc
  of the recorded turn is right (a turn stopped early on a fit that was right only later), the
  recorded arc is used.

The floor is what this sequence of motions could take at its bounds; the difference to the
measured time is the holds and the moves below their bounds. Prints per-phase medians, the
totals, and the CPU.

Run: .venv/bin/python benchmarks/cycle_floor.py [--trials 40]
"""

from __future__ import annotations

import argparse
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np

from pegtube._machine import machine_line

ROOT = Path(__file__).resolve().parents[1]
CAMPAIGN = ROOT / "docs" / "cycle_time" / "cycle_lever_13" / "levers_13.csv"
#: the insertion's force loop is stable up to this speed at 16 N (docs/cycle_time.md) [mm/s]
INSERT_BOUND_MM_S = 13.3
#: the partial-turn fits: first arc and step [deg]
ARC_START_DEG, ARC_STEP_DEG = 60.0, 10.0
HOLDS = ("tare", "settle", "locate")
CONTACT = ("descend", "advance", "verify", "touch", "touch-off", "spiral", "known-hole")


def segments(res: Any) -> list[tuple[str, float, np.ndarray]]:
    """Each phase record's name, duration [s] and cycles (indices into the trace: the cycles
    after its start, which is the previous phase's last cycle, up to its end)."""
    t = np.asarray(res.trace["time_s"])
    out = []
    for p in res.phases:
        idx = np.flatnonzero((t > p.start_s + 1e-9) & (t <= p.end_s + 1e-9))
        out.append((p.name, p.end_s - p.start_s, idx))
    return out


XYZ = ("x_mm", "y_mm", "z_mm")


def _span(idx: np.ndarray) -> slice:
    """These cycles and the one before (where the first of them moved from)."""
    return slice(max(int(idx[0]) - 1, 0), int(idx[-1]) + 1)


def _steps_mm(res: Any, idx: np.ndarray, axes: tuple[str, ...]) -> np.ndarray:
    """Each cycle's step along ``axes`` [mm]."""
    pts = np.stack([np.asarray(res.trace[k])[_span(idx)] for k in axes], axis=1)
    return np.linalg.norm(np.diff(pts, axis=0), axis=1)


def path_mm(res: Any, idx: np.ndarray, axes: tuple[str, ...] = XYZ) -> tuple[float, float]:
    """Path length along ``axes`` [mm] and total tilt change [deg] over these cycles (from the
    cycle before)."""
    if idx.size == 0:
        return 0.0, 0.0
    tilt = np.asarray(res.trace["tilt_deg"])[_span(idx)]
    return float(np.sum(_steps_mm(res, idx, axes))), float(np.sum(np.abs(np.diff(tilt))))


def shortest_right_arc_deg(res: Any, peg: Any, tube: Any, tilt_deg: float) -> tuple[float, bool]:
    """The shortest arc of the recorded turn whose fit is within the clearance of the truth;
    (arc, True), or (the recorded arc, False) when none is."""
    from pegtube.estimation import locate_arc

    a = np.asarray(res.profile.get("alpha_deg", []), dtype=float)
    z = np.asarray(res.profile.get("depth_mm", []), dtype=float)
    turned = np.cumsum(np.r_[0.0, (np.diff(a) + 180.0) % 360.0 - 180.0]) if a.size else np.zeros(1)
    if a.size < 10 or res.true_offset_mm is None:  # the peg sank into the bore early in the turn
        return float(turned[-1]), False
    truth = np.asarray(res.true_offset_mm, dtype=float)
    clearance = tube.inner_radius_mm - peg.radius_mm
    arc = ARC_START_DEG
    while arc <= turned[-1] + 1e-9:
        n = int(np.searchsorted(turned, arc, side="right"))
        est = locate_arc(a[:n], z[:n], peg, tube, tilt_deg, max_offset_mm=2.0 * peg.radius_mm)
        if est and est.offset_mm is not None and np.hypot(*(np.asarray(est.offset_mm) - truth)) < clearance:
            return arc, True
        arc += ARC_STEP_DEG
    return float(turned[-1]), False


def advance_floor_s(res: Any, idx: np.ndarray, cfg: Any, budget: Any) -> float:
    """The advance across the face: its fast cycles (the move toward a trusted estimate) at
    ``move_speed_mm_s``, its creep at the force budget's contact speed (the drop into the bore is
    not a commanded motion and is left out)."""
    if idx.size == 0:
        return 0.0
    steps = _steps_mm(res, idx, ("x_mm", "y_mm"))
    t = np.asarray(res.trace["time_s"])[_span(idx)]
    dt = float(np.median(np.diff(t))) if t.size > 1 else 0.012
    fast = steps > 1.5 * cfg.advance_speed_mm_s * dt
    return float(steps[fast].sum() / cfg.move_speed_mm_s + steps[~fast].sum() / budget.contact_speed_mm_s)


def floor_of(res: Any, cfg: Any, budget: Any, peg: Any,
             tube: Any) -> tuple[dict[str, float], dict[str, float], bool]:
    """(measured seconds per phase, floor seconds per phase, whether the turn's arc was found)."""
    measured: dict[str, float] = defaultdict(float)
    floor: dict[str, float] = defaultdict(float)
    turn_rate = cfg.safety.max_turn_deg_s
    right = True
    for name, took, idx in segments(res):
        measured[name] += took
        if name in HOLDS:
            continue
        dist, dtilt = path_mm(res, idx)
        if name == "rotate":
            arc, right = shortest_right_arc_deg(res, peg, tube, cfg.tilt_deg)
            floor[name] += arc / turn_rate
        elif name == "advance":
            floor[name] += advance_floor_s(res, idx, cfg, budget)
        elif name in CONTACT:
            floor[name] += dist / budget.contact_speed_mm_s
        elif name == "insert":  # its depth along the axis (the tube is not tilted here)
            floor[name] += path_mm(res, idx, ("z_mm",))[0] / INSERT_BOUND_MM_S
        else:  # free moves: the approach, the straightening, a retract
            floor[name] += max(dist / cfg.move_speed_mm_s, dtilt / turn_rate)
    return dict(measured), dict(floor), right


def main() -> int:
    from pegtube.campaign import ResultStore
    from pegtube.campaign.runner import replay_episode
    from pegtube.campaign.trial import parts
    from pegtube.control import InsertionConfig
    from pegtube.control.budget import ForceBudget
    from pegtube.sim.cell import CONTROL_PERIOD_S

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=40, help="first N trials of the campaign (default 40)")
    a = ap.parse_args()
    print(machine_line())
    # the first N insertions made at one search (a re-search turns again from elsewhere: the
    # episode keeps only its last turn's profile, and the truth is the start's)
    ok = [r for r in ResultStore(CAMPAIGN).rows() if r["success"]]
    rows, skipped = [], 0
    for r in ok:
        if len(rows) == a.trials:
            break
        if int(r["searches"]) == 1:
            rows.append(r)
        else:
            skipped += 1
    per_meas: dict[str, list[float]] = defaultdict(list)
    per_floor: dict[str, list[float]] = defaultdict(list)
    totals, floors, holds, unfound = [], [], [], 0
    for row in rows:
        rep = replay_episode(CAMPAIGN, int(row["trial"]), row["strategy"], row["fault"])
        res = rep.episode
        peg, tube = parts(rep.trial)
        search = {**rep.trial.extra.get("search", {}), "tilt_deg": rep.trial.tilt_deg}
        cfg = InsertionConfig.from_mapping(search, "search")
        budget = ForceBudget.of(cfg, CONTROL_PERIOD_S)
        meas, flo, right = floor_of(res, cfg, budget, peg, tube)
        unfound += not right
        for k, v in meas.items():
            per_meas[k].append(v)
        for k, v in flo.items():
            per_floor[k].append(v)
        totals.append(res.robot_time_s)
        floors.append(sum(flo.values()))
        holds.append(sum(v for k, v in meas.items() if k in HOLDS))
        print(f"  trial {row['trial']:>3}: {res.robot_time_s:5.2f} s, floor {floors[-1]:5.2f} s"
              + ("" if right else " (no arc of the turn was right: the recorded arc)"), flush=True)
    print(f"\n{len(rows)} episodes of {CAMPAIGN.relative_to(ROOT)} (the fast preset; the first insertions "
          f"at one search, {skipped} searched twice among them left out), medians per episode:")
    print(f"{'phase':12s} {'measured [s]':>13s} {'floor [s]':>10s}  bound")
    bounds = {"rotate": "shortest right arc at the turn-rate limit", "insert": f"{INSERT_BOUND_MM_S} mm/s",
              "descend": "force budget's contact speed",
              "advance": "its fast cycles at move_speed_mm_s, its creep at the budget's contact speed",
              "verify": "force budget's contact speed"}
    for k in per_meas:
        m = float(np.median(per_meas[k]))
        f = float(np.median(per_floor[k])) if k in per_floor else 0.0
        what = "hold (left out)" if k in HOLDS else bounds.get(k, "free move")
        print(f"{k:12s} {m:13.2f} {f:10.2f}  {what}")
    print(f"{'total':12s} {np.median(totals):13.2f} {np.median(floors):10.2f}  "
          f"(median of the episodes' totals; {unfound} turns with no right arc)")
    print(f"the holds (tares, settles, locate) took a median {np.median(holds):.2f} s; the floor with them "
          f"{np.median(np.asarray(floors) + np.asarray(holds)):.2f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
