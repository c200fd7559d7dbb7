"""Madgwick's gradient-descent MARG/IMU filter with gyroscope-bias drift compensation.

Madgwick, Harrison, Vaidyanathan, "Estimation of IMU and MARG orientation using a gradient
descent algorithm", ICORR 2011, doi:10.1109/ICORR.2011.5975346, and Madgwick's 2010 report
"An efficient orientation filter for inertial and inertial/magnetic sensor arrays" (§3.3–3.5,
appendix B), which adds the ζ term; equation numbers below are the report's.  Kieliba et al. run it with β = 0.041,
ζ = 0.02 and β = 2 during the first second of every trial (paper §II.C.3).

Per gyroscope step (NWU earth frame, ``q`` sensor→earth, previous estimate ``q``):

* gravity residual ``f_g = R(q)ᵀ[0,0,1] − â`` (eq. 25); flux ``h = q ⊗ m̂ ⊗ q*``,
  ``b = [‖h_xy‖, 0, h_z]`` (eqs. 45–46); flux residual ``f_b = R(q)ᵀ b − m̂`` (eq. 29);
  ``∇f = Jᵀ f`` (eq. 34), ``ŝ = ∇f / ‖∇f‖`` (eq. 44);
* bias: ``ω_ε = 2 q* ⊗ ŝ``, ``ω_b += ζ ω_ε Δt_acc``, ``ω_c = ω − ω_b`` (report eqs. 47–49);
* ``q ← normalise(q + ½ q ⊗ [0, ω_c] Δt − β ŝ Δt_acc)`` (eqs. 42–43).

Decisions the paper leaves open, taken here (each is tested):

* the flux reference ``b`` is computed from the previous estimate, inside the same step
  (as in the ICORR paper and the ``ahrs`` port);
* correction only when a new acc/mag sample arrives, weighted by its period ``Δt_acc``
  (``_common``), so β [rad/s] and ζ [rad/s²] keep their meaning at 200 Hz gyro / 100 Hz acc;
* ζ is inactive while the start-up gain acts: the normalised gradient then measures the
  initial orientation error, not gyro bias, and would drive ``ω_b`` to ~0.04 rad/s in one second;
* sensors without a magnetometer run the IMU form (gravity only) *with* ζ: the two bias
  components perpendicular to gravity are observable and estimated, the vertical one is not;
* the initial orientation comes from the first acc/mag sample unless ``q0`` is given.

The widely copied x-io ``MadgwickAHRS.c`` computes ``_2bx = sqrt(hx²+hy²)`` — which is ``bx``,
not ``2bx`` — and so predicts the earth field at half its size (dlaidig/broad issue #1,
arduino-libraries/MadgwickAHRS#50).  ``xio_compat=True`` reproduces that code (half-size flux
reference) so that figures made with it can be reproduced; do not use it otherwise.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numba import njit

from handbench.filters._common import FilterResult, Prepared, prepare_inputs
from handbench.filters._lanes import BLOCK, CAP, Lanes, W, lane_sources, lanes, lay_out, runs
from handbench.filters._linalg import integrate, rot
from handbench.filters.registry import check_gains, gain

__all__ = ["MadgwickParams", "madgwick", "Lanes", "lanes", "lane_sources", "Gains", "gains", "initial_state", "advance",
           "BLOCK", "W"]


@dataclass(frozen=True)
class MadgwickParams:
    """Gains of the Madgwick filter (defaults: Kieliba et al. §II.C.3).

    Attributes
    ----------
    beta:
        Gradient-descent gain β in rad/s: the largest rate at which the gradient step turns the
        estimate (2β when both directions disagree).  Madgwick: β = √(3/4)·ω̃_max gyro error.  0.041.
    zeta:
        Gyroscope-bias drift gain ζ in rad/s² per unit gradient; 0 disables bias estimation.  0.02.
    beta_startup:
        β in rad/s during the start-up phase, to converge from the initial orientation.  2.0.
    startup_s:
        Length of the start-up phase in s (0 for none).  1.0.
    xio_compat:
        Reproduce x-io's ``MadgwickAHRS.c`` half-size flux reference.  Only for reproducing
        figures made with that code.  False.
    """

    beta: float = gain(0.041, label="β (gradient-descent gain)", unit="rad/s", lo=0.0, hi=0.5, refine="log",
                       grid=(0.01, 0.02, 0.041, 0.08, 0.16, 0.32), accepts=(0.0, 100.0))
    zeta: float = gain(0.02, label="ζ (gyro-bias drift gain)", unit="rad/s²", lo=0.0, hi=0.2,
                       grid=(0.0, 0.005, 0.01, 0.02, 0.05, 0.1, 0.2), accepts=(0.0, 100.0))
    beta_startup: float = gain(2.0, label="β during start-up", unit="rad/s", lo=0.0, hi=5.0,
                               accepts=(0.0, 100.0))
    startup_s: float = gain(1.0, label="start-up phase", unit="s", lo=0.0, hi=5.0, accepts=(0.0, 1e6))
    xio_compat: bool = False

    def __post_init__(self) -> None:
        check_gains(self)
        if not isinstance(self.xio_compat, (bool, np.bool_)):
            raise ValueError(f"xio_compat must be true or false, got {self.xio_compat!r}")


def madgwick(gyr: np.ndarray, acc: np.ndarray, mag: np.ndarray | None = None, *, rate_hz: float,
             acc_rate_hz: float | None = None, params: MadgwickParams = MadgwickParams(),
             q0: np.ndarray | None = None) -> FilterResult:
    """Run the Madgwick filter over whole recordings.

    Parameters
    ----------
    gyr:
        Angular rate in rad/s, ``(N, 3)`` or ``(S, N, 3)`` at ``rate_hz`` — or inputs checked
        once by :func:`handbench.filters._common.prepare_inputs` (``acc``, ``mag``, ``q0`` None).
    acc:
        Specific force in m/s² (any scale works: it is normalised), ``(M, 3)`` or ``(S, M, 3)`` at
        ``acc_rate_hz`` (default ``rate_hz``); NaN rows skip a correction.
    mag:
        Magnetic field in any unit, shaped like ``acc``, or None; NaN marks absent samples/sensors.
    q0:
        Initial sensor→earth (NWU) orientation ``(4,)`` or ``(S, 4)``; default from the first
        acc/mag sample.

    Returns
    -------
    FilterResult with NWU quaternions (a strided view of a component-major buffer), the bias
    estimate ``ω_b`` and ``‖f‖`` per correction.
    """
    if not isinstance(params, MadgwickParams):
        raise ValueError(f"params must be MadgwickParams, got {type(params).__name__}")
    p = prepare_inputs(gyr, acc, mag, rate_hz=rate_hz, acc_rate_hz=acc_rate_hz, q0=q0)
    s, n, _ = p.gyr.shape
    out_q = np.empty((s, 4, n))  # component-major: the joint-angle kernels read it with unit stride
    out_b = np.empty((s, n, 3))
    out_r = np.empty((s, n))
    c = gains(params, p)
    for sel in runs(s):
        part = p.sensors(sel)
        src, pos, n_mag = lane_sources(part)
        _kernel(part.gyr, part.acc, part.mag, np.ascontiguousarray(part.q0[src].T), src, pos, n_mag, c,
                out_q[sel], out_b[sel], out_r[sel])
    q, b, r = p.finish(out_q.transpose(0, 2, 1), out_b, out_r)
    return FilterResult(quat_wxyz=q, gyr_bias_rad_s=b, residual=r, algorithm="madgwick",
                        params=params, estimates_bias=params.zeta > 0)


# The kernel runs every sensor of a recording at once, one SIMD lane per sensor
# (:mod:`handbench.filters._lanes`); each lane's arithmetic is the scalar step's, operation for
# operation, so the results are the same bits as one sensor at a time (the tests check this against
# a plain-Python step); where the scalar step branches on one sensor's data (no accelerometer or
# magnetometer sample, a zero gradient), the lanes compute both sides and select.


#: rows of a lane's state (:func:`initial_state`): quaternion, gyro bias, a step's normalised
#: gradient and whether it has one (scratch between the two halves of a correction); offsets into
#: the flat state, row r of lane l at ``st[r·CAP + l]`` (:data:`handbench.filters._lanes.CAP`)
QW, QX, QY, QZ, BX, BY, BZ, SW, SX, SY, SZ, HAS_S = (r * CAP for r in range(12))


class Gains(NamedTuple):
    """The kernel's constants (numba passes a named tuple as one argument)."""
    k: int  # gyro samples per acc/mag sample
    dt: float  # gyro period, s
    beta: float  # β, rad/s
    zeta: float  # ζ, rad/s²
    beta_startup: float  # β during the start-up phase, rad/s
    n_startup: int  # gyro steps in the start-up phase
    flux_scale: float  # 1, or x-io's 0.5


