"""The paper's Algorithm III.2: the sequence of an episode, on :class:`~pegtube.control.motions.Motions`.

Phases: tare, (touch-off), approach, guarded descent, settle, the strategy's search (for the
paper's method: tilted rotation recording (alpha, z, wrench), locate, straighten, advance until
the force drops), insert, and the proof of insertion. The checks of the paper's Sec. IV are here:

* re-search when the peg has moved more than its radius without finding the hole;
* a peg that enters without touching is released into the hole, with no search;
* a found hole location is remembered. The next peg goes straight there with a guarded move, and
  the search starts again if that move hits the tube surface.

The safety checks (force limit, sensor health, tracking, workspace, clocks) run under every cycle
in :class:`~pegtube.control.cycle.Cycle`. An episode returns an
:class:`~pegtube.control.outcome.EpisodeResult`; it says "inserted" only with evidence, and any
fault, including an exception from the robot, ends in a stop, a retract where that is safe, and a
failed result that names the reason.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import asdict, dataclass
from typing import Any

from pegtube.control.calibration import GravityModel
from pegtube.control.config import InsertionConfig
from pegtube.control.grasp import GraspCorrected, GraspEstimate, first_harmonic, solve_grasp
from pegtube.control.motions import Motions
from pegtube.control.outcome import Abort, EpisodeResult, FaultKind
from pegtube.control.phase import PHASE_IDS, Phase
from pegtube.control.record import NO_RECORDER, Recorder
from pegtube.control.robot import Robot, ToolPose
from pegtube.control.strategies import DepthStrategy, SearchStrategy
from pegtube.control.warmup import Prepared, prepare, prepare_process
from pegtube.geometry import Peg, Tube

#: the two search tilts of a grasp calibration [deg]: far enough apart to separate offset and tilt
GRASP_TILTS_DEG = (7.5, 15.0)


@dataclass(frozen=True)
class Status:
    """Where a running episode is, for progress and feedback (cheap to ask every cycle).

    Attributes:
        phase: the phase's name; robot_time_s: the robot's clock at the last cycle [s].
        fz_n: the last filtered Fz [N]; z_mm: the last measured cap-centre height [mm] (nan before
            the first cycle).
    """

    phase: str
    robot_time_s: float
    fz_n: float
    z_mm: float


class InsertionController:
    """Runs the search-and-insert procedure on any :class:`~pegtube.control.robot.Robot`.

    Args:
        robot: the robot (simulated or real).
        peg, tube: the parts (for localization, the geometry checks and the proof).
        config: the procedure and its limits (validated on construction).
        log: called with every log line (e.g. ``print``); lines are also kept in the result.
        strategy: the search strategy (default: the paper's depth method with ``config.method``).
        recorder: what every cycle and event is told to (an episode log, :class:`pegtube.logs.EpisodeLog`).

    Raises:
        PegtubeError: on a peg that does not fit the tube, a robot with a bad period, or speeds
            beyond the force budget.
    """

    def __init__(self, robot: Robot, peg: Peg, tube: Tube, config: InsertionConfig | None = None,
                 log: Callable[[str], None] | None = None, strategy: SearchStrategy | None = None,
                 recorder: Recorder | None = None) -> None:
        self.cfg = config or InsertionConfig()
        self.motion = Motions(robot, peg, tube, self.cfg, log)
        self.motion.cycle.recorder = recorder or NO_RECORDER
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

    def status(self) -> Status:
        """The running episode's phase and last reading."""
        c = self.motion.cycle
        tr = getattr(c, "trace", None)
        if not tr or not tr["time_s"]:
            return Status(c.phase.value, math.nan, 0.0, math.nan)
        return Status(c.phase.value, tr["time_s"][-1], tr["fz_filtered_n"][-1], tr["z_mm"][-1])

    def rotation_so_far(self) -> tuple[list[float], list[float]]:
        """The rotation's (azimuth [deg], depth below the surface in use [mm]) samples so far."""
        m = self.motion
        tr = getattr(m.cycle, "trace", None)
        if not tr:
            return [], []
        rotate_id = float(PHASE_IDS[Phase.ROTATE.value])
        surf = m.state.surface_z_mm if m.state.surface_z_mm is not None else 0.0
        rows = [k for k, ph in enumerate(tr["phase"]) if ph == rotate_id]
        return [float(tr["azimuth_deg"][k]) for k in rows], [float(tr["z_mm"][k] - surf) for k in rows]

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
        """One peg: search (unless a hole is remembered), insert and prove it.

        With ``grasp_calibration_xy_mm`` the grasp is measured there first, and the episode runs
        on the robot shown as its peg; the calibration's robot time is
        ``extra["grasp_calibration_s"]``, its estimate ``extra["grasp_estimate"]``.
        """
        self._prepared_process()
        spot = self.cfg.grasp_calibration_xy_mm
        grasp: dict[str, Any] = {}
        if spot is not None:
            est, cal = self.calibrate_grasp((float(spot[0]), float(spot[1])))
            if not cal.success:
                cal.outcome = f"the grasp calibration failed: {cal.outcome}"
                return cal
            self.motion.cycle.robot = GraspCorrected(self.robot, est)
            grasp = {"grasp_estimate": asdict(est), "grasp_calibration_s": cal.robot_time_s}

        def body(m: Motions) -> str:
            m.tare()
            if m.known_hole_xy_mm is not None:
                self._known_hole(m)
            else:
                self._search_and_insert(m)
            return self._prove(m)

        try:
            res = self._episode(body)
        finally:
            self.motion.cycle.robot = self.robot
        res.extra.update(grasp)
        return res

    def measure_profile(self) -> EpisodeResult:
        """Approach, touch down tilted and record one revolution; no localization, no insertion.

        For calibration and for comparing depth and force signals (the paper's Fig. 7).
        ``success`` is True when a full profile was recorded.
        """
        self._prepared_process()

        def body(m: Motions) -> str:
            m.tare()
            self._approach(m, self.cfg.tilt_deg)
            if not m.descend(tilted=True):
                raise Abort("the peg entered the hole without touching: no profile to record",
                            FaultKind.NOT_FOUND)
            m.settle(self.cfg.settle_time_s)
            m.rotate()
            return "profile recorded"

        return self._episode(body)

    def calibrate_grasp(self, spot_xy_mm: tuple[float, float],
                        tilts_deg: tuple[float, float] = GRASP_TILTS_DEG,
                        ) -> tuple[GraspEstimate, EpisodeResult]:
        """Measure how the gripper holds the peg (:mod:`pegtube.control.grasp`): at ``spot_xy_mm``,
        a flat spot of the part clear of the hole (the whole tilted rim on the face), a tilted turn
        at each of two tilts; their first harmonics give the grasp. Once per grasp; then run the
        episodes on ``GraspCorrected(robot, estimate)``.

        Returns:
            The estimate and the calibration's own result (its profiles, phases and log; it
            fails, and the estimate is a perfect grasp, if a turn could not be made).
        """
        self._prepared_process()
        turns: list[dict[str, list[float]]] = []

        def body(m: Motions) -> str:
            m.tare()
            p = m.commanded
            m.move_to(ToolPose(p.x_mm, p.y_mm, p.z_mm, 0.0, 0.0))
            for tilt in tilts_deg:
                self._approach(m, tilt)
                m.move_to(m.commanded.moved(x_mm=spot_xy_mm[0], y_mm=spot_xy_mm[1]))
                if not m.descend(tilted=True, tilt_deg=tilt):
                    raise Abort("the peg met no face at the calibration spot: give a flat spot of the "
                                "part", FaultKind.NO_CONTACT)
                m.settle(self.cfg.settle_time_s)
                turns.append(dict(m.rotate()))
            m.approach(0.0)
            m.move_to(m.commanded.moved(x_mm=p.x_mm, y_mm=p.y_mm))
            return "grasp measured"

        res = self._episode(body)
        if len(turns) < 2:
            return GraspEstimate((0.0, 0.0), 0.0, 0.0), res
        h = [first_harmonic(t["alpha_deg"], t["depth_mm"]) for t in turns]
        est = solve_grasp(h[0], tilts_deg[0], h[1], tilts_deg[1], self.peg.radius_mm)
        res.extra["grasp_estimate"] = asdict(est)
        self.motion.log(est.describe())
        return est, res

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
            m.tare()
            g = m.calibrate_gravity(tilt_deg if tilt_deg is not None else self.cfg.tilt_deg)
        finally:
            m.cycle.end_episode()
            m.cycle.stop()
        res.success, res.outcome = True, "calibrated"
        return g

    def _episode(self, body: Callable[[Motions], str]) -> EpisodeResult:
        """Run ``body`` as one episode: every fault stops the robot and becomes the outcome."""
        m, c = self.motion, self.motion.cycle
        try:
            res = m.start_episode()
        except Abort as exc:  # the robot's start pose itself is bad
            res = m.res
            res.outcome, res.fault = str(exc), exc.kind.value
            c.stop()
            return res
        res.extra["strategy"] = self.strategy.name
        res.extra["start_time_s"] = c.t_start_s  # the robot's clock when the episode began
        # what the episode ran on, so that a saved result can be drawn again (pegtube report)
        res.extra["parts"] = {"peg": asdict(self.peg), "tube": asdict(self.tube),
                              "tilt_deg": self.cfg.tilt_deg}
        c.recorder.note("episode", c.t_start_s, {"event": "start", "strategy": self.strategy.name,
                                                 **res.extra["parts"]})
        try:
            res.outcome = body(m)
            res.success = True
        except Abort as exc:
            res.outcome, res.fault = str(exc), exc.kind.value
            c.recorder.note("safety", c.robot_time(), {"fault": exc.kind.value, "message": str(exc),
                                                       "phase": c.phase.value})
            m.log(f"abort ({exc.kind.value}): {exc}")
            c.stop()
            if exc.retract:
                m.retract()
        except Exception as exc:  # the robot link or a sensor raised: stop, back away, report
            kind = FaultKind(getattr(exc, "fault", FaultKind.ROBOT_ERROR.value))
            what = "sensor fault" if kind is FaultKind.SENSOR else "robot error"
            res.outcome = f"{what} in phase {c.phase.value}: {type(exc).__name__}: {exc}"
            res.fault = kind.value
            c.recorder.note("safety", c.robot_time(), {"fault": kind.value, "message": res.outcome,
                                                       "phase": c.phase.value})
            m.log(f"abort ({kind.value}): {exc}")
            c.stop()
            if getattr(exc, "retract", True):
                m.retract()
        finally:
            c.end_episode()
            c.stop()
            t = c.robot_time() - c.t_start_s
            res.robot_time_s = t if math.isfinite(t) else 0.0  # this episode's duration
            c.recorder.note("episode", c.robot_time(), {"event": "end", "success": res.success,
                                                        "outcome": res.outcome, "fault": res.fault})
        return res

    # --- the sequence ---------------------------------------------------------------------------
    def _approach(self, m: Motions, tilt_deg: float) -> None:
        """Touch off if needed, go to the approach pose (lift first), tare there in free air."""
        if m.state.surface_z_mm is None:
            m.touch_off()
        m.approach(tilt_deg)
        m.tare()

    def _search_and_insert(self, m: Motions) -> None:
        cfg, res = self.cfg, m.res
        m.reset_tube_axis()
        while True:
            self.strategy.plan(m)
            tilt = self.strategy.search_tilt_deg(cfg)
            self._approach(m, tilt)
            if not m.descend(tilted=tilt > 0, tilt_deg=tilt):
                res.entered_without_touching = True
                m.log("the peg entered without touching the tube: releasing it into the hole")
                if tilt > 0:
                    m.straighten(force_control=False)
                break
            allowed = self.strategy.max_searches(cfg)
            if res.searches >= allowed:  # touched down again after the last search allowed
                raise Abort(f"hole not found after {allowed} searches", FaultKind.NOT_FOUND)
            res.searches += 1
            m.settle(cfg.settle_time_s)
            if self.strategy.find_hole(m):
                break
            m.log("moved more than the peg radius without finding the hole: searching again")
        m.insert()

    def _known_hole(self, m: Motions) -> None:
        """Guarded move to the remembered hole, and insert; search instead if it hits the surface."""
        assert m.known_hole_xy_mm is not None
        m.go_to_hole(m.known_hole_xy_mm)
        m.tare(in_phase=False)
        if m.descend(tilted=False, in_phase=False):
            m.log("the guarded move hit the tube surface: the remembered hole is wrong, searching")
            m.known_hole_xy_mm = None
            self._search_and_insert(m)
            return
        m.res.used_known_hole = True
        m.insert()

    def _prove(self, m: Motions) -> str:
        """Check the evidence of the insertion; returns the outcome or raises Abort(not proven)."""
        cfg, ev = self.cfg, m.evidence
        depth = ev.depth_below_surface_mm if ev.depth_below_surface_mm is not None else math.nan
        if not depth >= cfg.insert_depth_mm - 0.1:
            raise Abort(f"not proven: the peg is {depth:.3f} mm below the surface, "
                        f"{cfg.insert_depth_mm:g} mm required", FaultKind.NOT_PROVEN)
        direction = m.res.hole_direction_deg if m.res.hole_direction_deg is not None else 0.0
        m.verify_walls(direction)
        ev.proven = True
        m.known_hole_xy_mm = (m.commanded.x_mm, m.commanded.y_mm)
        notes = []
        if m.res.entered_without_touching:
            notes.append("entered without touching")
        if ev.entered_during_rotation:
            notes.append("slipped in during the rotation")
        if m.res.used_known_hole:
            notes.append("remembered hole")
        if ev.depth_reference == "given":
            notes.append("depth from the given surface height")
        return "inserted" + (f" ({'; '.join(notes)})" if notes else "")
