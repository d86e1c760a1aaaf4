"""The controller's parameters: the procedure (:class:`InsertionConfig`) and its limits
(:class:`SafetyConfig`). Both are frozen and validated on construction, with one-line errors
that name the bad value and what is allowed. mm, deg, N, s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from pegtube.config_schema import from_mapping
from pegtube.control.presets import PRESETS
from pegtube.errors import PegtubeError, check_bool, check_choice, check_number

LOCATE_METHODS = ("auto", "argmin", "cusp", "fit", "particle")
ROTATION_STOPS = ("full", "confident")
#: ``rotation_stop = "confident"``: the first fit of the arc at this much of the turn, then one
#: every step; two fits in a row must reach the confidence, agree (see arc_stop_sigma_mm) and
#: have the fitted hole direction inside the arc turned (ArcStop.offer; docs/design-notes.md#arc-stop)
ARC_FIRST_CHECK_DEG = 120.0
ARC_CHECK_STEP_DEG = 30.0
#: the fitted hole direction must lie at least this far into the arc: its hole-ward flank
#: recorded (docs/design-notes.md#arc-lead-margin)
ARC_LEAD_MARGIN_DEG = 30.0
ARC_STOP_CONFIDENCE = 0.99
ARC_STOP_SIGMA_MIN_MM = 0.02
ARC_STOP_SIGMA_MAX_MM = 0.1
#: the start-position prior when none is given, in peg radii
DEFAULT_PRIOR_RADII = 1.5
#: the radius holding 99 % of a 2-D Gaussian's draws, in sigmas: sqrt(2 ln 100)
GAUSSIAN_99_RADIUS = math.sqrt(2.0 * math.log(100.0))


def _pos(name: str, v: object) -> float:
    return check_number(name, v, lo=0.0, lo_open=True)


#: every number of :class:`SafetyConfig`: (lowest, highest, integer, which way is tighter). The
#: ranges refuse what protects nothing: a force limit above 200 N (the procedure pushes with
#: 2-16 N; a wrist F/T of this class reads a few hundred N), a sensor sample older than 0.5 s,
#: a workspace wider than 200 mm around the start (the search moves a few peg radii), a contact
#: stiffness below 10 N/mm (it would allow fast approaches on any real arm). Limits in a cell file
#: must lie inside them; a ROS 2 goal may only tighten the cell's (:meth:`SafetyConfig.loosened_by`).
SAFETY_RANGES: dict[str, tuple[float, float, bool, str]] = {
    "force_limit_n": (0.0, 200.0, False, "lower"),
    "jam_force_n": (0.0, 200.0, False, "lower"),
    "budget_margin": (0.0, 1.0, False, "lower"),
    "contact_stiffness_n_per_mm": (10.0, 20000.0, False, "higher"),
    "sensor_delay_s": (0.0, 0.2, False, "higher"),
    "spike_jump_n": (0.0, 100.0, False, "lower"),
    "max_wrench_age_s": (0.0, 0.5, False, "lower"),
    "frozen_samples": (2, 50, True, "lower"),
    "max_bias_n": (0.0, 500.0, False, "lower"),
    "max_noise_n": (0.0, 10.0, False, "lower"),
    "track_tol_mm": (0.0, 5.0, False, "lower"),
    "track_tol_deg": (0.0, 5.0, False, "lower"),
    "track_cycles": (2, 50, True, "lower"),
    "track_lag_cycles": (0, 50, True, "lower"),
    "workspace_radius_mm": (0.0, 200.0, False, "lower"),
    "workspace_below_mm": (0.0, 50.0, False, "lower"),
    "workspace_above_mm": (0.0, 500.0, False, "lower"),
    "max_tilt_deg": (0.0, 45.0, False, "lower"),
    "max_speed_mm_s": (0.0, 250.0, False, "lower"),
    "max_turn_deg_s": (0.0, 360.0, False, "lower"),
    "clock_stall_cycles": (2, 100, True, "lower"),
    "timeout_factor": (1.0, 20.0, False, "lower"),
    "episode_wall_timeout_s": (0.0, 3600.0, False, "lower"),
}
_ZERO_OK = {"budget_margin", "sensor_delay_s"}  # 0 is a valid setting of these


@dataclass(frozen=True)
class SafetyConfig:
    """Limits and sensor-health checks that run under every phase (see docs/safety.md).

    Attributes:
        force_limit_n: any force magnitude above this stops, retracts and aborts.
        jam_force_n: a force along the insertion above this during insertion is a jam.
        budget_margin: the true force may exceed ``force_limit_n`` by at most this fraction
            while the controller reacts; the contact speeds are checked against it
            (:class:`pegtube.control.safety.ForceBudget`).
        contact_stiffness_n_per_mm: stiffness between the commanded pose and a rigid contact
            (servo, arm, sensor, gripper), for the force budget. 200 N/mm is the simulated
            cell's; measure it on a real cell (a slow press on the tube, Fz against z).
        sensor_delay_s: delay of the force reading behind the true force (the real-time
            low-pass filter's group delay; 10 ms for the paper's 40 Hz 4th-order Butterworth).
        spike_jump_n: a reading that jumps by more than this from the last accepted one is held
            for one cycle and accepted only if the next reading confirms it. One-cycle spikes are
            rejected; a real step costs one cycle of delay.
        max_wrench_age_s: an F/T sample older than this is a sensor fault. While a sample is
            older than one period the controller holds still.
        frozen_samples: this many bit-identical F/T readings in a row, from a sensor that showed
            noise at the tare, is a frozen-sensor fault.
        require_sensor_noise: refuse a sensor that shows no noise at all at the tare (a live
            strain-gauge sensor always does; a frozen, disconnected or zero-filled one does not).
            Switch it off only for a noiseless simulated sensor.
        max_bias_n: a tare larger than this (N) means the sensor is broken or in other units.
        max_noise_n: free-air force noise (1 sigma) above this (N) is implausible: a wrong
            scaling, a broken gauge, or a cable picking up interference.
        track_tol_mm, track_tol_deg: the measured pose must stay this close to one of the last
            ``track_lag_cycles + 1`` commanded poses ...
        track_cycles: ... or, after this many cycles in a row, the robot is stopped (a stall,
            partial motion, a runaway, a controller that does not apply the corrections).
        track_lag_cycles: how many cycles the robot may lag behind its set-point.
        workspace_radius_mm: the tool may not move further than this from its start,
            horizontally.
        workspace_below_mm: ... nor more than this below the insertion depth ...
        workspace_above_mm: ... nor more than this above its start.
        max_tilt_deg: largest tilt ever commanded.
        max_speed_mm_s: largest commanded speed [mm/s] (per-cycle step / period).
        max_turn_deg_s: largest commanded angular speed of the tool axis [deg/s].
        clock_stall_cycles: this many cycles without the robot's clock advancing is a fault.
        timeout_factor: a phase times out after this x its nominal duration + 2 s (robot time).
        episode_wall_timeout_s: no episode runs longer than this on the wall clock.
    """

    force_limit_n: float = 40.0
    jam_force_n: float = 25.0
    budget_margin: float = 0.25
    contact_stiffness_n_per_mm: float = 200.0
    sensor_delay_s: float = 0.010
    spike_jump_n: float = 8.0
    max_wrench_age_s: float = 0.05
    frozen_samples: int = 4
    require_sensor_noise: bool = True
    max_bias_n: float = 200.0
    max_noise_n: float = 2.0
    track_tol_mm: float = 0.5
    track_tol_deg: float = 0.5
    track_cycles: int = 3
    track_lag_cycles: int = 3
    workspace_radius_mm: float = 30.0
    workspace_below_mm: float = 5.0
    workspace_above_mm: float = 100.0
    max_tilt_deg: float = 20.0
    max_speed_mm_s: float = 25.0
    max_turn_deg_s: float = 180.0
    clock_stall_cycles: int = 3
    timeout_factor: float = 3.0
    episode_wall_timeout_s: float = 600.0

    def __post_init__(self) -> None:
        for name, (lo, hi, integer, _) in SAFETY_RANGES.items():
            check_number(name, getattr(self, name), lo=lo, hi=hi, lo_open=lo == 0.0 and not integer
                         and name not in _ZERO_OK, integer=integer)
        check_number("max_tilt_deg", self.max_tilt_deg, lo=0.0, hi=45.0, lo_open=True, hi_open=True)
        check_bool("require_sensor_noise", self.require_sensor_noise)
        if self.jam_force_n > self.force_limit_n:
            raise PegtubeError(f"jam_force_n={self.jam_force_n:g} must not exceed "
                               f"force_limit_n={self.force_limit_n:g}")

    @classmethod
    def from_mapping(cls, data: dict[str, Any], where: str = "safety") -> SafetyConfig:
        """Build from a dict (a TOML table); unknown keys are errors."""
        return from_mapping(cls, data, where)

    def loosened_by(self, other: SafetyConfig) -> list[str]:
        """The settings in which ``other`` is less safe than this one, in words (empty: none).

        Each setting has a direction that makes it tighter (:data:`SAFETY_RANGES`): a lower
        force limit, a shorter sensor age, a smaller workspace, a stiffer assumed contact (a
        slower allowed approach), the live-sensor check on rather than off.
        """
        out = []
        for name, (_, _, _, tighter) in SAFETY_RANGES.items():
            mine, theirs = getattr(self, name), getattr(other, name)
            if (tighter == "lower" and theirs > mine) or (tighter == "higher" and theirs < mine):
                out.append(f"{name} = {theirs:g} (the cell's: {mine:g}; a goal may only make it "
                           f"{tighter})")
        if self.require_sensor_noise and not other.require_sensor_noise:
            out.append("require_sensor_noise = false (the cell's: true)")
        return out


@dataclass(frozen=True)
class InsertionConfig:
    """Parameters of the search-and-insert procedure. mm, deg, N, s.

    Attributes:
        tilt_deg: search tilt theta.
        contact_force_n: F_desired held during rotation and advance.
        touch_force_n: contact is declared when Fz exceeds this for two cycles in a row.
        surface_z_mm: height of the tube's top face in the robot base frame; depth = z - this.
            None: find it by a guarded touch-off below the start pose (a vertical peg landing
            flat on the face), within ``touch_off_travel_mm``.
        surface_tolerance_mm: how far the real surface may be from ``surface_z_mm`` (vision,
            fixture, tube tilt across the peg). A contact outside the geometry's range widened
            by this is an error, and so is no contact below it.
        start_uncertainty_mm: the radius around the tube axis within which the start position is
            trusted to lie (default: 1.5 peg radii, or 3.03 ``start_sigma_mm`` + 0.5 mm); it
            bounds where the geometry puts the first contact.
        start_sigma_mm: the start position's error as a Gaussian, 1 sigma per axis [mm] (a
            vision system's), when known: the adaptive strategy's expected spiral time uses
            E[d^2] = 2 sigma^2 (a uniform draw within the prior radius R has R^2 / 3).
        approach_height_mm: height above the surface from which the descent starts.
        descent_speed_mm_s: top speed of the force-controlled descent (the paper warns of impact
            thrust: see the force budget).
        fast_descent: in free space the descent moves at ``descent_speed_mm_s`` until the touch
            force, then the force loop takes over. False (the default, and every campaign in
            ``docs/``): the force loop alone, whose free-space speed is F_desired / B, 1.67 mm/s
            with the defaults, below ``descent_speed_mm_s``.
        settle_time_s: the force loop holds F_desired this long on first contact before the
            rotation (the depth means nothing before it settles).
        approach_turn_deg_s: turn rate of the free move that tilts the peg above the surface.
        rotation_time_s: duration of the 360 deg rotation.
        rotation_stop: ``"full"`` (the paper: one whole turn) or ``"confident"``: from
            ``ARC_FIRST_CHECK_DEG`` of the turn on, every ``ARC_CHECK_STEP_DEG`` the exact model
            is fitted to the arc recorded so far (:func:`pegtube.estimation.locate_arc`), and the
            rotation stops once two fits in a row are confident (``ARC_STOP_CONFIDENCE``), tight
            (sigma below ``arc_stop_sigma_mm``), agree within that, and the fitted hole direction
            lies inside the arc, ``ARC_LEAD_MARGIN_DEG`` or more after its start (the turn starts
            at azimuth 0); else it turns on, and
            the whole turn is localized as usual. On a real robot the fit runs in a separate
            process while the rotation goes on; in the simulator, at the checkpoint.
        straighten_time_s: duration of the tilt back to the tube's axis.
        advance_speed_mm_s: creeping speed along the hole direction (the paper's k).
        move_speed_mm_s: speed of free moves above the surface and of the move to a fitted hole
            position.
        drop_force_frac: the hole is found when Fz < this x F_desired ...
        drop_depth_mm: ... or when the peg sinks this much (d) below its on-face height.
        insert_depth_mm: final depth of the cap centre below the measured surface.
        insert_speed_mm_s: top insertion speed.
        insert_force_n: the insertion is force-limited: pushing against a resistance, the force
            settles at this instead of growing with the commanded depth.
        jam_time_s: no progress for this long while pushing is a jam.
        wall_force_n: lateral force that marks a wall in the final check.
        wall_speed_mm_s: speed of the guarded lateral moves of that check.
        prove_while_inserting: that check's probes run during the insertion, from 3 mm into the
            bore on, instead of after it (the push goes on along the axis while they move across
            it). False (the default, and every campaign in ``docs/``): after the insertion.
        touch_off_travel_mm: longest guarded descent when the surface height is not given.
        max_searches: rotations allowed per episode.
        max_search_time_s: a cycle-time budget: the search gives up (retracts, "timeout") once
            the episode has run this long on the robot's clock before the insertion starts.
            None: no budget beyond the phases' own timeouts.
        method: localization method for :func:`pegtube.locate`.
        use_offset: move straight to the fitted hole position when the method gives one.
        align_to_tube: straighten to the fitted axis of the tube (a tube not square to the
            robot, up to 3 deg) and insert along it; False keeps the peg vertical.
        grasp_calibration_xy_mm: a flat spot of the part, clear of the hole, in the base frame
            [mm]: before each search the grasp is measured there (two tilted turns,
            :meth:`InsertionController.calibrate_grasp`) and the episode runs on the robot shown as
            its peg (docs/design-notes.md#crooked-grasp). None: the grasp is taken as perfect.
        grasp_tolerance_mm: how far the gripper may hold the peg's cap centre off the tool point
            [mm]. An offset o adds o sin(tilt) cos(turn) to the profile, which a fit takes for a
            tube tilt; a fitted tube tilt that small an offset could make is not followed
            (docs/design-notes.md#crooked-grasp). 0: the grasp is taken as perfect.
        admittance_damping_n_s_per_mm, admittance_integral_time_s: the force loop (see Admittance).
        tool_stiffness_n_per_mm: vertical stiffness between the encoders and the peg tip (arm,
            sensor, gripper), when calibrated. The recorded depth is then z + Fz / k, the height
            where the peg actually touches. None records the kinematic z as the paper does.
        tare_time_s: duration of the free-air F/T tare before each descent.
        edge_catch_force_n, edge_catch_lift_mm: in the spiral, a lateral force above this means
            the cap's rim caught the hole's edge: the path stops and the peg lifts by this per
            cycle until the force eases (the lateral force would otherwise grow at speed x
            stiffness). In the advance it means the cap met the far wall of the bore's mouth:
            the peg backs off until the force halves and holds still under the force loop.
        robot_position_sigma_mm: the robot's own position error over an episode (repeatability
            and drift, rms), added to the estimate's model uncertainty in the controller: the
            profile cannot see it. 0.08 mm was measured on MuJoCo episodes with the paper's
            0.1 mm repeatability (``benchmarks/eval_sigma.py --sim``).
        safety: limits and sensor-health checks.
    """

    tilt_deg: float = 7.5
    contact_force_n: float = 5.0
    touch_force_n: float = 1.5
    surface_z_mm: float | None = None
    surface_tolerance_mm: float = 1.0
    start_uncertainty_mm: float | None = None
    start_sigma_mm: float | None = None
    approach_height_mm: float = 2.0
    descent_speed_mm_s: float = 2.5
    fast_descent: bool = False
    settle_time_s: float = 0.3
    approach_turn_deg_s: float = 20.0
    rotation_time_s: float = 6.0
    rotation_stop: str = "full"
    straighten_time_s: float = 0.6
    advance_speed_mm_s: float = 2.0
    move_speed_mm_s: float = 10.0
    drop_force_frac: float = 0.4
    drop_depth_mm: float = 0.3
    insert_depth_mm: float = 12.0
    insert_speed_mm_s: float = 8.0
    insert_force_n: float = 16.0
    jam_time_s: float = 0.25
    wall_force_n: float = 2.0
    wall_speed_mm_s: float = 1.5
    prove_while_inserting: bool = False
    touch_off_travel_mm: float = 20.0
    max_searches: int = 2
    max_search_time_s: float | None = None
    method: str = "auto"
    use_offset: bool = True
    align_to_tube: bool = True
    grasp_tolerance_mm: float = 0.0
    grasp_calibration_xy_mm: tuple[float, float] | None = None
    admittance_damping_n_s_per_mm: float = 3.0
    admittance_integral_time_s: float | None = 0.1
    tool_stiffness_n_per_mm: float | None = None
    tare_time_s: float = 0.2
    edge_catch_force_n: float = 10.0
    edge_catch_lift_mm: float = 0.02
    robot_position_sigma_mm: float = 0.08
    safety: SafetyConfig = field(default_factory=SafetyConfig)

    def __post_init__(self) -> None:
        check_number("tilt_deg", self.tilt_deg, lo=0.0, hi=45.0, hi_open=True)
        for name in ("contact_force_n", "touch_force_n", "surface_tolerance_mm", "approach_height_mm",
                     "descent_speed_mm_s", "rotation_time_s", "straighten_time_s",
                     "advance_speed_mm_s", "move_speed_mm_s", "drop_depth_mm", "insert_depth_mm",
                     "insert_speed_mm_s", "insert_force_n", "jam_time_s", "wall_force_n",
                     "wall_speed_mm_s", "touch_off_travel_mm", "admittance_damping_n_s_per_mm",
                     "tare_time_s", "edge_catch_force_n", "edge_catch_lift_mm", "settle_time_s",
                     "approach_turn_deg_s"):
            _pos(name, getattr(self, name))
        check_number("robot_position_sigma_mm", self.robot_position_sigma_mm, lo=0.0, hi=10.0)
        check_number("drop_force_frac", self.drop_force_frac, lo=0.0, hi=1.0, lo_open=True,
                     hi_open=True)
        check_number("max_searches", self.max_searches, lo=1, hi=100, integer=True)
        if self.surface_z_mm is not None:
            check_number("surface_z_mm", self.surface_z_mm, lo=-1e5, hi=1e5)
        for name in ("start_uncertainty_mm", "start_sigma_mm", "admittance_integral_time_s",
                     "tool_stiffness_n_per_mm", "max_search_time_s"):
            if getattr(self, name) is not None:
                _pos(name, getattr(self, name))
        check_choice("method", self.method, LOCATE_METHODS)
        check_choice("rotation_stop", self.rotation_stop, ROTATION_STOPS)
        for name in ("use_offset", "fast_descent", "prove_while_inserting", "align_to_tube"):
            check_bool(name, getattr(self, name))
        check_number("grasp_tolerance_mm", self.grasp_tolerance_mm, lo=0.0, hi=2.0)
        spot = self.grasp_calibration_xy_mm
        if spot is not None:
            if not (isinstance(spot, tuple | list) and len(spot) == 2):
                raise PegtubeError(f"grasp_calibration_xy_mm={spot!r}: allowed [x, y] in mm")
            for v in spot:
                check_number("grasp_calibration_xy_mm", v)
        if self.touch_force_n >= self.contact_force_n:
            raise PegtubeError(f"touch_force_n={self.touch_force_n:g} must be smaller than "
                               f"contact_force_n={self.contact_force_n:g}")
        if not isinstance(self.safety, SafetyConfig):
            raise PegtubeError(f"safety={self.safety!r} must be a SafetyConfig")
        lim = self.safety.force_limit_n
        for name in ("contact_force_n", "insert_force_n", "wall_force_n"):
            if getattr(self, name) >= self.safety.jam_force_n:
                raise PegtubeError(f"{name}={getattr(self, name):g} must be smaller than the "
                                   f"jam_force_n={self.safety.jam_force_n:g} (force_limit_n={lim:g})")
        if self.tilt_deg > self.safety.max_tilt_deg:
            raise PegtubeError(f"tilt_deg={self.tilt_deg:g} exceeds safety.max_tilt_deg="
                               f"{self.safety.max_tilt_deg:g}")
        for name in ("descent_speed_mm_s", "advance_speed_mm_s", "move_speed_mm_s",
                     "insert_speed_mm_s", "wall_speed_mm_s"):
            if getattr(self, name) > self.safety.max_speed_mm_s:
                raise PegtubeError(f"{name}={getattr(self, name):g} exceeds safety.max_speed_mm_s="
                                   f"{self.safety.max_speed_mm_s:g}")
        if self.approach_turn_deg_s > self.safety.max_turn_deg_s:
            raise PegtubeError(f"approach_turn_deg_s={self.approach_turn_deg_s:g} exceeds "
                               f"safety.max_turn_deg_s={self.safety.max_turn_deg_s:g}")
        if self.rotation_time_s < 360.0 / self.safety.max_turn_deg_s:
            raise PegtubeError(f"rotation_time_s={self.rotation_time_s:g} turns faster than "
                               f"safety.max_turn_deg_s={self.safety.max_turn_deg_s:g} allows "
                               f"(>= {360.0 / self.safety.max_turn_deg_s:g} s)")

    @classmethod
    def from_mapping(cls, data: dict[str, Any], where: str = "") -> InsertionConfig:
        """Build from a dict (a TOML table), with a ``safety`` sub-table; unknown keys are errors.

        ``preset`` names a set of settings from :data:`PRESETS`; the table's other keys override
        it (``preset = "fast"`` with ``rotation_time_s = 3.0``: the fast settings, a 3 s turn).
        """
        if isinstance(data, dict) and "preset" in data:
            name = data["preset"]
            if not isinstance(name, str) or name not in PRESETS:
                at = f"{where}: " if where else ""
                raise PegtubeError(f"{at}preset={name!r} is unknown; allowed: {', '.join(PRESETS)}")
            data = {**PRESETS[name], **{k: v for k, v in data.items() if k != "preset"}}
        return from_mapping(cls, data, where)

    def arc_stop_sigma_mm(self, clearance_mm: float) -> float:
        """How tight (1 sigma) and how close two arc fits must be to stop the rotation [mm]:
        half the radial clearance, within 0.02-0.1 mm."""
        return min(ARC_STOP_SIGMA_MAX_MM, max(ARC_STOP_SIGMA_MIN_MM, 0.5 * clearance_mm))

    def prior_radius_mm(self, peg_radius_mm: float) -> float:
        """Radius of the start-position prior (see ``start_uncertainty_mm``)."""
        if self.start_uncertainty_mm is not None:
            return self.start_uncertainty_mm
        if self.start_sigma_mm is not None:
            return GAUSSIAN_99_RADIUS * self.start_sigma_mm + 0.5
        return DEFAULT_PRIOR_RADII * peg_radius_mm

    def mean_square_start_mm2(self, peg_radius_mm: float) -> float:
        """E[d^2] of the start's distance from the axis [mm^2]: 2 sigma^2 for a Gaussian start
        error, else R^2 / 3 (uniform in distance within the prior radius R)."""
        if self.start_sigma_mm is not None:
            return 2.0 * self.start_sigma_mm**2
        return self.prior_radius_mm(peg_radius_mm) ** 2 / 3.0

