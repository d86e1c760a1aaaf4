"""Whether a replayed trial is the stored one: field by field, with tolerances that mean something.

A simulated episode is deterministic on one machine and one set of libraries: the same trial
gives the same row bit for bit. Elsewhere (another MuJoCo, numpy or CPU) rounding differs in the
last bits, and contact dynamics can grow that into a different path. A replay therefore says, per
field, whether it is identical, within a tolerance that is physically nothing (a microsecond, a
millinewton, a nanometre), or different and by how much, and which recorded versions differ
from this run's.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

#: absolute tolerance of each measured field, in its unit; every other field must be equal
TOLERANCES: dict[str, float] = {
    # a microsecond
    "robot_time_s": 1e-6, "search_time_s": 1e-6, "insert_time_s": 1e-6,
    # a millinewton
    "peak_force_n": 1e-3, "peak_true_force_n": 1e-3,
    # a nanometre
    "path_length_mm": 1e-6, "final_radial_error_mm": 1e-6,
    # 1e-4 deg: a nanometre of arc at 0.6 mm, the smallest offset the search works at
    "hole_direction_deg": 1e-4, "true_hole_direction_deg": 1e-4, "direction_error_deg": 1e-4,
}
#: fields of this PC's clock, not of the episode: never compared
NOT_COMPARED = frozenset({"wall_s", "loop_max_gap_s", "loop_late_cycles"})
#: what :func:`version_differences` compares
VERSION_KEYS = ("pegtube", "git_commit", "python", "numpy", "scipy", "numba", "mujoco", "dask", "cpu")


@dataclass(frozen=True)
class Difference:
    """One field that differs beyond its tolerance (``tolerance`` None: it must be equal)."""

    field: str
    stored: Any
    replayed: Any
    tolerance: float | None

    def describe(self) -> str:
        if self.tolerance is None:
            return f"{self.field}: stored {self.stored!r}, replayed {self.replayed!r}"
        d = abs(float(self.replayed) - float(self.stored))
        return (f"{self.field}: stored {float(self.stored):.9g}, replayed {float(self.replayed):.9g} "
                f"(differs by {d:.3g}, tolerance {self.tolerance:g})")


def _number(v: Any) -> float | None:
    if isinstance(v, bool):
        return None
    if v is None or v == "":
        return math.nan
    try:
        return float(v)
    except (TypeError, ValueError):
        return None


def _equal_numbers(x: float, y: float, tol: float) -> bool:
    if x == y:  # inf too (a plate's outer radius)
        return True
    if math.isnan(x) or math.isnan(y):
        return math.isnan(x) and math.isnan(y)
    return abs(x - y) <= tol


def compare_rows(replayed: dict[str, Any], stored: dict[str, Any], *,
                 exact: bool = False) -> list[Difference]:
    """The fields of ``stored`` that ``replayed`` does not reproduce within their tolerances (bit
    for bit with ``exact``); a column the stored row lacks, from an older version, is not compared."""
    out = []
    for k, b in stored.items():
        if k in NOT_COMPARED or k not in replayed:
            continue
        a = replayed[k]
        tol = None if exact else TOLERANCES.get(k)
        x, y = _number(a), _number(b)
        if x is None or y is None:
            if a != b:
                out.append(Difference(k, b, a, None))
        elif not _equal_numbers(x, y, tol or 0.0):
            out.append(Difference(k, b, a, tol))
    return out


def identical(replayed: dict[str, Any], stored: dict[str, Any]) -> bool:
    """Every compared field equal, bit for bit."""
    return not compare_rows(replayed, stored, exact=True)


def version_differences(recorded: list[dict[str, Any]], now: dict[str, Any]) -> list[str]:
    """What this run was made with that the stored rows were not, one line per version; for a
    campaign that recorded no environment, that line."""
    if not recorded:
        return ["the campaign recorded no environment (it was run before pegtube recorded one)"]
    out = []
    for k in VERSION_KEYS:
        was = sorted({str(e.get(k, "")) for e in recorded})
        here = str(now.get(k, ""))
        if was != [here]:
            out.append(f"{k}: stored with {' / '.join(v or '?' for v in was)}, now {here or '?'}")
    return out
