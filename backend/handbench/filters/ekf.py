"""Seven-state extended Kalman filter, ``x = [q, b_g]`` (Kieliba et al. §II.C.1, eqs. 1–3).

One filter per sensor.  Process model (eqs. 2–3), NWU earth frame, ``q`` sensor→earth:
``q⁻ = q + ½ Δt q ⊗ [0, ω − b]``, ``b⁻ = b``, linearised as

    F = [[I₄ + ½Δt Ω(ω − b), −½Δt Ξ(q)], [0, I₃]],
    Q = blkdiag(¼ σ_g² Δt Ξ(q) Ξ(q)ᵀ, σ_b² Δt I₃),

with ``q ⊗ [0, v] = Ξ(q) v = Ω(v) q``, ``σ_g`` the gyroscope noise density and ``σ_b`` the bias
random-walk density (continuous-time white noise integrated over ``Δt``).  Measurement: the
stacked, normalised accelerometer and magnetometer vectors (3 rows without a magnetometer),
``h(q) = [R(q)ᵀ [0,0,1]; R(q)ᵀ b]``.

The magnetic reference ``b`` must live in the filter's own frame — a dip angle from elsewhere
tilts the estimate (REFERENCES: 22° of tilt measured with a wrong-frame reference).  handbench
therefore recomputes it at each update from the predicted orientation,
``h = R(q⁻) m̂``, ``b = [‖h_xy‖, 0, h_z]`` (Madgwick's flux compensation): the magnetometer then
corrects heading only, no dip needs to be known, and a disturbed field cannot tilt the estimate.

Prediction runs at the gyroscope rate, the update once per *new* acc/mag sample (never from a
held sample); ``q`` is normalised after both.  Noise defaults follow the MPU-9150 datasheet
(rev. 4.3): gyro 0.005 °/s/√Hz, accelerometer 400 µg/√Hz (per-sample σ = density·√(f_acc/2)),
magnetometer 0.3 µT resolution taken over a 50 µT field.  The paper took the bias stability from
Vernacchia's report [13], which we could not consult; ``bias_rw`` is our choice, documented.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numba import njit

from handbench.filters._common import FilterResult, Prepared, check_gain, prepare_inputs
from handbench.filters._lanes import BLOCK, CAP, lane_sources, lay_out, runs
from handbench.filters._linalg import d_rot_t, rot
from handbench.filters.registry import check_gains, gain

__all__ = ["EKFParams", "ekf", "Gains", "gains", "initial_state", "advance"]

_G = 9.80665


@dataclass(frozen=True)
class EKFParams:
    """Noise settings of the 7-state EKF.

    Attributes
    ----------
    gyr_noise:
        Gyroscope white-noise density in rad/s/√Hz.  MPU-9150: 0.005 °/s/√Hz = 8.73e-5.
    acc_noise:
        Accelerometer white-noise density in m/s²/√Hz.  MPU-9150: 400 µg/√Hz = 3.92e-3.
    mag_noise:
        Magnetometer noise relative to the field magnitude (dimensionless, per sample).
        MPU-9150: 0.3 µT / 50 µT = 0.006.
    bias_rw:
        Gyroscope-bias random-walk density in rad/s/√s.  1e-4 (our choice, see module docstring).
    init_quat_std:
        Initial standard deviation of each quaternion component.  0.1.
    init_bias_std:
        Initial standard deviation of the gyroscope bias in rad/s.  0.01 (0.57 °/s).
    """

    gyr_noise: float = gain(math.radians(0.005), label="gyro noise density", unit="rad/s/√Hz", lo=1e-6, hi=1e-2,
                            scale="log", grid=(1e-5, 3e-5, 8.7266e-5, 3e-4, 1e-3), accepts=(0.0, 10.0), open_low=True)
    acc_noise: float = gain(400e-6 * _G, label="accelerometer noise density", unit="m/s²/√Hz", lo=1e-4, hi=1.0,
                            scale="log", grid=(1e-3, 3.9227e-3, 1e-2, 3e-2, 1e-1), accepts=(0.0, 100.0), open_low=True)
    mag_noise: float = gain(0.3 / 50.0, label="magnetometer noise (relative)", unit="", lo=1e-4, hi=1.0, scale="log",
                            accepts=(0.0, 100.0), open_low=True)
    bias_rw: float = gain(1e-4, label="gyro-bias random walk", unit="rad/s/√s", lo=1e-7, hi=1e-2, scale="log",
                          accepts=(0.0, 10.0))
    init_quat_std: float = 0.1
    init_bias_std: float = 0.01

    def __post_init__(self) -> None:
        check_gains(self)
        check_gain("init_quat_std", self.init_quat_std, low=0.0, low_open=True, high=10.0)
        check_gain("init_bias_std", self.init_bias_std, high=10.0)


def ekf(gyr: np.ndarray, acc: np.ndarray, mag: np.ndarray | None = None, *, rate_hz: float,
        acc_rate_hz: float | None = None, params: EKFParams = EKFParams(),
        q0: np.ndarray | None = None) -> FilterResult:
    """Run the 7-state EKF over whole recordings.

    Inputs as :func:`handbench.filters.madgwick.madgwick`.  Returns NWU sensor→earth quaternions,
    the bias state ``b`` (rad/s) and the innovation norm at each update.
    """
    if not isinstance(params, EKFParams):
        raise ValueError(f"params must be EKFParams, got {type(params).__name__}")
    p = prepare_inputs(gyr, acc, mag, rate_hz=rate_hz, acc_rate_hz=acc_rate_hz, q0=q0)
    s, n, _ = p.gyr.shape
    out_q = np.empty((s, 4, n))  # component-major, as Madgwick's: the joint-angle kernels read it so
    out_b = np.empty((s, n, 3))
    out_r = np.empty((s, n))
    c = gains(params, p)
    for sel in runs(s):
        part = p.sensors(sel)
        src, pos, n_mag = lane_sources(part)
        _kernel(part.gyr, part.acc, part.mag, np.ascontiguousarray(part.q0[src].T), src, pos, n_mag, c,
                out_q[sel], out_b[sel], out_r[sel])
    q, b, r = p.finish(out_q.transpose(0, 2, 1), out_b, out_r)
    return FilterResult(quat_wxyz=q, gyr_bias_rad_s=b, residual=r, algorithm="ekf",
                        params=params, estimates_bias=True)


# The kernel runs every sensor at once, one SIMD lane per sensor (:mod:`handbench.filters._lanes`:
# the layout, and why).  A lane's state is q, b and the upper triangle of P (28 of its 49
# entries); the prediction and the update are written out on that triangle, using F's and H's
# structure — F's bias rows are [0 | I], so F P Fᵀ changes only the quaternion block (M Fᵀ with
# M = F P) and the cross block (M's), and the bias block gains σ_b²Δt I; H has no bias columns.
# Each lane's arithmetic is the scalar step's, operation for operation, so the results are the
# same bits as one sensor at a time (tests/test_fast_kernels.py checks this against a
# plain-Python step).  Where the scalar step branches on one sensor's data the lanes compute both
# sides and select: no accelerometer sample (no update), no magnetometer sample (three rows), an
# innovation covariance that is not positive definite (no update).

#: rows of a lane's state (:func:`initial_state`): quaternion, gyro bias, then P's upper triangle
#: row by row (offsets into the flat state: row r of lane l is ``st[r·CAP + l]``,
#: :data:`handbench.filters._lanes.CAP`)
QW, QX, QY, QZ, BX, BY, BZ = (r * CAP for r in range(7))
(P00, P01, P02, P03, P04, P05, P06, P11, P12, P13, P14, P15, P16, P22, P23, P24, P25, P26, P33, P34, P35, P36,
 P44, P45, P46, P55, P56, P66) = (r * CAP for r in range(7, 35))


class Gains(NamedTuple):
    """The kernel's constants (numba passes a named tuple as one argument)."""
    k: int  # gyro samples per acc/mag sample
    dt: float  # gyro period, s
    var_g: float  # σ_g², (rad/s)²/Hz
    var_b: float  # σ_b², (rad/s)²/s
    var_a: float  # per-sample variance of the normalised accelerometer
    var_m: float  # per-sample variance of the normalised magnetometer
    p0q: float  # initial variance of each quaternion component
    p0b: float  # initial variance of each bias component, (rad/s)²


def gains(params: EKFParams, p: Prepared) -> Gains:
    """The kernel's constants for ``params`` on inputs ``p``."""
    acc_rate = 1.0 / (p.dt * p.k)
    sig_a = params.acc_noise * math.sqrt(acc_rate / 2.0) / _G  # per sample, normalised
    return Gains(p.k, p.dt, float(params.gyr_noise) ** 2, float(params.bias_rw) ** 2, sig_a ** 2,
                 float(params.mag_noise) ** 2, float(params.init_quat_std) ** 2, float(params.init_bias_std) ** 2)


@njit(cache=True, nogil=True, error_model="numpy")
def _kernel(gyr, acc, mag, q0, src, pos, n_mag, c, out_q, out_b, out_r):  # pragma: no cover - compiled
    """One call's run: each block's inputs laid out lane-major in small buffers, filtered, and its
    results written sensor-major (as :func:`handbench.filters.madgwick._kernel`)."""
    n = gyr.shape[1]
    m = acc.shape[1]
    k = c.k
    n_lanes = src.shape[0]
    st = initial_state(q0, c)
    gb = np.empty((BLOCK, 3, n_lanes))
    ab = np.empty((BLOCK // k + 1, 3, n_lanes))
    mb = np.empty((BLOCK // k + 1, 3, n_lanes))
    qb = np.empty((BLOCK, 4, n_lanes))
    bb = np.empty((BLOCK, 3, n_lanes))
    rb = np.empty((BLOCK, n_lanes))
    for i0 in range(0, n, BLOCK):
        i1 = min(i0 + BLOCK, n)
        j0, j1 = -(-i0 // k), min(-(-i1 // k), m)  # the acc/mag samples that arrive in the block
        lay_out(gyr, src, i0, i1, False, gb)
        lay_out(acc, src, j0, j1, True, ab)
        lay_out(mag, src, j0, j1, True, mb)
        advance(gb, ab, mb, m, n_mag, c, st, i0, i1, i0, j0, qb, bb, rb, True)
        for s in range(out_q.shape[0]):
            lane = pos[s]
            for i in range(i1 - i0):
                for j in range(4):
                    out_q[s, j, i0 + i] = qb[i, j, lane]
                for j in range(3):
                    out_b[s, i0 + i, j] = bb[i, j, lane]
                out_r[s, i0 + i] = rb[i, lane]


@njit(cache=True, nogil=True)
def initial_state(q0, c):  # pragma: no cover - compiled
    """The lanes' state before the first sample (rows :data:`QW` … :data:`P66`), one column per
    lane: ``q0``, zero bias, ``P = blkdiag(p0q I₄, p0b I₃)``."""
    st = np.zeros(35 * CAP)
    for lane in range(q0.shape[1]):
        st[QW + lane], st[QX + lane], st[QY + lane], st[QZ + lane] = q0[0, lane], q0[1, lane], q0[2, lane], q0[3, lane]
        st[P00 + lane] = st[P11 + lane] = st[P22 + lane] = st[P33 + lane] = c.p0q
        st[P44 + lane] = st[P55 + lane] = st[P66 + lane] = c.p0b
    return st


@njit(cache=True, nogil=True, error_model="numpy")
def advance(gyr, acc, mag, m_acc, n_mag, c, st, i0, i1, g0, a0, qb, out_b, out_r, extra):  # pragma: no cover - compiled
    """Gyro steps ``i0 … i1-1`` of every lane (of ``m_acc`` acc/mag samples in all; lanes
    ``[0, n_mag)`` are the sensors with a magnetometer): the state ``st`` moves on, step ``i``'s
    quaternions go to ``qb[i - i0]`` (4, L) and, when ``extra``, its bias to ``out_b[i - i0]``
    (3, L) and the innovation norm (NaN without an update) to ``out_r[i - i0]`` (L; given, of
    ``i1 - i0`` rows, even when not ``extra``).  The lane-major inputs hold gyro samples from ``g0``
    and acc/mag samples from ``a0``."""
    k, dt = c.k, c.dt
    n_lanes = gyr.shape[2]
    h = 0.5 * dt
    qg = 0.25 * c.var_g * dt
    vb = c.var_b * dt
    var_a, var_m = c.var_a, c.var_m
    for i in range(i0, i1):
        ig = i - g0
        for s in range(n_lanes):
            _lane_predict(st, s, gyr[ig, 0, s], gyr[ig, 1, s], gyr[ig, 2, s], h, qg, vb)
        j = i // k
        if i - j * k == 0 and j < m_acc:
            ja = j - a0
            for s in range(n_mag):
                r = _lane_update_gm(st, s, acc[ja, 0, s], acc[ja, 1, s], acc[ja, 2, s],
                                    mag[ja, 0, s], mag[ja, 1, s], mag[ja, 2, s], var_a, var_m)
                if extra:
                    out_r[i - i0, s] = r
            # the second group through views that start at its first lane: a loop from n_mag would
            # not vectorise (measured), one from 0 over views does
            stg, ag0, ag1, ag2, rg = st[n_mag:], acc[ja, 0, n_mag:], acc[ja, 1, n_mag:], acc[ja, 2, n_mag:], out_r[i - i0, n_mag:]
            for s in range(n_lanes - n_mag):
                r = _lane_update_g(stg, s, ag0[s], ag1[s], ag2[s], var_a)
                if extra:
                    rg[s] = r
        elif extra:
            for s in range(n_lanes):
                out_r[i - i0, s] = np.nan
        for s in range(n_lanes):
            qb[i - i0, 0, s] = st[QW + s]
            qb[i - i0, 1, s] = st[QX + s]
            qb[i - i0, 2, s] = st[QY + s]
            qb[i - i0, 3, s] = st[QZ + s]
        if extra:
            for s in range(n_lanes):
                out_b[i - i0, 0, s] = st[BX + s]
                out_b[i - i0, 1, s] = st[BY + s]
                out_b[i - i0, 2, s] = st[BZ + s]


# The lane steps below are written out term by term (made by a short script from the matrix
# expressions; the tests' plain-Python step is the same arithmetic as loops).

@njit(cache=True, inline="always", error_model="numpy")
def _lane_predict(st, s, gx, gy, gz, h, qg, vb):  # pragma: no cover - compiled
    """The prediction of lane ``s`` (eqs. 2-3): ``q⁻ = normalise(q + ½Δt q ⊗ [0, ω − b])`` and
    ``P ← F P Fᵀ + Q`` on the upper triangle, with ``h = ½Δt``, ``qg = ¼σ_g²Δt``, ``vb = σ_b²Δt``."""
    w, x, y, z = st[QW + s], st[QX + s], st[QY + s], st[QZ + s]
    ox = gx - st[BX + s]
    oy = gy - st[BY + s]
    oz = gz - st[BZ + s]
    p00 = st[P00 + s]
    p01 = st[P01 + s]
    p02 = st[P02 + s]
    p03 = st[P03 + s]
    p04 = st[P04 + s]
    p05 = st[P05 + s]
    p06 = st[P06 + s]
    p11 = st[P11 + s]
    p12 = st[P12 + s]
    p13 = st[P13 + s]
    p14 = st[P14 + s]
    p15 = st[P15 + s]
    p16 = st[P16 + s]
    p22 = st[P22 + s]
    p23 = st[P23 + s]
    p24 = st[P24 + s]
    p25 = st[P25 + s]
    p26 = st[P26 + s]
    p33 = st[P33 + s]
    p34 = st[P34 + s]
    p35 = st[P35 + s]
    p36 = st[P36 + s]
    p44 = st[P44 + s]
    p45 = st[P45 + s]
    p46 = st[P46 + s]
    p55 = st[P55 + s]
    p56 = st[P56 + s]
    p66 = st[P66 + s]
    # F's rows 0-3: [I + ½Δt Ω(ω − b) | −½Δt Ξ(q)], Ξ(q) = [[−x, −y, −z], [w, −z, y], [z, w, −x], [−y, x, w]];
    # its rows 4-6 are [0 | I]
    f01, f02, f03, f04, f05, f06 = -h * ox, -h * oy, -h * oz, -h * (-x), -h * (-y), -h * (-z)
    f10, f12, f13, f14, f15, f16 = h * ox, h * oz, -h * oy, -h * w, -h * (-z), -h * y
    f20, f21, f23, f24, f25, f26 = h * oy, -h * oz, h * ox, -h * z, -h * w, -h * (-x)
    f30, f31, f32, f34, f35, f36 = h * oz, h * oy, -h * ox, -h * (-y), -h * x, -h * w
    # M = F P, rows 0-3 (its rows 4-6 are P's)
    m00 = p00 + f01 * p01 + f02 * p02 + f03 * p03 + f04 * p04 + f05 * p05 + f06 * p06
    m01 = p01 + f01 * p11 + f02 * p12 + f03 * p13 + f04 * p14 + f05 * p15 + f06 * p16
    m02 = p02 + f01 * p12 + f02 * p22 + f03 * p23 + f04 * p24 + f05 * p25 + f06 * p26
    m03 = p03 + f01 * p13 + f02 * p23 + f03 * p33 + f04 * p34 + f05 * p35 + f06 * p36
    m04 = p04 + f01 * p14 + f02 * p24 + f03 * p34 + f04 * p44 + f05 * p45 + f06 * p46
    m05 = p05 + f01 * p15 + f02 * p25 + f03 * p35 + f04 * p45 + f05 * p55 + f06 * p56
    m06 = p06 + f01 * p16 + f02 * p26 + f03 * p36 + f04 * p46 + f05 * p56 + f06 * p66
    m10 = f10 * p00 + p01 + f12 * p02 + f13 * p03 + f14 * p04 + f15 * p05 + f16 * p06
    m11 = f10 * p01 + p11 + f12 * p12 + f13 * p13 + f14 * p14 + f15 * p15 + f16 * p16
    m12 = f10 * p02 + p12 + f12 * p22 + f13 * p23 + f14 * p24 + f15 * p25 + f16 * p26
    m13 = f10 * p03 + p13 + f12 * p23 + f13 * p33 + f14 * p34 + f15 * p35 + f16 * p36
    m14 = f10 * p04 + p14 + f12 * p24 + f13 * p34 + f14 * p44 + f15 * p45 + f16 * p46
    m15 = f10 * p05 + p15 + f12 * p25 + f13 * p35 + f14 * p45 + f15 * p55 + f16 * p56
    m16 = f10 * p06 + p16 + f12 * p26 + f13 * p36 + f14 * p46 + f15 * p56 + f16 * p66
    m20 = f20 * p00 + f21 * p01 + p02 + f23 * p03 + f24 * p04 + f25 * p05 + f26 * p06
    m21 = f20 * p01 + f21 * p11 + p12 + f23 * p13 + f24 * p14 + f25 * p15 + f26 * p16
    m22 = f20 * p02 + f21 * p12 + p22 + f23 * p23 + f24 * p24 + f25 * p25 + f26 * p26
    m23 = f20 * p03 + f21 * p13 + p23 + f23 * p33 + f24 * p34 + f25 * p35 + f26 * p36
    m24 = f20 * p04 + f21 * p14 + p24 + f23 * p34 + f24 * p44 + f25 * p45 + f26 * p46
    m25 = f20 * p05 + f21 * p15 + p25 + f23 * p35 + f24 * p45 + f25 * p55 + f26 * p56
    m26 = f20 * p06 + f21 * p16 + p26 + f23 * p36 + f24 * p46 + f25 * p56 + f26 * p66
    m30 = f30 * p00 + f31 * p01 + f32 * p02 + p03 + f34 * p04 + f35 * p05 + f36 * p06
    m31 = f30 * p01 + f31 * p11 + f32 * p12 + p13 + f34 * p14 + f35 * p15 + f36 * p16
    m32 = f30 * p02 + f31 * p12 + f32 * p22 + p23 + f34 * p24 + f35 * p25 + f36 * p26
    m33 = f30 * p03 + f31 * p13 + f32 * p23 + p33 + f34 * p34 + f35 * p35 + f36 * p36
    m34 = f30 * p04 + f31 * p14 + f32 * p24 + p34 + f34 * p44 + f35 * p45 + f36 * p46
    m35 = f30 * p05 + f31 * p15 + f32 * p25 + p35 + f34 * p45 + f35 * p55 + f36 * p56
    m36 = f30 * p06 + f31 * p16 + f32 * p26 + p36 + f34 * p46 + f35 * p56 + f36 * p66
    # F P Fᵀ + Q: its quaternion block M Fᵀ + ¼σ_g²Δt Ξ Ξᵀ, its cross block M's, its bias block P's + σ_b²Δt I
    st[P00 + s] = m00 + m01 * f01 + m02 * f02 + m03 * f03 + m04 * f04 + m05 * f05 + m06 * f06 + qg * ((-x) * (-x) + (-y) * (-y) + (-z) * (-z))
    st[P01 + s] = m00 * f10 + m01 + m02 * f12 + m03 * f13 + m04 * f14 + m05 * f15 + m06 * f16 + qg * ((-x) * w + (-y) * (-z) + (-z) * y)
    st[P02 + s] = m00 * f20 + m01 * f21 + m02 + m03 * f23 + m04 * f24 + m05 * f25 + m06 * f26 + qg * ((-x) * z + (-y) * w + (-z) * (-x))
    st[P03 + s] = m00 * f30 + m01 * f31 + m02 * f32 + m03 + m04 * f34 + m05 * f35 + m06 * f36 + qg * ((-x) * (-y) + (-y) * x + (-z) * w)
    st[P11 + s] = m10 * f10 + m11 + m12 * f12 + m13 * f13 + m14 * f14 + m15 * f15 + m16 * f16 + qg * (w * w + (-z) * (-z) + y * y)
    st[P12 + s] = m10 * f20 + m11 * f21 + m12 + m13 * f23 + m14 * f24 + m15 * f25 + m16 * f26 + qg * (w * z + (-z) * w + y * (-x))
    st[P13 + s] = m10 * f30 + m11 * f31 + m12 * f32 + m13 + m14 * f34 + m15 * f35 + m16 * f36 + qg * (w * (-y) + (-z) * x + y * w)
    st[P22 + s] = m20 * f20 + m21 * f21 + m22 + m23 * f23 + m24 * f24 + m25 * f25 + m26 * f26 + qg * (z * z + w * w + (-x) * (-x))
    st[P23 + s] = m20 * f30 + m21 * f31 + m22 * f32 + m23 + m24 * f34 + m25 * f35 + m26 * f36 + qg * (z * (-y) + w * x + (-x) * w)
    st[P33 + s] = m30 * f30 + m31 * f31 + m32 * f32 + m33 + m34 * f34 + m35 * f35 + m36 * f36 + qg * ((-y) * (-y) + x * x + w * w)
    st[P04 + s] = m04
    st[P05 + s] = m05
    st[P06 + s] = m06
    st[P14 + s] = m14
    st[P15 + s] = m15
    st[P16 + s] = m16
    st[P24 + s] = m24
    st[P25 + s] = m25
    st[P26 + s] = m26
    st[P34 + s] = m34
    st[P35 + s] = m35
    st[P36 + s] = m36
    st[P44 + s] = p44 + vb
    st[P55 + s] = p55 + vb
    st[P66 + s] = p66 + vb
    nw = w + h * (-x * ox - y * oy - z * oz)
    nx = x + h * (w * ox + y * oz - z * oy)
    ny = y + h * (w * oy - x * oz + z * ox)
    nz = z + h * (w * oz + x * oy - y * ox)
    nq = math.sqrt(nw * nw + nx * nx + ny * ny + nz * nz)
    st[QW + s] = nw / nq
    st[QX + s] = nx / nq
    st[QY + s] = ny / nq
    st[QZ + s] = nz / nq


@njit(cache=True, inline="always", error_model="numpy")
def _lane_update_g(st, s, ax, ay, az, var_a):  # pragma: no cover - compiled
    """The update of lane ``s`` from unit ``â`` (NaN: no update), gravity rows only.  Returns the
    innovation norm, NaN without an update."""
    w, x, y, z = st[QW + s], st[QX + s], st[QY + s], st[QZ + s]
    p00 = st[P00 + s]
    p01 = st[P01 + s]
    p02 = st[P02 + s]
    p03 = st[P03 + s]
    p04 = st[P04 + s]
    p05 = st[P05 + s]
    p06 = st[P06 + s]
    p11 = st[P11 + s]
    p12 = st[P12 + s]
    p13 = st[P13 + s]
    p14 = st[P14 + s]
    p15 = st[P15 + s]
    p16 = st[P16 + s]
    p22 = st[P22 + s]
    p23 = st[P23 + s]
    p24 = st[P24 + s]
    p25 = st[P25 + s]
    p26 = st[P26 + s]
    p33 = st[P33 + s]
    p34 = st[P34 + s]
    p35 = st[P35 + s]
    p36 = st[P36 + s]
    p44 = st[P44 + s]
    p45 = st[P45 + s]
    p46 = st[P46 + s]
    p55 = st[P55 + s]
    p56 = st[P56 + s]
    p66 = st[P66 + s]
    # predicted gravity R(q)ᵀ [0, 0, 1] and its Jacobian d(R(q*) v)/dq: d_rot at q*, columns x, y, z negated
    h00, h01, h02, h03, h10, h11, h12, h13, h20, h21, h22, h23 = d_rot_t(w, -x, -y, -z, 0.0, 0.0, 1.0)
    n0 = ax - 2.0 * (x * z - w * y)
    n1 = ay - 2.0 * (w * x + y * z)
    n2 = az - (1.0 - 2.0 * (x * x + y * y))
    # T = P Hᵀ (7 × rows: H has no bias columns) and S = H P Hᵀ + R, upper triangle
    t00 = p00 * h00 + p01 * (-h01) + p02 * (-h02) + p03 * (-h03)
    t01 = p00 * h10 + p01 * (-h11) + p02 * (-h12) + p03 * (-h13)
    t02 = p00 * h20 + p01 * (-h21) + p02 * (-h22) + p03 * (-h23)
    t10 = p01 * h00 + p11 * (-h01) + p12 * (-h02) + p13 * (-h03)
    t11 = p01 * h10 + p11 * (-h11) + p12 * (-h12) + p13 * (-h13)
    t12 = p01 * h20 + p11 * (-h21) + p12 * (-h22) + p13 * (-h23)
    t20 = p02 * h00 + p12 * (-h01) + p22 * (-h02) + p23 * (-h03)
    t21 = p02 * h10 + p12 * (-h11) + p22 * (-h12) + p23 * (-h13)
    t22 = p02 * h20 + p12 * (-h21) + p22 * (-h22) + p23 * (-h23)
    t30 = p03 * h00 + p13 * (-h01) + p23 * (-h02) + p33 * (-h03)
    t31 = p03 * h10 + p13 * (-h11) + p23 * (-h12) + p33 * (-h13)
    t32 = p03 * h20 + p13 * (-h21) + p23 * (-h22) + p33 * (-h23)
    t40 = p04 * h00 + p14 * (-h01) + p24 * (-h02) + p34 * (-h03)
    t41 = p04 * h10 + p14 * (-h11) + p24 * (-h12) + p34 * (-h13)
    t42 = p04 * h20 + p14 * (-h21) + p24 * (-h22) + p34 * (-h23)
    t50 = p05 * h00 + p15 * (-h01) + p25 * (-h02) + p35 * (-h03)
    t51 = p05 * h10 + p15 * (-h11) + p25 * (-h12) + p35 * (-h13)
    t52 = p05 * h20 + p15 * (-h21) + p25 * (-h22) + p35 * (-h23)
    t60 = p06 * h00 + p16 * (-h01) + p26 * (-h02) + p36 * (-h03)
    t61 = p06 * h10 + p16 * (-h11) + p26 * (-h12) + p36 * (-h13)
    t62 = p06 * h20 + p16 * (-h21) + p26 * (-h22) + p36 * (-h23)
    s00 = h00 * t00 + (-h01) * t10 + (-h02) * t20 + (-h03) * t30 + var_a
    s01 = h00 * t01 + (-h01) * t11 + (-h02) * t21 + (-h03) * t31
    s02 = h00 * t02 + (-h01) * t12 + (-h02) * t22 + (-h03) * t32
    s11 = h10 * t01 + (-h11) * t11 + (-h12) * t21 + (-h13) * t31 + var_a
    s12 = h10 * t02 + (-h11) * t12 + (-h12) * t22 + (-h13) * t32
    s22 = h20 * t02 + (-h21) * t12 + (-h22) * t22 + (-h23) * t32 + var_a
    # S = L Lᵀ (Cholesky, column by column); positive definite while every pivot is > 0
    d = s00
    ok = d > 0.0
    l00 = math.sqrt(d)
    l10 = (s01) / l00
    l20 = (s02) / l00
    d = s11 - l10 * l10
    ok &= d > 0.0
    l11 = math.sqrt(d)
    l21 = (s12 - l20 * l10) / l11
    d = s22 - l20 * l20 - l21 * l21
    ok &= d > 0.0
    l22 = math.sqrt(d)
    # U = L⁻¹ Tᵀ and v = L⁻¹ innovation: K·innovation = Uᵀ v and K T ᵀ = Uᵀ U (no back substitution)
    u00 = (t00) / l00
    u01 = (t10) / l00
    u02 = (t20) / l00
    u03 = (t30) / l00
    u04 = (t40) / l00
    u05 = (t50) / l00
    u06 = (t60) / l00
    v0 = (n0) / l00
    u10 = (t01 - l10 * u00) / l11
    u11 = (t11 - l10 * u01) / l11
    u12 = (t21 - l10 * u02) / l11
    u13 = (t31 - l10 * u03) / l11
    u14 = (t41 - l10 * u04) / l11
    u15 = (t51 - l10 * u05) / l11
    u16 = (t61 - l10 * u06) / l11
    v1 = (n1 - l10 * v0) / l11
    u20 = (t02 - l20 * u00 - l21 * u10) / l22
    u21 = (t12 - l20 * u01 - l21 * u11) / l22
    u22 = (t22 - l20 * u02 - l21 * u12) / l22
    u23 = (t32 - l20 * u03 - l21 * u13) / l22
    u24 = (t42 - l20 * u04 - l21 * u14) / l22
    u25 = (t52 - l20 * u05 - l21 * u15) / l22
    u26 = (t62 - l20 * u06 - l21 * u16) / l22
    v2 = (n2 - l20 * v0 - l21 * v1) / l22
    r2 = n0 * n0 + n1 * n1 + n2 * n2
    d0 = u00 * v0 + u10 * v1 + u20 * v2
    d1 = u01 * v0 + u11 * v1 + u21 * v2
    d2 = u02 * v0 + u12 * v1 + u22 * v2
    d3 = u03 * v0 + u13 * v1 + u23 * v2
    d4 = u04 * v0 + u14 * v1 + u24 * v2
    d5 = u05 * v0 + u15 * v1 + u25 * v2
    d6 = u06 * v0 + u16 * v1 + u26 * v2
    w00 = u00 * u00 + u10 * u10 + u20 * u20
    w01 = u00 * u01 + u10 * u11 + u20 * u21
    w02 = u00 * u02 + u10 * u12 + u20 * u22
    w03 = u00 * u03 + u10 * u13 + u20 * u23
    w04 = u00 * u04 + u10 * u14 + u20 * u24
    w05 = u00 * u05 + u10 * u15 + u20 * u25
    w06 = u00 * u06 + u10 * u16 + u20 * u26
    w11 = u01 * u01 + u11 * u11 + u21 * u21
    w12 = u01 * u02 + u11 * u12 + u21 * u22
    w13 = u01 * u03 + u11 * u13 + u21 * u23
    w14 = u01 * u04 + u11 * u14 + u21 * u24
    w15 = u01 * u05 + u11 * u15 + u21 * u25
    w16 = u01 * u06 + u11 * u16 + u21 * u26
    w22 = u02 * u02 + u12 * u12 + u22 * u22
    w23 = u02 * u03 + u12 * u13 + u22 * u23
    w24 = u02 * u04 + u12 * u14 + u22 * u24
    w25 = u02 * u05 + u12 * u15 + u22 * u25
    w26 = u02 * u06 + u12 * u16 + u22 * u26
    w33 = u03 * u03 + u13 * u13 + u23 * u23
    w34 = u03 * u04 + u13 * u14 + u23 * u24
    w35 = u03 * u05 + u13 * u15 + u23 * u25
    w36 = u03 * u06 + u13 * u16 + u23 * u26
    w44 = u04 * u04 + u14 * u14 + u24 * u24
    w45 = u04 * u05 + u14 * u15 + u24 * u25
    w46 = u04 * u06 + u14 * u16 + u24 * u26
    w55 = u05 * u05 + u15 * u15 + u25 * u25
    w56 = u05 * u06 + u15 * u16 + u25 * u26
    w66 = u06 * u06 + u16 * u16 + u26 * u26
    ok &= ax == ax  # no update without an accelerometer sample
    # x ← x + K·innovation, P ← P − Uᵀ U, q normalised
    nw = w + d0
    nx = x + d1
    ny = y + d2
    nz = z + d3
    nq = math.sqrt(nw * nw + nx * nx + ny * ny + nz * nz)
    st[QW + s] = nw / nq if ok else w
    st[QX + s] = nx / nq if ok else x
    st[QY + s] = ny / nq if ok else y
    st[QZ + s] = nz / nq if ok else z
    st[BX + s] = st[BX + s] + d4 if ok else st[BX + s]
    st[BY + s] = st[BY + s] + d5 if ok else st[BY + s]
    st[BZ + s] = st[BZ + s] + d6 if ok else st[BZ + s]
    st[P00 + s] = p00 - w00 if ok else p00
    st[P01 + s] = p01 - w01 if ok else p01
    st[P02 + s] = p02 - w02 if ok else p02
    st[P03 + s] = p03 - w03 if ok else p03
    st[P04 + s] = p04 - w04 if ok else p04
    st[P05 + s] = p05 - w05 if ok else p05
    st[P06 + s] = p06 - w06 if ok else p06
    st[P11 + s] = p11 - w11 if ok else p11
    st[P12 + s] = p12 - w12 if ok else p12
    st[P13 + s] = p13 - w13 if ok else p13
    st[P14 + s] = p14 - w14 if ok else p14
    st[P15 + s] = p15 - w15 if ok else p15
    st[P16 + s] = p16 - w16 if ok else p16
    st[P22 + s] = p22 - w22 if ok else p22
    st[P23 + s] = p23 - w23 if ok else p23
    st[P24 + s] = p24 - w24 if ok else p24
    st[P25 + s] = p25 - w25 if ok else p25
    st[P26 + s] = p26 - w26 if ok else p26
    st[P33 + s] = p33 - w33 if ok else p33
    st[P34 + s] = p34 - w34 if ok else p34
    st[P35 + s] = p35 - w35 if ok else p35
    st[P36 + s] = p36 - w36 if ok else p36
    st[P44 + s] = p44 - w44 if ok else p44
    st[P45 + s] = p45 - w45 if ok else p45
    st[P46 + s] = p46 - w46 if ok else p46
    st[P55 + s] = p55 - w55 if ok else p55
    st[P56 + s] = p56 - w56 if ok else p56
    st[P66 + s] = p66 - w66 if ok else p66
    return math.sqrt(r2) if ok else np.nan


@njit(cache=True, inline="always", error_model="numpy")
def _lane_update_gm(st, s, ax, ay, az, mx, my, mz, var_a, var_m):  # pragma: no cover - compiled
    """The update of lane ``s`` from unit ``â`` (NaN: no update) and ``m̂`` (NaN: none, the gravity
    rows alone).  The six-row update passes through the three-row one (a Cholesky factor's leading
    block is the leading block's factor, the forward solves' leading rows are the leading
    block's, the sums over rows run in row order), so both come from one pass, and one is kept."""
    w, x, y, z = st[QW + s], st[QX + s], st[QY + s], st[QZ + s]
    p00 = st[P00 + s]
    p01 = st[P01 + s]
    p02 = st[P02 + s]
    p03 = st[P03 + s]
    p04 = st[P04 + s]
    p05 = st[P05 + s]
    p06 = st[P06 + s]
    p11 = st[P11 + s]
    p12 = st[P12 + s]
    p13 = st[P13 + s]
    p14 = st[P14 + s]
    p15 = st[P15 + s]
    p16 = st[P16 + s]
    p22 = st[P22 + s]
    p23 = st[P23 + s]
    p24 = st[P24 + s]
    p25 = st[P25 + s]
    p26 = st[P26 + s]
    p33 = st[P33 + s]
    p34 = st[P34 + s]
    p35 = st[P35 + s]
    p36 = st[P36 + s]
    p44 = st[P44 + s]
    p45 = st[P45 + s]
    p46 = st[P46 + s]
    p55 = st[P55 + s]
    p56 = st[P56 + s]
    p66 = st[P66 + s]
    # predicted gravity R(q)ᵀ [0, 0, 1] and its Jacobian d(R(q*) v)/dq: d_rot at q*, columns x, y, z negated
    h00, h01, h02, h03, h10, h11, h12, h13, h20, h21, h22, h23 = d_rot_t(w, -x, -y, -z, 0.0, 0.0, 1.0)
    n0 = ax - 2.0 * (x * z - w * y)
    n1 = ay - 2.0 * (w * x + y * z)
    n2 = az - (1.0 - 2.0 * (x * x + y * y))
    # flux reference b = [‖h_xy‖, 0, h_z], h = R(q⁻) m̂, in the filter's own frame, and R(q)ᵀ b
    hx, hy, hz = rot(w, x, y, z, mx, my, mz)
    bx = math.sqrt(hx * hx + hy * hy)
    bz = hz
    h30, h31, h32, h33, h40, h41, h42, h43, h50, h51, h52, h53 = d_rot_t(w, -x, -y, -z, bx, 0.0, bz)
    n3 = mx - (bx * (1.0 - 2.0 * (y * y + z * z)) + bz * 2.0 * (x * z - w * y))
    n4 = my - (bx * 2.0 * (x * y - w * z) + bz * 2.0 * (w * x + y * z))
    n5 = mz - (bx * 2.0 * (x * z + w * y) + bz * (1.0 - 2.0 * (x * x + y * y)))
    # T = P Hᵀ (7 × rows: H has no bias columns) and S = H P Hᵀ + R, upper triangle
    t00 = p00 * h00 + p01 * (-h01) + p02 * (-h02) + p03 * (-h03)
    t01 = p00 * h10 + p01 * (-h11) + p02 * (-h12) + p03 * (-h13)
    t02 = p00 * h20 + p01 * (-h21) + p02 * (-h22) + p03 * (-h23)
    t03 = p00 * h30 + p01 * (-h31) + p02 * (-h32) + p03 * (-h33)
    t04 = p00 * h40 + p01 * (-h41) + p02 * (-h42) + p03 * (-h43)
    t05 = p00 * h50 + p01 * (-h51) + p02 * (-h52) + p03 * (-h53)
    t10 = p01 * h00 + p11 * (-h01) + p12 * (-h02) + p13 * (-h03)
    t11 = p01 * h10 + p11 * (-h11) + p12 * (-h12) + p13 * (-h13)
    t12 = p01 * h20 + p11 * (-h21) + p12 * (-h22) + p13 * (-h23)
    t13 = p01 * h30 + p11 * (-h31) + p12 * (-h32) + p13 * (-h33)
    t14 = p01 * h40 + p11 * (-h41) + p12 * (-h42) + p13 * (-h43)
    t15 = p01 * h50 + p11 * (-h51) + p12 * (-h52) + p13 * (-h53)
    t20 = p02 * h00 + p12 * (-h01) + p22 * (-h02) + p23 * (-h03)
    t21 = p02 * h10 + p12 * (-h11) + p22 * (-h12) + p23 * (-h13)
    t22 = p02 * h20 + p12 * (-h21) + p22 * (-h22) + p23 * (-h23)
    t23 = p02 * h30 + p12 * (-h31) + p22 * (-h32) + p23 * (-h33)
    t24 = p02 * h40 + p12 * (-h41) + p22 * (-h42) + p23 * (-h43)
    t25 = p02 * h50 + p12 * (-h51) + p22 * (-h52) + p23 * (-h53)
    t30 = p03 * h00 + p13 * (-h01) + p23 * (-h02) + p33 * (-h03)
    t31 = p03 * h10 + p13 * (-h11) + p23 * (-h12) + p33 * (-h13)
    t32 = p03 * h20 + p13 * (-h21) + p23 * (-h22) + p33 * (-h23)
    t33 = p03 * h30 + p13 * (-h31) + p23 * (-h32) + p33 * (-h33)
    t34 = p03 * h40 + p13 * (-h41) + p23 * (-h42) + p33 * (-h43)
    t35 = p03 * h50 + p13 * (-h51) + p23 * (-h52) + p33 * (-h53)
    t40 = p04 * h00 + p14 * (-h01) + p24 * (-h02) + p34 * (-h03)
    t41 = p04 * h10 + p14 * (-h11) + p24 * (-h12) + p34 * (-h13)
    t42 = p04 * h20 + p14 * (-h21) + p24 * (-h22) + p34 * (-h23)
    t43 = p04 * h30 + p14 * (-h31) + p24 * (-h32) + p34 * (-h33)
    t44 = p04 * h40 + p14 * (-h41) + p24 * (-h42) + p34 * (-h43)
    t45 = p04 * h50 + p14 * (-h51) + p24 * (-h52) + p34 * (-h53)
    t50 = p05 * h00 + p15 * (-h01) + p25 * (-h02) + p35 * (-h03)
    t51 = p05 * h10 + p15 * (-h11) + p25 * (-h12) + p35 * (-h13)
    t52 = p05 * h20 + p15 * (-h21) + p25 * (-h22) + p35 * (-h23)
    t53 = p05 * h30 + p15 * (-h31) + p25 * (-h32) + p35 * (-h33)
    t54 = p05 * h40 + p15 * (-h41) + p25 * (-h42) + p35 * (-h43)
    t55 = p05 * h50 + p15 * (-h51) + p25 * (-h52) + p35 * (-h53)
    t60 = p06 * h00 + p16 * (-h01) + p26 * (-h02) + p36 * (-h03)
    t61 = p06 * h10 + p16 * (-h11) + p26 * (-h12) + p36 * (-h13)
    t62 = p06 * h20 + p16 * (-h21) + p26 * (-h22) + p36 * (-h23)
    t63 = p06 * h30 + p16 * (-h31) + p26 * (-h32) + p36 * (-h33)
    t64 = p06 * h40 + p16 * (-h41) + p26 * (-h42) + p36 * (-h43)
    t65 = p06 * h50 + p16 * (-h51) + p26 * (-h52) + p36 * (-h53)
    s00 = h00 * t00 + (-h01) * t10 + (-h02) * t20 + (-h03) * t30 + var_a
    s01 = h00 * t01 + (-h01) * t11 + (-h02) * t21 + (-h03) * t31
    s02 = h00 * t02 + (-h01) * t12 + (-h02) * t22 + (-h03) * t32
    s03 = h00 * t03 + (-h01) * t13 + (-h02) * t23 + (-h03) * t33
    s04 = h00 * t04 + (-h01) * t14 + (-h02) * t24 + (-h03) * t34
    s05 = h00 * t05 + (-h01) * t15 + (-h02) * t25 + (-h03) * t35
    s11 = h10 * t01 + (-h11) * t11 + (-h12) * t21 + (-h13) * t31 + var_a
    s12 = h10 * t02 + (-h11) * t12 + (-h12) * t22 + (-h13) * t32
    s13 = h10 * t03 + (-h11) * t13 + (-h12) * t23 + (-h13) * t33
    s14 = h10 * t04 + (-h11) * t14 + (-h12) * t24 + (-h13) * t34
    s15 = h10 * t05 + (-h11) * t15 + (-h12) * t25 + (-h13) * t35
    s22 = h20 * t02 + (-h21) * t12 + (-h22) * t22 + (-h23) * t32 + var_a
    s23 = h20 * t03 + (-h21) * t13 + (-h22) * t23 + (-h23) * t33
    s24 = h20 * t04 + (-h21) * t14 + (-h22) * t24 + (-h23) * t34
    s25 = h20 * t05 + (-h21) * t15 + (-h22) * t25 + (-h23) * t35
    s33 = h30 * t03 + (-h31) * t13 + (-h32) * t23 + (-h33) * t33 + var_m
    s34 = h30 * t04 + (-h31) * t14 + (-h32) * t24 + (-h33) * t34
    s35 = h30 * t05 + (-h31) * t15 + (-h32) * t25 + (-h33) * t35
    s44 = h40 * t04 + (-h41) * t14 + (-h42) * t24 + (-h43) * t34 + var_m
    s45 = h40 * t05 + (-h41) * t15 + (-h42) * t25 + (-h43) * t35
    s55 = h50 * t05 + (-h51) * t15 + (-h52) * t25 + (-h53) * t35 + var_m
    # S = L Lᵀ (Cholesky, column by column); positive definite while every pivot is > 0
    d = s00
    ok = d > 0.0
    l00 = math.sqrt(d)
    l10 = (s01) / l00
    l20 = (s02) / l00
    l30 = (s03) / l00
    l40 = (s04) / l00
    l50 = (s05) / l00
    d = s11 - l10 * l10
    ok &= d > 0.0
    l11 = math.sqrt(d)
    l21 = (s12 - l20 * l10) / l11
    l31 = (s13 - l30 * l10) / l11
    l41 = (s14 - l40 * l10) / l11
    l51 = (s15 - l50 * l10) / l11
    d = s22 - l20 * l20 - l21 * l21
    ok &= d > 0.0
    l22 = math.sqrt(d)
    l32 = (s23 - l30 * l20 - l31 * l21) / l22
    l42 = (s24 - l40 * l20 - l41 * l21) / l22
    l52 = (s25 - l50 * l20 - l51 * l21) / l22
    d = s33 - l30 * l30 - l31 * l31 - l32 * l32
    ok_g = ok
    ok &= d > 0.0
    l33 = math.sqrt(d)
    l43 = (s34 - l40 * l30 - l41 * l31 - l42 * l32) / l33
    l53 = (s35 - l50 * l30 - l51 * l31 - l52 * l32) / l33
    d = s44 - l40 * l40 - l41 * l41 - l42 * l42 - l43 * l43
    ok &= d > 0.0
    l44 = math.sqrt(d)
    l54 = (s45 - l50 * l40 - l51 * l41 - l52 * l42 - l53 * l43) / l44
    d = s55 - l50 * l50 - l51 * l51 - l52 * l52 - l53 * l53 - l54 * l54
    ok &= d > 0.0
    l55 = math.sqrt(d)
    # U = L⁻¹ Tᵀ and v = L⁻¹ innovation: K·innovation = Uᵀ v and K T ᵀ = Uᵀ U (no back substitution)
    u00 = (t00) / l00
    u01 = (t10) / l00
    u02 = (t20) / l00
    u03 = (t30) / l00
    u04 = (t40) / l00
    u05 = (t50) / l00
    u06 = (t60) / l00
    v0 = (n0) / l00
    u10 = (t01 - l10 * u00) / l11
    u11 = (t11 - l10 * u01) / l11
    u12 = (t21 - l10 * u02) / l11
    u13 = (t31 - l10 * u03) / l11
    u14 = (t41 - l10 * u04) / l11
    u15 = (t51 - l10 * u05) / l11
    u16 = (t61 - l10 * u06) / l11
    v1 = (n1 - l10 * v0) / l11
    u20 = (t02 - l20 * u00 - l21 * u10) / l22
    u21 = (t12 - l20 * u01 - l21 * u11) / l22
    u22 = (t22 - l20 * u02 - l21 * u12) / l22
    u23 = (t32 - l20 * u03 - l21 * u13) / l22
    u24 = (t42 - l20 * u04 - l21 * u14) / l22
    u25 = (t52 - l20 * u05 - l21 * u15) / l22
    u26 = (t62 - l20 * u06 - l21 * u16) / l22
    v2 = (n2 - l20 * v0 - l21 * v1) / l22
    u30 = (t03 - l30 * u00 - l31 * u10 - l32 * u20) / l33
    u31 = (t13 - l30 * u01 - l31 * u11 - l32 * u21) / l33
    u32 = (t23 - l30 * u02 - l31 * u12 - l32 * u22) / l33
    u33 = (t33 - l30 * u03 - l31 * u13 - l32 * u23) / l33
    u34 = (t43 - l30 * u04 - l31 * u14 - l32 * u24) / l33
    u35 = (t53 - l30 * u05 - l31 * u15 - l32 * u25) / l33
    u36 = (t63 - l30 * u06 - l31 * u16 - l32 * u26) / l33
    v3 = (n3 - l30 * v0 - l31 * v1 - l32 * v2) / l33
    u40 = (t04 - l40 * u00 - l41 * u10 - l42 * u20 - l43 * u30) / l44
    u41 = (t14 - l40 * u01 - l41 * u11 - l42 * u21 - l43 * u31) / l44
    u42 = (t24 - l40 * u02 - l41 * u12 - l42 * u22 - l43 * u32) / l44
    u43 = (t34 - l40 * u03 - l41 * u13 - l42 * u23 - l43 * u33) / l44
    u44 = (t44 - l40 * u04 - l41 * u14 - l42 * u24 - l43 * u34) / l44
    u45 = (t54 - l40 * u05 - l41 * u15 - l42 * u25 - l43 * u35) / l44
    u46 = (t64 - l40 * u06 - l41 * u16 - l42 * u26 - l43 * u36) / l44
    v4 = (n4 - l40 * v0 - l41 * v1 - l42 * v2 - l43 * v3) / l44
    u50 = (t05 - l50 * u00 - l51 * u10 - l52 * u20 - l53 * u30 - l54 * u40) / l55
    u51 = (t15 - l50 * u01 - l51 * u11 - l52 * u21 - l53 * u31 - l54 * u41) / l55
    u52 = (t25 - l50 * u02 - l51 * u12 - l52 * u22 - l53 * u32 - l54 * u42) / l55
    u53 = (t35 - l50 * u03 - l51 * u13 - l52 * u23 - l53 * u33 - l54 * u43) / l55
    u54 = (t45 - l50 * u04 - l51 * u14 - l52 * u24 - l53 * u34 - l54 * u44) / l55
    u55 = (t55 - l50 * u05 - l51 * u15 - l52 * u25 - l53 * u35 - l54 * u45) / l55
    u56 = (t65 - l50 * u06 - l51 * u16 - l52 * u26 - l53 * u36 - l54 * u46) / l55
    v5 = (n5 - l50 * v0 - l51 * v1 - l52 * v2 - l53 * v3 - l54 * v4) / l55
    r2 = n0 * n0 + n1 * n1 + n2 * n2
    d0 = u00 * v0 + u10 * v1 + u20 * v2
    d1 = u01 * v0 + u11 * v1 + u21 * v2
    d2 = u02 * v0 + u12 * v1 + u22 * v2
    d3 = u03 * v0 + u13 * v1 + u23 * v2
    d4 = u04 * v0 + u14 * v1 + u24 * v2
    d5 = u05 * v0 + u15 * v1 + u25 * v2
    d6 = u06 * v0 + u16 * v1 + u26 * v2
    w00 = u00 * u00 + u10 * u10 + u20 * u20
    w01 = u00 * u01 + u10 * u11 + u20 * u21
    w02 = u00 * u02 + u10 * u12 + u20 * u22
    w03 = u00 * u03 + u10 * u13 + u20 * u23
    w04 = u00 * u04 + u10 * u14 + u20 * u24
    w05 = u00 * u05 + u10 * u15 + u20 * u25
    w06 = u00 * u06 + u10 * u16 + u20 * u26
    w11 = u01 * u01 + u11 * u11 + u21 * u21
    w12 = u01 * u02 + u11 * u12 + u21 * u22
    w13 = u01 * u03 + u11 * u13 + u21 * u23
    w14 = u01 * u04 + u11 * u14 + u21 * u24
    w15 = u01 * u05 + u11 * u15 + u21 * u25
    w16 = u01 * u06 + u11 * u16 + u21 * u26
    w22 = u02 * u02 + u12 * u12 + u22 * u22
    w23 = u02 * u03 + u12 * u13 + u22 * u23
    w24 = u02 * u04 + u12 * u14 + u22 * u24
    w25 = u02 * u05 + u12 * u15 + u22 * u25
    w26 = u02 * u06 + u12 * u16 + u22 * u26
    w33 = u03 * u03 + u13 * u13 + u23 * u23
    w34 = u03 * u04 + u13 * u14 + u23 * u24
    w35 = u03 * u05 + u13 * u15 + u23 * u25
    w36 = u03 * u06 + u13 * u16 + u23 * u26
    w44 = u04 * u04 + u14 * u14 + u24 * u24
    w45 = u04 * u05 + u14 * u15 + u24 * u25
    w46 = u04 * u06 + u14 * u16 + u24 * u26
    w55 = u05 * u05 + u15 * u15 + u25 * u25
    w56 = u05 * u06 + u15 * u16 + u25 * u26
    w66 = u06 * u06 + u16 * u16 + u26 * u26
    # the magnetometer rows, where there is a sample
    with_mag = mx == mx
    ok = ok if with_mag else ok_g
    r2 = r2 + n3 * n3 + n4 * n4 + n5 * n5 if with_mag else r2
    d0 = d0 + u30 * v3 + u40 * v4 + u50 * v5 if with_mag else d0
    d1 = d1 + u31 * v3 + u41 * v4 + u51 * v5 if with_mag else d1
    d2 = d2 + u32 * v3 + u42 * v4 + u52 * v5 if with_mag else d2
    d3 = d3 + u33 * v3 + u43 * v4 + u53 * v5 if with_mag else d3
    d4 = d4 + u34 * v3 + u44 * v4 + u54 * v5 if with_mag else d4
    d5 = d5 + u35 * v3 + u45 * v4 + u55 * v5 if with_mag else d5
    d6 = d6 + u36 * v3 + u46 * v4 + u56 * v5 if with_mag else d6
    w00 = w00 + u30 * u30 + u40 * u40 + u50 * u50 if with_mag else w00
    w01 = w01 + u30 * u31 + u40 * u41 + u50 * u51 if with_mag else w01
    w02 = w02 + u30 * u32 + u40 * u42 + u50 * u52 if with_mag else w02
    w03 = w03 + u30 * u33 + u40 * u43 + u50 * u53 if with_mag else w03
    w04 = w04 + u30 * u34 + u40 * u44 + u50 * u54 if with_mag else w04
    w05 = w05 + u30 * u35 + u40 * u45 + u50 * u55 if with_mag else w05
    w06 = w06 + u30 * u36 + u40 * u46 + u50 * u56 if with_mag else w06
    w11 = w11 + u31 * u31 + u41 * u41 + u51 * u51 if with_mag else w11
    w12 = w12 + u31 * u32 + u41 * u42 + u51 * u52 if with_mag else w12
    w13 = w13 + u31 * u33 + u41 * u43 + u51 * u53 if with_mag else w13
    w14 = w14 + u31 * u34 + u41 * u44 + u51 * u54 if with_mag else w14
    w15 = w15 + u31 * u35 + u41 * u45 + u51 * u55 if with_mag else w15
    w16 = w16 + u31 * u36 + u41 * u46 + u51 * u56 if with_mag else w16
    w22 = w22 + u32 * u32 + u42 * u42 + u52 * u52 if with_mag else w22
    w23 = w23 + u32 * u33 + u42 * u43 + u52 * u53 if with_mag else w23
    w24 = w24 + u32 * u34 + u42 * u44 + u52 * u54 if with_mag else w24
    w25 = w25 + u32 * u35 + u42 * u45 + u52 * u55 if with_mag else w25
    w26 = w26 + u32 * u36 + u42 * u46 + u52 * u56 if with_mag else w26
    w33 = w33 + u33 * u33 + u43 * u43 + u53 * u53 if with_mag else w33
    w34 = w34 + u33 * u34 + u43 * u44 + u53 * u54 if with_mag else w34
    w35 = w35 + u33 * u35 + u43 * u45 + u53 * u55 if with_mag else w35
    w36 = w36 + u33 * u36 + u43 * u46 + u53 * u56 if with_mag else w36
    w44 = w44 + u34 * u34 + u44 * u44 + u54 * u54 if with_mag else w44
    w45 = w45 + u34 * u35 + u44 * u45 + u54 * u55 if with_mag else w45
    w46 = w46 + u34 * u36 + u44 * u46 + u54 * u56 if with_mag else w46
    w55 = w55 + u35 * u35 + u45 * u45 + u55 * u55 if with_mag else w55
    w56 = w56 + u35 * u36 + u45 * u46 + u55 * u56 if with_mag else w56
    w66 = w66 + u36 * u36 + u46 * u46 + u56 * u56 if with_mag else w66
    ok &= ax == ax  # no update without an accelerometer sample
    # x ← x + K·innovation, P ← P − Uᵀ U, q normalised
    nw = w + d0
    nx = x + d1
    ny = y + d2
    nz = z + d3
    nq = math.sqrt(nw * nw + nx * nx + ny * ny + nz * nz)
    st[QW + s] = nw / nq if ok else w
    st[QX + s] = nx / nq if ok else x
    st[QY + s] = ny / nq if ok else y
    st[QZ + s] = nz / nq if ok else z
    st[BX + s] = st[BX + s] + d4 if ok else st[BX + s]
    st[BY + s] = st[BY + s] + d5 if ok else st[BY + s]
    st[BZ + s] = st[BZ + s] + d6 if ok else st[BZ + s]
    st[P00 + s] = p00 - w00 if ok else p00
    st[P01 + s] = p01 - w01 if ok else p01
    st[P02 + s] = p02 - w02 if ok else p02
    st[P03 + s] = p03 - w03 if ok else p03
    st[P04 + s] = p04 - w04 if ok else p04
    st[P05 + s] = p05 - w05 if ok else p05
    st[P06 + s] = p06 - w06 if ok else p06
    st[P11 + s] = p11 - w11 if ok else p11
    st[P12 + s] = p12 - w12 if ok else p12
    st[P13 + s] = p13 - w13 if ok else p13
    st[P14 + s] = p14 - w14 if ok else p14
    st[P15 + s] = p15 - w15 if ok else p15
    st[P16 + s] = p16 - w16 if ok else p16
    st[P22 + s] = p22 - w22 if ok else p22
    st[P23 + s] = p23 - w23 if ok else p23
    st[P24 + s] = p24 - w24 if ok else p24
    st[P25 + s] = p25 - w25 if ok else p25
    st[P26 + s] = p26 - w26 if ok else p26
    st[P33 + s] = p33 - w33 if ok else p33
    st[P34 + s] = p34 - w34 if ok else p34
    st[P35 + s] = p35 - w35 if ok else p35
    st[P36 + s] = p36 - w36 if ok else p36
    st[P44 + s] = p44 - w44 if ok else p44
    st[P45 + s] = p45 - w45 if ok else p45
    st[P46 + s] = p46 - w46 if ok else p46
    st[P55 + s] = p55 - w55 if ok else p55
    st[P56 + s] = p56 - w56 if ok else p56
    st[P66 + s] = p66 - w66 if ok else p66
    return math.sqrt(r2) if ok else np.nan

