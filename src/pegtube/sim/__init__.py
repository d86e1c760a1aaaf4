"""The simulated robot cell (MuJoCo). SI units inside; the Robot protocol outside speaks mm/deg/N."""

from pegtube.sim.cell import CONTROL_PERIOD_S, CellConfig, Imperfections, SimCell
from pegtube.sim.episode import run_episode
from pegtube.sim.scene import SceneConfig, build_mjcf

__all__ = [
    "CONTROL_PERIOD_S",
    "CellConfig",
    "Imperfections",
    "SceneConfig",
    "SimCell",
    "build_mjcf",
    "run_episode",
]
