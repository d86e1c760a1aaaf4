"""Stopping the tilted rotation early, once fits of the arc turned so far agree.

``InsertionConfig.rotation_stop = "confident"``: from :data:`ARC_FIRST_CHECK_DEG` of the turn
on, every :data:`ARC_CHECK_STEP_DEG`, the exact model is fitted to the arc recorded so far
(:func:`pegtube.estimation.locate_arc`). The rotation stops when two fits in a row are
confident, tight and agree (:meth:`ArcStop.offer`); the second one is the search's estimate.

Where the fit runs depends on the robot's clock. A simulated robot (``simulated_time`` True:
the cell waits for the controller) fits at the checkpoint itself, so an episode is the same on
every machine. A real robot must be commanded every cycle: a fit of 0.1 s in the control loop
would miss eight cycles of an 83 Hz link, so the fit runs in the off-loop worker process
(:mod:`pegtube.control.offloop`) while the rotation goes on, and its answer counts when it
arrives; a fit still running when the turn ends is dropped and the whole turn is localized.
"""

from __future__ import annotations

import functools
import math
from concurrent.futures import Future
from dataclasses import dataclass, field

import numpy as np

from pegtube.control import offloop
from pegtube.control.config import (
    ARC_CHECK_STEP_DEG,
    ARC_FIRST_CHECK_DEG,
    ARC_LEAD_MARGIN_DEG,
    ARC_STOP_CONFIDENCE,
)
from pegtube.estimation import HoleEstimate, locate_arc
from pegtube.geometry import Peg, Tube


def fit_arc(alpha_deg: np.ndarray, depth_mm: np.ndarray, *, peg: Peg, tube: Tube, tilt_deg: float,
            fit_tube_tilt: bool, max_offset_mm: float) -> HoleEstimate:
    """The fit of one arc (a top-level function: it runs in a worker process on a real robot)."""
    return locate_arc(alpha_deg, depth_mm, peg, tube, tilt_deg, fit_tube_tilt=fit_tube_tilt,
                      max_offset_mm=max_offset_mm)


@dataclass
class ArcStop:
    """The stop rule and its state for one rotation.

    Attributes:
        fit: a picklable callable (alpha_deg, depth_mm) -> HoleEstimate.
        sigma_mm: a fit counts if its 1-sigma offset uncertainty is at most this, and two in a
            row must agree within it.
        asynchronous: fit in a worker process while the rotation goes on (a real robot).
    """

    fit: functools.partial[HoleEstimate]
    sigma_mm: float
    asynchronous: bool = False
    estimate: HoleEstimate | None = None
    fits: list[dict[str, float]] = field(default_factory=list)
    _prev: HoleEstimate | None = None
    _next_deg: float = ARC_FIRST_CHECK_DEG
    _pending: Future[HoleEstimate] | None = None
    _pending_deg: float = math.nan
    start_azimuth_deg: float = 0.0

    def start(self, azimuth_deg: float = 0.0) -> None:
        """Before the rotation (which turns from ``azimuth_deg`` with growing azimuth)."""
        self.start_azimuth_deg = azimuth_deg
        if self.asynchronous and offloop.worker() is None:  # no worker process: the whole turn
            self.asynchronous, self._next_deg = False, math.inf

    def poll(self, turned_deg: float, alpha_deg: list[float], depth_mm: list[float]) -> bool:
        """Called every cycle of the rotation; True: stop turning, ``estimate`` holds the result."""
        if self._pending is not None:
            if not self._pending.done():
                return False
            fut, self._pending = self._pending, None
            try:
                est = fut.result()
            except Exception:  # a worker that died: no early stop, the whole turn is localized
                self.asynchronous = False
                self._next_deg = math.inf
                return False
            return self.offer(est, self._pending_deg)
        if turned_deg < self._next_deg:
            return False
        self._next_deg = turned_deg + ARC_CHECK_STEP_DEG
        a, d = np.asarray(alpha_deg, float), np.asarray(depth_mm, float)
        if self.asynchronous:
            w = offloop.worker()
            if w is not None and not w.alive:  # it died: a new one is started off the loop
                offloop.replacement()
            if w is None or not w.alive or not w.ready.is_set():  # loading: this checkpoint is skipped
                return False
            self._pending, self._pending_deg = w.submit(self.fit, a, d), turned_deg
            return False
        try:
            est = self.fit(a, d)
        except Exception as exc:  # an arc the fit refuses never breaks the turn; the whole turn
            est = HoleEstimate.failure("arc:fit", f"{type(exc).__name__}: {exc}")  # is judged later
        return self.offer(est, turned_deg)

    def offer(self, est: HoleEstimate, turned_deg: float) -> bool:
        """One fit of the arc: True if it and the one before are confident, tight and agree, and
        the fitted hole direction lies inside the arc turned, :data:`ARC_LEAD_MARGIN_DEG` or more
        after its start.

        The last condition is the one that matters most: an arc that has not yet passed over the
        hole-ward cusp can be explained, confidently and stably, by a position 0.5-1 mm off; and a
        direction at the arc's very start has its hole-ward flank unrecorded, so it must lie
        :data:`ARC_LEAD_MARGIN_DEG` into the arc (docs/design-notes.md#arc-stop).
        """
        sig = est.offset_sigma_mm if est else None
        ok = bool(est) and est.offset_mm is not None and sig is not None and math.isfinite(sig) \
            and sig <= self.sigma_mm and est.confidence >= ARC_STOP_CONFIDENCE \
            and ARC_LEAD_MARGIN_DEG <= (est.hole_direction_deg - self.start_azimuth_deg) % 360.0 <= turned_deg
        self.fits.append({"turned_deg": turned_deg, "ok": float(ok),
                          "confidence": est.confidence if est else 0.0,
                          "sigma_mm": sig if sig is not None else math.nan})
        prev, self._prev = self._prev, (est if ok else None)
        if ok and prev is not None and prev.offset_mm is not None and est.offset_mm is not None:
            if math.dist(prev.offset_mm, est.offset_mm) <= self.sigma_mm:
                self.estimate = est
                return True
        return False

    def cancel(self) -> None:
        """The rotation ended: a fit still running is not waited for."""
        if self._pending is not None:
            self._pending.cancel()
            self._pending = None
