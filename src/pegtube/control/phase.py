"""The phases of an episode: what the robot is doing, recorded per cycle and as spans of robot time."""

from __future__ import annotations

from enum import StrEnum


class Phase(StrEnum):
    """The phases of an episode (recorded per cycle in the trace as their index)."""

    TARE = "tare"
    TOUCH_OFF = "touch-off"
    APPROACH = "approach"
    DESCEND = "descend"
    SETTLE = "settle"
    ROTATE = "rotate"
    LOCATE = "locate"
    STRAIGHTEN = "straighten"
    ADVANCE = "advance"
    SPIRAL = "spiral"
    TOUCH = "touch"
    KNOWN_HOLE = "known-hole"
    INSERT = "insert"
    VERIFY = "verify"
    RETRACT = "retract"
    CALIBRATE = "calibrate"


PHASE_IDS: dict[str, int] = {p.value: i for i, p in enumerate(Phase)}
#: phases a search budget (``max_search_time_s``) does not cut: the insertion and what follows it
AFTER_SEARCH = frozenset({Phase.INSERT, Phase.VERIFY, Phase.RETRACT})
