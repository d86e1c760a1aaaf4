"""The paper's Algorithm III.2 as an explicit state machine over the :class:`Robot` protocol.

Phases: approach, guarded descent until the contact force, settle, tilted rotation under force
control recording (alpha, z, wrench), locate, straighten, advance toward the hole until the
vertical force drops or the peg sinks by d, insert. The checks of the paper's Sec. IV are all here:

* re-search when the peg has moved more than its radius without finding the hole;
* a peg that enters without touching is released into the hole, with no search;
* a found hole location is remembered. The next peg goes straight there with a guarded move, and
  the search starts again if that move hits the tube surface;
* safety: a force limit that retracts and reports, a timeout for every phase, workspace limits.

Every phase is logged, and an episode returns an :class:`EpisodeResult` that can be saved as JSON.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from pegtube.control.force import Admittance
from pegtube.control.robot import Robot, ToolPose
from pegtube.estimation import HoleEstimate
from pegtube.geometry import Peg, Tube

if TYPE_CHECKING:
    from pegtube.control.strategies import SearchStrategy


@dataclass(frozen=True)
class InsertionConfig:
    """Parameters of the search-and-insert procedure. mm, deg, N, s.

    Attributes:
        tilt_deg: search tilt theta.
        contact_force_n: F_desired held during rotation and advance.
        touch_force_n: the guarded descent stops when Fz reaches this.
        surface_z_mm: the robot's belief of the tube top's height (vision); depth = z - this.
        approach_height_mm: height above the surface from which the descent starts.
        descent_speed_mm_s: guarded descent speed (slow: the paper warns of impact thrust).
        rotation_time_s: duration of the 360 deg rotation.
        straighten_time_s: duration of the tilt back to vertical.
        advance_speed_mm_s: creeping speed along the hole direction (the paper's k).
        move_speed_mm_s: speed of free moves and of the move to a fitted hole position.
        drop_force_frac: the hole is found when Fz < this x F_desired ...
        drop_depth_mm: ... or when the peg sinks this much (d) below its on-face height.
        insert_depth_mm: final depth of the cap centre below the tube top.
        insert_speed_mm_s: insertion speed.
        force_limit_n: any force magnitude above this retracts and aborts.
        jam_force_n: a vertical force above this during insertion is a jam: retract, abort.
        max_searches: rotations allowed per episode.
        workspace_radius_mm: allowed distance of the tool from its start, horizontally.
        timeout_factor: a phase times out after this x its nominal duration + 2 s.
        method: localization method for :func:`pegtube.locate`.
        use_offset: move straight to the fitted hole position when the method gives one.
        admittance_damping_n_s_per_mm, admittance_integral_time_s: the force loop (see Admittance).
        tool_stiffness_n_per_mm: vertical stiffness between the encoders and the peg tip (arm,
            sensor, gripper), when calibrated. The recorded depth is then z + Fz / k, the height
            where the peg actually touches. None records the kinematic z as the paper does.
    """

    tilt_deg: float = 7.5
    contact_force_n: float = 5.0
    touch_force_n: float = 1.5
    surface_z_mm: float = 0.0
    approach_height_mm: float = 2.0
    descent_speed_mm_s: float = 4.0
    rotation_time_s: float = 6.0
    straighten_time_s: float = 0.6
    advance_speed_mm_s: float = 2.0
    move_speed_mm_s: float = 10.0
    drop_force_frac: float = 0.4
    drop_depth_mm: float = 0.3
    insert_depth_mm: float = 12.0
    insert_speed_mm_s: float = 8.0
    force_limit_n: float = 40.0
    jam_force_n: float = 25.0
    max_searches: int = 2
    workspace_radius_mm: float = 30.0
    timeout_factor: float = 3.0
    method: str = "auto"
    use_offset: bool = True
    admittance_damping_n_s_per_mm: float = 2.0
    admittance_integral_time_s: float | None = 0.1
    tool_stiffness_n_per_mm: float | None = None


@dataclass
class PhaseRecord:
    """One phase of an episode: name, robot-time span [s] and what happened."""

    name: str
    start_s: float
    end_s: float = math.nan
    note: str = ""


@dataclass
class EpisodeResult:
    """What an episode did. JSON-serialisable via :meth:`to_dict`.

    ``profile`` holds the rotation's samples: ``alpha_deg``, ``depth_mm`` (cap-centre height above
    the tube top, as the robot measured it), ``fz_raw_n``, ``fz_filtered_n``, ``time_s``.
    ``trace`` holds every cycle: ``time_s``, ``x_mm``, ``y_mm``, ``z_mm``, ``tilt_deg``,
    ``fz_raw_n``, ``fz_filtered_n``, ``phase``.
    """

    success: bool = False
    outcome: str = "not run"
    hole_direction_deg: float | None = None
    estimated_offset_mm: list[float] | None = None
    estimate: dict[str, Any] | None = None
    searches: int = 0
    entered_without_touching: bool = False
    used_known_hole: bool = False
    true_hole_direction_deg: float | None = None  # filled in by a simulator, never by a robot
    true_offset_mm: list[float] | None = None
    robot_time_s: float = 0.0
    path_length_mm: float = 0.0
    peak_force_n: float = 0.0
    phases: list[PhaseRecord] = field(default_factory=list)
    log: list[str] = field(default_factory=list)
    profile: dict[str, list[float]] = field(default_factory=dict)
    trace: dict[str, list[float]] = field(default_factory=dict)
    extra: dict[str, Any] = field(default_factory=dict)

    def phase_times_s(self) -> dict[str, float]:
        """Total robot time per phase name [s]."""
        out: dict[str, float] = {}
        for p in self.phases:
            out[p.name] = out.get(p.name, 0.0) + (p.end_s - p.start_s)
        return out

    def to_dict(self, with_trace: bool = True) -> dict[str, Any]:
        d = asdict(self)
        d["phase_times_s"] = self.phase_times_s()
        if not with_trace:
            d.pop("trace")
        return _clean(d)

    def save(self, path: str | Path) -> Path:
        """Write as JSON (atomically)."""
        from pegtube._io import atomic_write_text

        return atomic_write_text(path, json.dumps(self.to_dict()))


def _clean(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {k: _clean(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_clean(v) for v in obj]
    if isinstance(obj, np.generic):
        obj = obj.item()
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


_DROP_CYCLES = 3  # consecutive low-force cycles that count as the force drop (36 ms at 83 Hz)


class Abort(Exception):
    """An episode must stop: the reason is the outcome."""


_PHASE_IDS = {n: i for i, n in enumerate(
    ["approach", "descend", "settle", "rotate", "locate", "straighten", "advance", "insert",
     "retract", "known-hole", "spiral", "touch"])}


class InsertionController:
    """Runs the search-and-insert procedure on any :class:`Robot`.

    Args:
        robot: the robot (simulated or real).
        peg, tube: the parts (for localization and the radius check).
        config: the procedure's parameters.
        log: called with every log line (e.g. ``print``); lines are also kept in the result.
    """

    def __init__(self, robot: Robot, peg: Peg, tube: Tube, config: InsertionConfig | None = None,
                 log: Callable[[str], None] | None = None,
                 strategy: SearchStrategy | None = None) -> None:
        from pegtube.control.strategies import DepthStrategy

        self.robot, self.peg, self.tube = robot, peg, tube
        self.cfg = config or InsertionConfig()
        self.strategy: SearchStrategy = strategy or DepthStrategy(self.cfg.method, self.cfg.use_offset)
        self._log_cb = log
        self.known_hole_xy_mm: tuple[float, float] | None = None
        self.adm = Admittance(self.cfg.contact_force_n, self.cfg.admittance_damping_n_s_per_mm,
                              self.cfg.admittance_integral_time_s)

    # --- the episode -------------------------------------------------------------------------
    def _reset(self) -> EpisodeResult:
        self.res = res = EpisodeResult()
        self._trace: dict[str, list[float]] = {k: [] for k in (
            "time_s", "x_mm", "y_mm", "z_mm", "tilt_deg", "fz_raw_n", "fz_filtered_n", "phase")}
        self._phase = "approach"
        start = self.robot.read_pose()
        self._start_xy = (start.x_mm, start.y_mm)
        self._last = start
        return res

    def measure_profile(self) -> EpisodeResult:
        """Approach, touch down tilted and record one revolution; no localization, no insertion.

        For calibration and for comparing depth and force signals (the paper's Fig. 7).
        ``success`` is True when a full profile was recorded.
        """
        def body() -> str:
            self.approach(self.cfg.tilt_deg)
            self.begin("descend")
            if not self.guarded_descent(tilted=True):
                raise Abort("the peg entered the hole without touching: no profile to record")
            self.begin("settle")
            self.hold_force(0.3)
            self.rotate_record()
            return "profile recorded"

        return self._episode(body)

    def run(self) -> EpisodeResult:
        """One peg: search (unless a hole is remembered) and insert."""
        def body() -> str:
            if self.known_hole_xy_mm is not None:
                self._try_known_hole()
            else:
                self._search_and_insert()
            return "inserted"

        return self._episode(body)

    def _episode(self, body: Callable[[], str]) -> EpisodeResult:
        """Run ``body`` as one episode: an Abort retracts and becomes the outcome."""
        res = self._reset()
        try:
            res.outcome = body()
            res.success = True
        except Abort as exc:
            res.outcome = str(exc)
            self.log(f"abort: {exc}")
            self._retract()
        finally:
            self._end_phase()
            self.robot.stop()
            res.robot_time_s = self.robot.time_s()
            res.trace = self._trace
        return res

    def _search_and_insert(self) -> None:
        cfg, res = self.cfg, self.res
        tilt = self.strategy.search_tilt_deg(cfg)
        res.extra["strategy"] = self.strategy.name
        while True:
            self.approach(tilt)
            self.begin("descend")
            if not self.guarded_descent(tilted=tilt > 0):
                res.entered_without_touching = True
                self.log("the peg entered without touching the tube: releasing it into the hole")
                if tilt > 0:
                    self.begin("straighten")
                    self.straighten(force_control=False)
                break
            res.searches += 1
            if res.searches > cfg.max_searches:
                raise Abort(f"hole not found after {cfg.max_searches} searches")
            self.begin("settle")
            self.hold_force(0.3)
            if self.strategy.find_hole(self):
                break
            self.log("moved more than the peg radius without finding the hole: searching again")
        self.begin("insert")
        self.insert()

    def _try_known_hole(self) -> None:
        """Guarded move to the remembered hole, and insert; search instead if it hits the surface."""
        cfg = self.cfg
        assert self.known_hole_xy_mm is not None
        hx, hy = self.known_hole_xy_mm
        self.begin("known-hole")
        self.log(f"going to the remembered hole at ({hx:.3f}, {hy:.3f}) mm")
        p = self.robot.read_pose()
        self.move_to(p.moved(z_mm=cfg.surface_z_mm + cfg.approach_height_mm))
        self.move_to(ToolPose(hx, hy, cfg.surface_z_mm + cfg.approach_height_mm))
        if self.guarded_descent(tilted=False):
            self.log("the guarded move hit the tube surface: the remembered hole is wrong, searching")
            self.known_hole_xy_mm = None
            self._search_and_insert()
            return
        self.res.used_known_hole = True
        self.begin("insert")
        self.insert()

    # --- phases ------------------------------------------------------------------------------
    def approach(self, tilt_deg: float) -> None:
        """Up to the approach height above the surface, then tilt in the air (azimuth 0)."""
        cfg = self.cfg
        self.begin("approach")
        # the tilted peg's lowest rim point sits r sin(tilt) below the cap centre
        z_top = (cfg.surface_z_mm + cfg.approach_height_mm
                 + self.peg.radius_mm * math.sin(math.radians(tilt_deg)))
        p = self.robot.read_pose()
        self.move_to(p.moved(z_mm=max(p.z_mm, z_top)))
        self.move_to(self.robot.read_pose().moved(z_mm=z_top, tilt_deg=tilt_deg, azimuth_deg=0.0))

    def guarded_descent(self, tilted: bool) -> bool:
        """Lower until Fz >= touch force (True) or until the peg is clearly inside the hole (False)."""
        cfg = self.cfg
        p = self.robot.read_pose()
        z = p.z_mm
        # the peg is in the hole only when all of its cap is below the surface: for a tilted peg
        # the cap's high side sits r sin(theta) above its centre (its low side dips in far sooner,
        # while the high side may still hang over the face)
        floor = cfg.surface_z_mm - cfg.drop_depth_mm - 0.5
        if tilted:
            floor -= self.peg.radius_mm * math.sin(math.radians(cfg.tilt_deg))
        dz = cfg.descent_speed_mm_s * self.robot.period_s
        budget = (p.z_mm - floor) / cfg.descent_speed_mm_s
        t_end = self.robot.time_s() + cfg.timeout_factor * budget + 2.0
        while True:
            w = self.step(p.moved(z_mm=z))
            if w >= cfg.touch_force_n:
                self.log(f"contact at z = {self._last.z_mm:.4f} mm (Fz {w:.2f} N)")
                return True
            if self._last.z_mm < floor:
                return False
            z -= dz
            self.check_time(t_end)

    def hold_force(self, duration_s: float) -> None:
        """Admittance on z at the current pose."""
        self.adm.reset()
        p = self.robot.read_pose()
        z = p.z_mm
        n = max(1, round(duration_s / self.robot.period_s))
        for _ in range(n):
            fz = self.filtered_fz()
            z += self.adm.dz_mm(fz, self.robot.period_s)
            self.step(p.moved(z_mm=z))

    def rotate_record(self) -> dict[str, list[float]]:
        """The tilted 360 deg rotation under force control; returns and stores the samples."""
        cfg = self.cfg
        self.begin("rotate")
        self.adm.reset()
        p = self.robot.read_pose()
        z = p.z_mm
        n = max(36, round(cfg.rotation_time_s / self.robot.period_s))
        a0 = p.azimuth_deg
        prof: dict[str, list[float]] = {k: [] for k in ("alpha_deg", "depth_mm", "fz_raw_n",
                                                        "fz_filtered_n", "time_s")}
        t_end = self.robot.time_s() + cfg.timeout_factor * cfg.rotation_time_s + 2.0
        for k in range(n):
            z += self.adm.dz_mm(self.filtered_fz(), self.robot.period_s)
            self.step(p.moved(z_mm=z, azimuth_deg=a0 + 360.0 * (k + 1) / n))
            m = self._last
            fz_now = self.filtered_fz()
            sag = fz_now / cfg.tool_stiffness_n_per_mm if cfg.tool_stiffness_n_per_mm else 0.0
            prof["alpha_deg"].append(m.azimuth_deg)
            prof["depth_mm"].append(m.z_mm - cfg.surface_z_mm + sag)
            prof["fz_raw_n"].append(self.robot.read_wrench(filtered=False).fz_n)
            prof["fz_filtered_n"].append(fz_now)
            prof["time_s"].append(self.robot.time_s())
            self.check_time(t_end)
        self.res.profile = prof
        return prof

    def accept_estimate(self, est: HoleEstimate) -> None:
        """Record a localization result; abort if it failed."""
        self.res.estimate = est.to_dict()
        if not est:
            raise Abort(f"hole not found: {est.reason}")
        self.res.hole_direction_deg = est.hole_direction_deg
        if est.offset_mm is not None:
            self.res.estimated_offset_mm = [float(est.offset_mm[0]), float(est.offset_mm[1])]
        self.log(f"hole direction {est.hole_direction_deg:.2f} deg ({est.method}, confidence "
                 f"{est.confidence:.3f})" + (f", offset ({est.offset_mm[0]:.3f}, "
                                             f"{est.offset_mm[1]:.3f}) mm" if est.offset_mm else ""))

    def touch(self, azimuth_deg: float, lift_mm: float = 0.4) -> float:
        """Lift, turn the tilted peg to ``azimuth_deg`` in the air, touch down; returns the depth.

        One plunge of a touch-based search (Chhatpar & Branicky): the depth at first contact,
        measured like the rotation's samples.
        """
        cfg = self.cfg
        p = self.robot.read_pose()
        self.move_to(p.moved(z_mm=p.z_mm + lift_mm))
        q = self.robot.read_pose()
        self.move_to(q.moved(azimuth_deg=azimuth_deg), turn_speed_deg_s=120.0)
        if not self.guarded_descent(tilted=True):
            return math.nan
        m = self._last
        return m.z_mm - cfg.surface_z_mm

    def spiral(self, pitch_mm: float, speed_mm_s: float, max_radius_mm: float) -> bool:
        """Archimedean spiral of the vertical peg under force control until the force drops."""
        cfg = self.cfg
        self.begin("spiral")
        self.adm.reset()
        p = self.robot.read_pose()
        z = z_face = p.z_mm
        b = pitch_mm / (2 * math.pi)
        phi = 0.0
        below = 0
        t_end = self.robot.time_s() + cfg.timeout_factor * (
            math.pi * max_radius_mm**2 / (pitch_mm * speed_mm_s)) + 5.0
        while b * phi < max_radius_mm:
            rad = max(b * phi, pitch_mm / 4)
            phi += speed_mm_s * self.robot.period_s / math.hypot(rad, b)  # constant path speed
            x = p.x_mm + b * phi * math.cos(phi)
            y = p.y_mm + b * phi * math.sin(phi)
            z += self.adm.dz_mm(self.filtered_fz(), self.robot.period_s)
            self.step(ToolPose(x, y, z))
            below = self._low_force_cycles(below)
            if self._over_hole(below, z_face):
                self.log(f"force dropped at spiral radius {b * phi:.3f} mm")
                return True
            self.check_time(t_end)
        return False

    def straighten(self, force_control: bool) -> None:
        """Tilt back to vertical, keeping the contact force (feed-forward of the r sin(tilt) drop)."""
        cfg = self.cfg
        if force_control:
            self.begin("straighten")
        p = self.robot.read_pose()
        z = p.z_mm
        n = max(1, round(cfg.straighten_time_s / self.robot.period_s))
        r = self.peg.radius_mm
        for k in range(n):
            tilt_prev = cfg.tilt_deg * (1 - k / n)
            tilt = cfg.tilt_deg * (1 - (k + 1) / n)
            if force_control:
                # feed-forward: resting on its rim, the cap centre sits r sin(tilt) above the contact
                z += r * (math.sin(math.radians(tilt)) - math.sin(math.radians(tilt_prev)))
                z += self.adm.dz_mm(self.filtered_fz(), self.robot.period_s)
            self.step(p.moved(z_mm=z, tilt_deg=tilt))
        if force_control:
            self.hold_force(0.25)

    def advance(self, direction_deg: float, distance_mm: float | None = None) -> bool:
        """Move toward the hole under force control until the force drops; False if past r.

        With an estimated ``distance_mm`` the peg moves fast to just short of it, then creeps.
        """
        cfg = self.cfg
        self.begin("advance")
        self.adm.reset()
        p = self.robot.read_pose()
        z = p.z_mm
        z_face = p.z_mm  # vertical peg on the face
        phi = math.radians(direction_deg)
        ux, uy = math.cos(phi), math.sin(phi)
        fast_mm = 0.0
        if distance_mm is not None:
            gap = self.tube.inner_radius_mm - self.peg.radius_mm
            fast_mm = max(0.0, distance_mm - 3.0 * gap - 0.3)
        clearance = self.tube.inner_radius_mm - self.peg.radius_mm
        # the paper's check: re-search after moving the peg radius without finding the hole; after a
        # fast move to a fitted position, a short creep past it is all that should be needed
        limit = max(self.peg.radius_mm, fast_mm + min(self.peg.radius_mm, 2.0 + 4.0 * clearance))
        travelled = 0.0
        t_end = self.robot.time_s() + cfg.timeout_factor * (
            fast_mm / cfg.move_speed_mm_s + limit / cfg.advance_speed_mm_s) + 2.0
        x, y = p.x_mm, p.y_mm
        below = 0
        while travelled < limit:
            v = cfg.move_speed_mm_s if travelled < fast_mm else cfg.advance_speed_mm_s
            step = v * self.robot.period_s
            x += ux * step
            y += uy * step
            travelled += step
            fz = self.filtered_fz()
            z += self.adm.dz_mm(fz, self.robot.period_s)
            self.step(ToolPose(x, y, z))
            below = self._low_force_cycles(below)
            if self._over_hole(below, z_face):
                self.log(f"force dropped after {travelled:.3f} mm: the peg is over the hole")
                return True
            self.check_time(t_end)
        return False

    def _low_force_cycles(self, count: int) -> int:
        """Consecutive cycles with Fz below the drop threshold (debounce against one noisy sample)."""
        low = self.filtered_fz() < self.cfg.drop_force_frac * self.cfg.contact_force_n
        return count + 1 if low else 0

    def _over_hole(self, low_cycles: int, z_face: float) -> bool:
        """The hole is found when the force stayed low long enough or the peg sank by d; remember it."""
        if low_cycles >= _DROP_CYCLES or self._last.z_mm < z_face - self.cfg.drop_depth_mm:
            self.known_hole_xy_mm = (self._last.x_mm, self._last.y_mm)
            return True
        return False

    def insert(self) -> None:
        cfg = self.cfg
        p = self.robot.read_pose()
        target = cfg.surface_z_mm - cfg.insert_depth_mm
        z = p.z_mm
        dz = cfg.insert_speed_mm_s * self.robot.period_s
        t_end = self.robot.time_s() + cfg.timeout_factor * (p.z_mm - target) / cfg.insert_speed_mm_s + 2.0
        while self._last.z_mm > target + 0.05:
            z = max(target, z - dz)
            fz = self.step(p.moved(z_mm=z, tilt_deg=0.0))
            if fz > cfg.jam_force_n:
                raise Abort(f"jammed during insertion at z = {self._last.z_mm:.3f} mm (Fz {fz:.1f} N)")
            self.check_time(t_end)
        self.known_hole_xy_mm = (self._last.x_mm, self._last.y_mm)
        self.log(f"inserted to z = {self._last.z_mm:.3f} mm")

    def _retract(self) -> None:
        """Back up vertically to the approach height (best effort, never raises)."""
        self.begin("retract")
        try:
            p = self.robot.read_pose()
            top = self.cfg.surface_z_mm + self.cfg.approach_height_mm + 5.0
            n = max(1, round((top - p.z_mm) / (self.cfg.move_speed_mm_s * self.robot.period_s)))
            for k in range(n):
                self.robot.command(p.moved(z_mm=p.z_mm + (top - p.z_mm) * (k + 1) / n))
                self.robot.cycle()
        except Exception as exc:
            self.log(f"retract failed: {exc}")
        self._end_phase()

    # --- plumbing ----------------------------------------------------------------------------
    def move_to(self, target: ToolPose, turn_speed_deg_s: float = 20.0) -> None:
        """Straight-line move with position control (no force loop), guarded by the force limit."""
        p = self.robot.read_pose()
        dist = math.dist((p.x_mm, p.y_mm, p.z_mm), (target.x_mm, target.y_mm, target.z_mm))
        dtilt = abs(target.tilt_deg - p.tilt_deg)
        daz = abs((target.azimuth_deg - p.azimuth_deg + 180.0) % 360.0 - 180.0) if p.tilt_deg > 0 else 0.0
        dur = max(dist / self.cfg.move_speed_mm_s, dtilt / 20.0, daz / turn_speed_deg_s,
                  self.robot.period_s)
        n = max(1, round(dur / self.robot.period_s))
        t_end = self.robot.time_s() + self.cfg.timeout_factor * dur + 2.0
        for k in range(n):
            s = (k + 1) / n
            az = p.azimuth_deg + ((target.azimuth_deg - p.azimuth_deg + 180.0) % 360.0 - 180.0) * s
            self.step(ToolPose(p.x_mm + (target.x_mm - p.x_mm) * s,
                               p.y_mm + (target.y_mm - p.y_mm) * s,
                               p.z_mm + (target.z_mm - p.z_mm) * s,
                               p.tilt_deg + (target.tilt_deg - p.tilt_deg) * s, az))
            self.check_time(t_end)

    def filtered_fz(self) -> float:
        return self.robot.read_wrench(filtered=True).fz_n

    def step(self, pose: ToolPose) -> float:
        """Command, cycle, read, record, check the force limit and workspace; returns filtered Fz."""
        cfg = self.cfg
        self.robot.command(pose)
        self.robot.cycle()
        m = self.robot.read_pose()
        w = self.robot.read_wrench(filtered=True)
        raw = self.robot.read_wrench(filtered=False)
        self.res.path_length_mm += math.dist((m.x_mm, m.y_mm, m.z_mm),
                                             (self._last.x_mm, self._last.y_mm, self._last.z_mm))
        self._last = m
        fmag = math.hypot(*w.force_n)
        self.res.peak_force_n = max(self.res.peak_force_n, fmag)
        tr = self._trace
        tr["time_s"].append(self.robot.time_s())
        tr["x_mm"].append(m.x_mm)
        tr["y_mm"].append(m.y_mm)
        tr["z_mm"].append(m.z_mm)
        tr["tilt_deg"].append(m.tilt_deg)
        tr["fz_raw_n"].append(raw.fz_n)
        tr["fz_filtered_n"].append(w.fz_n)
        tr["phase"].append(float(_PHASE_IDS.get(self._phase, -1)))
        if fmag > cfg.force_limit_n:
            raise Abort(f"force limit: {fmag:.1f} N > {cfg.force_limit_n:g} N in {self._phase}")
        if math.dist((m.x_mm, m.y_mm), self._start_xy) > cfg.workspace_radius_mm:
            raise Abort(f"workspace limit: {cfg.workspace_radius_mm:g} mm from the start in {self._phase}")
        if m.z_mm < cfg.surface_z_mm - cfg.insert_depth_mm - 5.0:
            raise Abort(f"workspace limit: below z = {cfg.surface_z_mm - cfg.insert_depth_mm - 5.0:g} mm")
        return w.fz_n

    def check_time(self, t_end: float) -> None:
        if self.robot.time_s() > t_end:
            raise Abort(f"timeout in phase {self._phase}")

    def begin(self, name: str) -> None:
        self._end_phase()
        self._phase = name
        self.res.phases.append(PhaseRecord(name, self.robot.time_s()))

    def _end_phase(self) -> None:
        if self.res.phases and math.isnan(self.res.phases[-1].end_s):
            self.res.phases[-1].end_s = self.robot.time_s()

    def log(self, msg: str) -> None:
        line = f"[{self.robot.time_s():7.3f} s] {self._phase:10s} {msg}"
        self.res.log.append(line)
        if self._log_cb is not None:
            self._log_cb(line)
