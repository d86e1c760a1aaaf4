"""What the control loop tells an episode log, every cycle and at every event.

The loop calls a :class:`Recorder` and never waits on it: an implementation must return in
microseconds (:class:`pegtube.logs.EpisodeLog` packs a record and hands it to a writer process).
:data:`NO_RECORDER` records nothing. Units are the controller's: mm, deg, N, N m, the robot's
clock [s].
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Protocol

import numpy as np

from pegtube.control.robot import ToolPose


class Recorder(Protocol):
    def cycle(self, t_s: float, measured: ToolPose, commanded: ToolPose, raw: np.ndarray,
              filtered: np.ndarray, bias: np.ndarray, phase: str) -> None:
        """One traced cycle: the poses, the wrenches as read (raw and filtered, shape (6,)) and
        the bias the tare and gravity model subtract (shape (6,))."""

    def pose_only(self, t_s: float, measured: ToolPose, commanded: ToolPose) -> None:
        """A cycle that reads no wrench (the retract)."""

    def profile(self, t_s: float, azimuth_deg: float, depth_mm: float) -> None:
        """One sample of the rotation's depth profile."""

    def note(self, topic: str, t_s: float, data: dict[str, Any]) -> None:
        """An event: ``topic`` is ``phase``, ``event`` (a log line), ``estimate``, ``safety``
        (a check that fired) or ``episode`` (start and end)."""

    def simulated(self, true_force_n: Callable[[], float]) -> None:
        """In simulation: ``true_force_n()`` is the true contact force of the cycle just run."""


class _NoRecorder:
    def cycle(self, t_s: float, measured: ToolPose, commanded: ToolPose, raw: np.ndarray,
              filtered: np.ndarray, bias: np.ndarray, phase: str) -> None:
        pass

    def pose_only(self, t_s: float, measured: ToolPose, commanded: ToolPose) -> None:
        pass

    def profile(self, t_s: float, azimuth_deg: float, depth_mm: float) -> None:
        pass

    def note(self, topic: str, t_s: float, data: dict[str, Any]) -> None:
        pass

    def simulated(self, true_force_n: Callable[[], float]) -> None:
        pass


#: the recorder of an episode nobody logs
NO_RECORDER: Recorder = _NoRecorder()
