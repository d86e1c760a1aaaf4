"""Measured depth profiles: cleaning what a robot records, and making realistic synthetic ones."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pegtube.errors import PegtubeError
from pegtube.geometry import Peg, Tube, depth_at

MIN_SAMPLES = 36
MAX_GAP_DEG = 30.0


@dataclass(frozen=True)
class CleanProfile:
    """A measured profile after cleaning.

    Attributes:
        alpha_deg: sample angles in [0, 360) [deg], sorted, shape (n,).
        depth_mm: depths [mm], shape (n,).
        spikes: number of samples rejected as spikes.
        dropped: number of non-finite samples dropped.
        noise_mm: robust estimate of the depth noise (1 sigma) [mm].
        max_gap_deg: largest angular gap between consecutive samples [deg].
    """

    alpha_deg: NDArray[np.float64]
    depth_mm: NDArray[np.float64]
    spikes: int
    dropped: int
    noise_mm: float
    max_gap_deg: float


def _running_median(d: NDArray[np.float64], half: int, closed: bool = True) -> NDArray[np.float64]:
    n = d.size
    idx = np.arange(n)[:, None] + np.arange(-half, half + 1)[None, :]
    idx = idx % n if closed else np.clip(idx, 0, n - 1)
    return np.median(d[idx], axis=1)


def clean_profile(alpha_deg: ArrayLike, depth_mm: ArrayLike, closed: bool = True) -> CleanProfile | str:
    """Sort, wrap, drop non-finite samples and reject spikes.

    Returns a :class:`CleanProfile`, or a string saying why the profile cannot be used (too few
    samples, a coverage gap). Raises :class:`PegtubeError` only for malformed arrays.

    ``closed=False`` takes an arc of a rotation (a partial turn), in the order it was recorded
    from its first sample: one gap (the part not turned) is allowed, no other of more than
    ``MAX_GAP_DEG``, and the neighbours of its ends are not joined across the gap.
    """
    a = np.asarray(alpha_deg, dtype=float).ravel()
    d = np.asarray(depth_mm, dtype=float).ravel()
    if a.shape != d.shape:
        raise PegtubeError(f"alpha_deg and depth_mm must have equal length; got {a.size} and {d.size}")
    ok = np.isfinite(a) & np.isfinite(d)
    dropped = int(a.size - ok.sum())
    a, d = np.mod(a[ok], 360.0), d[ok]
    if a.size < MIN_SAMPLES:
        return f"too few samples: {a.size} usable, at least {MIN_SAMPLES} needed"
    if closed:
        order = np.argsort(a, kind="stable")
        a, d = a[order], d[order]
        gaps = np.diff(np.concatenate([a, [a[0] + 360.0]]))
    else:  # in recording order, unwrapped from the first sample: the arc is [0, span)
        rel = np.mod(a - a[0], 360.0)
        order = np.argsort(rel, kind="stable")
        a, d = a[order], d[order]
        gaps = np.diff(rel[order])
    max_gap = float(gaps.max()) if gaps.size else 360.0
    if max_gap > MAX_GAP_DEG:
        k = int(np.argmax(gaps))
        return (f"rotation does not cover the {'circle' if closed else 'arc'}: a gap of {max_gap:.1f} "
                f"deg after alpha={a[k]:.1f} deg (at most {MAX_GAP_DEG:g} deg allowed)")
    # spikes: far from a running median of 7 neighbours, in units of a robust noise estimate
    resid = d - _running_median(d, 3, closed)
    noise = 1.4826 * float(np.median(np.abs(resid - np.median(resid))))
    spike = np.abs(resid) > max(7.0 * noise, 0.05)
    a, d = a[~spike], d[~spike]
    if a.size < MIN_SAMPLES:
        return f"too few samples after spike rejection: {a.size}"
    # second differences of the cleaned profile give the noise level free of the shape
    if a.size > 8:
        sd = np.diff(np.concatenate([d[-1:], d, d[:1]]) if closed else d, 2)
        noise = max(1.4826 * float(np.median(np.abs(sd))) / np.sqrt(6.0), 1e-4)
    return CleanProfile(a, d, int(spike.sum()), dropped, float(noise), max_gap)


@dataclass(frozen=True)
class ProfileNoise:
    """Imperfections of a profile recorded by a robot (defaults: the paper's setup).

    Attributes:
        depth_sigma_mm: Gaussian depth noise (1 sigma).
        depth_bias_mm: constant depth offset (tool calibration), drawn uniformly in +-this.
        repeatability_mm: the realised offset differs from the commanded one by up to this.
        jitter_mm: per-sample horizontal pose noise (1 sigma).
        quantum_mm: depth resolution of the recorded value (0 = none).
        uneven_frac: each angle jitters by up to this fraction of the nominal step.
        missing_frac: share of samples lost.
        spike_frac: share of samples replaced by spikes of +-spike_mm.
        coverage_deg: (min, max) of the rotation actually covered.
    """

    depth_sigma_mm: float = 0.02
    depth_bias_mm: float = 0.1
    repeatability_mm: float = 0.1
    jitter_mm: float = 0.005
    quantum_mm: float = 0.001
    uneven_frac: float = 0.3
    missing_frac: float = 0.02
    spike_frac: float = 0.01
    spike_mm: float = 0.5
    coverage_deg: tuple[float, float] = (350.0, 370.0)

    @classmethod
    def ideal(cls) -> ProfileNoise:
        return cls(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, (360.0, 360.0))


@dataclass(frozen=True)
class SyntheticProfile:
    """A synthetic measurement: what the robot recorded and what was really true."""

    alpha_deg: NDArray[np.float64]
    depth_mm: NDArray[np.float64]
    true_offset_mm: NDArray[np.float64]
    depth_bias_mm: float


def synthetic_profile(peg: Peg, tube: Tube, tilt_deg: float, offset_mm: ArrayLike,
                      rng: np.random.Generator, noise: ProfileNoise | None = None,
                      n_samples: int = 360, start_deg: float | None = None) -> SyntheticProfile:
    """One revolution as a robot would record it: exact model plus ``noise``.

    Args:
        offset_mm: commanded cap-centre offset (cx, cy) [mm]; the realised one differs by the
            repeatability and is returned as ``true_offset_mm``.
        rng: the only source of randomness.
        n_samples: samples over the covered rotation.
        start_deg: angle at which the rotation starts; random when None.
    """
    nz = noise or ProfileNoise()
    off = np.asarray(offset_mm, dtype=float)
    u = rng.uniform(0.0, 2 * np.pi)
    realised = off + nz.repeatability_mm * np.sqrt(rng.uniform()) * np.array([np.cos(u), np.sin(u)])
    cover = rng.uniform(*nz.coverage_deg)
    start = rng.uniform(0.0, 360.0) if start_deg is None else start_deg
    step = cover / n_samples
    alpha = start + step * (np.arange(n_samples) + nz.uneven_frac * rng.uniform(-0.5, 0.5, n_samples))
    poses = realised + rng.normal(0.0, nz.jitter_mm, (n_samples, 2)) if nz.jitter_mm else realised
    depth = depth_at(peg, tube, tilt_deg, poses, np.mod(alpha, 360.0))[0]
    bias = float(rng.uniform(-nz.depth_bias_mm, nz.depth_bias_mm)) if nz.depth_bias_mm else 0.0
    depth = depth + bias + rng.normal(0.0, nz.depth_sigma_mm, n_samples) if nz.depth_sigma_mm \
        else depth + bias
    spikes = rng.uniform(size=n_samples) < nz.spike_frac
    depth[spikes] += rng.choice([-1.0, 1.0], spikes.sum()) * nz.spike_mm * rng.uniform(0.5, 1.5, spikes.sum())
    if nz.quantum_mm:
        depth = np.round(depth / nz.quantum_mm) * nz.quantum_mm
    keep = rng.uniform(size=n_samples) >= nz.missing_frac
    return SyntheticProfile(alpha[keep], depth[keep], realised, bias)
