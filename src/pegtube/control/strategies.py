"""Search strategies on the same small interface, for the controller and for campaigns.

A strategy starts where the guarded descent made contact. It ends, returning True, when the peg is
over the hole (the force dropped). It returns False to ask for a re-search, and raises ``Abort``
to give up. Each one uses only the primitives of the :class:`MotionLayer` (with its safety checks
under every cycle), so any :class:`Robot` can run any strategy.

* ``depth``: the paper's method. A tilted rotation, then :func:`pegtube.locate` (argmin, cusp,
  fit, particle or auto), straighten, then advance; with a fitted offset the advance is a fast
  move.
* ``spiral``: blind Archimedean spiral search of the vertical peg under force control (ref. [4]).
  The pitch comes from the clearance, the speed from the time the force drop needs.
* ``force``: the same tilted rotation, but the direction comes from the force surge after the
  cusp (the paper's Fig. 7 comparison), raw or filtered, with the filter lag subtracted.
* ``particle``: repeated touches (plunges) of the tilted peg at several azimuths, localized by the
  depth-map particle filter of Chhatpar & Branicky (ref. [3]), then a move to the estimate.
* ``adaptive``: a short spiral or the depth search, whichever the prior radius and the parts make
  faster in expectation; a missed spiral is followed by the depth search.
"""

from __future__ import annotations

import functools
import math
from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, ClassVar

import numpy as np

from pegtube.control.arcstop import ArcStop, fit_arc
from pegtube.control.config import DEFAULT_PRIOR_RADII
from pegtube.control.motion import DROP_CONFIRM_S, MotionLayer, Phase
from pegtube.control.outcome import Abort, FaultKind
from pegtube.errors import PegtubeError
from pegtube.estimation import HoleEstimate, locate
from pegtube.estimation.force import locate_force
from pegtube.estimation.particle import locate_particle
from pegtube.estimation.profile_data import CleanProfile

if TYPE_CHECKING:
    from pegtube.control.config import InsertionConfig


class SearchStrategy(ABC):
    """Find the hole from first contact. Subclasses set ``name`` and implement :meth:`find_hole`."""

    name: ClassVar[str]

    def plan(self, m: MotionLayer) -> None:  # noqa: B027 (a hook: most strategies need nothing)
        """Called before each search's approach, with the parts and the prior known (default: nothing)."""

    def search_tilt_deg(self, cfg: InsertionConfig) -> float:
        """Tilt at which the peg approaches and touches down."""
        return cfg.tilt_deg

    def max_searches(self, cfg: InsertionConfig) -> int:
        """Searches allowed in one episode (default: ``cfg.max_searches``)."""
        return cfg.max_searches

    @abstractmethod
    def find_hole(self, m: MotionLayer) -> bool:
        """Bring the peg over the hole (True), or ask for a re-search (False)."""


#: a fitted tube tilt is followed only if it moves the rim by this much [mm] (r sin(tilt)): below
#: it the profile cannot tell it from the model's error (a compliant peg pushed sideways by the
#: edge); NIST's 4 mm peg took such an error for a 0.75 deg tilt and jammed 9 mm deep
TILT_SIGNAL_MIN_MM = 0.05
#: with ``rotation_stop = "confident"`` the turn stops, on average, after this fraction of the
#: circle (mean of 240 exact-profile starts from 0 to r on the paper's tube: 250 deg)
EXPECTED_ARC_FRACTION = 0.7


def _entered(m: MotionLayer) -> bool:
    """The peg slipped into the hole during the rotation: straighten it there; the proof decides."""
    m.evidence["entered_during_rotation"] = True
    m.begin(Phase.STRAIGHTEN)
    m.straighten(force_control=False)
    return True


def accept_estimate(m: MotionLayer, est: HoleEstimate) -> None:
    """Record a localization result in the episode; abort if it failed.

    The recorded position uncertainty includes the robot's own (``robot_position_sigma_mm``):
    the profile's model sigma says how well the profile pins the offset down, not where the
    robot really is.
    """
    res = m.res
    res.estimate = est.to_dict()
    if est and est.offset_sigma_mm is not None and math.isfinite(est.offset_sigma_mm):
        res.estimate["profile_sigma_mm"] = est.offset_sigma_mm
        res.estimate["offset_sigma_mm"] = math.hypot(est.offset_sigma_mm, m.cfg.robot_position_sigma_mm)
    if not est:
        raise Abort(f"hole not found: {est.reason}", FaultKind.NOT_FOUND)
    res.hole_direction_deg = est.hole_direction_deg
    if est.offset_mm is not None:
        res.estimated_offset_mm = [float(est.offset_mm[0]), float(est.offset_mm[1])]
    m.log(f"hole direction {est.hole_direction_deg:.2f} deg ({est.method}, confidence "
          f"{est.confidence:.3f})" + (f", offset ({est.offset_mm[0]:.3f}, {est.offset_mm[1]:.3f}) mm"
                                      if est.offset_mm else ""))