def gains(params: MadgwickParams, p: Prepared) -> Gains:
    """The kernel's constants for ``params`` on inputs ``p``."""
    n_startup = int(math.ceil(params.startup_s / p.dt - 1e-9))  # gyro steps in the start-up phase
    return Gains(p.k, p.dt, float(params.beta), float(params.zeta), float(params.beta_startup), n_startup,
                 0.5 if params.xio_compat else 1.0)


@njit(cache=True, nogil=True, error_model="numpy")
def _kernel(gyr, acc, mag, q0, src, pos, n_mag, c, out_q, out_b, out_r):  # pragma: no cover - compiled
    """One call's run: each block's inputs laid out lane-major in small buffers (they stay in the
    cache; a whole recording's would be written to memory and read back), filtered, and its
    results written sensor-major."""
    n = gyr.shape[1]
    m = acc.shape[1]
    k = c.k
    n_lanes = src.shape[0]
    st = initial_state(q0)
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
def initial_state(q0):  # pragma: no cover - compiled
    """The lanes' state before the first sample (rows :data:`QW` … :data:`QZ` the quaternion,
    :data:`BX` … :data:`BZ` the gyro bias, then a step's gradient :data:`SW` … :data:`SZ` and
    whether it has one, :data:`HAS_S`), one column per lane."""
    st = np.zeros(12 * CAP)
    for lane in range(q0.shape[1]):
        st[QW + lane], st[QX + lane], st[QY + lane], st[QZ + lane] = q0[0, lane], q0[1, lane], q0[2, lane], q0[3, lane]
    return st


