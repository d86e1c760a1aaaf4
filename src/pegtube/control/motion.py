"""The motion layer: the one owner of the robot, with the safety checks under every cycle.

:class:`MotionLayer` holds the robot, the force loop, the F/T calibration, the recorder, the
limits and the current :class:`Phase`. Its primitives (move, tare, guarded descent, hold force,
rotate and record, straighten, advance, spiral, touch, insert, verify the walls, retract) are
the only code that commands the robot. Every cycle goes through :meth:`MotionLayer.step`, which

* refuses a non-finite, too fast, too tilted or out-of-workspace set-point;
* checks that the robot's clock advances and the wall-clock deadline is not passed;
* checks that the measured pose is finite and follows the commanded one;
* checks that the wrench is finite, fresh (holding still while it is stale) and not frozen;
* subtracts the tare, rejects spikes, and enforces the force limit;
* records the cycle.

Strategies (:mod:`pegtube.control.strategies`) and the sequencer
(:mod:`pegtube.control.insertion`) use the primitives; nothing else talks to the robot.
"""

from __future__ import annotations

import math
import time
from collections import deque
from collections.abc import Callable, Generator
from dataclasses import dataclass
from enum import StrEnum
from typing import Any

import numpy as np

from pegtube.control import offloop
from pegtube.control.arcstop import ArcStop
from pegtube.control.calibration import GravityModel, Tare, tare_from_samples
from pegtube.control.config import InsertionConfig
from pegtube.control.force import Admittance
from pegtube.control.outcome import Abort, EpisodeResult, FaultKind, PhaseRecord
from pegtube.control.realtime import LoopTimer
from pegtube.control.robot import Robot, ToolPose, rot_from_tool, tool_axis, waits_for_controller
from pegtube.control.safety import (
    ClockMonitor,
    CommandLimits,
    ForceBudget,
    FrozenDetector,
    SpikeGuard,
    TrackingMonitor,
    axis_angle_deg,
    check_pose_finite,
    check_wrench_finite,
)
from pegtube.errors import PegtubeError
from pegtube.geometry import Peg, Tube, depth_at
from pegtube.geometry.parts import check_fit


class Phase(StrEnum):
    """The phases of an episode (recorded per cycle in the trace as their index)."""

    TARE = "tare"
    TOUCH_OFF = "touch-off"
    APPROACH = "approach"
    DESCEND = "descend"
    SETTLE = "settle"
    ROTATE = "rotate"
    LOCATE = "locate"
    STRAIGHTEN = "straighten"
    ADVANCE = "advance"
    SPIRAL = "spiral"
    TOUCH = "touch"
    KNOWN_HOLE = "known-hole"
    INSERT = "insert"
    VERIFY = "verify"
    RETRACT = "retract"
    CALIBRATE = "calibrate"


PHASE_IDS: dict[str, int] = {p.value: i for i, p in enumerate(Phase)}
_AFTER_SEARCH = frozenset({Phase.INSERT, Phase.VERIFY, Phase.RETRACT})  # not cut by a search budget
_TOUCH_CYCLES = 2  # consecutive readings above the touch force that count as contact
DROP_CONFIRM_S = 0.036  # the force must stay low this long to count as the drop (3 cycles at 83 Hz)
DROP_SINK_MM = 0.05  # ... and the peg sink this far below its height on the face (2x the 5 N sag)
_WALL_CYCLES = 2  # consecutive readings that count as meeting a wall
#: with ``prove_while_inserting`` the wall probes start once the peg is this far into the bore:
#: its side is then inside the bore's wall, which the probes must meet
PROVE_FROM_DEPTH_MM = 3.0
#: a peg this close to the axis (a fraction of r), or with no fitted offset (the fit fails mostly
#: there: the cap sits in the bore's mouth), straightens in no less than this: quicker, its rim
#: meets the bore's edge as it drops into the mouth (0.3 s jammed a start 0.79 mm out at 38.6 N,
#: 1 in 200; 0.6 s inserted it)
NEAR_AXIS_FRAC = 0.25
NEAR_AXIS_STRAIGHTEN_S = 0.6
#: a sensor that need not show noise (``require_sensor_noise = false``: a noiseless simulated one)
#: arms the frozen-sensor check only if its tare spread exceeds this [N]: below it is arithmetic
FROZEN_ARM_NOISE_N = 1e-4
#: the advance moves fast toward a fitted hole position only on an estimate this confident: fast
#: over the hole (a wrong estimate's path crossing it), the peg drops in and meets the far wall at
#: the fast speed (NIST 4 mm plate: 38.4 N true at 10 mm/s, a confident fit 8.1 mm away)
FAST_MIN_CONFIDENCE = 0.9


def _known_sigma_mm(sigma_mm: float | None) -> float:
    """An estimate's position sigma, 0 when it gives none (or a non-finite one)."""
    return sigma_mm if sigma_mm is not None and math.isfinite(sigma_mm) else 0.0


TRACE_KEYS = ("time_s", "x_mm", "y_mm", "z_mm", "tilt_deg", "azimuth_deg", "fz_raw_n", "fz_filtered_n",
              "phase")


@dataclass(frozen=True)
class Reading:
    """One cycle as the controller sees it: the measured pose and the tared, spike-free wrench.

    The force limit uses ``force`` as it is, and so does the force loop where fast force changes
    are physical (the rotation over the cusp, the insertion): holding a real fast rise back would
    let it grow. Decisions (contact, jam, wall) and the force loop on the flat face (settle,
    straighten, advance, spiral) use ``guarded``; the loss of contact (the drop) needs both low,
    :attr:`fz_low`. From ``guarded``, spikes of one or two readings are removed: a spike fed to
    the loop there lifts the peg off the face for long enough to fake the force drop over the hole.

    Attributes:
        pose: measured tool pose.
        force: filtered wrench minus the tare, shape (6,) [N, N m].
        guarded: the same with spikes of one or two readings rejected (:class:`SpikeGuard`).
        raw: raw wrench minus the tare, shape (6,).
        time_s: robot time [s].
    """

    pose: ToolPose
    force: np.ndarray
    guarded: np.ndarray
    raw: np.ndarray
    time_s: float

    @property
    def fz(self) -> float:
        return float(self.force[2])

    @property
    def fz_guarded(self) -> float:
        return float(self.guarded[2])

    @property
    def fz_low(self) -> float:
        """The force for a loss-of-contact decision: low only if both readings say so.

        The guard holds its last accepted value through a jump, and that value can itself be a
        short low: a real rise after it would read as a lasting low (a fake drop over the hole).
        """
        return max(self.fz, self.fz_guarded)

    def along(self, u: np.ndarray, guarded: bool = False) -> float:
        """Force component along the unit vector ``u`` [N]."""
        return float((self.guarded if guarded else self.force)[:3] @ u)


@dataclass(frozen=True)
class ContactEnvelope:
    """Where the geometry puts the first contact of a descending peg, over the start prior.

    Heights are of the cap centre above the tube's top face [mm].

    Attributes:
        lo_mm, hi_mm: lowest and highest first-contact height for starts within the prior.
        hole_entry_possible: some start lets the whole cap sink below the face inside the hole
            before anything touches (a loose tube, or a start within the clearance).
        floor_mm: below this height the whole cap is below the face.
    """

    lo_mm: float
    hi_mm: float
    hole_entry_possible: bool
    floor_mm: float


def contact_envelope(peg: Peg, tube: Tube, tilt_deg: float, prior_radius_mm: float,
                     drop_depth_mm: float) -> ContactEnvelope:
    """The exact geometry over a polar grid of start offsets within ``prior_radius_mm``.

    The descent is at a fixed azimuth and the prior is a disc about the axis, so one azimuth
    covers all. Starts from which the peg misses the tube (it would reach the table beside it)
    give no contact height; they are not counted. 5 ms for its 6816 starts (0.7 s the first
    time in a process): too long for a control cycle, so it is cached (:func:`cached_envelope`)
    and computed ahead or off the loop (:meth:`MotionLayer.envelope`).
    """
    floor = -drop_depth_mm - 0.5 - peg.radius_mm * math.sin(math.radians(tilt_deg))
    if tilt_deg <= 1e-9:
        # a vertical cap lands flat on the face (or on the edge at face height), or enters
        return ContactEnvelope(0.0, 0.0, True, floor)
    r = np.linspace(0.0, prior_radius_mm, 71)
    a = np.linspace(0.0, 2.0 * math.pi, 96, endpoint=False)
    R, A = np.meshgrid(r, a)
    off = np.stack([(R * np.cos(A)).ravel(), (R * np.sin(A)).ravel()], axis=-1)
    d, code = depth_at(peg, tube, tilt_deg, off, 0.0)
    table = code == 7  # ContactState.RIM_TABLE
    inside = np.hypot(off[:, 0], off[:, 1]) < tube.inner_radius_mm
    touches = ~table
    lo = float(d[touches].min()) if touches.any() else floor
    hi = float(d[touches].max()) if touches.any() else 0.0
    entry = bool(np.any(inside & (table | (d < floor))))
    return ContactEnvelope(lo, hi, entry, floor)


