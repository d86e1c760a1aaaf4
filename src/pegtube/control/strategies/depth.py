"""The paper's depth-profile search: a tilted rotation, the localization, straighten, advance."""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, ClassVar

from pegtube.control.arcstop import ArcStop, fit_arc
from pegtube.control.config import DEFAULT_PRIOR_RADII
from pegtube.control.outcome import Abort, FaultKind
from pegtube.control.strategies.base import SearchStrategy, accept_estimate, entered, estimate_sigma_mm
from pegtube.control.strategies.spiral import SpiralStrategy
from pegtube.errors import PegtubeError
from pegtube.estimation import HoleEstimate, locate

if TYPE_CHECKING:
    from pegtube.control.motions import Motions

#: a fitted tube tilt is followed only if it moves the rim by this much [mm] (r sin(tilt)): below
#: it the profile cannot tell it from the model's error (docs/design-notes.md#tube-tilt-signal)
TILT_SIGNAL_MIN_MM = 0.05
#: a fitted tube tilt within this many times what the grasp tolerance can make is not followed
GRASP_MARGIN = 1.5


@dataclass
class DepthStrategy(SearchStrategy):
    """The paper's depth-profile search with a selectable localization method.

    Attributes:
        method: the localization (``auto``, ``argmin``, ``cusp``, ``fit``, ``particle``); see
            :func:`pegtube.locate`.
        use_offset: with a fitted offset, advance that far at once (else: creep until the drop).
        fit_tube_tilt: fit the tube's tilt too (never on a chamfer: see :meth:`find_hole`).
        local_spiral: when the advance to a fitted position ends beside the hole, spiral around it.
    """

    method: str = "auto"
    use_offset: bool = True
    fit_tube_tilt: bool = True
    local_spiral: bool = True
    name: ClassVar[str] = "depth"

    def _arc_stop(self, m: Motions, bound_mm: float) -> ArcStop | None:
        """The rule that ends the turn once the arc pins the hole (``rotation_stop = "confident"``)."""
        if m.cfg.rotation_stop != "confident" or self.method not in ("auto", "fit"):
            return None
        # without the tube's tilt: an arc holds two more unknowns poorly; the whole turn fits it
        # (docs/design-notes.md#chamfer-no-tilt-fit)
        fit = functools.partial(fit_arc, peg=m.peg, tube=m.tube, tilt_deg=m.cfg.tilt_deg,
                                fit_tube_tilt=False, max_offset_mm=bound_mm)
        return ArcStop(fit, m.cfg.arc_stop_sigma_mm(m.tube.inner_radius_mm - m.peg.radius_mm),
                       asynchronous=not m.in_place)

    def _follow_tube_tilt(self, m: Motions, est: HoleEstimate) -> None:
        if not (m.cfg.align_to_tube and "tube_tilt_deg" in est.details):
            return
        lean = est.details["tube_tilt_deg"]
        # a grasp offset o makes the profile's first harmonic o sin(tilt), as a tube tilt whose
        # edge rises R1 sin(lean) does: within 1.5 times that, the tilt may be the grasp's
        grasp = GRASP_MARGIN * m.cfg.grasp_tolerance_mm * math.sin(math.radians(m.cfg.tilt_deg))
        if m.tube.inner_radius_mm * math.sin(math.radians(lean)) <= grasp:
            m.log(f"fitted tube tilt {lean:.2f} deg is within what a grasp offset of "
                  f"{m.cfg.grasp_tolerance_mm:g} mm makes of the profile: the peg stays vertical")
            return
        if m.peg.radius_mm * math.sin(math.radians(lean)) >= TILT_SIGNAL_MIN_MM:
            m.set_tube_axis(lean, est.details["tube_tilt_azimuth_deg"])
            tilt, azimuth = m.state.tube_axis_deg
            m.log(f"tube axis tilted {tilt:.2f} deg toward {azimuth:.1f} deg")
        else:
            m.log(f"fitted tube tilt {lean:.2f} deg is below what this peg's profile resolves "
                  f"(r sin(tilt) < {TILT_SIGNAL_MIN_MM:g} mm): the peg stays vertical")

    def find_hole(self, m: Motions) -> bool:
        # the fit's bound: where the peg may be now, never tighter than the default prior (a tight
        # bound costs the fit its basin on near-centred profiles: docs/design-notes.md#fit-bound)
        bound = max(m.prior_radius_mm(), DEFAULT_PRIOR_RADII * m.peg.radius_mm)
        stop = self._arc_stop(m, bound)
        prof = m.rotate(stop)
        if m.state.entered_hole:
            return entered(m)
        # no tube-tilt fit on a chamfer, the hole's or the peg's: the cone's sideways push is a
        # height error the rigid model lacks, which a tilt fit takes for a tilt
        # (docs/design-notes.md#chamfer-no-tilt-fit)
        tilt_fit = self.fit_tube_tilt and m.tube.chamfer_mm == 0 and m.peg.chamfer_mm == 0
        try:
            if stop is not None and stop.estimate is not None:
                m.locate(None)
                est = stop.estimate
            else:
                est = m.locate(locate, prof["alpha_deg"], prof["depth_mm"], m.peg, m.tube, m.cfg.tilt_deg,
                               self.method, fit_tube_tilt=tilt_fit, max_offset_mm=bound)
        except PegtubeError as exc:  # a profile this peg on this tube cannot make
            raise Abort(f"the recorded profile does not fit the parts: {exc}",
                        FaultKind.BAD_CONTACT) from None
        accept_estimate(m, est)
        self._follow_tube_tilt(m, est)
        p = m.commanded
        m.straighten(force_control=True, near_axis=m.near_axis(est.offset_mm))
        offset = est.offset_mm if self.use_offset else None
        dist = math.hypot(*offset) if offset is not None else None
        sigma = estimate_sigma_mm(m)
        if m.advance(est.hole_direction_deg, dist, sigma, est.confidence):
            return True
        if not (self.local_spiral and offset is not None and dist is not None
                and m.offset_plausible(dist, sigma)):
            return False
        # the line to the fitted position passed beside the hole (its clearance is smaller than
        # the fit's error plus the robot's): search around that position, not from scratch
        clearance = m.tube.inner_radius_mm - m.peg.radius_mm
        radius = min(max(3.0 * (sigma or 0.1), 0.15) + clearance, 0.5 * m.peg.radius_mm)
        pitch, speed = SpiralStrategy().pitch_speed(m)
        return m.local_spiral(p.x_mm - offset[0], p.y_mm - offset[1], radius, pitch, speed)