def _sigma(m: MotionLayer) -> float | None:
    """The accepted estimate's position sigma, the robot's own included [mm] (None: not given)."""
    v = (m.res.estimate or {}).get("offset_sigma_mm")
    return float(v) if v is not None else None


@dataclass
class DepthStrategy(SearchStrategy):
    """The paper's depth-profile search with a selectable localization method."""

    method: str = "auto"
    use_offset: bool = True
    fit_tube_tilt: bool = True
    local_spiral: bool = True
    name: ClassVar[str] = "depth"

    def find_hole(self, m: MotionLayer) -> bool:
        tilt_fit = self.fit_tube_tilt and m.tube.chamfer_mm == 0
        bound = max(m.prior_radius_mm(), DEFAULT_PRIOR_RADII * m.peg.radius_mm)
        stop = None
        if m.cfg.rotation_stop == "confident" and self.method in ("auto", "fit"):
            # without the tube's tilt: two more unknowns are poorly held by an arc (a fit of 150 deg
            # put a square tube at 3.5 deg, beyond the fixture check); the whole turn fits it
            fit = functools.partial(fit_arc, peg=m.peg, tube=m.tube, tilt_deg=m.cfg.tilt_deg,
                                    fit_tube_tilt=False, max_offset_mm=bound)
            stop = ArcStop(fit, m.cfg.arc_stop_sigma_mm(m.tube.inner_radius_mm - m.peg.radius_mm),
                           asynchronous=not m.in_place)
        prof = m.rotate_record(stop)
        if m.entered_hole:
            return _entered(m)
        m.begin(Phase.LOCATE)
        # the fit's bound: where the peg may be now, but never tighter than the default prior (a
        # tight bound cost the fit its basin on near-centred profiles: 5 of 60 misses at 1 mm)
        # on a chamfer's cone the contact pushes the peg sideways (by F / the lateral stiffness),
        # which on the slope is a height error the rigid model lacks: a tube-tilt fit took it for
        # a 3 deg tilt and the insertion jammed. A chamfer guides the peg in without it.
        try:
            est = stop.estimate if stop is not None and stop.estimate is not None else m.compute(
                locate, prof["alpha_deg"], prof["depth_mm"], m.peg, m.tube, m.cfg.tilt_deg, self.method,
                fit_tube_tilt=tilt_fit, max_offset_mm=bound, what="the localization", contact=True)
        except PegtubeError as exc:  # a profile this peg on this tube cannot make
            raise Abort(f"the recorded profile does not fit the parts: {exc}",
                        FaultKind.BAD_CONTACT) from None
        accept_estimate(m, est)
        if m.cfg.align_to_tube and "tube_tilt_deg" in est.details:
            lean = est.details["tube_tilt_deg"]
            if m.peg.radius_mm * math.sin(math.radians(lean)) >= TILT_SIGNAL_MIN_MM:
                m.set_tube_axis(lean, est.details["tube_tilt_azimuth_deg"])
                m.log(f"tube axis tilted {m.tube_axis_deg[0]:.2f} deg toward {m.tube_axis_deg[1]:.1f} deg")
            else:
                m.log(f"fitted tube tilt {lean:.2f} deg is below what this peg's profile resolves "
                      f"(r sin(tilt) < {TILT_SIGNAL_MIN_MM:g} mm): the peg stays vertical")
        p = m.commanded
        m.straighten(force_control=True, near_axis=m.near_axis(est.offset_mm))
        dist = math.hypot(*est.offset_mm) if (self.use_offset and est.offset_mm is not None) else None
        if m.advance(est.hole_direction_deg, dist, _sigma(m), est.confidence):
            return True
        if not (self.local_spiral and dist is not None and est.offset_mm is not None
                and m.offset_plausible(dist, _sigma(m))):
            return False
        # the line to the fitted position passed beside the hole (its clearance is smaller than
        # the fit's error plus the robot's): search around that position, not from scratch
        sigma = float((m.res.estimate or {}).get("offset_sigma_mm") or 0.1)
        clearance = m.tube.inner_radius_mm - m.peg.radius_mm
        radius = min(max(3.0 * sigma, 0.15) + clearance, 0.5 * m.peg.radius_mm)
        pitch, speed = SpiralStrategy().pitch_speed(m)
        return m.local_spiral(p.x_mm - est.offset_mm[0], p.y_mm - est.offset_mm[1], radius, pitch, speed)