@njit(cache=True, nogil=True, error_model="numpy")
def advance(gyr, acc, mag, m_acc, n_mag, c, st, i0, i1, g0, a0, qb, out_b, out_r, extra):  # pragma: no cover - compiled
    """Gyro steps ``i0 … i1-1`` of every lane (of ``m_acc`` acc/mag samples in all; lanes
    ``[0, n_mag)`` are the sensors with a magnetometer): the state ``st`` moves on, step ``i``'s
    quaternions go to ``qb[i - i0]`` (4, L) and, when ``extra``, its bias to ``out_b[i - i0]``
    (3, L) and ``‖f‖`` (NaN without a correction) to ``out_r[i - i0]`` (L).  The lane-major
    inputs hold gyro samples from ``g0`` and acc/mag samples from ``a0``."""
    k, dt, beta, zeta, beta_startup, n_startup, flux_scale = c
    n_lanes = gyr.shape[2]
    dta = k * dt
    for i in range(i0, i1):
        j = i // k
        if i - j * k == 0 and j < m_acc:
            startup = i < n_startup
            gain = beta_startup if startup else beta
            bias_on = zeta > 0.0 and not startup
            # in two passes over the lanes: each pass's chain is short enough for the core to
            # overlap several lanes' (one pass: ≈ 15 % slower)
            ja, ig = j - a0, i - g0
            for s in range(n_mag):
                r = _lane_gradient(st, s, acc[ja, 0, s], acc[ja, 1, s], acc[ja, 2, s], mag[ja, 0, s], mag[ja, 1, s],
                                   mag[ja, 2, s], flux_scale, True)
                if extra:
                    out_r[i - i0, s] = math.sqrt(r)  # only when asked: the streamed path has no use for it
            # the sensors without a magnetometer: the gravity half alone (for them the full
            # gradient's flux half is computed and dropped — the same bits, ≈ 2× the work), through
            # views that start at the group's first lane (as the EKF's advance: a loop from n_mag
            # would not vectorise)
            stg, ag0, ag1, ag2 = st[n_mag:], acc[ja, 0, n_mag:], acc[ja, 1, n_mag:], acc[ja, 2, n_mag:]
            for s in range(n_lanes - n_mag):
                r = _lane_gradient(stg, s, ag0[s], ag1[s], ag2[s], np.nan, np.nan, np.nan, flux_scale, False)
                if extra:
                    out_r[i - i0, n_mag + s] = math.sqrt(r)
            for s in range(n_lanes):
                _lane_correct(st, s, gyr[ig, 0, s], gyr[ig, 1, s], gyr[ig, 2, s], dta, dt, gain, bias_on, zeta)
        else:
            ig = i - g0
            for s in range(n_lanes):
                _lane_predict(st, s, gyr[ig, 0, s], gyr[ig, 1, s], gyr[ig, 2, s], dt)
            if extra:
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


