"""The glove's 18 MPU-9150 units: per-sensor errors and the readings they give for a motion.

Error model, per sensor (the forward form of Tedaldi et al. 2014's calibration model, which the
calibration step inverts):

    gyr = T_g K_g ω + b_g(t) + n_g        b_g(t) = b_g0 + bias random walk
    acc = T_a K_a a + b_a + n_a           T_a upper-triangular (Tedaldi's axis misalignment)
    mag = A m + h + n_m                   A soft iron (symmetric), h hard iron

with ω the true body rate, ``a = R(q)ᵀ(g ẑ + p̈)`` the specific force (the motion's linear
acceleration included) and ``m = R(q)ᵀ (B_earth + B_local)``.  Noise at the datasheet densities
(InvenSense MPU-9150 product specification rev. 4.3: gyro 0.005 °/s/√Hz, accelerometer
400 µg/√Hz, magnetometer 0.3 µT/LSB), then int16 quantisation and range saturation: gyro ±2000 °/s,
accelerometer ±8 g, magnetometer 0.3 µT/LSB (±4095 counts, the AK8975's 13-bit range).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from handbench.kinematics.quaternion import quat_conj, quat_mul, quat_rotate

__all__ = ["SensorErrors", "FULL_SCALE", "EARTH_FIELD_UT", "draw_sensor_errors", "ideal_readings",
           "measure", "to_counts"]

G = 9.80665
#: Enschede (NL), where the paper's data were recorded: ≈ 49 µT at 67° inclination (NWU: north, down)
EARTH_FIELD_UT = 49.0 * np.array([math.cos(math.radians(67.0)), 0.0, -math.sin(math.radians(67.0))])
#: int16 full-scale ranges as declared in a session manifest
FULL_SCALE = {
    "gyr": {"unit": "counts", "full_scale": 2000.0, "full_scale_unit": "deg/s"},
    "acc": {"unit": "counts", "full_scale": 8.0, "full_scale_unit": "g"},
    "mag": {"unit": "counts", "full_scale": 0.3 * 32768, "full_scale_unit": "uT"},
}
_MAG_MAX_COUNTS = 4095


@dataclass(frozen=True)
class SensorErrors:
    """Errors of ``S`` sensors (arrays with the sensor on axis 0), SI units."""

    gyr_T: np.ndarray  # (S, 3, 3) misalignment
    gyr_K: np.ndarray  # (S, 3) scale
    gyr_bias0_rad_s: np.ndarray  # (S, 3) turn-on bias
    gyr_bias_rw_rad_s_sqrt_s: float
    acc_T: np.ndarray  # (S, 3, 3) upper triangular
    acc_K: np.ndarray  # (S, 3)
    acc_bias_m_s2: np.ndarray  # (S, 3)
    mag_A: np.ndarray  # (S, 3, 3) soft iron
    mag_h_uT: np.ndarray  # (S, 3) hard iron
    gyr_density_rad_s: float = math.radians(0.005)
    acc_density_m_s2: float = 400e-6 * G
    mag_sigma_uT: float = 0.3

    def as_arrays(self, prefix: str = "err_") -> dict[str, np.ndarray]:
        return {prefix + k: np.asarray(v) for k, v in self.__dict__.items()}


def draw_sensor_errors(n: int, rng: np.random.Generator, *, gyro_bias_rw_deg: float = 0.005) -> SensorErrors:
    """Errors of ``n`` MPU-9150s as a batch would show them (datasheet tolerances, narrowed to
    what a factory-trimmed part typically shows).  ``gyro_bias_rw_deg`` is the gyro-bias random
    walk in °/s/√s: the bias that drifts after the calibration removed the turn-on bias."""
    def small(angle_deg, shape):
        return np.radians(rng.normal(0.0, angle_deg, size=shape))

    gyr_T = np.eye(3) + small(0.5, (n, 3, 3)) * (1 - np.eye(3))
    acc_T = np.tile(np.eye(3), (n, 1, 1))
    upper = small(0.3, (n, 3))
    acc_T[:, 0, 1], acc_T[:, 0, 2], acc_T[:, 1, 2] = -upper[:, 0], upper[:, 1], -upper[:, 2]
    soft = rng.normal(0.0, 0.04, size=(n, 3, 3))
    soft = 0.5 * (soft + np.transpose(soft, (0, 2, 1)))
    return SensorErrors(
        gyr_T=gyr_T, gyr_K=1.0 + rng.normal(0.0, 0.01, size=(n, 3)),
        gyr_bias0_rad_s=np.radians(rng.normal(0.0, 1.5, size=(n, 3))),
        gyr_bias_rw_rad_s_sqrt_s=math.radians(gyro_bias_rw_deg),
        acc_T=acc_T, acc_K=1.0 + rng.normal(0.0, 0.01, size=(n, 3)),
        acc_bias_m_s2=rng.normal(0.0, 0.2, size=(n, 3)),
        mag_A=np.eye(3) + soft, mag_h_uT=rng.normal(0.0, 15.0, size=(n, 3)),
    )


def ideal_readings(q_ws: np.ndarray, p_ws: np.ndarray, rate_hz: float, decimation: int,
                   field_uT: np.ndarray) -> dict[str, np.ndarray]:
    """Error-free readings of sensors with orientation ``q_ws`` (S, N, 4, sensor→NWU) and position
    ``p_ws`` (S, N, 3, m) at ``rate_hz``: body rate (S, N, 3), and at every ``decimation``-th
    sample the specific force and the field ``field_uT`` (S, N, 3, earth frame, µT) in sensor axes.

    Row ``k ≥ 1`` of the rate is exactly the turn from ``q_{k-1}`` to ``q_k`` over one period
    (``q_k = q_{k-1} ⊗ exp(ω_k Δt / 2)``); row 0 repeats row 1."""
    dt = 1.0 / rate_hz
    s, n, _ = q_ws.shape
    dq = quat_mul(quat_conj(q_ws[:, :-1]), q_ws[:, 1:])
    rv = np.empty((s * (n - 1), 3))
    _rotvec_rows(dq.reshape(-1, 4), rv)
    rv = rv.reshape(s, n - 1, 3)
    gyr = np.concatenate([rv[:, :1], rv], axis=1) / dt
    acc_lin = np.gradient(np.gradient(p_ws, dt, axis=1), dt, axis=1)
    qa = q_ws[:, ::decimation]
    f = acc_lin[:, ::decimation] + np.array([0.0, 0.0, G])
    acc = quat_rotate(quat_conj(qa), f)
    mag = quat_rotate(quat_conj(qa), field_uT[:, ::decimation])
    return {"gyr": gyr, "acc": acc, "mag": mag}


@njit(cache=True, nogil=True, error_model="numpy")
def _rotvec_rows(q, out):  # pragma: no cover - compiled
    """Rotation vectors of quaternions ``(M, 4)`` (wxyz) — scipy's ``Rotation.from_quat(q,
    scalar_first=True).as_rotvec()`` operation for operation (normalised, the canonical sign,
    ``θ = 2 atan2(‖u‖, w)``, ``θ / sin(θ/2)`` or its series below 10⁻³ rad), so its bits, in one
    pass (tests/test_simulator.py checks them against scipy)."""
    for i in range(q.shape[0]):
        w, x, y, z = q[i, 0], q[i, 1], q[i, 2], q[i, 3]
        n = math.sqrt(x * x + y * y + z * z + w * w)
        x, y, z, w = x / n, y / n, z / n, w / n
        if w < 0.0 or (w == 0.0 and (x < 0.0 or (x == 0.0 and (y < 0.0 or (y == 0.0 and z < 0.0))))):
            x, y, z, w = -x, -y, -z, -w
        angle = 2.0 * math.atan2(math.sqrt(x * x + y * y + z * z), w)
        if angle <= 1e-3:
            a2 = angle * angle
            scale = 2.0 + a2 / 12.0 + 7.0 * a2 * a2 / 2880.0
        else:
            scale = angle / math.sin(angle / 2.0)
        out[i, 0] = scale * x
        out[i, 1] = scale * y
        out[i, 2] = scale * z


def measure(ideal: dict[str, np.ndarray], err: SensorErrors, rate_hz: float, decimation: int,
            rng: np.random.Generator, bias_start: np.ndarray | None = None) -> dict[str, np.ndarray]:
    """Readings with the sensors' errors and noise, SI units (before quantisation).

    ``bias_start`` (S, 3) continues a bias random walk from an earlier recording."""
    s, n, _ = ideal["gyr"].shape
    dt = 1.0 / rate_hz
    b0 = err.gyr_bias0_rad_s if bias_start is None else bias_start
    walk = np.cumsum(rng.normal(0.0, err.gyr_bias_rw_rad_s_sqrt_s * math.sqrt(dt), size=(s, n, 3)), axis=1)
    bias = b0[:, None, :] + walk
    gyr = _per_sensor_matrices(err.gyr_T, err.gyr_K[:, None, :] * ideal["gyr"]) + bias
    gyr += rng.normal(0.0, err.gyr_density_rad_s * math.sqrt(rate_hz / 2), size=gyr.shape)
    acc_rate = rate_hz / decimation
    acc = _per_sensor_matrices(err.acc_T, err.acc_K[:, None, :] * ideal["acc"]) + err.acc_bias_m_s2[:, None, :]
    acc += rng.normal(0.0, err.acc_density_m_s2 * math.sqrt(acc_rate / 2), size=acc.shape)
    mag = _per_sensor_matrices(err.mag_A, ideal["mag"]) + err.mag_h_uT[:, None, :]
    mag += rng.normal(0.0, err.mag_sigma_uT, size=mag.shape)
    return {"gyr": gyr, "acc": acc, "mag": mag, "gyr_bias": bias}


def _per_sensor_matrices(m: np.ndarray, x: np.ndarray) -> np.ndarray:
    """``out[s, n] = m[s] @ x[s, n]`` — ``np.einsum("sij,snj->sni", m, x)``, one compiled pass."""
    out = np.empty(x.shape)
    _matvec(np.ascontiguousarray(m, dtype=np.float64), np.ascontiguousarray(x, dtype=np.float64), out)
    return out


@njit(cache=True, nogil=True, error_model="numpy")
def _matvec(m, x, out):  # pragma: no cover - compiled
    """einsum's sum of products: from zero, over j in order."""
    for s in range(x.shape[0]):
        for n in range(x.shape[1]):
            x0, x1, x2 = x[s, n, 0], x[s, n, 1], x[s, n, 2]
            for i in range(3):
                acc = 0.0
                acc += m[s, i, 0] * x0
                acc += m[s, i, 1] * x1
                acc += m[s, i, 2] * x2
                out[s, n, i] = acc


def to_counts(values_si: np.ndarray, quantity: str) -> np.ndarray:
    """int16 counts as the sensor's registers hold them (rounded, saturated at the range)."""
    spec = FULL_SCALE[quantity]
    unit = {"deg/s": math.pi / 180.0, "g": G, "uT": 1.0}[spec["full_scale_unit"]]
    lsb = spec["full_scale"] * unit / 32768.0
    lim = _MAG_MAX_COUNTS if quantity == "mag" else 32767
    return np.clip(np.round(values_si / lsb), -lim - (quantity != "mag"), lim).astype(np.int16)
