"""Search and insertion: the robot protocol, the safety layer, the loop, the motion primitives,
the strategies and the Algorithm III.2 sequencer (docs/architecture.md draws it).

Dependencies run one way: robot, config, outcome, state <- safety, calibration, force <- cycle
<- primitives <- motions <- strategies <- insertion. Imports nothing of ``pegtube.sim`` or of
any concrete robot.
"""

from pegtube.control.budget import ForceBudget
from pegtube.control.calibration import GravityModel, Tare
from pegtube.control.config import InsertionConfig, SafetyConfig
from pegtube.control.envelope import ContactEnvelope, contact_envelope
from pegtube.control.episode import Episode
from pegtube.control.force import Admittance
from pegtube.control.insertion import InsertionController, Status
from pegtube.control.motions import Motions
from pegtube.control.outcome import Abort, EpisodeResult, FaultKind, PhaseRecord
from pegtube.control.phase import Phase
from pegtube.control.robot import Robot, RobotError, ToolPose, Wrench
from pegtube.control.state import Evidence, WallProof
from pegtube.control.strategies import (
    STRATEGIES,
    AdaptiveStrategy,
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
    "AdaptiveStrategy",
    "Admittance",
    "ContactEnvelope",
    "DepthStrategy",
    "Episode",
    "EpisodeResult",
    "Evidence",
    "FaultKind",
    "ForceBudget",
    "ForceStrategy",
    "GravityModel",
    "InsertionConfig",
    "InsertionController",
    "Motions",
    "ParticleStrategy",
    "Phase",
    "PhaseRecord",
    "Robot",
    "RobotError",
    "SafetyConfig",
    "SearchStrategy",
    "SpiralStrategy",
    "Status",
    "Tare",
    "ToolPose",
    "WallProof",
    "Wrench",
    "contact_envelope",
    "make_strategy",
]