@njit(cache=True, inline="always", error_model="numpy")
def _lane_predict(st, s, gx, gy, gz, dt):  # pragma: no cover - compiled
    """The step of lane ``s`` without an acc/mag sample: gyro integration only."""
    w, x, y, z = st[QW + s], st[QX + s], st[QY + s], st[QZ + s]
    gx -= st[BX + s]
    gy -= st[BY + s]
    gz -= st[BZ + s]
    st[QW + s], st[QX + s], st[QY + s], st[QZ + s] = integrate(w, x, y, z, gx, gy, gz, 0.5 * dt, 0.0, 0.0, 0.0, 0.0)


@njit(cache=True, inline="always", error_model="numpy")
def _lane_gradient(st, s, ax, ay, az, mx, my, mz, flux_scale, may_have_mag):  # pragma: no cover - compiled
    """The first half of lane ``s``'s step with an acc/mag sample (unit vectors ``â``, ``m̂``;
    ``may_have_mag`` a constant at each call — False: the gravity half only, as for a NaN ``m̂``):
    the normalised gradient ``ŝ`` into ``st[SW:SZ + 1, s]`` (zero for no correction) and whether there is
    one into ``st[HAS_S + s]``.  Returns ‖f‖² (NaN without an accelerometer sample).  No branches on the data: both sides are computed and one
    selected, so that the loop over lanes vectorises."""
    w, x, y, z = st[QW + s], st[QX + s], st[QY + s], st[QZ + s]
    ok_acc = ax == ax  # â and m̂ come normalised, NaN where there is none (Lanes)
    ok_mag = mx == mx
    # gravity residual and J_gᵀ f_g (eqs. 25-26)
    fg0 = 2.0 * (x * z - w * y) - ax
    fg1 = 2.0 * (w * x + y * z) - ay
    fg2 = 1.0 - 2.0 * (x * x + y * y) - az
    sw = -2.0 * y * fg0 + 2.0 * x * fg1
    sx = 2.0 * z * fg0 + 2.0 * w * fg1 - 4.0 * x * fg2
    sy = -2.0 * w * fg0 + 2.0 * z * fg1 - 4.0 * y * fg2
    sz = 2.0 * x * fg0 + 2.0 * y * fg1
    r2 = fg0 * fg0 + fg1 * fg1 + fg2 * fg2
    if may_have_mag:
        # flux reference, residual and J_bᵀ f_b (eqs. 45-46, 29-30)
        hx, hy, hz = rot(w, x, y, z, mx, my, mz)
        bx = math.sqrt(hx * hx + hy * hy) * flux_scale
        bz = hz * flux_scale
        fb0 = bx * (1.0 - 2.0 * (y * y + z * z)) + bz * 2.0 * (x * z - w * y) - mx
        fb1 = bx * 2.0 * (x * y - w * z) + bz * 2.0 * (w * x + y * z) - my
        fb2 = bx * 2.0 * (x * z + w * y) + bz * (1.0 - 2.0 * (x * x + y * y)) - mz
        tw = -2.0 * bz * y * fb0 + (-2.0 * bx * z + 2.0 * bz * x) * fb1 + 2.0 * bx * y * fb2
        tx = 2.0 * bz * z * fb0 + (2.0 * bx * y + 2.0 * bz * w) * fb1 + (2.0 * bx * z - 4.0 * bz * x) * fb2
        ty = (-4.0 * bx * y - 2.0 * bz * w) * fb0 + (2.0 * bx * x + 2.0 * bz * z) * fb1 + (2.0 * bx * w - 4.0 * bz * y) * fb2
        tz = (-4.0 * bx * z + 2.0 * bz * x) * fb0 + (-2.0 * bx * w + 2.0 * bz * y) * fb1 + 2.0 * bx * x * fb2
        sw = sw + tw if ok_mag else sw
        sx = sx + tx if ok_mag else sx
        sy = sy + ty if ok_mag else sy
        sz = sz + tz if ok_mag else sz
        r2 = r2 + (fb0 * fb0 + fb1 * fb1 + fb2 * fb2) if ok_mag else r2
    # ŝ = ∇f / ‖∇f‖ (eq. 44); no correction without an accelerometer sample or with a zero gradient
    ns = math.sqrt(sw * sw + sx * sx + sy * sy + sz * sz)
    ok = ok_acc & (ns > 0.0)
    st[SW + s] = sw / ns if ok else 0.0
    st[SX + s] = sx / ns if ok else 0.0
    st[SY + s] = sy / ns if ok else 0.0
    st[SZ + s] = sz / ns if ok else 0.0
    st[HAS_S + s] = 1.0 if ok else 0.0
    return r2 if ok_acc else np.nan


