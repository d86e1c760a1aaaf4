"""What an episode ends with: the abort reasons, the phase log and the result record."""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, field, fields
from enum import StrEnum
from pathlib import Path
from typing import Any

import numpy as np

from pegtube.control.state import Evidence


class FaultKind(StrEnum):
    """Why an episode stopped without inserting. The campaign report groups by these."""

    SENSOR = "sensor-fault"  # F/T non-finite, frozen, stale, noiseless, implausible bias
    POSE = "pose-fault"  # the measured pose is non-finite
    TRACKING = "tracking-fault"  # the measured pose does not follow the command
    CLOCK = "clock-fault"  # the robot's clock stopped or went backwards
    FORCE_LIMIT = "force-limit"
    WORKSPACE = "workspace-limit"
    NO_CONTACT = "no-contact"  # the geometry says the peg must have touched by now
    BAD_CONTACT = "bad-contact"  # touched where the geometry says it cannot
    NOT_FOUND = "hole-not-found"
    JAM = "jam"
    NOT_PROVEN = "not-proven"  # the insertion depth was reached but the evidence is missing
    TIMEOUT = "timeout"
    ROBOT_ERROR = "robot-error"  # the robot link or a sensor raised


class Abort(Exception):
    """An episode must stop. ``kind`` classifies it; the message is the outcome.

    Args:
        message: what happened, in words a cell operator can act on.
        kind: the fault class.
        retract: whether backing away is safe (False when the robot does not follow commands,
            where any further motion could make things worse).
    """

    def __init__(self, message: str, kind: FaultKind = FaultKind.NOT_FOUND, retract: bool = True):
        super().__init__(message)
        self.kind = kind
        self.retract = retract


@dataclass
class PhaseRecord:
    """One phase of an episode: name, robot-time span [s] and what happened."""

    name: str
    start_s: float
    end_s: float = math.nan
    note: str = ""


@dataclass
class EpisodeResult:
    """What an episode did. JSON-serialisable via :meth:`to_dict`.

    ``success`` is True only when the controller holds evidence of the insertion (``evidence``,
    a :class:`~pegtube.control.state.Evidence`: the surface contact where the geometry allows it,
    the depth below the measured surface, and the two opposite walls of the hole at the expected
    span). Otherwise ``fault`` says why. ``searches`` counts the searches run (each a touch-down on
    the part and what the strategy did from there); a touch-down after the last one allowed ends
    the episode ("hole not found after N searches") and is not one.

    ``profile`` holds the rotation's samples: ``alpha_deg``, ``depth_mm`` (cap-centre height above
    the tube top, as the robot measured it), ``fz_raw_n``, ``fz_filtered_n``, ``time_s``.
    ``trace`` holds every cycle: ``time_s``, ``x_mm``, ``y_mm``, ``z_mm``, ``tilt_deg``,
    ``fz_raw_n``, ``fz_filtered_n``, ``phase``. ``loop`` says how the control loop kept the
    robot's cycle on this PC's clock (:class:`pegtube.control.realtime.LoopStats`).
    """

    success: bool = False
    outcome: str = "not run"
    fault: str | None = None
    hole_direction_deg: float | None = None
    estimated_offset_mm: list[float] | None = None
    estimate: dict[str, Any] | None = None
    searches: int = 0
    entered_without_touching: bool = False
    used_known_hole: bool = False
    true_hole_direction_deg: float | None = None  # filled in by a simulator, never by a robot
    true_offset_mm: list[float] | None = None
    robot_time_s: float = 0.0  # the episode's duration on the robot's clock
    path_length_mm: float = 0.0
    peak_force_n: float = 0.0
    evidence: Evidence = field(default_factory=Evidence)
    calibration: dict[str, Any] = field(default_factory=dict)
    phases: list[PhaseRecord] = field(default_factory=list)
    log: list[str] = field(default_factory=list)
    profile: dict[str, list[float]] = field(default_factory=dict)
    trace: dict[str, list[float]] = field(default_factory=dict)
    extra: dict[str, Any] = field(default_factory=dict)
    loop: dict[str, Any] = field(default_factory=dict)

    def phase_times_s(self) -> dict[str, float]:
        """Total robot time per phase name [s]."""
        out: dict[str, float] = {}
        for p in self.phases:
            out[p.name] = out.get(p.name, 0.0) + (p.end_s - p.start_s)
        return out

    def to_dict(self, with_trace: bool = True) -> dict[str, Any]:
        d = asdict(self)
        d["evidence"] = self.evidence.to_dict()
        d["phase_times_s"] = self.phase_times_s()
        if not with_trace:
            d.pop("trace")
        return _clean(d)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> EpisodeResult:
        """A result back from :meth:`to_dict` (a saved JSON): every field but the evidence, which
        stays as it was saved in ``extra["evidence"]``; JSON's nulls stay None (nan before)."""
        kw = {f.name: d[f.name] for f in fields(cls) if f.name in d and f.name not in ("phases", "evidence")}
        res = cls(**kw)
        res.phases = [PhaseRecord(p["name"], p["start_s"], _nan(p.get("end_s")), p.get("note", ""))
                      for p in d.get("phases", [])]
        for k, v in res.trace.items():
            res.trace[k] = [_nan(x) for x in v]
        res.extra = {**res.extra, "evidence": d.get("evidence", {})}
        return res

    def save(self, path: str | Path) -> Path:
        """Write as JSON (atomically), with what it was made with (``environment``: pegtube and
        its git commit, Python, numpy, scipy, numba, MuJoCo, Dask, the CPU, the date)."""
        from pegtube._io import atomic_write_text
        from pegtube._machine import environment

        return atomic_write_text(path, json.dumps({**self.to_dict(), "environment": environment()}))


def _nan(v: Any) -> Any:
    """JSON's null for a number: nan."""
    return math.nan if v is None else v


def _clean(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {k: _clean(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_clean(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _clean(obj.tolist())
    if isinstance(obj, np.generic):
        obj = obj.item()
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj
