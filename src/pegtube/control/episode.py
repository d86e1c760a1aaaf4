"""What an episode knows: the parts, the procedure, the loop, the state, the evidence.

:class:`Episode` holds the episode's :class:`~pegtube.control.cycle.Cycle`, its
:class:`~pegtube.control.state.EpisodeState` and :class:`~pegtube.control.state.Evidence`, and
answers the geometry's questions (how far from the axis the peg may be, where the first contact
can be). The motion primitives (:mod:`pegtube.control.primitives`) take it as their first
argument; :class:`~pegtube.control.motions.Motions` adds them to it as methods. The state changes
only through the setters here, which validate.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

from pegtube.control.budget import ForceBudget
from pegtube.control.config import InsertionConfig
from pegtube.control.cycle import Cycle, Motion
from pegtube.control.envelope import (
    ContactEnvelope,
    cached_envelope,
    contact_envelope,
    envelope_key,
    is_cached,
    store,
)
from pegtube.control.force import Admittance
from pegtube.control.outcome import Abort, EpisodeResult, FaultKind
from pegtube.control.robot import Robot, ToolPose
from pegtube.control.state import EpisodeState, Evidence
from pegtube.geometry import Peg, Tube
from pegtube.geometry.parts import check_fit

#: the largest tube tilt a fit may report before the fixture is called wrong [deg]
MAX_TUBE_TILT_DEG = 3.5
#: the force must stay low this long to count as the drop (3 cycles at 83 Hz)
DROP_CONFIRM_S = 0.036
#: a peg this close to the axis (a fraction of r), or with no fitted offset (the fit fails mostly
#: there: the cap sits in the bore's mouth), straightens in no less than
#: :data:`~pegtube.control.primitives.straighten.NEAR_AXIS_STRAIGHTEN_S`: quicker, its rim meets
#: the bore's edge as it drops into the mouth (docs/cycle_time.md)
NEAR_AXIS_FRAC = 0.25


def known_sigma_mm(sigma_mm: float | None) -> float:
    """An estimate's position sigma, 0 when it gives none (or a non-finite one)."""
    return sigma_mm if sigma_mm is not None and math.isfinite(sigma_mm) else 0.0


