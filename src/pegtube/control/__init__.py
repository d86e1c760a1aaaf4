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

__all__ = [
    "Abort",
    "Admittance",
    "EpisodeResult",
    "InsertionConfig",
    "InsertionController",
    "PhaseRecord",
    "Robot",
    "ToolPose",
    "Wrench",
]