@dataclass
class SpiralStrategy(SearchStrategy):
    """Blind spiral search (ref. [4]), as commercial force-control packages implement it.

    Attributes:
        pitch_factor: pitch = this x radial clearance. Every point then lies within half a pitch
            of the path, which is inside the capture zone.
        dwell_s: time the peg must spend over the hole for the drop to register (twice the
            drop's confirmation time); it sets the speed, v = 2 x clearance / dwell_s.
        max_speed_mm_s: speed cap. The safety layer's contact speed caps it too: a peg dropping
            into the hole meets the far wall a clearance later at the spiral's speed, and the
            true force must stay in the force budget (a 0.28 mm clearance asked for 7.8 mm/s,
            and a plate campaign measured 56-59 N at the sensor; the budget allows 3.5 mm/s).
        max_radius_factor: the spiral stops at this x the peg radius (then: re-search).
    """

    pitch_factor: float = 1.5
    dwell_s: float = 2 * DROP_CONFIRM_S
    max_speed_mm_s: float = 10.0
    max_radius_factor: float = 1.5
    name: ClassVar[str] = "spiral"

    def search_tilt_deg(self, cfg: InsertionConfig) -> float:
        return 0.0

    max_radius_mm: float | None = None  # overrides max_radius_factor (the adaptive strategy's prior)

    def pitch_speed(self, m: MotionLayer) -> tuple[float, float]:
        """The pitch [mm] and path speed [mm/s] on these parts.

        The capture range is the radial clearance, chamfer or not: a chamfer guides a peg in
        only as far as the lateral stiffness lets the cone's push move it (5 N on a 45 deg cone
        against the simulated cell's 50 N/mm gripper: 0.1 mm). With the capture taken as the
        clearance plus the chamfer's width, 2 of 12 spirals on a 0.6 mm chamfer ended "not
        inserted" (a pass missed, the peg later sank off the outer edge; the proof caught it).
        """
        clearance = m.tube.inner_radius_mm - m.peg.radius_mm
        pitch = self.pitch_factor * clearance
        speed = min(self.max_speed_mm_s, 2.0 * clearance / max(self.dwell_s, 2 * m.drop_cycles * m.period_s),
                    m.budget.contact_speed_mm_s)  # dropping in, the peg meets the far wall at this speed
        return pitch, speed

    def find_hole(self, m: MotionLayer) -> bool:
        pitch, speed = self.pitch_speed(m)
        m.log(f"spiral: pitch {pitch:.3f} mm, speed {speed:.2f} mm/s")
        reach = (self.max_radius_mm if self.max_radius_mm is not None
                 else self.max_radius_factor * m.peg.radius_mm)
        return m.spiral(pitch, speed, reach)


@dataclass
class ForceStrategy(SearchStrategy):
    """Hole direction from the force surge of the tilted rotation (Fig. 7), then the creep.

    Attributes:
        signal: ``"filtered"`` (the real-time low-pass output) or ``"raw"``.
        filter_delay_s: group delay of the robot's force filter, subtracted when the filtered
            signal is used (10.3 ms for the paper's 4th-order 40 Hz Butterworth run at 1 kHz);
            0 leaves the lag in, as the paper observed it.
    """

    signal: str = "filtered"
    filter_delay_s: float = 0.0103
    name: ClassVar[str] = "force"

    def find_hole(self, m: MotionLayer) -> bool:
        prof = m.rotate_record()
        if m.entered_hole:
            return _entered(m)
        m.begin(Phase.LOCATE)
        omega = 360.0 / m.cfg.rotation_time_s
        if self.signal == "raw":
            est = m.compute(locate_force, prof["alpha_deg"], prof["fz_raw_n"], 0.0, smooth_deg=3.0,
                            what="the localization", contact=True)
        else:
            est = m.compute(locate_force, prof["alpha_deg"], prof["fz_filtered_n"],
                            self.filter_delay_s * omega, what="the localization", contact=True)
        accept_estimate(m, est)
        m.straighten(force_control=True)
        return m.advance(est.hole_direction_deg, None)


