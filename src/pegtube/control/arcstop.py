"""Stopping the tilted rotation early, once fits of the arc turned so far agree.

``InsertionConfig.rotation_stop = "confident"``: from :data:`ARC_FIRST_CHECK_DEG` of the turn
on, every :data:`ARC_CHECK_STEP_DEG`, the exact model is fitted to the arc recorded so far
(:func:`pegtube.estimation.locate_arc`). The rotation stops when two fits in a row are
confident, tight and agree (:meth:`ArcStop.offer`); the second one is the search's estimate.

Where the fit runs depends on the robot's clock. A simulated robot (``simulated_time`` True:
the cell waits for the controller) fits at the checkpoint itself, so an episode is the same on
every machine. A real robot must be commanded every cycle: a fit of 0.1 s in the control loop
would miss eight cycles of an 83 Hz link (in a thread, it holds the interpreter lock: the loop
was measured up to 36 ms late), so the fit runs in a separate process (``_arcworker``) while the
rotation goes on, and its answer counts when it arrives; a fit still running when the turn ends
is dropped and the whole turn is localized.
"""

from __future__ import annotations

import atexit
import contextlib
import functools
import math
import os
import pickle
import subprocess
import sys
import threading
from collections import deque
from collections.abc import Callable
from concurrent.futures import Future
from dataclasses import dataclass, field
from typing import Any

import numpy as np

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


class _Worker:
    """One ``pegtube.control._arcworker`` subprocess; jobs are answered in order."""

    def __init__(self) -> None:
        env = {**os.environ, "PYTHONPATH": os.pathsep.join(p for p in sys.path if p)}
        self._proc = subprocess.Popen([sys.executable, "-m", "pegtube.control._arcworker"],
                                      stdin=subprocess.PIPE, stdout=subprocess.PIPE, env=env)
        self._pending: deque[Future[Any]] = deque()
        self._lock = threading.Lock()
        self.ready = threading.Event()
        self.answered = 0
        threading.Thread(target=self._read, name="pegtube-arc-worker", daemon=True).start()
        atexit.register(self.close)

    def _read(self) -> None:
        out = self._proc.stdout
        assert out is not None
        try:
            while True:
                kind, value = pickle.load(out)
                if kind == "ready":
                    self.ready.set()
                    continue
                with self._lock:
                    fut = self._pending.popleft()
                    self.answered += 1
                if kind == "ok":
                    fut.set_result(value)
                else:
                    fut.set_exception(RuntimeError(f"the arc-fit worker failed: {value}"))
        except Exception:  # the worker exited (EOF) or the stream broke: fail what is pending
            with self._lock:
                pending, self._pending = list(self._pending), deque()
            for fut in pending:
                if not fut.done():
                    fut.set_exception(RuntimeError("the arc-fit worker process ended"))

    def submit(self, fn: Callable[..., Any], *args: Any, **kwargs: Any) -> Future[Any]:
        fut: Future[Any] = Future()
        with self._lock:
            if self._proc.poll() is not None:
                fut.set_exception(RuntimeError("the arc-fit worker process ended"))
                return fut
            self._pending.append(fut)
            stdin = self._proc.stdin
            assert stdin is not None
            try:
                pickle.dump((fn, args, kwargs), stdin)
                stdin.flush()
            except OSError as exc:
                self._pending.pop()
                fut.set_exception(RuntimeError(f"the arc-fit worker does not take jobs: {exc}"))
        return fut

    def close(self) -> None:
        if self._proc.stdin is not None and not self._proc.stdin.closed:
            with contextlib.suppress(OSError):
                self._proc.stdin.close()
        try:
            self._proc.wait(timeout=2.0)
        except subprocess.TimeoutExpired:
            self._proc.kill()
            self._proc.wait(timeout=2.0)
        if self._proc.stdout is not None:
            self._proc.stdout.close()


@functools.lru_cache(maxsize=1)
def _worker() -> _Worker | None:
    """The worker, started on first use; None if it cannot be started (then every turn is whole)."""
    try:
        return _Worker()
    except OSError:
        return None


def prestart_worker() -> None:
    """Start the worker process now (a real robot's episode calls it before its first command)."""
    _worker()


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
        """Before the rotation (which turns from ``azimuth_deg`` with growing azimuth): on a real
        robot, start the worker (its imports take a second)."""
        self.start_azimuth_deg = azimuth_deg
        if self.asynchronous and _worker() is None:  # no worker process: no early stop, the whole turn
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
            w = _worker()
            if w is None or not w.ready.is_set():  # still importing: this checkpoint is skipped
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

        The last condition is the one that matters most. An arc that has not yet passed over the
        hole-ward cusp can be explained, confidently and stably, by a position 0.5-1 mm off: on
        exact profiles of the paper's tube (80 starts, checks from 120 deg), 2 of 80 stops were
        that far off at 2.7-2.9 mm from the axis, and three agreeing fits in a row instead of two
        did not remove them; requiring the cusp inside the arc did (0 of 240), at the price of a
        median stop at 240 deg instead of 150 deg. Passed, but not by a fitted direction at the
        arc's very start: its hole-ward flank was never recorded, and in MuJoCo two starts 0.7 and
        1.1 mm from the axis (of 200) were fitted 2.3-3.4 mm off with the hole 1.5-3.5 deg after
        the start, confidently; so the direction must lie :data:`ARC_LEAD_MARGIN_DEG` into the arc.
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
