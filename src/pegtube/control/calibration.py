"""F/T calibration: the free-air tare, and the tool's weight and centre of mass.

The wrench a sensor reports with nothing touching the tool is its bias: the electrical offset of
the gauges plus the weight of everything below the sensor (gripper and peg). The controller tares
before every descent, in free air and at the search pose, and subtracts the bias afterwards. The
tare also measures the sensor's noise, which tells a live sensor from a frozen one.

A tare is exact only at the pose where it was taken. When the tool turns, the gauge offsets turn
with the sensor while the weight does not, and the weight's lever arm turns too (the torque
changes). :class:`GravityModel` identifies offsets, mass and centre of mass from a few free-air
poses (a short calibration motion) and predicts the bias at any orientation; the tare then only
removes the drift since the calibration.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from pegtube.control.config import SafetyConfig
from pegtube.control.outcome import Abort, FaultKind

G_MS2 = 9.80665
_G_VEC = np.array([0.0, 0.0, -G_MS2])


@dataclass(frozen=True)
class Tare:
    """The result of a free-air tare.

    Attributes:
        bias: median filtered wrench (Fx, Fy, Fz [N], Tx, Ty, Tz [N m]), shape (6,).
        noise: standard deviation of the raw wrench per channel, outliers left out, shape (6,).
        samples: number of samples averaged.
        readings_vary: whether the device's own readings (its counts, before any rotation)
            changed at all during the tare: what tells a live sensor from a frozen one.
    """

    bias: np.ndarray
    noise: np.ndarray
    samples: int
    readings_vary: bool = True

    @property
    def force_noise_n(self) -> float:
        """Largest 1-sigma noise of the three force channels [N]."""
        return float(np.max(self.noise[:3]))

    def to_dict(self) -> dict[str, Any]:
        return {"bias": [float(v) for v in self.bias], "noise": [float(v) for v in self.noise],
                "samples": self.samples, "force_noise_n": self.force_noise_n,
                "readings_vary": self.readings_vary}


def tare_from_samples(raw: np.ndarray, filtered: np.ndarray, safety: SafetyConfig,
                      device: list[tuple[float, ...]] | None = None) -> Tare:
    """Average free-air readings into a :class:`Tare`, refusing a sensor that cannot be live.

    Args:
        raw, filtered: readings in the base frame, shape (n, 6).
        safety: ``require_sensor_noise``, ``max_noise_n`` and ``max_bias_n``.
        device: the same readings as the device sent them (:meth:`Wrench.device_reading`), if
            known: whether they change is judged on these. A box repeating its counts reads, once
            rotated into the base frame by a pose that moves by micrometres, as values that differ
            by 1e-6 N: rounding, not noise.

    Raises:
        Abort: (sensor fault) on non-finite readings, no noise at all where noise is required,
            noise beyond ``max_noise_n`` or a bias beyond ``max_bias_n``.
    """
    raw, filtered = np.asarray(raw, float), np.asarray(filtered, float)
    if raw.ndim != 2 or raw.shape[1] != 6 or raw.shape[0] < 2:
        raise ValueError(f"tare needs (n >= 2, 6) readings, got {raw.shape}")
    if not (np.all(np.isfinite(raw)) and np.all(np.isfinite(filtered))):
        raise Abort("the F/T sensor gives non-finite readings in free air (NaN or inf): it is not "
                    "connected, not streaming, or its channel is missing", FaultKind.SENSOR)
    # robust: a spike during the tare must not shift the bias (median) nor fake the noise level
    # (std of the samples near the median); any variation at all shows the sensor is live
    bias = np.median(filtered, axis=0)
    med = np.median(raw, axis=0)
    mad = 1.4826 * np.median(np.abs(raw - med), axis=0)
    spread = np.ptp(raw, axis=0)
    near = np.abs(raw - med) <= np.maximum(6.0 * mad, 0.5 * spread + 1e-12)[None, :]
    noise = np.array([raw[near[:, c], c].std() for c in range(6)])
    vary = len(set(device)) > 1 if device is not None else float(np.max(spread)) > 0.0
    if safety.require_sensor_noise and not vary:
        raise Abort(f"the F/T sensor shows no noise at all in {raw.shape[0]} free-air readings "
                    f"(the device sent the same reading every time: {_first3(device, raw)}): a live "
                    "strain-gauge sensor always varies; it is frozen, disconnected or zero-filled (a "
                    "noiseless simulated sensor needs safety.require_sensor_noise = false)",
                    FaultKind.SENSOR)
    if float(np.max(noise[:3])) > safety.max_noise_n:
        raise Abort(f"the F/T noise in free air is {np.max(noise[:3]):.2f} N (1 sigma; allowed "
                    f"{safety.max_noise_n:g} N): a wrong scaling (counts per unit), a broken gauge, "
                    "or interference", FaultKind.SENSOR)
    fb = float(np.linalg.norm(bias[:3]))
    if fb > safety.max_bias_n:
        raise Abort(f"the F/T bias in free air is {fb:.1f} N (allowed {safety.max_bias_n:g} N): the "
                    "sensor is overloaded, broken or reports in other units", FaultKind.SENSOR)
    return Tare(bias, noise, raw.shape[0], vary)


def _first3(device: list[tuple[float, ...]] | None, raw: np.ndarray) -> str:
    v = device[0][:3] if device else tuple(raw[0, :3])
    return "(" + ", ".join(f"{x:g}" for x in v) + ")"


@dataclass(frozen=True)
class GravityModel:
    """Gauge offsets and tool weight, identified from free-air wrenches at several orientations.

    Model, base frame, R the sensor (tool) orientation:
    F = R o_f + m g,   T = R o_t + (R c) x (m g),   g = (0, 0, -9.81) m/s^2.
    Linear in (o_f, m, o_t, m c): least squares over the poses.

    Attributes:
        offset_force_n, offset_torque_nm: gauge offsets in the sensor frame, shape (3,).
        mass_kg: mass below the sensor.
        com_mm: its centre of mass in the tool frame, from the point the moments are about (the
            tool point, :class:`pegtube.control.Wrench`) [mm], shape (3,).
        identifiable: whether the poses spanned enough orientations to separate the weight from
            the offsets (the prediction is right near the poses used either way).
        rms_n: fit residual of the forces [N].
    """

    offset_force_n: np.ndarray
    offset_torque_nm: np.ndarray
    mass_kg: float
    com_mm: np.ndarray
    identifiable: bool
    rms_n: float

    @classmethod
    def fit(cls, rotations: np.ndarray, wrenches: np.ndarray) -> GravityModel:
        """Identify from k poses: ``rotations`` (k, 3, 3) sensor-to-base, ``wrenches`` (k, 6)."""
        Rs, W = np.asarray(rotations, float), np.asarray(wrenches, float)
        k = Rs.shape[0]
        if k < 3 or W.shape != (k, 6):
            raise ValueError(f"gravity calibration needs >= 3 poses with (k, 6) wrenches, got {W.shape}")
        gx = np.array([[0.0, -_G_VEC[2], _G_VEC[1]], [_G_VEC[2], 0.0, -_G_VEC[0]],
                       [-_G_VEC[1], _G_VEC[0], 0.0]])
        A = np.zeros((6 * k, 10))
        for i, R in enumerate(Rs):
            A[6 * i:6 * i + 3, 0:3] = R
            A[6 * i:6 * i + 3, 3] = _G_VEC
            A[6 * i + 3:6 * i + 6, 4:7] = R
            A[6 * i + 3:6 * i + 6, 7:10] = -gx @ R
        b = W.reshape(-1)
        x, *_ = np.linalg.lstsq(A, b, rcond=1e-9)
        sv = np.linalg.svd(A, compute_uv=False)
        identifiable = bool(sv[-1] > 1e-3 * sv[0])
        resid = (A @ x - b).reshape(k, 6)
        m = float(x[3])
        com = 1e3 * x[7:10] / m if abs(m) > 1e-6 else np.full(3, math.nan)
        return cls(x[0:3], x[4:7], m, com, identifiable, float(np.sqrt(np.mean(resid[:, :3] ** 2))))

    def predict(self, R: np.ndarray) -> np.ndarray:
        """Free-air wrench at sensor orientation R (3, 3), shape (6,)."""
        f = R @ self.offset_force_n + self.mass_kg * _G_VEC
        p = self.mass_kg * (self.com_mm * 1e-3 if np.all(np.isfinite(self.com_mm)) else np.zeros(3))
        t = R @ self.offset_torque_nm + np.cross(R @ p, _G_VEC)
        return np.concatenate([f, t])

    def to_dict(self) -> dict[str, Any]:
        return {"offset_force_n": self.offset_force_n.tolist(),
                "offset_torque_nm": self.offset_torque_nm.tolist(), "mass_kg": self.mass_kg,
                "com_mm": self.com_mm.tolist(), "identifiable": self.identifiable, "rms_n": self.rms_n}
