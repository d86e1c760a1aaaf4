"""Before the link connects: everything an episode will run is loaded and run once.

The first call of a numba kernel in a process loads it from numba's cache (0.3-0.7 s on 2 cores)
or, with an empty cache (the first run after an install), compiles it (about 11 s); the first contact
envelope of a pair of parts takes 0.7 s with it. Inside the control loop either would leave a
robot on its own clock unanswered for tens to hundreds of cycles. :func:`prepare` does it first:

* every kernel an episode can use, with the argument types it uses (:func:`warm_kernels`);
* the contact envelopes of the first descent, for these parts and this prior;
* the off-loop worker process, started and warmed (for work that is long by nature): it loads
  the kernels on the other core while this process does; with an empty cache this process
  compiles them first and the worker then loads them (compiled twice at once, they cost twice the
  CPU, 24 s instead of 12 on 2 cores, and beside other work the start-up waited for both);
* then the garbage collector's heap is frozen (``gc.freeze``): a full collection over what the
  imports left (120 000 objects) took 66 ms, and it would come at a moment nobody chooses.

It is idempotent and cheap the second time. ``pegtube insert`` / ``check`` and the ROS 2 action
node call it before they connect; the robot links call the part that does not depend on the parts
(:func:`prepare_process`) before they start answering a controller, and so does
:meth:`pegtube.control.InsertionController.run`, for code that connected a link of its own.
"""

from __future__ import annotations

import gc
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

_warm = False
_process_ready = False


@dataclass
class Prepared:
    """What :func:`prepare` did and how long it took [s]."""

    kernels_s: float = 0.0
    #: numba's cache was empty: the kernels were compiled here (the first run after an install)
    compiled: bool = False
    envelopes_s: float = 0.0
    worker_s: float = 0.0
    worker_ready: bool = False
    #: kernel signatures the worker compiled rather than loaded (0: it found them in the cache)
    worker_compiled: int | None = None
    #: False where no worker was started on purpose (a robot whose clock waits: work runs in place)
    worker_wanted: bool = True
    notes: list[str] = field(default_factory=list)

    def describe(self) -> str:
        w = ("long work runs in place (the robot's clock waits)" if not self.worker_wanted
             else f"worker ready in {self.worker_s:.2f} s{self._worker_loaded()}" if self.worker_ready
             else "no off-loop worker: long work runs in a thread")
        k = " (compiled here: numba's cache was empty)" if self.compiled else ""
        return (f"prepared: kernels {self.kernels_s:.2f} s{k}, contact envelopes {self.envelopes_s:.2f} s, "
                f"{w}")

    def _worker_loaded(self) -> str:
        n = self.worker_compiled
        return "" if n is None else " (kernels from the cache)" if n == 0 else f" (it compiled {n} kernels)"


def kernels_cached() -> bool:
    """Whether numba's cache holds the kernels: the first kernel of an episode is loaded (0.3 s on
    2 cores), or, with an empty cache, compiled (5 s), and numba says which. Where numba cannot
    keep a cache at all, this is always False and the worker compiles again after this process
    (its ``ready`` message says how many kernels it compiled)."""
    from pegtube.geometry import Peg, Tube, depth_at
    from pegtube.geometry._kernels import exact_depth_many

    depth_at(Peg(9.42), Tube(9.70, 12.65), 7.5, np.zeros((4, 2)), 0.0)
    stats = getattr(exact_depth_many, "stats", None)  # None: numba's JIT is switched off
    return stats is None or not stats.cache_misses


def compiled_here() -> int | None:
    """How many kernel signatures this process compiled rather than loaded from numba's cache;
    None with numba's JIT switched off (``NUMBA_DISABLE_JIT``: nothing is compiled or cached)."""
    from numba.core import config

    from pegtube import filters
    from pegtube.geometry import _kernels

    if getattr(config, "DISABLE_JIT", False):  # set at import from the environment
        return None
    return sum(sum(f.stats.cache_misses.values()) for m in (_kernels, filters) for f in vars(m).values()
               if hasattr(f, "stats") and hasattr(f.stats, "cache_misses"))


