"""An IMU as an MPU-9150 would report a known orientation trajectory.

Truth in, readings out, NWU earth frame: the accelerometer reads ``R(q)ᵀ (g·ẑ + a_lin)``, the
magnetometer ``R(q)ᵀ B`` with ``B`` north and down (dip), the gyroscope the body-frame rate that
takes each true orientation to the next exactly (``q_k = q_{k-1} ⊗ exp(ω_k Δt / 2)``).  White
noise at the datasheet densities (InvenSense MPU-9150 product specification rev. 4.3), a
constant turn-on gyroscope bias and a bias random walk are added on request.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from handbench.kinematics.quaternion import quat_conj, quat_mul, quat_rotate

__all__ = ["ImuNoise", "MPU9150", "simulate_imu", "smooth_orientations"]

G = 9.80665


@dataclass(frozen=True)
class ImuNoise:
    """Sensor errors; densities per √Hz, per-sample σ = density·√(f/2).

    gyr_density_rad_s: gyroscope white noise, rad/s/√Hz.
    acc_density_m_s2: accelerometer white noise, m/s²/√Hz.
    mag_sigma_uT: magnetometer white noise per sample, µT.
    gyr_bias_rad_s: σ of the constant turn-on bias per axis, rad/s.
    gyr_bias_rw_rad_s_sqrt_s: bias random-walk density, rad/s/√s.
    """

    gyr_density_rad_s: float = 0.0
    acc_density_m_s2: float = 0.0
    mag_sigma_uT: float = 0.0
    gyr_bias_rad_s: float = 0.0
    gyr_bias_rw_rad_s_sqrt_s: float = 0.0


#: MPU-9150 datasheet noise (gyro 0.005 °/s/√Hz, acc 400 µg/√Hz, mag 0.3 µT), a 0.5 °/s residual
#: turn-on bias (after calibration) and a slow bias random walk.
MPU9150 = ImuNoise(gyr_density_rad_s=math.radians(0.005), acc_density_m_s2=400e-6 * G,
                   mag_sigma_uT=0.3, gyr_bias_rad_s=math.radians(0.5),
                   gyr_bias_rw_rad_s_sqrt_s=math.radians(0.005))


def smooth_orientations(n: int, rate_hz: float, *, rng: np.random.Generator, amplitude_rad: float = 0.8,
                        max_freq_hz: float = 0.5, n_components: int = 4,
                        base: np.ndarray | None = None) -> np.ndarray:
    """A smooth random orientation trajectory ``(n, 4)``: a fixed base orientation turned by a
    rotation vector that is a sum of ``n_components`` sinusoids per axis (max ``amplitude_rad``)."""
    t = np.arange(n) / rate_hz
    freq = rng.uniform(0.05, max_freq_hz, size=(n_components, 3))
    phase = rng.uniform(0, 2 * np.pi, size=(n_components, 3))
    amp = rng.uniform(0.3, 1.0, size=(n_components, 3)) * amplitude_rad / n_components
    rotvec = np.sum(amp[None] * np.sin(2 * np.pi * freq[None] * t[:, None, None] + phase[None]), axis=1)
    q = Rotation.from_rotvec(rotvec).as_quat(scalar_first=True)
    if base is None:
        base = Rotation.random(random_state=rng).as_quat(scalar_first=True)
    return quat_mul(np.asarray(base, dtype=np.float64), q)


def simulate_imu(q_true: np.ndarray, rate_hz: float, *, acc_decimation: int = 1,
                 noise: ImuNoise = ImuNoise(), rng: np.random.Generator | None = None,
                 lin_acc_m_s2: np.ndarray | None = None, field_uT: float = 50.0,
                 dip_deg: float = 60.0) -> dict[str, np.ndarray]:
    """Readings of an IMU that follows ``q_true`` (``(..., N, 4)`` sensor→NWU at ``rate_hz``).

    Returns ``gyr`` (rad/s, at ``rate_hz``; row ``k`` is the rate from ``q_{k-1}`` to ``q_k``,
    row 0 the rate into ``q_0`` from ``q_0`` i.e. zero motion), ``acc`` (m/s²) and ``mag`` (µT)
    at ``rate_hz / acc_decimation`` (samples at gyro indices ``0, d, 2d, …``), the bias ``bias``
    actually added to the gyro (rad/s), and ``q_true``.
    """
    q = np.asarray(q_true, dtype=np.float64)
    rng = np.random.default_rng(0) if rng is None else rng
    dt = 1.0 / rate_hz
    dq = quat_mul(quat_conj(q[..., :-1, :]), q[..., 1:, :])
    shape = q.shape[:-1]
    rot = Rotation.from_quat(dq.reshape(-1, 4), scalar_first=True).as_rotvec().reshape(dq.shape[:-1] + (3,))
    gyr = np.concatenate([np.zeros(shape[:-1] + (1, 3)), rot / dt], axis=-2)
    bias = np.zeros(shape + (3,))
    if noise.gyr_bias_rad_s or noise.gyr_bias_rw_rad_s_sqrt_s:
        b0 = rng.normal(0.0, noise.gyr_bias_rad_s, size=shape[:-1] + (1, 3))
        steps = rng.normal(0.0, noise.gyr_bias_rw_rad_s_sqrt_s * math.sqrt(dt), size=shape + (3,))
        bias = b0 + np.cumsum(steps, axis=-2)
    gyr = gyr + bias + rng.normal(0.0, noise.gyr_density_rad_s * math.sqrt(rate_hz / 2), size=gyr.shape)
    qa = q[..., ::acc_decimation, :]
    f_earth = np.broadcast_to(np.array([0.0, 0.0, G]), qa.shape[:-1] + (3,)).copy()
    if lin_acc_m_s2 is not None:
        f_earth = f_earth + np.asarray(lin_acc_m_s2, dtype=np.float64)[..., ::acc_decimation, :]
    acc_rate = rate_hz / acc_decimation
    acc = quat_rotate(quat_conj(qa), f_earth)
    acc = acc + rng.normal(0.0, noise.acc_density_m_s2 * math.sqrt(acc_rate / 2), size=acc.shape)
    dip = math.radians(dip_deg)
    b_earth = field_uT * np.array([math.cos(dip), 0.0, -math.sin(dip)])
    mag = quat_rotate(quat_conj(qa), b_earth)
    mag = mag + rng.normal(0.0, noise.mag_sigma_uT, size=mag.shape)
    return {"gyr": gyr, "acc": acc, "mag": mag, "bias": bias, "q_true": q}