class Episode:
    """The episode's parts, procedure, loop, state and geometry on one robot.

    Args:
        robot: the robot (simulated or real); peg, tube: the parts; config: the procedure.
        log: called with every log line.

    Raises:
        PegtubeError: if the peg does not fit the tube, the robot's period is not a number in
            (0, 1) s, or a contact speed or force loop of ``config`` is beyond the force budget.
    """

    def __init__(self, robot: Robot, peg: Peg, tube: Tube, config: InsertionConfig,
                 log: Callable[[str], None] | None = None) -> None:
        check_fit(peg, tube)
        self.cycle = Cycle(robot, config, log)
        self.peg, self.tube, self.cfg = peg, tube, config
        # the low force must last DROP_CONFIRM_S whatever the cycle: at 4 ms a bounce of the
        # contact can leave three cycles below the threshold while the peg is still on the face
        self.drop_cycles = max(3, math.ceil(DROP_CONFIRM_S / self.cycle.period_s - 1e-9))
        self.budget = ForceBudget.of(config, self.cycle.period_s)
        self.budget.check(config)
        self.budget.check_loops(config)
        self.state = EpisodeState(surface_z_mm=config.surface_z_mm)
        self.evidence = Evidence()
        self.known_hole_xy_mm: tuple[float, float] | None = None

    # --- the episode -------------------------------------------------------------------------------
    @property
    def res(self) -> EpisodeResult:
        return self.cycle.res

    @property
    def in_place(self) -> bool:
        """The robot's clock waits for us (a simulator): long work is done in place."""
        return self.cycle.in_place

    @property
    def commanded(self) -> ToolPose:
        return self.cycle.cmd

    def start_episode(self) -> EpisodeResult:
        """A fresh result, checks and limits, from the pose the robot is at now."""
        res = self.cycle.start_episode()
        self.state.search_radius_mm = None
        self._set_floor()
        self.state.last_touch_z_mm = None
        self.state.measured_surface_z_mm = None
        self.evidence = Evidence()
        res.evidence = self.evidence
        return res

    def _set_floor(self) -> None:
        s, st = self.cfg.safety, self.state
        if st.surface_z_mm is not None:
            floor = st.surface_z_mm - self.cfg.insert_depth_mm - s.workspace_below_mm
        else:
            floor = self.cycle.start_pose.z_mm - self.cfg.touch_off_travel_mm - s.workspace_below_mm
        self.cycle.set_floor(floor)

    def log(self, msg: str) -> None:
        self.cycle.log(msg)

    def count(self, key: str, n: int = 1) -> None:
        """Add ``n`` to a counter of the episode's result (``res.extra``)."""
        self.res.extra[key] = self.res.extra.get(key, 0) + n

    def admittance(self, force_n: float, max_speed_mm_s: float, integral: bool = True) -> Admittance:
        """The z force loop of ``config`` toward ``force_n`` (see :meth:`Cycle.admittance`)."""
        return self.cycle.admittance(force_n, max_speed_mm_s, integral)

    # --- the state: read by the primitives, changed through these -----------------------------------
    def surface(self) -> float:
        """The surface height in use (given, or found by the touch-off).

        Raises:
            Abort: (no contact) while it is unknown.
        """
        if self.state.surface_z_mm is None:
            raise Abort("the surface height is unknown: give surface_z_mm or run the touch-off",
                        FaultKind.NO_CONTACT)
        return self.state.surface_z_mm

    def found_surface(self, z_mm: float) -> None:
        """The touch-off found the surface: it is the one in use, and the workspace follows it."""
        self.state.surface_z_mm = z_mm
        self.state.measured_surface_z_mm = z_mm
        self._set_floor()

    def set_tube_axis(self, tilt_deg: float, azimuth_deg: float) -> None:
        """The fitted axis of the tube; straighten, insert and verify follow it.

        Raises:
            Abort: (hole not found) for a tilt beyond :data:`MAX_TUBE_TILT_DEG`: fix the fixture.
        """
        if not (0.0 <= tilt_deg <= MAX_TUBE_TILT_DEG):
            raise Abort(f"fitted tube tilt {tilt_deg:.2f} deg is beyond {MAX_TUBE_TILT_DEG:g} deg: fix the "
                        "fixture", FaultKind.NOT_FOUND)
        self.state.tube_axis_deg = (tilt_deg, azimuth_deg % 360.0)

    def reset_tube_axis(self) -> None:
        """Back to the vertical: a new search fits the tube afresh."""
        self.state.tube_axis_deg = (0.0, 0.0)

    def set_search_radius(self, radius_mm: float) -> None:
        """How far from the axis this episode's search may start (a pattern around the start)."""
        self.state.search_radius_mm = radius_mm

    # --- geometry ------------------------------------------------------------------------------------
    def prior_radius_mm(self) -> float:
        """How far from the hole's axis the peg may be now [mm].

        The start lies within the prior radius of the axis (or the search radius, for a strategy
        searching on a pattern); every move since adds its distance: a re-search after an advance
        that went the wrong way starts that much further out.
        """
        prior = self.cfg.prior_radius_mm(self.peg.radius_mm)
        if self.state.search_radius_mm is not None:
            prior = max(prior, self.state.search_radius_mm)
        p, s = self.cycle.cmd, self.cycle.start_pose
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
        return distance_mm <= self.profile_reach_mm() + 3.0 * known_sigma_mm(sigma_mm)

    def near_axis(self, offset_mm: tuple[float, float] | None) -> bool:
        """Whether an estimate puts the peg near the tube's axis: a fitted offset within
        :data:`NEAR_AXIS_FRAC` r, or none (the fit failed;
        it fails mostly there)."""
        return offset_mm is None or math.hypot(*offset_mm) < NEAR_AXIS_FRAC * self.peg.radius_mm

    def slow_top_z(self) -> float:
        """Lowest-point height above which free moves may go at full speed [mm]."""
        if self.state.surface_z_mm is None:
            return self.cycle.start_pose.z_mm + 1.0
        return self.state.surface_z_mm + self.cfg.approach_height_mm + self.cfg.surface_tolerance_mm

    def envelope(self, tilt_deg: float) -> Motion[ContactEnvelope]:
        """The contact envelope for this tilt and the prior now (cached; computed off the loop,
        the robot holding, the first time, on a robot on its own clock)."""
        key = envelope_key(self.peg, self.tube, tilt_deg, self.prior_radius_mm(), self.cfg.drop_depth_mm)
        if self.in_place or is_cached(key):
            return cached_envelope(*key)
        env = yield from self.cycle.hold_while(contact_envelope, key, {}, what="the contact envelope",
                                               contact=False)
        return store(key, env)

    def compute(self, fn: Callable[..., Any], *args: Any, what: str, contact: bool, **kwargs: Any) -> Any:
        """``fn(*args, **kwargs)`` without stalling the robot: in place on a robot whose clock waits
        for us, else off the loop while every cycle holds (:meth:`Cycle.hold_while`)."""
        if self.in_place:
            return fn(*args, **kwargs)
        return self.cycle.run(self.cycle.hold_while(fn, args, kwargs, what=what, contact=contact))
