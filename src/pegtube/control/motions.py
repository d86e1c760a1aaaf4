"""What the sequencer and the search strategies can make the robot do.

:class:`Motions` is the :class:`~pegtube.control.episode.Episode` (the parts, the loop, the state,
the geometry) with the motion primitives of :mod:`pegtube.control.primitives` as methods, each run
on the episode's :class:`~pegtube.control.cycle.Cycle` to its end. A strategy gets this interface.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from pegtube.control.arcstop import ArcStop
from pegtube.control.calibration import GravityModel, Tare
from pegtube.control.episode import Episode
from pegtube.control.primitives import advance as _advance
from pegtube.control.primitives import approach as _approach
from pegtube.control.primitives import descend as _descend
from pegtube.control.primitives import hold as _hold
from pegtube.control.primitives import insert as _insert
from pegtube.control.primitives import retract as _retract
from pegtube.control.primitives import rotate as _rotate
from pegtube.control.primitives import spiral as _spiral
from pegtube.control.primitives import straighten as _straighten
from pegtube.control.primitives import tare as _tare
from pegtube.control.primitives import touch as _touch
from pegtube.control.primitives import touch_off as _touch_off
from pegtube.control.primitives import walls as _walls
from pegtube.control.primitives.move import move_to
from pegtube.control.robot import ToolPose
from pegtube.control.state import WallProof


class Motions(Episode):
    """The episode on one robot, with its primitives; each method runs one to its end.

    Args: as :class:`~pegtube.control.episode.Episode`.
    """

    def tare(self, in_phase: bool = True) -> Tare:
        return _tare.tare(self, _tare.PHASE if in_phase else None)

    def calibrate_gravity(self, tilt_deg: float) -> GravityModel:
        return _tare.calibrate_gravity(self, tilt_deg)

    def move_to(self, target: ToolPose, **kw: Any) -> None:
        self.cycle.run(move_to(self, target, **kw))

    def touch_off(self) -> float:
        return self.cycle.run(_touch_off.touch_off(self))

    def approach(self, tilt_deg: float) -> None:
        self.cycle.run(_approach.approach(self, tilt_deg))

    def go_to_hole(self, xy_mm: tuple[float, float]) -> None:
        self.cycle.run(_approach.go_to_hole(self, xy_mm))

    def descend(self, tilted: bool, tilt_deg: float | None = None, in_phase: bool = True) -> bool:
        phase = _descend.PHASE if in_phase else None
        return self.cycle.run(_descend.guarded_descent(self, tilted, tilt_deg, phase))

    def settle(self, duration_s: float) -> None:
        self.cycle.run(_hold.hold_force(self, duration_s, _hold.SETTLE))

    def rotate(self, stop: ArcStop | None = None) -> dict[str, list[float]]:
        return self.cycle.run(_rotate.rotate_record(self, stop))

    def locate(self, fn: Callable[..., Any] | None, *args: Any, what: str = "the localization",
               **kwargs: Any) -> Any:
        """In the locate phase: ``fn(*args, **kwargs)``, the peg held on the edge meanwhile (see
        :meth:`compute`); None without ``fn`` (an estimate already in hand)."""
        self.cycle.begin(_hold.LOCATE)
        return None if fn is None else self.compute(fn, *args, what=what, contact=True, **kwargs)

    def straighten(self, force_control: bool, near_axis: bool = False) -> None:
        self.cycle.run(_straighten.straighten(self, force_control, near_axis=near_axis))

    def advance(self, direction_deg: float, distance_mm: float | None = None, sigma_mm: float | None = None,
                confidence: float = 1.0) -> bool:
        return self.cycle.run(_advance.advance(self, direction_deg, distance_mm, sigma_mm, confidence))

    def spiral(self, pitch_mm: float, speed_mm_s: float, max_radius_mm: float) -> bool:
        return self.cycle.run(_spiral.spiral(self, pitch_mm, speed_mm_s, max_radius_mm))

    def local_spiral(self, x_mm: float, y_mm: float, radius_mm: float, pitch_mm: float,
                     speed_mm_s: float) -> bool:
        return self.cycle.run(_spiral.local_spiral(self, x_mm, y_mm, radius_mm, pitch_mm, speed_mm_s))

    def touches(self, count: int) -> tuple[list[float], list[float]]:
        return self.cycle.run(_touch.touches(self, count))

    def insert(self) -> None:
        self.cycle.run(_insert.insert(self))

    def verify_walls(self, direction_deg: float = 0.0) -> WallProof:
        return self.cycle.run(_walls.verify_walls(self, direction_deg))

    def retract(self) -> None:
        _retract.retract(self)
