"""The paper's Algorithm III.2 as a sequence of motion-layer primitives.

Phases: tare, (touch-off), approach, guarded descent, settle, the strategy's search (for the
paper's method: tilted rotation recording (alpha, z, wrench), locate, straighten, advance until
the force drops), insert, and the proof of insertion. The checks of the paper's Sec. IV are here:

* re-search when the peg has moved more than its radius without finding the hole;
* a peg that enters without touching is released into the hole, with no search;
* a found hole location is remembered. The next peg goes straight there with a guarded move, and
  the search starts again if that move hits the tube surface.

The safety checks (force limit, sensor health, tracking, workspace, clocks) run under every cycle
in :class:`pegtube.control.motion.MotionLayer`. An episode returns an
:class:`~pegtube.control.outcome.EpisodeResult`; it says "inserted" only with evidence, and any
fault, including an exception from the robot, ends in a stop, a retract where that is safe, and a
failed result that names the reason.
"""

from __future__ import annotations

import math
from collections.abc import Callable

from pegtube.control.calibration import GravityModel
from pegtube.control.config import InsertionConfig
from pegtube.control.motion import MotionLayer, Phase
from pegtube.control.outcome import Abort, EpisodeResult, FaultKind
from pegtube.control.robot import Robot, ToolPose
from pegtube.control.strategies import DepthStrategy, SearchStrategy
from pegtube.control.warmup import Prepared, prepare, prepare_process
from pegtube.geometry import Peg, Tube


