"""The control loop: the one owner of the robot, with every check under every cycle.

A :class:`Cycle` commands a set-point, lets the robot run one period, reads it back and judges
the reading, in this order, every cycle (:meth:`Cycle.step`):

1. the set-point: finite, not too fast, not too tilted, inside the workspace (:class:`CommandLimits`);
2. the command goes out (and the loop's timing is recorded, :class:`LoopTimer`);
3. the robot's clock advances (:class:`ClockMonitor`), the episode's wall-clock deadline holds
   (:class:`WallDeadline`);
4. the measured pose is finite, follows the commands (:class:`TrackingMonitor`), stays inside;
5. the wrench is finite (raw and filtered), fresh (:class:`WrenchAge`: a stale one holds the
   set-point for a cycle), not frozen (:class:`FrozenDetector`); the tare is subtracted, one- and
   two-reading spikes are held back (:class:`SpikeGuard`);
6. the cycle is traced; the force limit holds (:class:`ForceLimit`); the search's time budget
   (:class:`SearchBudget`).

A motion primitive (:mod:`pegtube.control.primitives`) is a generator that yields set-points and
receives each cycle's checked :class:`Reading`; :meth:`Cycle.run` drives it and returns what it
returns (the shape of libfranka's motion callbacks). Primitives compose with ``yield from``.
Nothing else commands the robot; the retract runs on :meth:`Cycle.run_basic`, the checks that
still make sense while backing away from a fault.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Generator
from typing import Any, TypeVar

import numpy as np

from pegtube.control import offloop
from pegtube.control.calibration import GravityModel, Tare
from pegtube.control.config import InsertionConfig
from pegtube.control.force import Admittance
from pegtube.control.outcome import Abort, EpisodeResult, FaultKind, PhaseRecord
from pegtube.control.phase import AFTER_SEARCH, PHASE_IDS, Phase
from pegtube.control.reading import TRACE_KEYS, Reading
from pegtube.control.realtime import LoopTimer
from pegtube.control.record import NO_RECORDER, Recorder
from pegtube.control.robot import Robot, ToolPose, link_step_limits, rot_from_tool, waits_for_controller
from pegtube.control.safety import (
    ClockMonitor,
    CommandLimits,
    ForceLimit,
    FrozenDetector,
    SearchBudget,
    SpikeGuard,
    TrackingMonitor,
    WallDeadline,
    WrenchAge,
    check_pose_finite,
    check_wrench_finite,
)
from pegtube.errors import PegtubeError

T = TypeVar("T")
R = TypeVar("R")
#: a motion primitive: yields set-points, receives the checked reading of each, returns T
Motion = Generator[ToolPose, Reading, T]


class Cycle:
    """The robot, the checks, the trace, the phases and the loop's clock of an episode.

    Args:
        robot: the robot (simulated or real); config: the procedure and its limits.
        log: called with every log line.

    Raises:
        PegtubeError: if the robot's period is not a number in (0, 1) s.
    """

    def __init__(self, robot: Robot, config: InsertionConfig,
                 log: Callable[[str], None] | None = None) -> None:
        period = robot.period_s
        if not (isinstance(period, int | float) and math.isfinite(period) and 0.0 < period < 1.0):
            raise PegtubeError(f"robot.period_s={period!r}: allowed 0 < period < 1 s")
        self.robot, self.cfg = robot, config
        self.period_s = float(period)
        #: the robot's clock waits for us (a simulator): long work is done in place, else off the loop
        self.in_place = waits_for_controller(robot)
        self._log_cb = log
        #: what every cycle and event is told to (an episode log); it never makes the loop wait
        self.recorder: Recorder = NO_RECORDER
        self.res = EpisodeResult()
        self.phase = Phase.TARE
        self.timer = LoopTimer(self.period_s)
        # the F/T calibration, kept from episode to episode
        self.tare: Tare | None = None
        self.tare_pose: ToolPose | None = None
        self.gravity: GravityModel | None = None

    # --- the episode -------------------------------------------------------------------------------
    def start_episode(self) -> EpisodeResult:
        """A fresh result, fresh checks, from the pose the robot is at now."""
        s = self.cfg.safety
        self.res = EpisodeResult()
        self.timer = LoopTimer(self.period_s).start()
        self.trace: dict[str, list[float]] = {k: [] for k in TRACE_KEYS}
        self.res.trace = self.trace
        self.phase = Phase.TARE
        self.clock = ClockMonitor(s.clock_stall_cycles)
        self.tracking = TrackingMonitor(s.track_tol_mm, s.track_tol_deg, s.track_lag_cycles, s.track_cycles)
        self.frozen = FrozenDetector(s.frozen_samples)
        self.frozen.armed = self.tare is not None and self.frozen_armed(self.tare)
        self.spikes = SpikeGuard(s.spike_jump_n)
        self.force_limit = ForceLimit(s.force_limit_n)
        self.deadline = WallDeadline(s.episode_wall_timeout_s)
        self.wrench_age = WrenchAge(s.max_wrench_age_s, self.period_s)
        self.t_start_s = self.robot_time()
        self.search_budget = SearchBudget(self.cfg.max_search_time_s, self.t_start_s, AFTER_SEARCH)
        start = self.robot.read_pose()
        check_pose_finite(start, "start pose")
        self.start_pose = start
        self.cmd = start
        self.last = start
        self.tracking.reset(start)
        return self.res

    @property
    def max_step(self) -> tuple[float, float]:
        """The most a set-point may change in one cycle on this robot, (mm, deg): its link's guard
        cuts a longer step (a link knows it once connected; a simulated cell cuts nothing)."""
        return link_step_limits(self.robot)

    def set_floor(self, floor_z_mm: float) -> None:
        """The workspace box: centred on the start pose, from ``floor_z_mm`` up."""
        self.limits = CommandLimits(self.cfg.safety, self.start_pose, floor_z_mm, self.period_s)

    def frozen_armed(self, tare: Tare) -> bool:
        """The frozen-sensor check is on for every sensor that must show noise (the tare refused one
        whose readings never changed), else only for one that showed some."""
        return self.cfg.safety.require_sensor_noise or tare.force_noise_n > FROZEN_ARM_NOISE_N

    def begin(self, phase: Phase) -> None:
        self.end_phase()
        self.phase = phase
        t = self.robot_time()
        self.res.phases.append(PhaseRecord(phase.value, t))
        self.recorder.note("phase", t, {"phase": phase.value})

    def end_phase(self) -> None:
        if self.res.phases and math.isnan(self.res.phases[-1].end_s):
            self.res.phases[-1].end_s = self.robot_time()

    def end_episode(self) -> None:
        """Close the last phase and record how the loop kept time."""
        self.end_phase()
        self.res.loop = {**self.timer.stop().to_dict(), "clock_waits": waits_for_controller(self.robot)}

    def robot_time(self) -> float:
        """The robot's clock [s]; nan if it cannot be read or is not finite."""
        try:
            t = float(self.robot.time_s())
        except Exception:
            return math.nan
        return t if math.isfinite(t) else math.nan

    def log(self, msg: str) -> None:
        t = self.robot_time()
        line = f"[{t:7.3f} s] {self.phase.value:10s} {msg}"
        self.res.log.append(line)
        self.recorder.note("event", t, {"phase": self.phase.value, "text": msg})
        if self._log_cb is not None:
            self._log_cb(line)

    def time_budget(self, nominal_s: float) -> float:
        """Robot-time deadline of a motion of nominal duration ``nominal_s``."""
        return self.robot_time() + self.cfg.safety.timeout_factor * nominal_s + 2.0

    def check_time(self, t_end: float) -> None:
        if self.robot_time() > t_end:
            raise Abort(f"timeout in phase {self.phase.value}", FaultKind.TIMEOUT)

    # --- running motions ------------------------------------------------------------------------------
    def run(self, motion: Motion[T]) -> T:
        """Drive a primitive: step each set-point it yields, send it the reading; its result."""
        return _drive(motion, self.step)

    def run_basic(self, motion: Generator[ToolPose, ToolPose, T]) -> T:
        """Drive a primitive on :meth:`step_basic` (the retract): it receives the measured pose."""
        return _drive(motion, self.step_basic)

    # --- one cycle ------------------------------------------------------------------------------------
    def step(self, target: ToolPose) -> Reading:
        """Command ``target`` for one cycle, read back, check everything; the guarded reading."""
        self.limits.check(self.cmd, target)
        self.send(target)
        r = self.sense()
        while r is None:  # a stale wrench: hold the set-point until a fresh sample (or the limit)
            self.send(self.cmd)
            r = self.sense()
        self.search_budget.check(self.robot_time, self.phase.value)
        return r

    def step_basic(self, target: ToolPose) -> ToolPose:
        """One cycle with the checks that make sense while backing away from a fault: the
        set-point's limits, the clock, a finite pose. Nothing is traced."""
        self.limits.check(self.cmd, target)
        self.send(target)
        t = float(self.robot.time_s())
        self.clock.update(t)
        m = self.robot.read_pose()
        check_pose_finite(m)
        self.last = m
        self.recorder.pose_only(t, m, self.cmd)
        return m

    def admittance(self, force_n: float, max_speed_mm_s: float, integral: bool = True) -> Admittance:
        """The z force loop toward ``force_n`` with the configuration's damping (and integral time,
        unless ``integral`` is False), its speed capped at ``max_speed_mm_s``."""
        return Admittance(force_n, self.cfg.admittance_damping_n_s_per_mm,
                          self.cfg.admittance_integral_time_s if integral else None, max_speed_mm_s)

    def hold_while(self, fn: Callable[..., Any], args: tuple[Any, ...], kwargs: dict[str, Any], *,
                   what: str, contact: bool, timeout_s: float = 30.0) -> Motion[Any]:
        """``fn(*args, **kwargs)`` in the off-loop worker process while every cycle holds the
        set-point (under the force loop if ``contact``: the peg rests on the part), with all the
        checks; the answer, or the exception ``fn`` raised, when it is ready. The cycles held are
        counted in ``res.extra["held_cycles"]``.

        Raises:
            Abort: (timeout) when no answer came within ``timeout_s`` of this PC's clock.
        """
        fut = offloop.submit(fn, *args, **kwargs)
        t_end = time.monotonic() + timeout_s
        adm = self.admittance(self.cfg.contact_force_n, 5.0)
        p = self.cmd
        z = p.z_mm
        held = 0
        while not fut.done():
            if time.monotonic() > t_end:
                fut.cancel()
                raise Abort(f"timeout: {what} took longer than {timeout_s:g} s", FaultKind.TIMEOUT)
            r = yield p.moved(z_mm=z)
            held += 1
            if contact:
                z += adm.dz_mm(r.fz_guarded, self.period_s, r.fz)
        self.res.extra["held_cycles"] = self.res.extra.get("held_cycles", 0) + held
        return fut.result()

    def hold_free(self) -> None:
        """One cycle holding the set-point with the force checks off (a calibration in free air:
        the force is what is measured); the rest of the checks and the trace as always."""
        self.send(self.cmd)
        self.sense(check_force=False)

    def send(self, target: ToolPose) -> None:
        """Command ``target`` and let the robot run one period."""
        self.robot.command(target)
        self.tracking.commanded(target)
        self.cmd = target
        self.timer.tick(self.phase.value)
        self.robot.cycle()
        self.timer.tock()

    def sense(self, check_force: bool = True) -> Reading | None:
        """Read and check one cycle; None when the wrench is stale (the caller holds)."""
        t = float(self.robot.time_s())
        self.clock.update(t)
        self.deadline.check(self.phase.value)
        m = self.robot.read_pose()
        check_pose_finite(m)
        self.tracking.measured(m)
        self.limits.check_inside(m, "measured pose")
        raw_w = self.robot.read_wrench(filtered=False)
        filt_w = self.robot.read_wrench(filtered=True)
        check_wrench_finite(raw_w, "raw F/T reading")
        check_wrench_finite(filt_w, "filtered F/T reading")
        fresh = self.wrench_age.check(raw_w, filt_w)
        self.frozen.update(raw_w, self.period_s)
        bias = self.bias(m)
        raw_read, filt_read = raw_w.as_array(), filt_w.as_array()
        raw = raw_read - bias
        force = filt_read - bias
        guarded = self.spikes.filter(force) if check_force else force
        self.res.path_length_mm += math.dist((m.x_mm, m.y_mm, m.z_mm),
                                             (self.last.x_mm, self.last.y_mm, self.last.z_mm))
        self.last = m
        fmag = float(np.linalg.norm(force[:3]))
        if check_force:
            self.res.peak_force_n = max(self.res.peak_force_n, fmag)
        self._record(t, m, raw, force)
        self.recorder.cycle(t, m, self.cmd, raw_read, filt_read, bias, self.phase.value)
        if check_force:
            self.force_limit.check(fmag, self.phase.value)
        if not fresh:
            return None
        return Reading(m, force, guarded, raw, t)

    def _record(self, t: float, m: ToolPose, raw: np.ndarray, force: np.ndarray) -> None:
        tr = self.trace
        tr["time_s"].append(t)
        tr["x_mm"].append(m.x_mm)
        tr["y_mm"].append(m.y_mm)
        tr["z_mm"].append(m.z_mm)
        tr["tilt_deg"].append(m.tilt_deg)
        tr["azimuth_deg"].append(m.azimuth_deg)
        tr["fz_raw_n"].append(float(raw[2]))
        tr["fz_filtered_n"].append(float(force[2]))
        tr["phase"].append(float(PHASE_IDS[self.phase.value]))

    def bias(self, pose: ToolPose) -> np.ndarray:
        """What the tare and the gravity model subtract at this pose, shape (6,)."""
        if self.tare is None:
            return np.zeros(6)
        if self.gravity is None or self.tare_pose is None:
            return self.tare.bias
        R = rot_from_tool(pose.tilt_deg, pose.azimuth_deg)
        R0 = rot_from_tool(self.tare_pose.tilt_deg, self.tare_pose.azimuth_deg)
        return self.tare.bias + self.gravity.predict(R) - self.gravity.predict(R0)

    def last_fz(self) -> float:
        """The last traced filtered Fz [N] (0 before any)."""
        return self.trace["fz_filtered_n"][-1] if self.trace["fz_filtered_n"] else 0.0

    def stop(self) -> None:
        """Ask the robot to hold (best effort)."""
        try:
            self.robot.stop()
        except Exception as exc:
            self.log(f"robot stop failed: {exc}")


#: a sensor that need not show noise (``require_sensor_noise = false``: a noiseless simulated one)
#: arms the frozen-sensor check only if its tare spread exceeds this [N]: below it is arithmetic
FROZEN_ARM_NOISE_N = 1e-4


def _drive(motion: Generator[ToolPose, R, T], step: Callable[[ToolPose], R]) -> T:
    """Step each set-point ``motion`` yields, send it what ``step`` returns; its result."""
    try:
        target = next(motion)
    except StopIteration as done:
        return done.value
    while True:
        answer = step(target)
        try:
            target = motion.send(answer)
        except StopIteration as done:
            return done.value
