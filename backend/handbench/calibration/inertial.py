"""Accelerometer and gyroscope calibration after Tedaldi, Pretto, Menegatti, "A robust and easy to
implement method for IMU calibration without external equipments", ICRA 2014
(doi:10.1109/ICRA.2014.6907297), as adapted by Kieliba et al. §II.E.2.

Sensor model (the simulator's forward form, ``handbench.simulate.glove``):
``acc_raw = T_a K_a a + b_a`` with ``T_a`` unit upper-triangular (Tedaldi's axis misalignment —
it fixes the body frame to the accelerometer's orthogonalised axes), ``K_a`` diagonal scale;
``gyr_raw = T_g K_g ω + b_g`` with ``T_g`` unit-diagonal (six misalignment angles).

1. Static intervals of the multi-position recording (:mod:`.statics`).
2. Accelerometer: minimise ``Σ (‖(T_a K_a)⁻¹(ā_i − b_a)‖ − g)²`` over the static means ``ā_i``
   (9 unknowns, Tedaldi eq. 10), Levenberg–Marquardt.
3. Gyroscope: bias from the static intervals — Tedaldi uses the initial one; we take every static
   interval's mean and interpolate between them, which also removes the bias drift of a
   several-minute recording; then ``T_g K_g`` (9 unknowns) by integrating the calibrated rate
   from each static interval to the next and matching the gravity direction the calibrated
   accelerometer gives there (Tedaldi eqs. 12–16), with exact per-sample rotations.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit
from scipy.optimize import least_squares

from handbench.calibration.statics import detect_static_intervals

__all__ = ["InertialCalibration", "CalibrationDataError", "calibrate_inertial", "MIN_STATICS", "G"]

G = 9.80665
MIN_STATICS = 9  # Tedaldi's accelerometer model has 9 unknowns


class CalibrationDataError(ValueError):
    """The calibration data cannot determine the parameters (says what is missing)."""


@dataclass(frozen=True)
class InertialCalibration:
    acc_T: np.ndarray  # (3, 3) unit upper triangular
    acc_K: np.ndarray  # (3,)
    acc_bias_m_s2: np.ndarray  # (3,)
    gyr_T: np.ndarray  # (3, 3) unit diagonal
    gyr_K: np.ndarray  # (3,)
    gyr_bias_rad_s: np.ndarray  # (3,) at the first static interval
    n_static: int
    acc_norm_rms_before_m_s2: float  # RMS of ‖ā‖ − g over the statics, raw
    acc_norm_rms_after_m_s2: float  # … calibrated
    gyr_gravity_rms_before_deg: float  # RMS direction error of gravity after integrating, raw
    gyr_gravity_rms_after_deg: float
    static_norms_raw_m_s2: np.ndarray  # (n_static,) ‖ā_i‖ before …
    static_norms_cal_m_s2: np.ndarray  # … and after calibration (for the before/after figure)

    def apply_acc(self, raw: np.ndarray) -> np.ndarray:
        m = np.linalg.inv(self.acc_T * self.acc_K)
        return (np.asarray(raw) - self.acc_bias_m_s2) @ m.T

    def apply_gyr(self, raw: np.ndarray) -> np.ndarray:
        m = np.linalg.inv(self.gyr_T * self.gyr_K)
        return (np.asarray(raw) - self.gyr_bias_rad_s) @ m.T


def _split(g: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``G = T K`` with ``T`` unit-diagonal: ``K = diag(G)``, ``T = G K⁻¹``."""
    k = np.diag(g).copy()
    return g / k[None, :], k


