"""The proof of an insertion: guarded moves across the bore meet opposite walls at the span the
clearance gives. In the air, beside the tube or on a wrong feature they do not."""

from __future__ import annotations

import math
from collections.abc import Generator
from typing import TYPE_CHECKING

import numpy as np

from pegtube.control.outcome import Abort, FaultKind
from pegtube.control.phase import Phase
from pegtube.control.reading import Reading
from pegtube.control.robot import tool_axis
from pegtube.control.state import WallProof

if TYPE_CHECKING:
    from pegtube.control.cycle import Motion
    from pegtube.control.episode import Episode

PHASE = Phase.VERIFY
#: readings in a row that count as meeting a wall
WALL_CYCLES = 2
#: the probes' own generator: lateral set-points relative to a base point on the axis line, fed
#: each cycle's reading with that cycle's base point
Probes = Generator[np.ndarray, tuple[Reading, np.ndarray], WallProof]


def proof_nominal_s(m: Episode) -> float:
    """The proof's nominal duration [s]: four probes of up to ``2 c + 0.5`` mm at the probe speed
    and four moves back at twice it."""
    clearance = m.tube.inner_radius_mm - m.peg.radius_mm
    return 6.0 * (2.0 * clearance + 0.5) / m.cfg.wall_speed_mm_s


def wall_probes(m: Episode, direction_deg: float) -> Probes:
    """The probes, one cycle at a time.

    From where they start the peg moves along +u until the wall pushes back with ``wall_force_n``
    (two readings), then along -u: wherever the peg sits across the bore, that chord's midpoint
    lies on the bore's diameter perpendicular to u. From that midpoint the same along +v and -v
    (v perpendicular to u) crosses the full diameter: those two travels add up to the diametral
    clearance (plus the deflection at the threshold force) inside a hole. The peg ends centred.

    Yields the peg's lateral set-point relative to a base point on the tube's axis line and
    receives each cycle's reading with the base point of that cycle (fixed at the inserted pose,
    or moving down the axis during the insertion: the probes are perpendicular to the axis, so
    the push does not enter their travel). Returns what they found.
    """
    cfg = m.cfg
    clearance = m.tube.inner_radius_mm - m.peg.radius_mm
    expected = 2.0 * clearance
    max_travel = expected + 0.5
    axis = tool_axis(*m.state.tube_axis_deg)
    step = cfg.wall_speed_mm_s * m.cycle.period_s
    back = 2.0 * step  # moves back across the bore at twice the probe speed

    def across(deg: float) -> np.ndarray:
        phi = math.radians(deg)
        w = np.array([math.cos(phi), math.sin(phi), 0.0])
        w -= axis * float(w @ axis)
        return np.asarray(w / np.linalg.norm(w))

    home = np.zeros(3)  # the probes' start, relative to the base point

    def probe(u: np.ndarray) -> Generator[np.ndarray, tuple[Reading, np.ndarray], tuple[float, float]]:
        """Along u until the wall pushes back: (the measured travel or nan, the commanded)."""
        d, hits = 0.0, 0
        while d < max_travel:
            d += step
            r, base = yield home + u * d
            hits = hits + 1 if r.along(u, guarded=True) < -cfg.wall_force_n else 0
            if hits >= WALL_CYCLES:
                p = np.array([r.pose.x_mm, r.pose.y_mm, r.pose.z_mm]) - base - home
                return float(max(0.0, p @ u)), d
        return math.nan, d

    def move(frm: np.ndarray, to: np.ndarray) -> Generator[np.ndarray, tuple[Reading, np.ndarray], None]:
        dist = float(np.linalg.norm(to - frm))
        f = 0.0
        while f < 1.0 - 1e-12:
            f = min(1.0, f + (back / dist if dist > 1e-12 else 1.0))
            yield frm + (to - frm) * f

    spans: dict[str, tuple[float, float]] = {}
    missing: list[str] = []
    for name, w in (("u", across(direction_deg)), ("v", across(direction_deg + 90.0))):
        plus, d_cmd = yield from probe(w)
        yield from move(home + w * d_cmd, home)
        minus, d_cmd = yield from probe(-w)
        at = home - w * d_cmd
        spans[name] = (plus, minus)
        missing += [f"{'+' if k == 0 else '-'}{name}" for k, d in enumerate((plus, minus))
                    if not math.isfinite(d)]
        if missing:
            yield from move(at, home)
            break
        mid = home + w * (0.5 * (plus - minus))  # the middle of this chord
        yield from move(at, mid)
        home = mid
    tol_lo, tol_hi = 0.1, 0.35 + 0.5 * clearance
    chord = sum(spans["u"]) if "u" in spans and not missing else math.nan
    span = sum(spans["v"]) if "v" in spans and not missing else math.nan
    ok = not missing and expected - tol_lo <= span <= expected + tol_hi and chord <= expected + tol_hi
    v_plus, v_minus = spans.get("v", (math.nan, math.nan))
    allowed = (expected - tol_lo, expected + tol_hi)
    return WallProof(direction_deg, chord, span, v_plus, v_minus, expected, allowed, max_travel, missing,
                     (float(home[0]), float(home[1]), float(home[2])), bool(ok))


def verify_walls(m: Episode, direction_deg: float = 0.0) -> Motion[WallProof]:
    """The proof at the inserted pose (or the judgement of the probes the insertion already ran,
    with ``prove_while_inserting``).

    Raises:
        Abort: (not proven) when a wall is missing or the span is wrong.
    """
    c = m.cycle
    c.begin(PHASE)
    ev = m.evidence.walls
    if not (ev and ev.during_insertion):
        home = c.cmd
        base = np.array([home.x_mm, home.y_mm, home.z_mm])
        t_end = c.time_budget(proof_nominal_s(m))
        probes = wall_probes(m, direction_deg)
        off = next(probes)
        while True:
            r = yield home.moved(x_mm=home.x_mm + off[0], y_mm=home.y_mm + off[1], z_mm=home.z_mm + off[2])
            try:
                off = probes.send((r, base))
            except StopIteration as done:
                ev = done.value
                break
            c.check_time(t_end)
        ev.centre_xy_mm = (c.cmd.x_mm, c.cmd.y_mm)
        m.evidence.walls = ev
    assert ev is not None
    span, chord, expected = ev.span_mm, ev.chord_mm, ev.expected_span_mm
    lo, hi = ev.allowed_mm
    if ev.missing:
        raise Abort(f"not inserted: no wall within {ev.max_travel_mm:.2f} mm on the "
                    f"{' and '.join(ev.missing)} side: the peg is not in a hole (tube absent or moved, "
                    "or the peg beside it)", FaultKind.NOT_PROVEN)
    if not ev.ok:
        raise Abort(f"not proven: the walls are {span:.3f} mm apart across the bore (chord {chord:.3f} "
                    f"mm), expected {expected:.3f} mm (-{expected - lo:g}/+{hi - expected:.2f}): the "
                    "peg is not in this hole, or is wedged", FaultKind.NOT_PROVEN)
    c.log(f"walls found {span:.3f} mm apart across the bore (first chord {chord:.3f} mm), "
          f"clearance {expected:.3f} mm; the peg is centred"
          + (" (probed during the insertion)" if ev.during_insertion else ""))
    return ev