class InsertionController:
    """Runs the search-and-insert procedure on any :class:`Robot`.

    Args:
        robot: the robot (simulated or real).
        peg, tube: the parts (for localization, the geometry checks and the proof).
        config: the procedure and its limits (validated on construction).
        log: called with every log line (e.g. ``print``); lines are also kept in the result.
        strategy: the search strategy (default: the paper's depth method with ``config.method``).

    Raises:
        PegtubeError: on a peg that does not fit the tube, a robot with a bad period, or speeds
            beyond the force budget.
    """

    def __init__(self, robot: Robot, peg: Peg, tube: Tube, config: InsertionConfig | None = None,
                 log: Callable[[str], None] | None = None,
                 strategy: SearchStrategy | None = None) -> None:
        self.cfg = config or InsertionConfig()
        self.motion = MotionLayer(robot, peg, tube, self.cfg, log)
        self.robot, self.peg, self.tube = robot, peg, tube
        self.strategy: SearchStrategy = strategy or DepthStrategy(
            self.cfg.method, self.cfg.use_offset, fit_tube_tilt=self.cfg.align_to_tube)

    @property
    def known_hole_xy_mm(self) -> tuple[float, float] | None:
        """The remembered hole position (set only after a proven insertion)."""
        return self.motion.known_hole_xy_mm

    @known_hole_xy_mm.setter
    def known_hole_xy_mm(self, xy: tuple[float, float] | None) -> None:
        self.motion.known_hole_xy_mm = xy

    # --- episodes -----------------------------------------------------------------------------
    def prepare(self) -> Prepared | None:
        """Load what an episode on these parts runs (:func:`pegtube.control.warmup.prepare`),
        unless the robot's clock waits for us; call it before the link connects. The episodes
        themselves do only the part that does not depend on the parts (which pegtube's links have
        done before connecting): nothing of seconds runs once a controller is answered."""
        if self.motion.in_place:
            return None
        return prepare(self.peg, self.tube, self.cfg)

    def _prepared_process(self) -> None:
        if not self.motion.in_place:
            prepare_process()

    def run(self) -> EpisodeResult:
        """One peg: search (unless a hole is remembered), insert and prove it."""
        self._prepared_process()

        def body(m: MotionLayer) -> str:
            m.begin(Phase.TARE)
            m.do_tare()
            if m.known_hole_xy_mm is not None:
                self._known_hole(m)
            else:
                self._search_and_insert(m)
            return self._prove(m)

        return self._episode(body)

    def measure_profile(self) -> EpisodeResult:
        """Approach, touch down tilted and record one revolution; no localization, no insertion.

        For calibration and for comparing depth and force signals (the paper's Fig. 7).
        ``success`` is True when a full profile was recorded.
        """
        self._prepared_process()

        def body(m: MotionLayer) -> str:
            m.begin(Phase.TARE)
            m.do_tare()
            self._approach(m, self.cfg.tilt_deg)
            m.begin(Phase.DESCEND)
            if not m.guarded_descent(tilted=True):
                raise Abort("the peg entered the hole without touching: no profile to record",
                            FaultKind.NOT_FOUND)
            m.begin(Phase.SETTLE)
            m.hold_force(self.cfg.settle_time_s)
            m.rotate_record()
            return "profile recorded"

        return self._episode(body)

    def calibrate(self, tilt_deg: float | None = None) -> GravityModel:
        """Identify the F/T offsets and the tool's weight in free air (a short motion, no contact).

        Moves to vertical and to the search tilt at four azimuths, right where the tool is; the
        tool must be clear of everything by ``approach_height_mm`` + r sin(tilt). The model is kept
        and used by later episodes (the tare before each descent then only removes drift).
        """
        self._prepared_process()
        m = self.motion
        res = m.start_episode()
        try:
            m.begin(Phase.TARE)
            m.do_tare()
            m.begin(Phase.CALIBRATE)
            g = m.calibrate_gravity(tilt_deg if tilt_deg is not None else self.cfg.tilt_deg)
        finally:
            m.end_episode()
            m.stop()
        res.success, res.outcome = True, "calibrated"
        return g

    def _episode(self, body: Callable[[MotionLayer], str]) -> EpisodeResult:
        """Run ``body`` as one episode: every fault stops the robot and becomes the outcome."""
        m = self.motion
        try:
            res = m.start_episode()
        except Abort as exc:  # the robot's start pose itself is bad
            res = m.res
            res.outcome, res.fault = str(exc), exc.kind.value
            m.stop()
            return res
        res.extra["strategy"] = self.strategy.name
        res.extra["start_time_s"] = m.t_start_s  # the robot's clock when the episode began
        try:
            outcome = body(m)
            res.outcome, res.success = outcome, True
        except Abort as exc:
            res.outcome, res.fault = str(exc), exc.kind.value
            m.log(f"abort ({exc.kind.value}): {exc}")
            m.stop()
            if exc.retract:
                m.retract()
        except Exception as exc:  # the robot link or a sensor raised: stop, back away, report
            kind = FaultKind(getattr(exc, "fault", FaultKind.ROBOT_ERROR.value))
            what = "sensor fault" if kind is FaultKind.SENSOR else "robot error"
            res.outcome = f"{what} in phase {m.phase.value}: {type(exc).__name__}: {exc}"
            res.fault = kind.value
            m.log(f"abort ({kind.value}): {exc}")
            m.stop()
            if getattr(exc, "retract", True):
                m.retract()
        finally:
            m.end_episode()
            m.stop()
            t = m._robot_time() - getattr(m, "t_start_s", 0.0)
            res.robot_time_s = t if math.isfinite(t) else 0.0  # this episode's duration
        return res

    # --- the sequence ---------------------------------------------------------------------------
    def _approach(self, m: MotionLayer, tilt_deg: float) -> None:
        """Touch off if needed, go to the approach pose (lift first), tare there in free air."""
        cfg = self.cfg
        if m.surface_z_mm is None:
            m.begin(Phase.TOUCH_OFF)
            m.touch_off()
        m.begin(Phase.APPROACH)
        surf = m.surface()
        # the tilted peg's lowest rim point sits r sin(tilt) below the cap centre
        z_top = surf + cfg.approach_height_mm + self.peg.radius_mm * math.sin(math.radians(tilt_deg))
        p = m.commanded
        if p.z_mm < z_top:
            m.move_to(p.moved(z_mm=z_top))
        m.move_to(m.commanded.moved(z_mm=z_top, tilt_deg=tilt_deg, azimuth_deg=0.0),
                  turn_speed_deg_s=cfg.approach_turn_deg_s)
        m.begin(Phase.TARE)
        m.do_tare()

    def _search_and_insert(self, m: MotionLayer) -> None:
        cfg, res = self.cfg, m.res
        m.tube_axis_deg = (0.0, 0.0)
        while True:
            self.strategy.plan(m)
            tilt = self.strategy.search_tilt_deg(cfg)
            self._approach(m, tilt)
            m.begin(Phase.DESCEND)
            if not m.guarded_descent(tilted=tilt > 0, tilt_deg=tilt):
                res.entered_without_touching = True
                m.log("the peg entered without touching the tube: releasing it into the hole")
                if tilt > 0:
                    m.begin(Phase.STRAIGHTEN)
                    m.straighten(force_control=False)
                break
            res.searches += 1
            allowed = self.strategy.max_searches(cfg)
            if res.searches > allowed:
                raise Abort(f"hole not found after {allowed} searches", FaultKind.NOT_FOUND)
            m.begin(Phase.SETTLE)
            m.hold_force(cfg.settle_time_s)
            if self.strategy.find_hole(m):
                break
            m.log("moved more than the peg radius without finding the hole: searching again")
        m.begin(Phase.INSERT)
        m.insert()

    def _known_hole(self, m: MotionLayer) -> None:
        """Guarded move to the remembered hole, and insert; search instead if it hits the surface."""
        cfg = self.cfg
        assert m.known_hole_xy_mm is not None
        hx, hy = m.known_hole_xy_mm
        m.begin(Phase.KNOWN_HOLE)
        m.log(f"going to the remembered hole at ({hx:.3f}, {hy:.3f}) mm")
        z = m.surface() + cfg.approach_height_mm
        p = m.commanded
        m.move_to(p.moved(z_mm=max(p.z_mm, z)))
        m.move_to(ToolPose(hx, hy, z, *m.tube_axis_deg))
        m.do_tare()
        if m.guarded_descent(tilted=False):
            m.log("the guarded move hit the tube surface: the remembered hole is wrong, searching")
            m.known_hole_xy_mm = None
            self._search_and_insert(m)
            return
        m.res.used_known_hole = True
        m.begin(Phase.INSERT)
        m.insert()

    def _prove(self, m: MotionLayer) -> str:
        """Check the evidence of the insertion; returns the outcome or raises Abort(not proven)."""
        cfg, ev = self.cfg, m.res.evidence
        depth = ev.get("depth_below_surface_mm", math.nan)
        if not depth >= cfg.insert_depth_mm - 0.1:
            raise Abort(f"not proven: the peg is {depth:.3f} mm below the surface, "
                        f"{cfg.insert_depth_mm:g} mm required", FaultKind.NOT_PROVEN)
        direction = m.res.hole_direction_deg if m.res.hole_direction_deg is not None else 0.0
        m.verify_walls(direction)
        ev["proven"] = True
        m.known_hole_xy_mm = (m.commanded.x_mm, m.commanded.y_mm)
        notes = []
        if m.res.entered_without_touching:
            notes.append("entered without touching")
        if ev.get("entered_during_rotation"):
            notes.append("slipped in during the rotation")
        if m.res.used_known_hole:
            notes.append("remembered hole")
        if ev.get("depth_reference") == "given":
            notes.append("depth from the given surface height")
        return "inserted" + (f" ({'; '.join(notes)})" if notes else "")
