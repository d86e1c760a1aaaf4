"""The simulated robot cell (MuJoCo). SI units inside; the Robot protocol outside speaks mm/deg/N.

The names below load on first use, so that ``pegtube.sim.faults`` (fault settings, used by the
campaign specs) can be imported without starting MuJoCo.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from pegtube.sim.cell import CONTROL_PERIOD_S, CellConfig, Grasp, Imperfections, SimCell, SimulationError
    from pegtube.sim.episode import Paced, run_episode
    from pegtube.sim.faults import FAULT_CLASSES, Faults, FaultyRobot, fault_class
    from pegtube.sim.scene import SceneConfig, build_mjcf

_WHERE = {
    "CONTROL_PERIOD_S": "cell", "CellConfig": "cell", "Grasp": "cell", "Imperfections": "cell",
    "SimCell": "cell",
    "SimulationError": "cell", "run_episode": "episode", "Paced": "episode", "FAULT_CLASSES": "faults",
    "Faults": "faults",
    "FaultyRobot": "faults", "fault_class": "faults", "SceneConfig": "scene", "build_mjcf": "scene",
}

__all__ = [
    "CONTROL_PERIOD_S",
    "FAULT_CLASSES",
    "CellConfig",
    "Faults",
    "FaultyRobot",
    "Grasp",
    "Imperfections",
    "Paced",
    "SceneConfig",
    "SimCell",
    "SimulationError",
    "build_mjcf",
    "fault_class",
    "run_episode",
]


def __getattr__(name: str) -> Any:
    if name in _WHERE:
        return getattr(importlib.import_module(f"pegtube.sim.{_WHERE[name]}"), name)
    raise AttributeError(f"module 'pegtube.sim' has no attribute {name!r}")