def warm_kernels() -> float:
    """Load (or compile) every compiled kernel of an episode, in this process; seconds taken."""
    global _warm
    if _warm:
        return 0.0
    t0 = time.perf_counter()
    from scipy.spatial.transform import Rotation

    from pegtube.estimation import locate, locate_arc, synthetic_profile
    from pegtube.estimation.force import locate_force
    from pegtube.estimation.particle import locate_particle
    from pegtube.estimation.profile_data import clean_profile
    from pegtube.filters import LowPass
    from pegtube.geometry import Peg, Tube, depth_at, depth_profile

    Rotation.from_matrix(np.eye(3)).as_rotvec()
    Rotation.from_rotvec(np.zeros(3)).as_quat()
    LowPass(40.0, 1000.0)(np.zeros((3, 6)))
    peg = Peg(9.42)  # any parts: the kernels are compiled for argument types, not sizes
    tubes = (Tube(9.70, 12.65), Tube(9.70, None), Tube(9.70, 12.65, chamfer_mm=0.5))
    rng = np.random.default_rng(0)
    for tube in tubes:
        depth_at(peg, tube, 7.5, np.zeros((4, 2)), 0.0)
        depth_profile(peg, tube, 7.5, (-3.0, 1.0), step_deg=30.0)
    chamfered = Peg(9.42, chamfer_mm=0.5)  # a chamfered peg's kernel, on either tube
    for tube in (tubes[0], tubes[2]):
        depth_at(chamfered, tube, 7.5, np.zeros((4, 2)), 0.0)
    depth_profile(peg, tubes[0], 7.5, (-3.0, 1.0), step_deg=30.0, model="paper")
    tube = tubes[0]
    s = synthetic_profile(peg, tube, 7.5, (-3.0, -2.0), rng)
    for method in ("auto", "argmin", "cusp", "fit"):
        locate(s.alpha_deg, s.depth_mm, peg, tube, 7.5, method)
    locate(s.alpha_deg, s.depth_mm, peg, tube, 7.5, "auto", fit_tube_tilt=True, max_offset_mm=14.0)
    locate(s.alpha_deg, s.depth_mm, peg, tubes[1], 7.5, "auto")
    locate(s.alpha_deg, s.depth_mm, peg, tubes[2], 7.5, "auto")
    half = s.alpha_deg < 200.0
    locate_arc(s.alpha_deg[half], s.depth_mm[half], peg, tube, 7.5, max_offset_mm=14.0)
    locate_force(s.alpha_deg, s.depth_mm, 0.1)
    clean = clean_profile(s.alpha_deg, s.depth_mm)
    assert not isinstance(clean, str), clean
    locate_particle(clean, peg, tube, 7.5, rng, n_particles=50, batch=4, passes=1, final_moves=1,
                    move_samples=5)
    _warm = True
    return time.perf_counter() - t0


def prepare_process() -> Prepared:
    """What every episode on any parts needs, once per process: the kernels, the off-loop worker
    (started and warmed), the garbage collector's heap frozen. The robot links call it before
    they start answering a controller; :meth:`pegtube.control.InsertionController.run` too."""
    global _process_ready
    rep = Prepared()
    if _process_ready:
        rep.worker_ready = True
        return rep
    from pegtube.control import offloop as off

    t0 = time.perf_counter()
    if _warm or kernels_cached():
        started = off.worker(before_the_loop=True) is not None  # it loads on the other core meanwhile
        warm_kernels()
    else:  # compiled once, here; then the worker loads them from the cache
        rep.compiled = True
        warm_kernels()
        started = off.worker(before_the_loop=True) is not None
    rep.kernels_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    rep.worker_ready = started and off.prestart()
    rep.worker_s = time.perf_counter() - t0
    w = off.worker() if rep.worker_ready else None
    rep.worker_compiled = w.compiled if w is not None else None
    gc.collect()
    gc.freeze()
    _process_ready = True
    return rep


def prepare(peg: Any, tube: Any, config: Any, *, search_radius_mm: float | None = None,
            worker: bool = True) -> Prepared:
    """Load everything an episode on these parts will run, before the link connects: what
    :func:`prepare_process` does, and the contact envelopes of the first descent (the ones a
    re-search needs are computed off the loop when it comes).

    Args:
        peg, tube: the parts; config: the :class:`~pegtube.control.InsertionConfig`.
        search_radius_mm: a strategy's search radius beyond the prior (the adaptive pattern's).
        worker: start the off-loop worker too; False for a robot whose clock waits for the
            controller (a lock-step dry run), which does its long work in place: the kernels only.
    """
    from pegtube.control.envelope import cached_envelope

    rep = prepare_process() if worker else Prepared(kernels_s=warm_kernels(), worker_wanted=False)
    t0 = time.perf_counter()
    prior = config.prior_radius_mm(peg.radius_mm)
    radii = {prior} | ({max(prior, search_radius_mm)} if search_radius_mm is not None else set())
    for tilt in {config.tilt_deg, 0.0}:
        for radius in radii:
            cached_envelope(peg, tube, tilt, round(radius, 9), config.drop_depth_mm)
    rep.envelopes_s = time.perf_counter() - t0
    return rep
