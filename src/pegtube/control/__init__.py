"""Search and insertion: the robot protocol, the force loop, and the Algorithm III.2 controller.

Imports nothing of ``pegtube.sim`` or of any concrete robot.
"""

from pegtube.control.force import Admittance
from pegtube.control.insertion import (
    Abort,
    EpisodeResult,
    InsertionConfig,
    InsertionController,
    PhaseRecord,
)
from pegtube.control.robot import Robot, ToolPose, Wrench
from pegtube.control.strategies import (
    STRATEGIES,
    DepthStrategy,
    ForceStrategy,
    ParticleStrategy,
    SearchStrategy,
    SpiralStrategy,
    make_strategy,
)

__all__ = [
    "STRATEGIES",
    "Abort",
    "Admittance",
    "DepthStrategy",
    "EpisodeResult",
    "ForceStrategy",
    "InsertionConfig",
    "InsertionController",
    "ParticleStrategy",
    "PhaseRecord",
    "Robot",
    "SearchStrategy",
    "SpiralStrategy",
    "ToolPose",
    "Wrench",
    "make_strategy",
]