@dataclass
class ParticleStrategy(SearchStrategy):
    """Touch-based particle-filter localization (Chhatpar & Branicky 2005).

    Attributes:
        touches: plunges of the tilted peg, at evenly spread azimuths.
        particles: particle count of the filter.
        depth_noise_mm: assumed depth noise of one touch (1 sigma).
        seed: the filter's random generator.
    """

    touches: int = 24
    particles: int = 2000
    depth_noise_mm: float = 0.02
    seed: int = 0
    name: ClassVar[str] = "particle"

    def find_hole(self, m: MotionLayer) -> bool:
        m.begin(Phase.TOUCH)
        start = m.commanded.azimuth_deg
        alpha, depth = [], []
        for k in range(self.touches):
            a = (start + 360.0 * k / self.touches) % 360.0
            d = m.touch(a)
            if math.isfinite(d):
                alpha.append(a)
                depth.append(d)
        m.res.profile = {"alpha_deg": alpha, "depth_mm": depth}
        m.begin(Phase.LOCATE)
        a_arr, d_arr = np.array(alpha), np.array(depth)
        order = np.argsort(a_arr)
        gaps = np.diff(np.concatenate([a_arr[order], a_arr[order][:1] + 360.0])) if a_arr.size else [360]
        clean = CleanProfile(a_arr[order], d_arr[order], 0, 0, self.depth_noise_mm, float(np.max(gaps)))
        est = m.compute(locate_particle, clean, m.peg, m.tube, m.cfg.tilt_deg,
                        np.random.default_rng(self.seed), n_particles=self.particles, batch=4, passes=3,
                        what="the particle filter", contact=True)
        accept_estimate(m, est)
        m.straighten(force_control=True)
        dist = math.hypot(*est.offset_mm) if est.offset_mm is not None else None
        return m.advance(est.hole_direction_deg, dist, _sigma(m), est.confidence)


def depth_reach_mm(peg_radius_mm: float, inner_radius_mm: float, tilt_deg: float) -> float:
    """How far from the axis one depth search reliably finds the hole [mm].

    The rotating rim sweeps a circle of radius r cos(tilt) around the cap centre; the profile
    sees the hole while that circle reaches into it, out to R1 + r cos(tilt) (the capture range).
    9/10 of it: near the limit the rim barely dips into the hole and the fit can take the
    mirror solution (a plate campaign missed at 0.93 of it).
    """
    return 0.9 * (inner_radius_mm + peg_radius_mm * math.cos(math.radians(tilt_deg)))


def hex_ring(centre_xy: tuple[float, float], spacing_mm: float,
             first_deg: float) -> list[tuple[float, float]]:
    """Six points at ``spacing_mm`` around ``centre_xy``, nearest in angle to ``first_deg`` first.

    With the reach of one search as the spacing, the centre and the ring cover every start
    within sqrt(3) x the reach of the hole.
    """
    angles = [first_deg + 60.0 * k for k in range(6)]
    order = sorted(range(6), key=lambda k: min(k, 6 - k))  # 0, 1, 5, 2, 4, 3: nearest first
    cx, cy = centre_xy
    return [(cx + spacing_mm * math.cos(math.radians(angles[k])),
             cy + spacing_mm * math.sin(math.radians(angles[k]))) for k in order]


