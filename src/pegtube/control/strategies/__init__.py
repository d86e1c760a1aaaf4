"""Search strategies on the same small interface, for the controller and for campaigns.

A strategy starts where the guarded descent made contact. It ends, returning True, when the peg is
over the hole (the force dropped). It returns False to ask for a re-search, and raises ``Abort``
to give up. Each one moves the robot only through :class:`~pegtube.control.motions.Motions` (with
the safety checks under every cycle), so any :class:`~pegtube.control.robot.Robot` can run any
strategy.

* ``depth``: the paper's method. A tilted rotation, then :func:`pegtube.locate` (argmin, cusp,
  fit, particle or auto), straighten, then advance; with a fitted offset the advance is a fast
  move.
* ``spiral``: blind Archimedean spiral search of the vertical peg under force control (ref. [4]).
  The pitch comes from the clearance, the speed from the time the force drop needs.
* ``force``: the same tilted rotation, but the direction comes from the force surge after the
  cusp (the paper's Fig. 7 comparison), raw or filtered, with the filter lag subtracted.
* ``particle``: repeated touches (plunges) of the tilted peg at several azimuths, localized by the
  depth-map particle filter of Chhatpar & Branicky (ref. [3]), then a move to the estimate.
* ``adaptive``: a short spiral or the depth search, whichever the prior radius and the parts make
  faster in expectation; a missed spiral is followed by the depth search.
"""

from __future__ import annotations

from pegtube.control.strategies.adaptive import (
    EXPECTED_ARC_FRACTION,
    AdaptiveStrategy,
    depth_reach_mm,
    hex_ring,
)
from pegtube.control.strategies.base import SearchStrategy, accept_estimate
from pegtube.control.strategies.depth import TILT_SIGNAL_MIN_MM, DepthStrategy
from pegtube.control.strategies.force import ForceStrategy
from pegtube.control.strategies.particle import ParticleStrategy
from pegtube.control.strategies.spiral import SpiralStrategy
from pegtube.errors import PegtubeError

STRATEGIES: dict[str, type[SearchStrategy]] = {
    "depth": DepthStrategy, "spiral": SpiralStrategy, "force": ForceStrategy, "particle": ParticleStrategy,
    "adaptive": AdaptiveStrategy,
}


def make_strategy(name: str, **options: object) -> SearchStrategy:
    """A strategy by name (one of :data:`STRATEGIES`) with keyword options.

    Raises:
        PegtubeError: for an unknown name.
    """
    if name not in STRATEGIES:
        raise PegtubeError(f"strategy={name!r} is unknown; allowed: {', '.join(STRATEGIES)}")
    return STRATEGIES[name](**options)


__all__ = [
    "EXPECTED_ARC_FRACTION", "STRATEGIES", "TILT_SIGNAL_MIN_MM", "AdaptiveStrategy", "DepthStrategy",
    "ForceStrategy", "ParticleStrategy", "SearchStrategy", "SpiralStrategy", "accept_estimate",
    "depth_reach_mm", "hex_ring", "make_strategy",
]