def calibrate_inertial(acc: np.ndarray, gyr: np.ndarray, acc_rate_hz: float, gyr_rate_hz: float,
                       *, sensor: str = "") -> InertialCalibration:
    """Calibrate one sensor from its multi-position recording (``acc`` (M, 3) m/s², ``gyr`` (N, 3)
    rad/s, both smoothed already).  Raises :class:`CalibrationDataError` naming what is missing."""
    who = f"sensor {sensor}: " if sensor else ""
    k = int(round(gyr_rate_hz / acc_rate_hz))
    statics = detect_static_intervals(acc, acc_rate_hz)
    if len(statics) < MIN_STATICS:
        raise CalibrationDataError(
            f"{who}too few static attitudes in the sensor calibration: found {len(statics)}, need at "
            f"least {MIN_STATICS} (the protocol asks for 40-50, each held still for a few seconds)")
    means = np.array([acc[a:b].mean(axis=0) for a, b in statics])
    spread = np.linalg.svd(means / np.linalg.norm(means, axis=1, keepdims=True) - means.mean(0) / np.linalg.norm(means.mean(0)),
                           compute_uv=False)
    if spread[-1] < 0.05:
        raise CalibrationDataError(f"{who}the static attitudes do not span three dimensions: gravity was seen "
                                   f"in too few directions to separate scale from bias")

    # --- accelerometer: M = (T K)⁻¹ upper triangular, bias b
    def acc_res(p):
        m = np.array([[p[0], p[1], p[2]], [0.0, p[3], p[4]], [0.0, 0.0, p[5]]])
        return np.linalg.norm((means - p[6:9]) @ m.T, axis=1) - G

    s0 = G / float(np.mean(np.linalg.norm(means, axis=1)))
    p0 = np.array([s0, 0, 0, s0, 0, s0, 0, 0, 0], dtype=float)
    fit = least_squares(acc_res, p0, method="lm", x_scale="jac")
    m_a = np.array([[fit.x[0], fit.x[1], fit.x[2]], [0.0, fit.x[3], fit.x[4]], [0.0, 0.0, fit.x[5]]])
    acc_t, acc_k = _split(np.linalg.inv(m_a))
    acc_b = fit.x[6:9]
    up = (means - acc_b) @ m_a.T
    up /= np.linalg.norm(up, axis=1, keepdims=True)

    # --- gyroscope: bias per static interval, interpolated over time
    g_idx = [(a * k, b * k) for a, b in statics]
    b_static = np.array([gyr[a:b].mean(axis=0) for a, b in g_idx])
    centers = np.array([(a + b - 1) / 2.0 for a, b in g_idx])
    n = gyr.shape[0]
    bias_t = np.column_stack([np.interp(np.arange(n), centers, b_static[:, j]) for j in range(3)])
    w = np.ascontiguousarray(gyr - bias_t)
    starts = np.array([b for _, b in g_idx[:-1]], dtype=np.int64)
    stops = np.array([a for a, _ in g_idx[1:]], dtype=np.int64)
    u0 = np.ascontiguousarray(up[:-1])
    target = up[1:]
    dt = 1.0 / gyr_rate_hz

    def gyr_res(p):
        return (_integrate(w, p.reshape(3, 3), starts, stops, u0, dt) - target).ravel()

    res_raw = gyr_res(np.eye(3).ravel())
    gfit = least_squares(gyr_res, np.eye(3).ravel(), method="lm", x_scale="jac")
    gyr_t, gyr_k = _split(np.linalg.inv(gfit.x.reshape(3, 3)))

    def ang_rms(res):
        r = res.reshape(-1, 3)
        return float(np.degrees(np.sqrt(np.mean(np.sum(r * r, axis=1)))))

    return InertialCalibration(
        acc_T=acc_t, acc_K=acc_k, acc_bias_m_s2=acc_b, gyr_T=gyr_t, gyr_K=gyr_k,
        gyr_bias_rad_s=b_static[0], n_static=len(statics),
        acc_norm_rms_before_m_s2=float(np.sqrt(np.mean((np.linalg.norm(means, axis=1) - G) ** 2))),
        acc_norm_rms_after_m_s2=float(np.sqrt(np.mean(acc_res(fit.x) ** 2))),
        gyr_gravity_rms_before_deg=ang_rms(res_raw), gyr_gravity_rms_after_deg=ang_rms(gfit.fun),
        static_norms_raw_m_s2=np.linalg.norm(means, axis=1), static_norms_cal_m_s2=acc_res(fit.x) + G)


@njit(cache=True)
def _integrate(w, m, starts, stops, u0, dt):  # pragma: no cover - compiled
    """Gravity direction in sensor axes carried from ``starts[i]`` to ``stops[i]`` by the rate
    ``m @ w[k]``: each sample turns the body by ``θ = ω Δt`` exactly, so a world-fixed vector
    seen from the body turns by ``−θ`` (Rodrigues)."""
    out = np.empty_like(u0)
    for i in range(starts.shape[0]):
        ux, uy, uz = u0[i, 0], u0[i, 1], u0[i, 2]
        for t in range(starts[i], stops[i]):
            ox = (m[0, 0] * w[t, 0] + m[0, 1] * w[t, 1] + m[0, 2] * w[t, 2]) * dt
            oy = (m[1, 0] * w[t, 0] + m[1, 1] * w[t, 1] + m[1, 2] * w[t, 2]) * dt
            oz = (m[2, 0] * w[t, 0] + m[2, 1] * w[t, 1] + m[2, 2] * w[t, 2]) * dt
            th = math.sqrt(ox * ox + oy * oy + oz * oz)
            if th < 1e-12:
                continue
            kx, ky, kz = -ox / th, -oy / th, -oz / th
            c, s = math.cos(th), math.sin(th)
            kd = kx * ux + ky * uy + kz * uz
            cx = ky * uz - kz * uy
            cy = kz * ux - kx * uz
            cz = kx * uy - ky * ux
            ux, uy, uz = (ux * c + cx * s + kx * kd * (1 - c), uy * c + cy * s + ky * kd * (1 - c),
                          uz * c + cz * s + kz * kd * (1 - c))
        out[i, 0], out[i, 1], out[i, 2] = ux, uy, uz
    return out
