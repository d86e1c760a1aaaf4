"""What every search strategy is, and how an estimate of the hole becomes the episode's."""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from typing import TYPE_CHECKING, ClassVar

from pegtube.control.outcome import Abort, FaultKind
from pegtube.estimation import HoleEstimate

if TYPE_CHECKING:
    from pegtube.control.config import InsertionConfig
    from pegtube.control.motions import Motions


class SearchStrategy(ABC):
    """Find the hole from first contact. Subclasses set ``name`` and implement :meth:`find_hole`.

    A strategy starts where the guarded descent made contact. It ends, returning True, when the
    peg is over the hole (the force dropped); it returns False to ask for a re-search, and raises
    :class:`~pegtube.control.outcome.Abort` to give up. It moves the robot only through the
    :class:`~pegtube.control.motions.Motions` it is given, so any robot can run any strategy.
    """

    name: ClassVar[str]

    def plan(self, m: Motions) -> None:  # noqa: B027 (a hook: most strategies need nothing)
        """Called before each search's approach, with the parts and the prior known (default: nothing)."""

    def search_tilt_deg(self, cfg: InsertionConfig) -> float:
        """Tilt at which the peg approaches and touches down."""
        return cfg.tilt_deg

    def max_searches(self, cfg: InsertionConfig) -> int:
        """Searches allowed in one episode (default: ``cfg.max_searches``)."""
        return cfg.max_searches

    @abstractmethod
    def find_hole(self, m: Motions) -> bool:
        """Bring the peg over the hole (True), or ask for a re-search (False)."""


def entered(m: Motions) -> bool:
    """The peg slipped into the hole during the rotation: straighten it there; the proof decides."""
    m.evidence.entered_during_rotation = True
    m.straighten(force_control=False)
    return True


def accept_estimate(m: Motions, est: HoleEstimate) -> None:
    """Record a localization result in the episode; abort if it failed.

    The recorded position uncertainty includes the robot's own (``robot_position_sigma_mm``):
    the profile's model sigma says how well the profile pins the offset down, not where the
    robot really is.

    Raises:
        Abort: (hole not found) for a failed estimate, with its reason.
    """
    res = m.res
    res.estimate = est.to_dict()
    if est and est.offset_sigma_mm is not None and math.isfinite(est.offset_sigma_mm):
        res.estimate["profile_sigma_mm"] = est.offset_sigma_mm
        res.estimate["offset_sigma_mm"] = math.hypot(est.offset_sigma_mm, m.cfg.robot_position_sigma_mm)
    p = m.commanded
    note = dict(res.estimate)
    if est.offset_mm is not None:  # the offset is the peg's from the hole
        note["hole_xy_mm"] = [p.x_mm - est.offset_mm[0], p.y_mm - est.offset_mm[1]]
    m.cycle.recorder.note("estimate", m.cycle.robot_time(), note)
    if not est:
        raise Abort(f"hole not found: {est.reason}", FaultKind.NOT_FOUND)
    res.hole_direction_deg = est.hole_direction_deg
    if est.offset_mm is not None:
        res.estimated_offset_mm = [float(est.offset_mm[0]), float(est.offset_mm[1])]
    m.log(f"hole direction {est.hole_direction_deg:.2f} deg ({est.method}, confidence "
          f"{est.confidence:.3f})" + (f", offset ({est.offset_mm[0]:.3f}, {est.offset_mm[1]:.3f}) mm"
                                      if est.offset_mm else ""))


def estimate_sigma_mm(m: Motions) -> float | None:
    """The accepted estimate's position sigma, the robot's own included [mm] (None: not given)."""
    v = (m.res.estimate or {}).get("offset_sigma_mm")
    return float(v) if v is not None else None


__all__ = ["SearchStrategy", "accept_estimate", "entered", "estimate_sigma_mm"]