@dataclass
class AdaptiveStrategy(SearchStrategy):
    """The fastest of a short spiral, a depth search and depth searches on a pattern.

    The start lies within the prior radius R (``InsertionConfig.start_uncertainty_mm``) of the
    hole's axis, at a distance taken as uniform in [0, R] (a campaign's draw), or Gaussian with
    ``start_sigma_mm`` per axis. The spiral reaches distance d after pi d^2 / (pitch x speed), so
    its expected search time is pi E[d^2] / (pitch speed), E[d^2] = R^2 / 3 or 2 sigma^2 (a
    benchmark at sigma 1 mm chose the depth search from R^2 / 3 and was 5 s slower); the depth
    search costs its rotation and straightening plus ``depth_overhead_s`` whatever the
    distance. The spiral runs out to R plus ``margin_mm`` only; if it misses, the next search is
    the depth search.

    When R exceeds the reach of one depth search (:func:`depth_reach_mm`), a search that does
    not find the hole (a flat profile, or an advance that ends beside it) is followed by depth
    searches from a hexagonal ring of six points around the start, one reach away, the point
    nearest the last estimated hole direction first: together they cover sqrt(3) x the reach.

    Attributes:
        depth_overhead_s: the depth search's time beyond its rotation and straightening (the
            tilted approach and the advance; 1.5 s measured on the paper's tube).
        margin_mm: the spiral searches this far beyond the prior (the robot's own error).
    """

    spiral: SpiralStrategy = field(default_factory=SpiralStrategy)
    depth: DepthStrategy = field(default_factory=DepthStrategy)
    depth_overhead_s: float = 1.5
    margin_mm: float = 0.5
    name: ClassVar[str] = "adaptive"

    def __post_init__(self) -> None:
        self._chosen: SearchStrategy = self.depth
        self._pattern: list[tuple[float, float]] = []
        self._centre: tuple[float, float] | None = None

    def expected_s(self, m: MotionLayer) -> tuple[float, float]:
        """(spiral, depth) expected search times [s] for this prior and these parts."""
        pitch, speed = self.spiral.pitch_speed(m)
        t_spiral = math.pi * m.cfg.mean_square_start_mm2(m.peg.radius_mm) / (pitch * speed)
        turn = EXPECTED_ARC_FRACTION if m.cfg.rotation_stop == "confident" else 1.0
        t_depth = turn * m.cfg.rotation_time_s + m.cfg.straighten_time_s + self.depth_overhead_s
        return t_spiral, t_depth

    def reach_mm(self, m: MotionLayer) -> float:
        """The reach of one depth search on these parts at the search tilt [mm]."""
        return depth_reach_mm(m.peg.radius_mm, m.tube.inner_radius_mm, m.cfg.tilt_deg)

    def uses_pattern(self, m: MotionLayer) -> bool:
        """Whether the prior reaches beyond one depth search."""
        return m.cfg.prior_radius_mm(m.peg.radius_mm) > self.reach_mm(m)

    def max_searches(self, cfg: InsertionConfig) -> int:
        return cfg.max_searches + 6  # the ring's six points

    def plan(self, m: MotionLayer) -> None:
        if m.res.searches > 0:  # this episode's first choice did not find it: the depth search now
            self._chosen = self.depth
            if self._pattern:
                self._go_to_next_point(m)
            return
        self._pattern, self._centre = [], (m.commanded.x_mm, m.commanded.y_mm)
        t_spiral, t_depth = self.expected_s(m)
        prior = m.cfg.prior_radius_mm(m.peg.radius_mm)
        if t_spiral < t_depth:
            self._chosen = self.spiral
            self.spiral.max_radius_mm = prior + self.margin_mm
        else:
            self._chosen = self.depth
        note = ""
        if self._chosen is self.depth and self.uses_pattern(m):
            reach = self.reach_mm(m)
            m.search_radius_mm = prior + reach
            self._pattern = hex_ring(self._centre, reach, 0.0)
            note = f", then a ring of 6 depth searches {reach:.2f} mm around the start if needed"
        m.log(f"adaptive: prior radius {prior:.2f} mm, expected search {t_spiral:.1f} s by spiral, "
              f"{t_depth:.1f} s by depth: {self._chosen.name}{note}")
        m.res.extra["adaptive_choice"] = self._chosen.name + (" + pattern" if self._pattern else "")

    def _go_to_next_point(self, m: MotionLayer) -> None:
        """Lift clear of the face and move above the next point of the ring."""
        if len(self._pattern) == 6 and m.res.hole_direction_deg is not None and self._centre is not None:
            # first time on the ring: start with the point nearest the last estimated direction
            reach = self.reach_mm(m)
            self._pattern = hex_ring(self._centre, reach, m.res.hole_direction_deg)
        x, y = self._pattern.pop(0)
        m.res.extra["pattern_points"] = m.res.extra.get("pattern_points", 0) + 1
        m.log(f"adaptive: next depth search from ({x:.3f}, {y:.3f}) mm ({len(self._pattern)} left)")
        clear = (m.surface() + m.cfg.approach_height_mm
                 + m.peg.radius_mm * math.sin(math.radians(m.cfg.tilt_deg)))
        p = m.commanded
        if p.z_mm < clear:
            m.move_to(p.moved(z_mm=clear))
        m.move_to(m.commanded.moved(x_mm=x, y_mm=y))

    def search_tilt_deg(self, cfg: InsertionConfig) -> float:
        return self._chosen.search_tilt_deg(cfg)

    def find_hole(self, m: MotionLayer) -> bool:
        try:
            return self._chosen.find_hole(m)
        except Abort as exc:
            if exc.kind is FaultKind.NOT_FOUND and self._pattern:  # a flat profile: not near here
                m.log(f"adaptive: {exc}; the pattern goes on")
                return False
            raise


STRATEGIES: dict[str, type[SearchStrategy]] = {
    "depth": DepthStrategy, "spiral": SpiralStrategy, "force": ForceStrategy, "particle": ParticleStrategy,
    "adaptive": AdaptiveStrategy,
}


def make_strategy(name: str, **options: object) -> SearchStrategy:
    """A strategy by name (``depth``, ``spiral``, ``force``, ``particle``) with keyword options."""
    from pegtube.errors import PegtubeError

    if name not in STRATEGIES:
        raise PegtubeError(f"strategy={name!r} is unknown; allowed: {', '.join(STRATEGIES)}")
    return STRATEGIES[name](**options)