@njit(cache=True, inline="always", error_model="numpy")
def _lane_correct(st, s, gx, gy, gz, dta, dt, gain, bias_on, zeta):  # pragma: no cover - compiled
    """The second half: bias and orientation of lane ``s`` moved on with the gradient in ``st[SW:HAS_S + 1, s]``."""
    w, x, y, z = st[QW + s], st[QX + s], st[QY + s], st[QZ + s]
    bgx, bgy, bgz = st[BX + s], st[BY + s], st[BZ + s]
    sw, sx, sy, sz = st[SW + s], st[SX + s], st[SY + s], st[SZ + s]
    ok = st[HAS_S + s] != 0.0
    if bias_on:  # ω_ε = 2 q* ⊗ ŝ ; ω_b += ζ ω_ε Δt (report eqs. 47-48)
        ex = 2.0 * (w * sx - x * sw - y * sz + z * sy)
        ey = 2.0 * (w * sy + x * sz - y * sw - z * sx)
        ez = 2.0 * (w * sz - x * sy + y * sx - z * sw)
        bgx = bgx + zeta * ex * dta if ok else bgx
        bgy = bgy + zeta * ey * dta if ok else bgy
        bgz = bgz + zeta * ez * dta if ok else bgz
    gx -= bgx
    gy -= bgy
    gz -= bgz
    # q̇ = ½ q ⊗ [0, ω_c] − β ŝ (eqs. 42-43)
    gdt = (gain if ok else 0.0) * dta
    st[QW + s], st[QX + s], st[QY + s], st[QZ + s] = integrate(w, x, y, z, gx, gy, gz, 0.5 * dt,
                                                       gdt * sw, gdt * sx, gdt * sy, gdt * sz)
    st[BX + s] = bgx
    st[BY + s] = bgy
    st[BZ + s] = bgz