_ENVELOPES: dict[tuple[Any, ...], ContactEnvelope] = {}


def cached_envelope(peg: Peg, tube: Tube, tilt_deg: float, prior_radius_mm: float,
                    drop_depth_mm: float) -> ContactEnvelope:
    """:func:`contact_envelope`, computed once per process for each set of arguments."""
    key = (peg, tube, tilt_deg, prior_radius_mm, drop_depth_mm)
    if key not in _ENVELOPES:
        _ENVELOPES[key] = contact_envelope(*key)
    return _ENVELOPES[key]


class MotionLayer:
    """Owns the robot and runs every motion primitive under the safety checks.

    Args:
        robot: the robot (simulated or real).
        peg, tube: the parts.
        config: the procedure and its limits.
        log: called with every log line (e.g. ``print``).

    Raises:
        PegtubeError: if the peg does not fit the tube, the robot's period is not a positive
            number, or a contact speed of ``config`` exceeds the force budget.
    """

    def __init__(self, robot: Robot, peg: Peg, tube: Tube, config: InsertionConfig,
                 log: Callable[[str], None] | None = None) -> None:
        check_fit(peg, tube)
        period = robot.period_s
        if not (isinstance(period, int | float) and math.isfinite(period) and 0.0 < period < 1.0):
            raise PegtubeError(f"robot.period_s={period!r}: allowed 0 < period < 1 s")
        self.robot, self.peg, self.tube, self.cfg = robot, peg, tube, config
        self.period_s = float(period)
        # the low force must last DROP_CONFIRM_S whatever the cycle: at 4 ms a bounce of the
        # contact can leave three cycles below the threshold while the peg is still on the face
        self.drop_cycles = max(3, math.ceil(DROP_CONFIRM_S / self.period_s - 1e-9))
        self.budget = ForceBudget.of(config, self.period_s)
        self.budget.check(config)
        self.budget.check_loops(config)
        self._log_cb = log
        self.surface_z_mm: float | None = config.surface_z_mm
        self.known_hole_xy_mm: tuple[float, float] | None = None
        self.gravity: GravityModel | None = None
        self.tare: Tare | None = None
        self._tare_pose: ToolPose | None = None
        self.tube_axis_deg: tuple[float, float] = (0.0, 0.0)  # (tilt, azimuth) of the tube's axis
        #: the robot's clock waits for us (a simulator): long work is done in place, else off the loop
        self.in_place = waits_for_controller(robot)
        #: how far from the hole's axis a search may start [mm]: the prior radius, or more for a
        #: strategy that searches on a pattern around the start (set per episode by the strategy)
        self.search_radius_mm: float | None = None
        self.entered_hole = False  # the last rotation ended with the peg in the hole
        self.res = EpisodeResult()
        self.phase = Phase.TARE
        self.timer = LoopTimer(self.period_s)

    # --- episode bookkeeping -------------------------------------------------------------------
    def start_episode(self) -> EpisodeResult:
        """Fresh result, monitors and limits, from the pose the robot is at now."""
        s = self.cfg.safety
        self.res = EpisodeResult()
        self.timer = LoopTimer(self.period_s).start()
        self.search_radius_mm = None
        self.trace: dict[str, list[float]] = {k: [] for k in TRACE_KEYS}
        self.res.trace = self.trace
        self.phase = Phase.TARE
        self.clock = ClockMonitor(s.clock_stall_cycles)
        self.tracking = TrackingMonitor(s.track_tol_mm, s.track_tol_deg, s.track_lag_cycles,
                                        s.track_cycles)
        self.frozen = FrozenDetector(s.frozen_samples)
        self.frozen.armed = self.tare is not None and self._frozen_armed(self.tare)
        self.spikes = SpikeGuard(s.spike_jump_n)
        self._over = 0
        self._wall_deadline = time.monotonic() + s.episode_wall_timeout_s
        self.t_start_s = self._robot_time()
        start = self.robot.read_pose()
        check_pose_finite(start, "start pose")
        self.start_pose = start
        self._cmd = start
        self._last = start
        self.tracking.reset(start)
        self._set_limits()
        self.last_touch_z_mm: float | None = None
        self.measured_surface_z_mm: float | None = None
        self.evidence: dict[str, Any] = self.res.evidence
        return self.res

    def _set_limits(self) -> None:
        s = self.cfg.safety
        if self.surface_z_mm is not None:
            floor = self.surface_z_mm - self.cfg.insert_depth_mm - s.workspace_below_mm
        else:
            floor = self.start_pose.z_mm - self.cfg.touch_off_travel_mm - s.workspace_below_mm
        self.limits = CommandLimits(s, self.start_pose, floor, self.period_s)

    def begin(self, phase: Phase) -> None:
        self.end_phase()
        self.phase = phase
        self.res.phases.append(PhaseRecord(phase.value, self._robot_time()))

    def end_phase(self) -> None:
        if self.res.phases and math.isnan(self.res.phases[-1].end_s):
            self.res.phases[-1].end_s = self._robot_time()

    def end_episode(self) -> None:
        """Close the last phase and record how the loop kept time."""
        self.end_phase()
        self.res.loop = self.timer.stop().to_dict()

    def _robot_time(self) -> float:
        try:
            t = float(self.robot.time_s())
        except Exception:
            return math.nan
        return t if math.isfinite(t) else math.nan

    def log(self, msg: str) -> None:
        line = f"[{self._robot_time():7.3f} s] {self.phase.value:10s} {msg}"
        self.res.log.append(line)
        if self._log_cb is not None:
            self._log_cb(line)

    def time_budget(self, nominal_s: float) -> float:
        """Robot-time deadline of a phase of nominal duration ``nominal_s``."""
        return self._robot_time() + self.cfg.safety.timeout_factor * nominal_s + 2.0

    def check_time(self, t_end: float) -> None:
        if self._robot_time() > t_end:
            raise Abort(f"timeout in phase {self.phase.value}", FaultKind.TIMEOUT)

    # --- the cycle -------------------------------------------------------------------------------
    def step(self, target: ToolPose) -> Reading:
        """Command ``target`` for one cycle, read back, check everything; the guarded reading."""
        self.limits.check(self._cmd, target)
        self._send(target)
        r = self._sense()
        while r is None:  # a stale wrench: hold the set-point until a fresh sample (or the limit)
            self._send(self._cmd)
            r = self._sense()
        budget = self.cfg.max_search_time_s
        if (budget is not None and self.phase not in _AFTER_SEARCH
                and self._robot_time() - self.t_start_s > budget):
            raise Abort(f"timeout: the search budget of {budget:g} s is spent (phase "
                        f"{self.phase.value})", FaultKind.TIMEOUT)
        return r

    def _send(self, target: ToolPose) -> None:
        self.robot.command(target)
        self.tracking.commanded(target)
        self._cmd = target
        self.timer.tick(self.phase.value)
        self.robot.cycle()
        self.timer.tock()

    def _sense(self, check_force: bool = True) -> Reading | None:
        """Read and check one cycle; None when the wrench is stale (the caller holds)."""
        s = self.cfg.safety
        t = float(self.robot.time_s())
        self.clock.update(t)
        if time.monotonic() > self._wall_deadline:
            raise Abort(f"episode wall-clock deadline ({s.episode_wall_timeout_s:g} s) passed in "
                        f"phase {self.phase.value}", FaultKind.TIMEOUT)
        m = self.robot.read_pose()
        check_pose_finite(m)
        self.tracking.measured(m)
        self.limits.check_inside(m, "measured pose")
        raw_w = self.robot.read_wrench(filtered=False)
        filt_w = self.robot.read_wrench(filtered=True)
        check_wrench_finite(raw_w, "raw F/T reading")
        check_wrench_finite(filt_w, "filtered F/T reading")
        age = max(raw_w.age_s, filt_w.age_s)
        if age > s.max_wrench_age_s:
            raise Abort(f"the F/T sample is {1e3 * age:.0f} ms old (allowed {1e3 * s.max_wrench_age_s:.0f}"
                        " ms): the sensor stopped streaming", FaultKind.SENSOR)
        self.frozen.update(raw_w, self.period_s)
        bias = self._bias(m)
        raw = raw_w.as_array() - bias
        force = filt_w.as_array() - bias
        guarded = self.spikes.filter(force) if check_force else force
        self.res.path_length_mm += math.dist((m.x_mm, m.y_mm, m.z_mm),
                                             (self._last.x_mm, self._last.y_mm, self._last.z_mm))
        self._last = m
        fmag = float(np.linalg.norm(force[:3]))
        if check_force:
            self.res.peak_force_n = max(self.res.peak_force_n, fmag)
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
        if check_force:
            # over the limit for two readings in a row (one is a spike), or twice over it at once
            self._over = self._over + 1 if fmag > s.force_limit_n else 0
            if self._over >= 2 or fmag > 2.0 * s.force_limit_n:
                raise Abort(f"force limit: {fmag:.1f} N > {s.force_limit_n:g} N in {self.phase.value}",
                            FaultKind.FORCE_LIMIT)
        if age > 0.75 * self.period_s:
            return None
        return Reading(m, force, guarded, raw, t)

    def _bias(self, pose: ToolPose) -> np.ndarray:
        if self.tare is None:
            return np.zeros(6)
        if self.gravity is None or self._tare_pose is None:
            return self.tare.bias
        R = rot_from_tool(pose.tilt_deg, pose.azimuth_deg)
        R0 = rot_from_tool(self._tare_pose.tilt_deg, self._tare_pose.azimuth_deg)
        return self.tare.bias + self.gravity.predict(R) - self.gravity.predict(R0)

    @property
    def last(self) -> ToolPose:
        """The last measured pose."""
        return self._last

    @property
    def commanded(self) -> ToolPose:
        """The last commanded pose."""
        return self._cmd

    # --- calibration -----------------------------------------------------------------------------
    def do_tare(self) -> Tare:
        """Hold still in free air and take the F/T bias and noise (the force limit is off meanwhile)."""
        n = max(8, round(self.cfg.tare_time_s / self.period_s))
        raw, filt, device = [], [], []
        for _ in range(n):
            self._send(self._cmd)
            self._sense(check_force=False)
            w = self.robot.read_wrench(filtered=False)
            raw.append(w.as_array())
            device.append(w.device_reading())
            filt.append(self.robot.read_wrench(filtered=True).as_array())
        tare = tare_from_samples(np.array(raw), np.array(filt), self.cfg.safety, device)
        self.tare, self._tare_pose = tare, self._last
        self.frozen.armed = self._frozen_armed(tare)
        self.spikes.reset(np.zeros(6))  # in free air, the tared reading is zero
        self.res.calibration["tare"] = tare.to_dict()
        self.log(f"tare: bias ({tare.bias[0]:.2f}, {tare.bias[1]:.2f}, {tare.bias[2]:.2f}) N, noise "
                 f"{tare.force_noise_n:.3f} N" + ("" if self.frozen.armed else
                                                   " (noiseless sensor: frozen-sensor check off)"))
        return tare

    def _frozen_armed(self, tare: Tare) -> bool:
        """The frozen-sensor check is on for every sensor that must show noise (the tare refused
        one whose readings never changed), else only for one that showed some."""
        return self.cfg.safety.require_sensor_noise or tare.force_noise_n > FROZEN_ARM_NOISE_N

    def calibrate_gravity(self, tilt_deg: float, azimuths_deg: tuple[float, ...] = (0, 90, 180, 270)
                          ) -> GravityModel:
        """Free-air poses (vertical and tilted at ``azimuths_deg``): identify offsets and weight."""
        rots, wrenches = [], []
        # first up by what the tilt lowers the peg's rim, plus 2 mm: the poses are in free air
        p = self._cmd.moved(z_mm=self._cmd.z_mm + self.peg.radius_mm * math.sin(math.radians(tilt_deg)) + 2.0)
        self.move_to(p, guarded=False)
        for tilt, az in [(0.0, 0.0), *((tilt_deg, a) for a in azimuths_deg)]:
            self.move_to(p.moved(tilt_deg=tilt, azimuth_deg=az), guarded=False)
            w = []
            for _ in range(max(8, round(self.cfg.tare_time_s / self.period_s))):
                self._send(self._cmd)
                self._sense(check_force=False)
                w.append(self.robot.read_wrench(filtered=True).as_array())
            rots.append(rot_from_tool(tilt, az))
            wrenches.append(np.mean(w, axis=0))
        g = GravityModel.fit(np.array(rots), np.array(wrenches))
        self.gravity = g
        self.res.calibration["gravity"] = g.to_dict()
        self.log(f"gravity: mass {g.mass_kg:.3f} kg, centre of mass ({g.com_mm[0]:.1f}, {g.com_mm[1]:.1f}, "
                 f"{g.com_mm[2]:.1f}) mm, fit rms {g.rms_n:.3f} N"
                 + ("" if g.identifiable else " (weight and offsets not separable at these poses)"))
        return g

    # --- geometry ----------------------------------------------------------------------------------
    def envelope(self, tilt_deg: float) -> ContactEnvelope:
        """:func:`contact_envelope` for this tilt and the prior now (cached; computed off the loop
        while the robot holds, the first time, on a robot on its own clock)."""
        key = (self.peg, self.tube, tilt_deg, round(self.prior_radius_mm(), 9), self.cfg.drop_depth_mm)
        if self.in_place or key in _ENVELOPES:
            return cached_envelope(*key)
        env = self.compute(contact_envelope, *key, what="the contact envelope", contact=False)
        _ENVELOPES[key] = env
        return env

    def compute(self, fn: Callable[..., Any], *args: Any, what: str, contact: bool,
                timeout_s: float = 30.0, **kwargs: Any) -> Any:
        """``fn(*args, **kwargs)`` for the controller, without stalling the robot.

        On a robot whose clock waits for us (a simulator) it runs in place. On any other, it runs
        in the off-loop worker process (:mod:`pegtube.control.offloop`) while every cycle holds
        the set-point, under the force loop if ``contact`` (the peg rests on the part), with all
        the checks; the answer, or the exception ``fn`` raised, comes back when it is ready.

        Raises:
            Abort: (timeout) when no answer came within ``timeout_s`` of this PC's clock.
        """
        if self.in_place:
            return fn(*args, **kwargs)
        fut = offloop.submit(fn, *args, **kwargs)
        t_end = time.monotonic() + timeout_s
        adm = self._admittance(self.cfg.contact_force_n, 5.0)
        p = self._cmd
        z = p.z_mm
        held = 0
        while not fut.done():
            if time.monotonic() > t_end:
                fut.cancel()
                raise Abort(f"timeout: {what} took longer than {timeout_s:g} s", FaultKind.TIMEOUT)
            r = self.step(p.moved(z_mm=z))
            held += 1
            if contact:
                z += adm.dz_mm(r.fz_guarded, self.period_s)
        self.res.extra["held_cycles"] = self.res.extra.get("held_cycles", 0) + held
        return fut.result()

    def prior_radius_mm(self) -> float:
        """How far from the hole's axis the peg may be now [mm].

        The start lies within the prior radius of the axis (or ``search_radius_mm``, for a
        strategy searching on a pattern); every move since adds its distance: a re-search after
        an advance that went the wrong way starts that much further out.
        """
        prior = self.cfg.prior_radius_mm(self.peg.radius_mm)
        if self.search_radius_mm is not None:
            prior = max(prior, self.search_radius_mm)
        p, s = self._cmd, self.start_pose
        return prior + math.hypot(p.x_mm - s.x_mm, p.y_mm - s.y_mm)

    def profile_reach_mm(self) -> float:
        """How far from the axis a peg can be and still touch the hole's edge in the rotation [mm].

        The lowest point of the tilted cap lies r cos(tilt) from its centre; beyond R1 (+ the
        chamfer) + r cos(tilt) from the axis of a plate's hole it turns on the flat face, beyond
        R2 + r cos(tilt) of a tube's it touches nothing. A fitted offset farther out is the fit's
        error, whatever its confidence.
        """
        t = self.tube
        edge = t.outer_radius_mm if t.outer_radius_mm is not None else t.inner_radius_mm + t.chamfer_mm
        return edge + self.peg.radius_mm * math.cos(math.radians(self.cfg.tilt_deg))

    def offset_plausible(self, distance_mm: float, sigma_mm: float | None) -> bool:
        """Whether a fitted offset this far from the axis is one the profile can show."""
        return distance_mm <= self.profile_reach_mm() + 3.0 * _known_sigma_mm(sigma_mm)

    def surface(self) -> float:
        """The surface height in use (given, or found by touch-off)."""
        if self.surface_z_mm is None:
            raise Abort("the surface height is unknown: give surface_z_mm or run the touch-off",
                        FaultKind.NO_CONTACT)
        return self.surface_z_mm

    def _slow_top_z(self) -> float:
        """Lowest-point height above which free moves may go at full speed."""
        if self.surface_z_mm is None:
            return self.start_pose.z_mm + 1.0
        return self.surface_z_mm + self.cfg.approach_height_mm + self.cfg.surface_tolerance_mm

    # --- primitives --------------------------------------------------------------------------------
    def move_to(self, target: ToolPose, turn_speed_deg_s: float = 20.0, guarded: bool = True,
                speed_mm_s: float | None = None) -> None:
        """Straight-line position-controlled move.

        Where the peg's lowest point is within ``approach_height_mm + surface_tolerance_mm`` of
        the surface (or anywhere below the start while the surface is unknown) it goes no faster
        than the descent speed: a surface that is off by up to that much is met at a speed the
        force budget allows. ``guarded``: an unexpected contact (the touch force for two cycles)
        aborts, since a free move should touch nothing; a pure lift away from a contact is not
        guarded.
        """
        cfg = self.cfg
        p = self._cmd
        if p.tilt_deg < 1e-6:  # upright, the azimuth means nothing: turn from the target's own
            p = p.moved(azimuth_deg=target.azimuth_deg)
        v_fast = speed_mm_s or cfg.move_speed_mm_s
        dist = math.dist((p.x_mm, p.y_mm, p.z_mm), (target.x_mm, target.y_mm, target.z_mm))
        daz = (target.azimuth_deg - p.azimuth_deg + 180.0) % 360.0 - 180.0
        dtilt = target.tilt_deg - p.tilt_deg
        # how far the tool axis turns: the tilt change, the azimuth swing at the smaller tilt
        turn = max(abs(dtilt), abs(daz) * math.sin(math.radians(min(p.tilt_deg, target.tilt_deg))),
                   axis_angle_deg(p, target))
        nominal = max(dist / min(v_fast, cfg.descent_speed_mm_s), turn / turn_speed_deg_s, self.period_s)
        t_end = self.time_budget(nominal)
        s, touching = 0.0, 0
        r_sin = self.peg.radius_mm
        lateral = math.hypot(target.x_mm - p.x_mm, target.y_mm - p.y_mm)
        lifting = target.z_mm > p.z_mm and lateral < 1e-9 and turn < 1e-9
        guarded = guarded and not lifting
        while s < 1.0 - 1e-12:
            low = p.z_mm + (target.z_mm - p.z_mm) * s - r_sin * math.sin(math.radians(
                max(p.tilt_deg, target.tilt_deg)))
            v = v_fast if low > self._slow_top_z() or target.z_mm >= p.z_mm else cfg.descent_speed_mm_s
            ds = 1.0 - s
            if dist > 1e-12:
                ds = min(ds, v * self.period_s / dist)
            if turn > 1e-12:
                ds = min(ds, turn_speed_deg_s * self.period_s / turn)
            s = min(1.0, s + ds)
            pose = ToolPose(p.x_mm + (target.x_mm - p.x_mm) * s, p.y_mm + (target.y_mm - p.y_mm) * s,
                            p.z_mm + (target.z_mm - p.z_mm) * s, p.tilt_deg + dtilt * s,
                            (p.azimuth_deg + daz * s) % 360.0)
            r = self.step(pose)
            if guarded:
                touching = touching + 1 if float(np.linalg.norm(r.guarded[:3])) > cfg.touch_force_n else 0
                if touching >= _TOUCH_CYCLES:
                    raise Abort(f"unexpected contact during a free move at z = {r.pose.z_mm:.3f} mm "
                                f"({np.linalg.norm(r.guarded[:3]):.1f} N): the surface is higher than "
                                "expected, or an obstacle", FaultKind.BAD_CONTACT)
            self.check_time(t_end)

    def _admittance(self, force_n: float, max_speed_mm_s: float, integral: bool = True) -> Admittance:
        return Admittance(force_n, self.cfg.admittance_damping_n_s_per_mm,
                          self.cfg.admittance_integral_time_s if integral else None, max_speed_mm_s)

    def touch_off(self) -> float:
        """Find the surface: lower the vertical peg under force control until it lands on the face."""
        cfg = self.cfg
        if self._cmd.tilt_deg > 1e-6:
            self.move_to(self._cmd.moved(tilt_deg=0.0, azimuth_deg=0.0))
        adm = self._admittance(cfg.contact_force_n, cfg.descent_speed_mm_s, integral=False)
        p = self._cmd
        z, bottom = p.z_mm, p.z_mm - cfg.touch_off_travel_mm
        t_end = self.time_budget(cfg.touch_off_travel_mm / cfg.descent_speed_mm_s)
        above = 0
        while True:
            r = self.step(p.moved(z_mm=z))
            above = above + 1 if r.fz_guarded >= cfg.touch_force_n else 0
            if above >= _TOUCH_CYCLES:
                break
            if r.pose.z_mm < bottom:
                raise Abort(f"touch-off: no surface within {cfg.touch_off_travel_mm:g} mm below the start "
                            f"(z = {p.z_mm:.2f} mm): the peg is not over the tube, or the F/T sensor does "
                            "not see the contact", FaultKind.NO_CONTACT)
            z += adm.dz_mm(r.fz_guarded, self.period_s)
            self.check_time(t_end)
        self.hold_force(0.3)
        surf = self._last.z_mm
        self.surface_z_mm = surf
        self.measured_surface_z_mm = surf
        self._set_limits()
        self.evidence["touch_off_surface_z_mm"] = surf
        self.log(f"touch-off: surface at z = {surf:.3f} mm")
        return surf

    def guarded_descent(self, tilted: bool, tilt_deg: float | None = None) -> bool:
        """Lower under force control until contact (True) or until the whole cap is in the hole (False).

        The admittance moves down at F_desired / B (at most the descent speed) in free space and
        settles at F_desired on contact, so the contact itself is force-limited. Contact counts
        after two readings above the touch force (spike-proof). A contact outside the range the
        geometry allows, or no contact where the geometry says one must have happened, aborts.
        """
        cfg = self.cfg
        tilt = (tilt_deg if tilt_deg is not None else cfg.tilt_deg) if tilted else 0.0
        env = self.envelope(tilt)
        surf = self.surface()
        tol = cfg.surface_tolerance_mm
        adm = self._admittance(cfg.contact_force_n, cfg.descent_speed_mm_s, integral=False)
        p = self._cmd
        z = p.z_mm
        floor = surf + env.floor_mm
        no_contact_z = surf + env.lo_mm - tol
        t_end = self.time_budget(max(p.z_mm - min(floor, no_contact_z), 1.0) / cfg.descent_speed_mm_s)
        above = 0
        while True:
            r = self.step(p.moved(z_mm=z))
            above = above + 1 if r.fz_guarded >= cfg.touch_force_n else 0
            if above >= _TOUCH_CYCLES:
                zt = r.pose.z_mm
                self.last_touch_z_mm = zt
                h = zt - surf
                self.evidence["surface_contact"] = {
                    "z_mm": zt, "height_mm": h, "expected_mm": [env.lo_mm, env.hi_mm], "tilt_deg": tilt}
                self.log(f"contact at z = {zt:.4f} mm (Fz {r.fz:.2f} N), {h:+.3f} mm from the surface; "
                         f"the geometry allows {env.lo_mm:+.3f} to {env.hi_mm:+.3f} mm")
                if not (env.lo_mm - tol <= h <= env.hi_mm + tol):
                    raise Abort(f"contact at {h:+.3f} mm from the surface, outside the {env.lo_mm:+.3f} to "
                                f"{env.hi_mm:+.3f} mm (+- {tol:g}) the geometry allows: the surface is not "
                                f"at z = {surf:.3f} mm, or something else is in the way",
                                FaultKind.BAD_CONTACT)
                return True
            zm = r.pose.z_mm
            if zm < no_contact_z and not env.hole_entry_possible:
                raise Abort(f"no contact by z = {zm:.3f} mm although the geometry puts the first contact "
                            f"between {env.lo_mm:+.3f} and {env.hi_mm:+.3f} mm from the surface for any "
                            "start "
                            f"within {self.prior_radius_mm():.1f} mm of the axis: the F/T "
                            "sensor does not see the contact, or the tube is not where expected",
                            FaultKind.NO_CONTACT)
            if zm < floor:
                return False
            if cfg.fast_descent and r.fz_guarded < cfg.touch_force_n:
                z -= cfg.descent_speed_mm_s * self.period_s  # free space: at the budget's speed
            else:
                z += adm.dz_mm(r.fz_guarded, self.period_s)
            self.check_time(t_end)

    def hold_force(self, duration_s: float) -> None:
        """PI admittance on z at the current pose."""
        adm = self._admittance(self.cfg.contact_force_n, 5.0)
        p = self._cmd
        z = p.z_mm
        r: Reading | None = None
        for _ in range(max(1, round(duration_s / self.period_s))):
            if r is not None:
                z += adm.dz_mm(r.fz_guarded, self.period_s)
            r = self.step(p.moved(z_mm=z))

    def rotate_record(self, stop: ArcStop | None = None) -> dict[str, list[float]]:
        """The tilted 360 deg rotation under force control; returns and stores the samples.

        With ``stop`` (``rotation_stop = "confident"``) the rotation ends as soon as its rule is
        met; the arc turned is ``res.extra["rotation_arc_deg"]``.
        """
        cfg = self.cfg
        self.begin(Phase.ROTATE)
        adm = self._admittance(cfg.contact_force_n, 5.0)
        p = self._cmd
        z = p.z_mm
        n = max(36, round(cfg.rotation_time_s / self.period_s))
        a0 = p.azimuth_deg
        surf = self.surface()
        prof: dict[str, list[float]] = {k: [] for k in ("alpha_deg", "depth_mm", "fz_raw_n",
                                                        "fz_filtered_n", "time_s")}
        t_end = self.time_budget(cfg.rotation_time_s)
        fz = self._last_fz()
        env = self.envelope(p.tilt_deg)
        inside = surf + env.floor_mm - 0.5  # the whole cap well below the face
        below_face = surf - self.peg.radius_mm * math.sin(math.radians(p.tilt_deg)) - cfg.drop_depth_mm
        lost, lost_max = 0, max(3, round(0.3 / self.period_s))
        self.entered_hole = False
        if stop is not None:
            stop.start(a0)
        turned = 0.0
        for k in range(n):
            z += adm.dz_mm(fz, self.period_s)
            r = self.step(p.moved(z_mm=z, azimuth_deg=(a0 + 360.0 * (k + 1) / n) % 360.0))
            fz = r.fz
            # the rolling peg never leaves the edge: a long loss of contact means the tube is not
            # under the peg any more; sinking with its whole cap below the face while it still
            # pushes on the edge means it slipped into the hole (a start near the axis)
            lost = lost + 1 if r.fz_low < cfg.drop_force_frac * cfg.contact_force_n else 0
            if lost >= lost_max and r.pose.z_mm < below_face:
                # the force is gone and the cap is lower than any tilted peg on the face: it sank
                # into the bore's mouth (or past the outer edge); straighten, insert, let the proof tell
                self.entered_hole = True
                self.log(f"the peg sank into the hole during the rotation (z = {r.pose.z_mm:.3f} mm, no "
                         "contact force)")
                break
            # below the face with no force, the cap is sinking into the bore's mouth (a start
            # near the axis: the tilted peg's cross-section, r / cos(tilt) by r, fits the bore)
            # at the force loop's free-space speed: give it time to get below the face's range
            sinking = r.pose.z_mm < surf and lost < 4 * lost_max
            if lost >= lost_max and not sinking:
                raise Abort(f"lost the tube during the rotation at {r.pose.azimuth_deg:.1f} deg: Fz "
                            f"{fz:.2f} N for {lost} cycles at z = {r.pose.z_mm:.3f} mm: the tube moved, "
                            "or the peg slipped off it", FaultKind.NO_CONTACT)
            if r.pose.z_mm < inside and lost == 0:
                self.entered_hole = True
                self.log(f"the peg slipped into the hole during the rotation (z = {r.pose.z_mm:.3f} mm, "
                         "its whole cap below the face)")
                break
            sag = fz / cfg.tool_stiffness_n_per_mm if cfg.tool_stiffness_n_per_mm else 0.0
            prof["alpha_deg"].append(r.pose.azimuth_deg)
            prof["depth_mm"].append(r.pose.z_mm - surf + sag)
            prof["fz_raw_n"].append(float(r.raw[2]))
            prof["fz_filtered_n"].append(fz)
            prof["time_s"].append(r.time_s)
            turned = 360.0 * (k + 1) / n
            if stop is not None and stop.poll(turned, prof["alpha_deg"], prof["depth_mm"]):
                self.log(f"the fits of the arc agree after {turned:.0f} deg of the turn: rotation stopped")
                break
            self.check_time(t_end)
        if stop is not None:
            stop.cancel()
            self.res.extra["rotation_arc_deg"] = turned
            self.res.extra["arc_fits"] = self.res.extra.get("arc_fits", 0) + len(stop.fits)
        self.res.profile = prof
        return prof

    def _last_fz(self) -> float:
        return self.trace["fz_filtered_n"][-1] if self.trace["fz_filtered_n"] else 0.0

    def straighten(self, force_control: bool, to_deg: tuple[float, float] | None = None,
                   near_axis: bool = False) -> None:
        """Turn the peg from its tilt to the tube's axis (default) or ``to_deg`` = (tilt, azimuth).

        ``near_axis``: the estimate puts the peg near the axis (see :meth:`near_axis`): no quicker
        than :data:`NEAR_AXIS_STRAIGHTEN_S`.

        Under force control the contact force is kept, with the feed-forward of the cap centre's
        drop: resting on its rim, the centre sits r sin(tilt relative to the face) above it.

        Nothing moves sideways meanwhile. The advance's fast move blended into the straightening
        was measured (docs/cycle_time.md) and left out: the tilted cap's low rim hangs below the
        face wherever it is over the bore, and sliding it toward a confident but wrong fit met
        the bore's edge (49 N true at 10 mm/s); at the force budget's contact speed the slide took
        the cap off the edge it rested on and the feed-forward dropped it onto the face (35-46 N).
        """
        cfg = self.cfg
        if force_control:
            self.begin(Phase.STRAIGHTEN)
        tilt1, az1 = to_deg if to_deg is not None else self.tube_axis_deg
        p = self._cmd
        n0 = tool_axis(p.tilt_deg, p.azimuth_deg)
        n1 = tool_axis(tilt1, az1)
        ang = math.acos(max(-1.0, min(1.0, float(n0 @ n1))))
        duration = max(cfg.straighten_time_s, NEAR_AXIS_STRAIGHTEN_S) if near_axis else cfg.straighten_time_s
        steps = max(1, round(duration / self.period_s))
        r = self.peg.radius_mm
        z = p.z_mm
        adm = self._admittance(cfg.contact_force_n, 5.0)
        fz = self._last_fz()

        def rel_sin(n: np.ndarray) -> float:
            return math.sin(math.acos(max(-1.0, min(1.0, float(n @ n1)))))

        prev_n = n0
        for k in range(steps):
            s = (k + 1) / steps
            if ang > 1e-12:  # slerp of the peg axis
                n = (math.sin((1 - s) * ang) * n0 + math.sin(s * ang) * n1) / math.sin(ang)
            else:
                n = n1
            tilt = math.degrees(math.acos(max(-1.0, min(1.0, float(n[2])))))
            az = math.degrees(math.atan2(n[1], n[0])) % 360.0 if tilt > 1e-9 else az1
            if force_control:
                z += r * (rel_sin(n) - rel_sin(prev_n))
                z += adm.dz_mm(fz, self.period_s)
            rd = self.step(p.moved(z_mm=z, tilt_deg=tilt, azimuth_deg=az))
            fz = rd.fz_guarded
            prev_n = n
        if force_control:
            self.hold_force(min(0.25, cfg.settle_time_s))

    def near_axis(self, offset_mm: tuple[float, float] | None) -> bool:
        """Whether an estimate puts the peg near the tube's axis: a fitted offset within
        :data:`NEAR_AXIS_FRAC` r, or none (the fit failed; it fails mostly there)."""
        return offset_mm is None or math.hypot(*offset_mm) < NEAR_AXIS_FRAC * self.peg.radius_mm

    def advance(self, direction_deg: float, distance_mm: float | None = None,
                sigma_mm: float | None = None, confidence: float = 1.0) -> bool:
        """Slide the straight peg toward the hole under force control until the force drops.

        Returns False after the paper's check (moved more than the peg radius, R1 + r for a plate,
        or past a fitted position, without finding the hole). With an estimated ``distance_mm``
        the peg moves fast to just short of it (``3 sigma_mm`` and the clearance short), then
        creeps, but only if the estimate is trusted: ``confidence`` at least
        :data:`FAST_MIN_CONFIDENCE` and the distance one the profile can show (a peg farther from
        the axis than ``profile_reach_mm`` does not touch the hole's edge in the rotation). Else
        it creeps all the way, at the speed at which meeting a wall stays in the force budget.
        """
        cfg = self.cfg
        self.begin(Phase.ADVANCE)
        adm = self._admittance(cfg.contact_force_n, 5.0)
        p = self._cmd
        z = z_face = p.z_mm
        if self._note_surface(z_face):
            return True
        phi = math.radians(direction_deg)
        ux, uy = math.cos(phi), math.sin(phi)
        clearance = self.tube.inner_radius_mm - self.peg.radius_mm
        # the paper's check: more than a peg radius (a plate has no outer rim, so the profile finds
        # holes out to its capture range R1 + r cos(tilt): that far)
        reach = self.tube.inner_radius_mm + self.peg.radius_mm if self.tube.is_plate else self.peg.radius_mm
        fast_mm, limit = 0.0, reach
        if distance_mm is not None:
            sig = _known_sigma_mm(sigma_mm)
            plausible = self.offset_plausible(distance_mm, sig)
            if confidence >= FAST_MIN_CONFIDENCE and plausible:
                fast_mm = max(0.0, distance_mm - max(3.0 * clearance, clearance + 3.0 * sig) - 0.3)
                limit = max(reach, fast_mm + min(self.peg.radius_mm, 2.0 + 4.0 * clearance))
            else:
                if plausible:
                    limit = max(reach, distance_mm + min(self.peg.radius_mm, 2.0 + 4.0 * clearance))
                self.log(f"estimate {distance_mm:.2f} mm away "
                         + (f"with confidence {confidence:.2f}" if plausible else
                            f"beyond what the profile can show ({self.profile_reach_mm():.2f} mm)")
                         + f": creeping at {cfg.advance_speed_mm_s:g} mm/s, no fast move")
                self.res.extra["slow_advances"] = self.res.extra.get("slow_advances", 0) + 1
        t_end = self.time_budget(fast_mm / cfg.move_speed_mm_s + limit / cfg.advance_speed_mm_s)
        x, y = p.x_mm, p.y_mm
        travelled, below, z_on = 0.0, 0, z_face
        fz = self._last_fz()
        backing = False
        while travelled < limit:
            v = cfg.move_speed_mm_s if travelled < fast_mm else cfg.advance_speed_mm_s
            if backing:
                v = -cfg.advance_speed_mm_s
            step = v * self.period_s
            x += ux * step
            y += uy * step
            travelled += step
            z += adm.dz_mm(fz, self.period_s)
            r = self.step(p.moved(x_mm=x, y_mm=y, z_mm=z))
            fz = r.fz_guarded
            lateral = math.hypot(r.guarded[0], r.guarded[1])
            if not backing and lateral > cfg.edge_catch_force_n:
                # the cap's rim ran into the edge of the bore (the path passes beside the axis by
                # more than the clearance, and a step of the face at the far edge stops it):
                # pressed on, the lateral force would grow at speed x stiffness (a plate
                # campaign: 41.5 N at 0.057 mm clearance). Back off until it eases and give up
                # this line: the caller searches locally or again.
                backing = True
                self.res.extra["edge_catches"] = self.res.extra.get("edge_catches", 0) + 1
                self.log(f"lateral force {lateral:.1f} N after {travelled:.3f} mm: the rim caught an "
                         "edge, backing off")
            elif backing and lateral < 0.5 * cfg.edge_catch_force_n:
                return False
            below, z_on = self._drop_count(r, below, z_on)
            if self._dropped(r, below, z_on, z_face):
                self.log(f"force dropped after {travelled:.3f} mm: the peg is over the hole")
                self.evidence["hole_found"] = {"how": "force drop", "travel_mm": travelled,
                                               "xy_mm": [r.pose.x_mm, r.pose.y_mm]}
                return True
            self.check_time(t_end)
        return False

    def _drop_count(self, r: Reading, below: int, z_on: float) -> tuple[int, float]:
        """Cycles in a row with the force low, and the height of the last cycle on the face."""
        low = self.cfg.drop_force_frac * self.cfg.contact_force_n
        if r.fz_low < low:
            return below + 1, z_on
        # on the face only if both readings agree (the guard may be holding a value through a jump)
        return 0, r.pose.z_mm if min(r.fz, r.fz_guarded) >= low else z_on

    def _dropped(self, r: Reading, below: int, z_on: float, z_face: float) -> bool:
        """The force drop over the hole: low for :data:`DROP_CONFIRM_S` *and* the peg sinking.

        A peg that bounces off the face (a contact transient) or steps down off a burr loses the
        force too, but it does not sink: it comes back to the face. Over the hole it sinks below
        both the face at the start and its last height on the face. Sinking the drop depth below
        the face counts on its own.

        A chamfered hole lets the straight peg slide down its cone, losing force and sinking, up
        to the chamfer's depth before the peg is over the bore: nothing above that depth (and a
        margin) counts.
        """
        if (self.tube.chamfer_mm > 0 and self.surface_z_mm is not None
                and r.pose.z_mm > self.surface_z_mm - self.tube.chamfer_depth_mm - DROP_SINK_MM):
            return False
        if r.pose.z_mm < z_face - self.cfg.drop_depth_mm:
            return True
        return below >= self.drop_cycles and r.pose.z_mm < min(z_on, z_face) - DROP_SINK_MM

    def _note_surface(self, z_face: float) -> bool:
        """The straight peg resting on the face under F_desired: the measured surface height.

        It must agree with the surface in use; otherwise the peg rests on something else. Returns
        True when the peg is already below the face with no force: it is over the hole.
        """
        cfg = self.cfg
        sag = cfg.contact_force_n / cfg.tool_stiffness_n_per_mm if cfg.tool_stiffness_n_per_mm else 0.0
        z = z_face + sag
        surf = self.surface()
        if z < surf - cfg.surface_tolerance_mm:
            # straightening left the peg below the face: it is in the bore's mouth, perhaps leaning
            # on its edge (or beside the tube, or on something lower): nothing to advance to; the
            # force-limited insertion and the proof decide
            self.log(f"the straight peg is already {surf - z:.3f} mm below the face: over the hole")
            self.evidence["hole_found"] = {"how": "below the face after straightening",
                                           "xy_mm": [self._last.x_mm, self._last.y_mm]}
            return True
        if abs(z - surf) > cfg.surface_tolerance_mm:
            raise Abort(f"the straight peg rests at z = {z:.3f} mm, {z - surf:+.3f} mm from the surface "
                        f"(allowed +- {cfg.surface_tolerance_mm:g} mm): it is not on the tube's face",
                        FaultKind.BAD_CONTACT)
        if self.measured_surface_z_mm is None:
            self.measured_surface_z_mm = z
            self.evidence["surface_measured_z_mm"] = z
        return False

    def spiral(self, pitch_mm: float, speed_mm_s: float, max_radius_mm: float) -> bool:
        """Archimedean spiral of the straight peg under force control until the force drops."""
        cfg = self.cfg
        self.begin(Phase.SPIRAL)
        adm = self._admittance(cfg.contact_force_n, 5.0)
        p = self._cmd
        z = z_face = p.z_mm
        if self._note_surface(z_face):
            return True
        b = pitch_mm / (2 * math.pi)
        phi = 0.0
        below, z_on = 0, z_face
        t_end = self.time_budget(math.pi * max_radius_mm**2 / (pitch_mm * speed_mm_s) + 3.0)
        fz = self._last_fz()
        caught = False
        while b * phi < max_radius_mm:
            rad = max(b * phi, pitch_mm / 4)
            if caught:  # the rim caught the hole's edge: stand and lift (no force loop) until it eases
                z += cfg.edge_catch_lift_mm
            else:
                phi += speed_mm_s * self.period_s / math.hypot(rad, b)  # constant path speed
                z += adm.dz_mm(fz, self.period_s)
            now = b * phi
            r = self.step(p.moved(x_mm=p.x_mm + now * math.cos(phi), y_mm=p.y_mm + now * math.sin(phi),
                                  z_mm=z))
            fz = r.fz_guarded
            lateral = math.hypot(r.guarded[0], r.guarded[1])
            if not caught and lateral > cfg.edge_catch_force_n:
                # sliding back over the edge of the hole, the flat cap's rim catches it; pressed on
                # at the path speed the lateral force would rise at speed x stiffness (past the
                # budget): stop the path, lift off the edge, and go on once it has eased
                caught = True
                self.res.extra["edge_catches"] = self.res.extra.get("edge_catches", 0) + 1
            elif caught and (lateral < 0.5 * cfg.edge_catch_force_n or z > z_face + 1.0):
                caught = False
            below, z_on = self._drop_count(r, below, z_on)
            if self._dropped(r, below, z_on, z_face):
                self.log(f"force dropped at spiral radius {b * phi:.3f} mm")
                self.evidence["hole_found"] = {"how": "force drop (spiral)", "travel_mm": b * phi,
                                               "xy_mm": [r.pose.x_mm, r.pose.y_mm]}
                return True
            self.check_time(t_end)
        return False

    def local_spiral(self, x_mm: float, y_mm: float, radius_mm: float, pitch_mm: float,
                     speed_mm_s: float) -> bool:
        """A short spiral of the straight peg around a fitted hole position; True over the hole.

        Lifts off the face, moves to ``(x_mm, y_mm)`` just above it, touches down (a peg that
        enters without touching is over the hole) and spirals out to ``radius_mm``.
        """
        p = self._cmd
        lift = p.z_mm + 0.3
        self.move_to(p.moved(z_mm=lift))
        self.move_to(self._cmd.moved(x_mm=x_mm, y_mm=y_mm))
        self.begin(Phase.DESCEND)
        if not self.guarded_descent(tilted=False):
            self.log("the peg entered at the fitted hole position without touching")
            self.evidence["hole_found"] = {"how": "entered at the fitted position",
                                           "xy_mm": [x_mm, y_mm]}
            return True
        self.res.extra["local_spirals"] = self.res.extra.get("local_spirals", 0) + 1
        self.log(f"spiral around the fitted hole position, out to {radius_mm:.3f} mm")
        return self.spiral(pitch_mm, speed_mm_s, radius_mm)

    def touch(self, azimuth_deg: float, lift_mm: float = 0.4) -> float:
        """Lift, turn the tilted peg to ``azimuth_deg`` in the air, touch down; returns the depth.

        One plunge of a touch-based search (Chhatpar & Branicky): the depth at first contact,
        measured like the rotation's samples; nan if the peg entered without touching.
        """
        p = self._cmd
        # clear the face before turning: after a touch inside the bore's mouth, a turn just above
        # that touch would sweep the tilted rim into the edge
        clear = self.surface() + self.peg.radius_mm * math.sin(math.radians(p.tilt_deg)) + 0.3
        self.move_to(p.moved(z_mm=max(p.z_mm + lift_mm, clear)))
        q = self._cmd
        self.move_to(q.moved(azimuth_deg=azimuth_deg), turn_speed_deg_s=120.0)
        if not self.guarded_descent(tilted=True, tilt_deg=q.tilt_deg):
            return math.nan
        return self._last.z_mm - self.surface()

    def insert(self) -> None:
        """Push the peg in along the tube's axis, force-limited, to the insertion depth.

        The admittance along the axis moves at the insertion speed in free sliding and settles at
        ``insert_force_n`` against a resistance, so a jam cannot drive the force up; a force above
        the jam force, or no progress for ``jam_time_s`` while pushing, is a jam.

        With ``prove_while_inserting`` the proof's wall probes (:meth:`verify_walls`) run during
        the push, from :data:`PROVE_FROM_DEPTH_MM` in on: across the axis, so the push goes on
        while they move; if the depth is reached first, the peg holds it until they are done.
        """
        cfg = self.cfg
        surf_ref = self.measured_surface_z_mm if self.measured_surface_z_mm is not None else self.surface()
        axis = tool_axis(*self.tube_axis_deg)
        p = self._cmd
        target_z = surf_ref - cfg.insert_depth_mm
        s_target = (p.z_mm - target_z) / axis[2]
        adm = Admittance(cfg.insert_force_n, cfg.insert_force_n / cfg.insert_speed_mm_s, None,
                         cfg.insert_speed_mm_s)
        proof: Generator[np.ndarray, tuple[Reading, np.ndarray], dict[str, Any]] | None = None
        proof_ev: dict[str, Any] | None = None
        lateral = np.zeros(3)
        nominal = max(s_target, 1.0) / cfg.insert_speed_mm_s
        if cfg.prove_while_inserting:
            nominal += self._proof_nominal_s()
        t_end = self.time_budget(nominal)
        s = 0.0
        window = max(2, round(cfg.jam_time_s / self.period_s))
        hist: deque[float] = deque(maxlen=window)
        start = np.array([p.x_mm, p.y_mm, p.z_mm])
        f_ax = 0.0
        while True:
            s = min(s_target, s - adm.dz_mm(f_ax, self.period_s))
            base = start - axis * s
            x, y, z = base + lateral
            r = self.step(p.moved(x_mm=float(x), y_mm=float(y), z_mm=float(z),
                                  tilt_deg=self.tube_axis_deg[0], azimuth_deg=self.tube_axis_deg[1]))
            m = np.array([r.pose.x_mm, r.pose.y_mm, r.pose.z_mm])
            s_meas = float((start - m) @ axis)
            f_ax = r.along(axis)
            if r.along(axis, guarded=True) > cfg.safety.jam_force_n:
                raise Abort(f"jammed during insertion at {s_meas:.3f} mm in (force along the axis "
                            f"{f_ax:.1f} N > {cfg.safety.jam_force_n:g} N)", FaultKind.JAM)
            hist.append(s_meas)
            if (len(hist) == window and hist[-1] - hist[0] < 0.05
                    and f_ax > 0.5 * cfg.insert_force_n and s_meas < s_target - 0.05):
                raise Abort(f"jammed during insertion at {s_meas:.3f} mm in: no progress for "
                            f"{cfg.jam_time_s:g} s while pushing with {f_ax:.1f} N", FaultKind.JAM)
            if proof is not None and proof_ev is None:
                try:
                    lateral = proof.send((r, base))
                except StopIteration as done:
                    proof_ev = done.value
            elif (proof is None and cfg.prove_while_inserting
                  and s_meas >= min(PROVE_FROM_DEPTH_MM, s_target - 0.05)):
                proof = self._wall_proof(self.res.hole_direction_deg or 0.0)
                lateral = next(proof)
            if s_meas >= s_target - 0.05 and (not cfg.prove_while_inserting or proof_ev is not None):
                break
            self.check_time(t_end)
        depth = surf_ref - self._last.z_mm
        self.evidence["depth_below_surface_mm"] = depth
        self.evidence["depth_reference"] = ("measured" if self.measured_surface_z_mm is not None
                                            else "given")
        self.log(f"inserted to z = {self._last.z_mm:.3f} mm, {depth:.3f} mm below the "
                 f"{self.evidence['depth_reference']} surface")
        if proof_ev is not None:
            proof_ev["during_insertion"] = True
            proof_ev["centre_xy_mm"] = [self._cmd.x_mm, self._cmd.y_mm]
            self.evidence["walls"] = proof_ev

    def _proof_nominal_s(self) -> float:
        """The proof's nominal duration [s]: four probes of up to ``2 c + 0.5`` mm at the probe
        speed and four moves back at twice it."""
        clearance = self.tube.inner_radius_mm - self.peg.radius_mm
        return 6.0 * (2.0 * clearance + 0.5) / self.cfg.wall_speed_mm_s

    def verify_walls(self, direction_deg: float = 0.0) -> dict[str, Any]:
        """The proof: guarded moves across the hole meet opposite walls at the expected span.

        From the inserted pose the peg moves along +u until the wall pushes back with
        ``wall_force_n`` (two readings), then along -u: wherever the peg sits across the bore,
        that chord's midpoint lies on the bore's diameter perpendicular to u. From that midpoint
        the same along +v and -v (v perpendicular to u) crosses the full diameter: those two
        travels add up to the diametral clearance (plus the deflection at the threshold force)
        inside a hole; in the air, beside the tube or on a wrong feature they do not. The peg
        ends centred in the bore. With ``prove_while_inserting`` the probes ran during the
        insertion (:meth:`insert`), and this judges what they found.

        Raises:
            Abort: (not proven) when a wall is missing or the span is wrong.
        """
        self.begin(Phase.VERIFY)
        ev = self.evidence.get("walls")
        if not (ev and ev.get("during_insertion")):
            home = self._cmd
            base = np.array([home.x_mm, home.y_mm, home.z_mm])
            t_end = self.time_budget(self._proof_nominal_s())
            proof = self._wall_proof(direction_deg)
            off = next(proof)
            while True:
                r = self.step(home.moved(x_mm=home.x_mm + off[0], y_mm=home.y_mm + off[1],
                                         z_mm=home.z_mm + off[2]))
                try:
                    off = proof.send((r, base))
                except StopIteration as done:
                    ev = done.value
                    break
                self.check_time(t_end)
            ev["centre_xy_mm"] = [self._cmd.x_mm, self._cmd.y_mm]
            self.evidence["walls"] = ev
        assert ev is not None
        missing, span, chord, expected = ev["missing"], ev["span_mm"], ev["chord_mm"], ev["expected_span_mm"]
        lo, hi = ev["allowed_mm"]
        if missing:
            raise Abort(f"not inserted: no wall within {ev['max_travel_mm']:.2f} mm on the "
                        f"{' and '.join(missing)} side: the peg is not in a hole (tube absent or moved, "
                        "or the peg beside it)", FaultKind.NOT_PROVEN)
        if not ev["ok"]:
            raise Abort(f"not proven: the walls are {span:.3f} mm apart across the bore (chord {chord:.3f} "
                        f"mm), expected {expected:.3f} mm (-{expected - lo:g}/+{hi - expected:.2f}): the "
                        "peg is not in this hole, or is wedged", FaultKind.NOT_PROVEN)
        self.log(f"walls found {span:.3f} mm apart across the bore (first chord {chord:.3f} mm), "
                 f"clearance {expected:.3f} mm; the peg is centred"
                 + (" (probed during the insertion)" if ev.get("during_insertion") else ""))
        return ev

    def _wall_proof(self, direction_deg: float
                    ) -> Generator[np.ndarray, tuple[Reading, np.ndarray], dict[str, Any]]:
        """The probes of :meth:`verify_walls`, one cycle at a time.

        Yields the peg's lateral set-point relative to a base point on the tube's axis line and
        receives each cycle's reading with the base point of that cycle (fixed for the proof at
        the inserted pose, moving down the axis during the insertion: the probes' directions are
        perpendicular to the axis, so the push does not enter their travel). Returns the
        evidence (``ok``, spans, missing walls).
        """
        cfg = self.cfg
        clearance = self.tube.inner_radius_mm - self.peg.radius_mm
        expected = 2.0 * clearance
        max_travel = expected + 0.5
        axis = tool_axis(*self.tube_axis_deg)
        step = cfg.wall_speed_mm_s * self.period_s
        back = 2.0 * step  # moves back across the bore at twice the probe speed

        def across(deg: float) -> np.ndarray:
            phi = math.radians(deg)
            w = np.array([math.cos(phi), math.sin(phi), 0.0])
            w -= axis * float(w @ axis)
            return np.asarray(w / np.linalg.norm(w))

        home = np.zeros(3)  # the probes' start, relative to the base point

        def probe(u: np.ndarray) -> Generator[np.ndarray, tuple[Reading, np.ndarray], tuple[float, float]]:
            """Along u until the wall pushes back: (the measured travel or nan, the commanded)."""
            d, hits = 0.0, 0
            while d < max_travel:
                d += step
                r, base = yield home + u * d
                hits = hits + 1 if r.along(u, guarded=True) < -cfg.wall_force_n else 0
                if hits >= _WALL_CYCLES:
                    m = np.array([r.pose.x_mm, r.pose.y_mm, r.pose.z_mm]) - base - home
                    return float(max(0.0, m @ u)), d
            return math.nan, d

        def move(frm: np.ndarray, to: np.ndarray) -> Generator[np.ndarray, tuple[Reading, np.ndarray], None]:
            dist = float(np.linalg.norm(to - frm))
            f = 0.0
            while f < 1.0 - 1e-12:
                f = min(1.0, f + (back / dist if dist > 1e-12 else 1.0))
                yield frm + (to - frm) * f

        spans: dict[str, tuple[float, float]] = {}
        missing: list[str] = []
        for name, w in (("u", across(direction_deg)), ("v", across(direction_deg + 90.0))):
            plus, d_cmd = yield from probe(w)
            yield from move(home + w * d_cmd, home)
            minus, d_cmd = yield from probe(-w)
            at = home - w * d_cmd
            spans[name] = (plus, minus)
            missing += [f"{'+' if k == 0 else '-'}{name}" for k, d in enumerate((plus, minus))
                        if not math.isfinite(d)]
            if missing:
                yield from move(at, home)
                break
            mid = home + w * (0.5 * (plus - minus))  # the middle of this chord
            yield from move(at, mid)
            home = mid
        tol_lo, tol_hi = 0.1, 0.35 + 0.5 * clearance
        chord = sum(spans["u"]) if "u" in spans and not missing else math.nan
        span = sum(spans["v"]) if "v" in spans and not missing else math.nan
        ok = not missing and expected - tol_lo <= span <= expected + tol_hi and chord <= expected + tol_hi
        return {"direction_deg": direction_deg, "chord_mm": chord, "span_mm": span,
                "plus_mm": spans.get("v", (math.nan,))[0],
                "minus_mm": spans.get("v", (math.nan, math.nan))[1],
                "expected_span_mm": expected, "allowed_mm": [expected - tol_lo, expected + tol_hi],
                "max_travel_mm": max_travel, "missing": missing,
                "centre_offset_mm": [float(v) for v in home], "ok": ok}

    def retract(self) -> None:
        """Back out along the tube's axis to above the approach height (best effort).

        Position control with the command limits and basic checks only: after a force-limit stop
        the force is high at the start of the retract, and moving away is what lowers it. Inside
        the bore it backs out slowly (``wall_speed_mm_s``) and stops if pulling takes more than
        the jam force: a peg wedged in the bore and pulled at the free-move speed broke loose
        with 50 N at the sensor (NIST's 4 mm peg after a jam); a peg that will not come out is
        left for the operator.
        """
        self.begin(Phase.RETRACT)
        try:
            cfg = self.cfg
            p = self._cmd
            surf = self.surface_z_mm if self.surface_z_mm is not None else p.z_mm
            top = max(p.z_mm, surf + cfg.approach_height_mm + 5.0)
            # in the hole, back out along its axis; above the face, straight up
            in_bore = p.z_mm < surf - 0.3  # the cap clearly below the face (not pressed onto it)
            axis = tool_axis(*self.tube_axis_deg) if in_bore else np.array([0.0, 0.0, 1.0])
            dist = (top - p.z_mm) / axis[2]
            slow = min(dist, (surf + 0.5 - p.z_mm) / axis[2]) if in_bore else 0.0
            start = np.array([p.x_mm, p.y_mm, p.z_mm])
            done = 0.0
            while done < dist - 1e-12:
                speed = cfg.wall_speed_mm_s if done < slow else cfg.move_speed_mm_s
                done = min(dist, done + speed * self.period_s)
                x, y, z = start + axis * done
                target = p.moved(x_mm=float(x), y_mm=float(y), z_mm=float(z))
                self.limits.check(self._cmd, target)
                self._send(target)
                self.clock.update(float(self.robot.time_s()))
                m = self.robot.read_pose()
                check_pose_finite(m)
                self._last = m
                if done < slow:
                    f = self.robot.read_wrench(filtered=True).as_array() - self._bias(m)
                    pull = float(np.linalg.norm(f[:3]))
                    if pull > cfg.safety.jam_force_n:  # nan (a dead sensor) goes on, slowly
                        self._send(m)  # hold where it is
                        self.log(f"retract stopped {done:.2f} mm out: pulling takes {pull:.1f} N "
                                 f"(> {cfg.safety.jam_force_n:g} N), the peg is held in the bore")
                        self.res.extra["retract_held"] = True
                        return
        except Exception as exc:  # a failed retract is logged, never raised over the first fault
            self.log(f"retract stopped: {exc}")
        finally:
            self.end_phase()

    def stop(self) -> None:
        """Ask the robot to hold (best effort)."""
        try:
            self.robot.stop()
        except Exception as exc:
            self.log(f"robot stop failed: {exc}")

    # --- used by the sequencer -------------------------------------------------------------------
    def set_tube_axis(self, tilt_deg: float, azimuth_deg: float) -> None:
        """The fitted axis of the tube; straighten, insert and verify follow it."""
        if not (0.0 <= tilt_deg <= 3.5):
            raise Abort(f"fitted tube tilt {tilt_deg:.2f} deg is beyond 3 deg: fix the fixture",
                        FaultKind.NOT_FOUND)
        self.tube_axis_deg = (tilt_deg, azimuth_deg % 360.0)


__all__ = [
    "PHASE_IDS",
    "ContactEnvelope",
    "MotionLayer",
    "Phase",
    "Reading",
    "axis_angle_deg",
    "cached_envelope",
    "contact_envelope",
]
