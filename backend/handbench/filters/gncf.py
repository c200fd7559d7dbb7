"""Gauss–Newton orientation from gravity and flux, fused with the gyroscope by a quaternion
complementary filter (Comotti 2011; Kieliba et al. §II.C.2).

D. Comotti, "Orientation estimation based on Gauss-Newton method and implementation of a
quaternion complementary filter", 2011 (code and write-up: danicomo/9dof-orientation-estimation,
eqs. 1–12; the Gauss–Newton step after Marins et al. 2001).  Per gyroscope step, NWU earth frame,
``q̂`` sensor→earth:

1. gyro prediction from the last *fused* estimate: ``q_ω = normalise(q̂ + ½ q̂ ⊗ [0, ω] Δt)``;
2. when a new acc/mag sample arrives, Gauss–Newton from ``n = q̂``, ``n_iter`` iterations of
   ``n ← normalise(n + (DᵀD)⁻¹ Dᵀ ε)`` with the residual in the earth frame
   ``ε = [0,0,1, b] − [R(n) â, R(n) m̂]``, ``D = ∂(R(n)v)/∂n`` and the distortion-compensated flux
   reference ``b = [‖h_xy‖, 0, h_z]``, ``h = R(n) m̂``, recomputed each iteration;
3. blend: ``q̂ ← normalise(α q_ω + (1 − α) q_obs)`` with ``q_obs`` put in ``q_ω``'s hemisphere.

Without a magnetometer (10 of the glove's 18 sensors) ``DᵀD`` is singular: heading is not
observable from gravity.  handbench then takes the **minimum-norm** Gauss–Newton step
``n ← n + Dᵀ (D Dᵀ)⁻¹ ε`` (3 equations, 4 unknowns): the smallest change of ``n`` that zeros the
linearised gravity residual.  It corrects tilt and leaves heading where the previous estimate had
it, so heading follows the gyroscope alone — which is all such a sensor can do.

The linear algebra in closed form.  ``D_v = ∂(R(n)v)/∂n`` (the quadratic form of ``R``) has
orthogonal rows of norm ``2|n||v|`` — ``D_v D_vᵀ = 4|n|²|v|² I₃`` — and, for unit ``n`` and ``v``,
the null direction ``u_v = n ⊗ [0, v]`` (a turn about ``v`` leaves ``R(n)v`` where it is).  So the
minimum-norm step is ``Dᵀ ε / (4|n|²|â|²)``, and ``DᵀD = D_aᵀD_a + D_mᵀD_m = 4 (2I − u_a u_aᵀ −
u_m u_mᵀ)``, whose inverse by the Woodbury identity is ``(I + U (2I₂ − UᵀU)⁻¹ Uᵀ) / 8`` with
``U = [u_a u_m]``, ``UᵀU = [[1, c], [c, 1]]``, ``c = â·m̂`` (a unit quaternion's product keeps dot
products).  These are the solutions of the two systems (to rounding: tests/test_filter_lanes.py
solves them by Cholesky factorisations): a solve takes one division and no square root, where
a 3 × 3 or 4 × 4 Cholesky solve takes 3–4 square roots and 9–14 divisions (the iterate's
normalisation keeps its own); the system is singular only for ``â ∥ m̂`` (heading
unobservable), where the iteration stops.

Rates: α weights one blend per acc/mag sample, so its time constant is ``τ = α Δt_acc / (1 − α)``
(57 ms for α = 0.85 at 100 Hz); between acc samples the filter integrates the gyroscope.
GN+CF estimates no gyroscope bias.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numba import njit

from handbench.filters._common import FilterResult, Prepared, prepare_inputs
from handbench.filters._lanes import BLOCK, CAP, lane_sources, lay_out, runs
from handbench.filters._linalg import d_rot_t, integrate, rot
from handbench.filters.registry import check_gains, gain

__all__ = ["GNCFParams", "gncf", "Gains", "gains", "initial_state", "advance"]


@dataclass(frozen=True)
class GNCFParams:
    """Settings of the Gauss–Newton + complementary filter (defaults: Kieliba et al. §II.C.3).

    Attributes
    ----------
    alpha:
        Complementary blend weight of the gyroscope prediction, dimensionless in [0, 1]; 1 is pure
        gyro integration, 0 the Gauss–Newton solution alone.  0.85.
    n_iter:
        Gauss–Newton iterations per acc/mag sample.  3 (Comotti).
    """

    alpha: float = gain(0.85, label="α (weight of the gyro prediction)", unit="", lo=0.0, hi=1.0,
                        grid=(0.5, 0.7, 0.8, 0.85, 0.9, 0.95, 0.98, 0.99), accepts=(0.0, 1.0))
    n_iter: int = 3

    def __post_init__(self) -> None:
        check_gains(self)
        if isinstance(self.n_iter, bool) or not isinstance(self.n_iter, (int, np.integer)) or not 1 <= self.n_iter <= 50:
            raise ValueError(f"n_iter must be a whole number from 1 to 50, got {self.n_iter!r}")


def gncf(gyr: np.ndarray, acc: np.ndarray, mag: np.ndarray | None = None, *, rate_hz: float,
         acc_rate_hz: float | None = None, params: GNCFParams = GNCFParams(),
         q0: np.ndarray | None = None) -> FilterResult:
    """Run GN + complementary filter over whole recordings.

    Inputs as :func:`handbench.filters.madgwick.madgwick` (gyro rad/s at ``rate_hz``; acc m/s² and
    optional mag, any unit, at ``acc_rate_hz``; NaN for missing samples).  Returns NWU
    sensor→earth quaternions; ``residual`` is ``‖ε‖`` after the last Gauss–Newton iteration.
    """
    if not isinstance(params, GNCFParams):
        raise ValueError(f"params must be GNCFParams, got {type(params).__name__}")
    p = prepare_inputs(gyr, acc, mag, rate_hz=rate_hz, acc_rate_hz=acc_rate_hz, q0=q0)
    s, n, _ = p.gyr.shape
    out_q = np.empty((s, 4, n))  # component-major, as Madgwick's: the joint-angle kernels read it so
    out_r = np.empty((s, n))
    c = gains(params, p)
    for sel in runs(s):
        part = p.sensors(sel)
        src, pos, n_mag = lane_sources(part)
        _kernel(part.gyr, part.acc, part.mag, np.ascontiguousarray(part.q0[src].T), src, pos, n_mag, c,
                out_q[sel], out_r[sel])
    q, r = p.finish(out_q.transpose(0, 2, 1), out_r)
    b = np.zeros(q.shape[:-1] + (3,))
    return FilterResult(quat_wxyz=q, gyr_bias_rad_s=b, residual=r, algorithm="gncf",
                        params=params, estimates_bias=False)


# The kernel runs every sensor at once, one SIMD lane per sensor (:mod:`handbench.filters._lanes`:
# the layout, and why).  Each lane's arithmetic is one sensor's — the module docstring's three
# steps, the systems solved in closed form — so a sensor gives the same bits among others as
# alone (tests/test_filter_lanes.py, which also checks the steps against a plain-Python step that
# factorises the systems).  Where a sensor's step branches on its data the lanes compute both
# sides and select: no accelerometer sample (no correction), no magnetometer sample (the
# minimum-norm step), a singular system (the iteration stops there).

#: rows of a lane's state (:func:`initial_state`): the fused estimate q̂, this step's gyro
#: prediction q_ω, the Gauss–Newton iterate n, and whether the iteration is still going
#: (offsets into the flat state: row r of lane l is ``st[r·CAP + l]``, :data:`handbench.filters._lanes.CAP`)
QW, QX, QY, QZ, PW, PX, PY, PZ, OW, OX, OY, OZ, ACT = (r * CAP for r in range(13))


class Gains(NamedTuple):
    """The kernel's constants (numba passes a named tuple as one argument)."""
    k: int  # gyro samples per acc/mag sample
    dt: float  # gyro period, s
    alpha: float  # weight of the gyro prediction
    n_iter: int  # Gauss-Newton iterations


def gains(params: GNCFParams, p: Prepared) -> Gains:
    """The kernel's constants for ``params`` on inputs ``p``."""
    return Gains(p.k, p.dt, float(params.alpha), int(params.n_iter))


@njit(cache=True, nogil=True, error_model="numpy")
def _kernel(gyr, acc, mag, q0, src, pos, n_mag, c, out_q, out_r):  # pragma: no cover - compiled
    """One call's run: each block's inputs laid out lane-major in small buffers, filtered, and its
    results written sensor-major (as :func:`handbench.filters.madgwick._kernel`)."""
    n = gyr.shape[1]
    m = acc.shape[1]
    k = c.k
    n_lanes = src.shape[0]
    st = initial_state(q0)
    gb = np.empty((BLOCK, 3, n_lanes))
    ab = np.empty((BLOCK // k + 1, 3, n_lanes))
    mb = np.empty((BLOCK // k + 1, 3, n_lanes))
    qb = np.empty((BLOCK, 4, n_lanes))
    rb = np.empty((BLOCK, n_lanes))
    for i0 in range(0, n, BLOCK):
        i1 = min(i0 + BLOCK, n)
        j0, j1 = -(-i0 // k), min(-(-i1 // k), m)  # the acc/mag samples that arrive in the block
        lay_out(gyr, src, i0, i1, False, gb)
        lay_out(acc, src, j0, j1, True, ab)
        lay_out(mag, src, j0, j1, True, mb)
        advance(gb, ab, mb, m, n_mag, c, st, i0, i1, i0, j0, qb, rb, True)
        for s in range(out_q.shape[0]):
            lane = pos[s]
            for i in range(i1 - i0):
                for j in range(4):
                    out_q[s, j, i0 + i] = qb[i, j, lane]
                out_r[s, i0 + i] = rb[i, lane]


@njit(cache=True, nogil=True)
def initial_state(q0):  # pragma: no cover - compiled
    """The lanes' state before the first sample (rows :data:`QW` … :data:`ACT`), one column per lane."""
    st = np.zeros(13 * CAP)
    for lane in range(q0.shape[1]):
        st[QW + lane], st[QX + lane], st[QY + lane], st[QZ + lane] = q0[0, lane], q0[1, lane], q0[2, lane], q0[3, lane]
    return st


@njit(cache=True, nogil=True, error_model="numpy")
def advance(gyr, acc, mag, m_acc, n_mag, c, st, i0, i1, g0, a0, qb, out_r, extra):  # pragma: no cover - compiled
    """Gyro steps ``i0 … i1-1`` of every lane (of ``m_acc`` acc/mag samples in all; lanes
    ``[0, n_mag)`` are the sensors with a magnetometer): the state ``st`` moves on, step ``i``'s
    quaternions go to ``qb[i - i0]`` (4, L) and, when ``extra``, ``‖ε‖`` (NaN without a
    correction) to ``out_r[i - i0]`` (L).  The lane-major inputs hold gyro samples from ``g0``
    and acc/mag samples from ``a0``."""
    k, dt, alpha, n_iter = c
    n_lanes = gyr.shape[2]
    hdt = 0.5 * dt
    for i in range(i0, i1):
        j = i // k
        ig = i - g0
        if i - j * k == 0 and j < m_acc:
            ja = j - a0
            for s in range(n_lanes):
                _lane_predict(st, s, gyr[ig, 0, s], gyr[ig, 1, s], gyr[ig, 2, s], hdt, acc[ja, 0, s])
            stg, ag0, ag1, ag2 = st[n_mag:], acc[ja, 0, n_mag:], acc[ja, 1, n_mag:], acc[ja, 2, n_mag:]
            gap = False  # a magnetometer sample missing on a sensor that has one: both steps, selected
            for s in range(n_mag):
                gap |= mag[ja, 0, s] != mag[ja, 0, s]
            for _ in range(n_iter):
                if gap:
                    for s in range(n_mag):
                        _lane_iterate(st, s, acc[ja, 0, s], acc[ja, 1, s], acc[ja, 2, s],
                                      mag[ja, 0, s], mag[ja, 1, s], mag[ja, 2, s], 2)
                else:
                    for s in range(n_mag):
                        _lane_iterate(st, s, acc[ja, 0, s], acc[ja, 1, s], acc[ja, 2, s],
                                      mag[ja, 0, s], mag[ja, 1, s], mag[ja, 2, s], 1)
                for s in range(n_lanes - n_mag):  # the second group through views (see the EKF's advance)
                    _lane_iterate(stg, s, ag0[s], ag1[s], ag2[s], 0.0, 0.0, 0.0, 0)
            if extra:
                for s in range(n_mag):
                    out_r[i - i0, s] = _lane_residual(st, s, acc[ja, 0, s], acc[ja, 1, s], acc[ja, 2, s],
                                                      mag[ja, 0, s], mag[ja, 1, s], mag[ja, 2, s], True)
                rg = out_r[i - i0, n_mag:]
                for s in range(n_lanes - n_mag):
                    rg[s] = _lane_residual(stg, s, ag0[s], ag1[s], ag2[s], 0.0, 0.0, 0.0, False)
            for s in range(n_lanes):
                _lane_blend(st, s, alpha, acc[ja, 0, s])
        else:
            for s in range(n_lanes):
                w, x, y, z = st[QW + s], st[QX + s], st[QY + s], st[QZ + s]
                st[QW + s], st[QX + s], st[QY + s], st[QZ + s] = integrate(
                    w, x, y, z, gyr[ig, 0, s], gyr[ig, 1, s], gyr[ig, 2, s], hdt, 0.0, 0.0, 0.0, 0.0)
            if extra:
                for s in range(n_lanes):
                    out_r[i - i0, s] = np.nan
        for s in range(n_lanes):
            qb[i - i0, 0, s] = st[QW + s]
            qb[i - i0, 1, s] = st[QX + s]
            qb[i - i0, 2, s] = st[QY + s]
            qb[i - i0, 3, s] = st[QZ + s]


@njit(cache=True, inline="always", error_model="numpy")
def _lane_predict(st, s, gx, gy, gz, hdt, ax):  # pragma: no cover - compiled
    """Step 1 on a step with an acc/mag sample: ``q_ω`` from ``q̂``; the iteration starts at ``q̂``
    and goes on only with an accelerometer sample (``â`` NaN where there is none)."""
    w, x, y, z = st[QW + s], st[QX + s], st[QY + s], st[QZ + s]
    st[PW + s], st[PX + s], st[PY + s], st[PZ + s] = integrate(w, x, y, z, gx, gy, gz, hdt, 0.0, 0.0, 0.0, 0.0)
    st[OW + s], st[OX + s], st[OY + s], st[OZ + s] = w, x, y, z
    st[ACT + s] = 1.0 if ax == ax else 0.0


@njit(cache=True, inline="always", error_model="numpy")
def _lane_iterate(st, s, ax, ay, az, mx, my, mz, mode):  # pragma: no cover - compiled
    """One Gauss–Newton iteration of lane ``s`` (step 2): ``mode`` 0 gravity only (the
    minimum-norm step), 1 gravity and flux (the normal equations), 2 either, by whether ``m̂`` is
    there.  The iterate moves only while the iteration goes on; a system that is not positive
    definite stops it."""
    w, x, y, z = st[OW + s], st[OX + s], st[OY + s], st[OZ + s]
    ex, ey, ez = rot(w, x, y, z, ax, ay, az)
    e0 = -ex
    e1 = -ey
    e2 = 1.0 - ez
    j00, j01, j02, j03, j10, j11, j12, j13, j20, j21, j22, j23 = d_rot_t(w, x, y, z, ax, ay, az)
    ok_g = True
    gw = gx = gy = gz = 0.0
    if mode != 1:  # minimum-norm step δ = Dᵀ (D Dᵀ)⁻¹ ε (3 equations, 4 unknowns), D Dᵀ = 4 |n|² |â|² I₃
        sc = 0.25 / ((w * w + x * x + y * y + z * z) * (ax * ax + ay * ay + az * az))
        gw = (j00 * e0 + j10 * e1 + j20 * e2) * sc
        gx = (j01 * e0 + j11 * e1 + j21 * e2) * sc
        gy = (j02 * e0 + j12 * e1 + j22 * e2) * sc
        gz = (j03 * e0 + j13 * e1 + j23 * e2) * sc
    ok_m = True
    fw = fx = fy = fz = 0.0
    if mode != 0:  # normal equations (DᵀD) δ = Dᵀ ε; ε₅ = b_z − h_z = 0 by construction
        hx, hy, hz = rot(w, x, y, z, mx, my, mz)
        e3 = math.sqrt(hx * hx + hy * hy) - hx
        e4 = -hy
        k00, k01, k02, k03, k10, k11, k12, k13, k20, k21, k22, k23 = d_rot_t(w, x, y, z, mx, my, mz)
        # g = Dᵀ ε, and DᵀD = 4 (2 I − u_a u_aᵀ − u_m u_mᵀ) in closed form (module docstring):
        # δ = (g + U (2 I₂ − UᵀU)⁻¹ Uᵀ g) / 8, U = [u_a u_m], UᵀU = [[1, c], [c, 1]], c = â·m̂
        g0 = j00 * e0 + j10 * e1 + j20 * e2 + k00 * e3 + k10 * e4
        g1 = j01 * e0 + j11 * e1 + j21 * e2 + k01 * e3 + k11 * e4
        g2 = j02 * e0 + j12 * e1 + j22 * e2 + k02 * e3 + k12 * e4
        g3 = j03 * e0 + j13 * e1 + j23 * e2 + k03 * e3 + k13 * e4
        aw, ax_, ay_, az_ = _times_vector(w, x, y, z, ax, ay, az)  # u_a = n ⊗ [0, â]
        bw, bx_, by_, bz_ = _times_vector(w, x, y, z, mx, my, mz)  # u_m = n ⊗ [0, m̂]
        c = ax * mx + ay * my + az * mz
        det = 1.0 - c * c
        ok_m = det > 0.0  # â ∥ m̂: heading is not observable, DᵀD is singular
        pa = aw * g0 + ax_ * g1 + ay_ * g2 + az_ * g3
        pm = bw * g0 + bx_ * g1 + by_ * g2 + bz_ * g3
        inv = 1.0 / det
        ta = (pa + c * pm) * inv
        tm = (c * pa + pm) * inv
        fw = 0.125 * (g0 + aw * ta + bw * tm)
        fx = 0.125 * (g1 + ax_ * ta + bx_ * tm)
        fy = 0.125 * (g2 + ay_ * ta + by_ * tm)
        fz = 0.125 * (g3 + az_ * ta + bz_ * tm)
    if mode == 2:
        with_mag = mx == mx
        ok = ok_m if with_mag else ok_g
        dw = fw if with_mag else gw
        dx = fx if with_mag else gx
        dy = fy if with_mag else gy
        dz = fz if with_mag else gz
    elif mode == 1:
        ok, dw, dx, dy, dz = ok_m, fw, fx, fy, fz
    else:
        ok, dw, dx, dy, dz = ok_g, gw, gx, gy, gz
    nw = w + dw
    nx = x + dx
    ny = y + dy
    nz = z + dz
    nq = math.sqrt(nw * nw + nx * nx + ny * ny + nz * nz)
    go = (st[ACT + s] != 0.0) & ok
    st[OW + s] = nw / nq if go else w
    st[OX + s] = nx / nq if go else x
    st[OY + s] = ny / nq if go else y
    st[OZ + s] = nz / nq if go else z
    st[ACT + s] = 1.0 if go else 0.0


@njit(cache=True, inline="always")
def _times_vector(w, x, y, z, vx, vy, vz):  # pragma: no cover - compiled
    """``q ⊗ [0, v]``."""
    return (-x * vx - y * vy - z * vz, w * vx + y * vz - z * vy, w * vy - x * vz + z * vx, w * vz + x * vy - y * vx)


@njit(cache=True, inline="always", error_model="numpy")
def _lane_residual(st, s, ax, ay, az, mx, my, mz, may_have_mag):  # pragma: no cover - compiled
    """``‖ε‖`` at the last iterate of lane ``s``; NaN where the iteration stopped early or never ran."""
    w, x, y, z = st[OW + s], st[OX + s], st[OY + s], st[OZ + s]
    ex, ey, ez = rot(w, x, y, z, ax, ay, az)
    e0 = -ex
    e1 = -ey
    e2 = 1.0 - ez
    r2 = e0 * e0 + e1 * e1 + e2 * e2
    if may_have_mag:
        hx, hy, hz = rot(w, x, y, z, mx, my, mz)
        e3 = math.sqrt(hx * hx + hy * hy) - hx
        e4 = -hy
        r2 = r2 + (e3 * e3 + e4 * e4) if mx == mx else r2
    return math.sqrt(r2) if st[ACT + s] != 0.0 else np.nan


@njit(cache=True, inline="always", error_model="numpy")
def _lane_blend(st, s, alpha, ax):  # pragma: no cover - compiled
    """Step 3: ``q̂ ← normalise(α q_ω + (1 − α) n)``, ``n`` in ``q_ω``'s hemisphere; ``q_ω`` alone
    without an accelerometer sample."""
    pw, px, py, pz = st[PW + s], st[PX + s], st[PY + s], st[PZ + s]
    ow, ox, oy, oz = st[OW + s], st[OX + s], st[OY + s], st[OZ + s]
    flip = ow * pw + ox * px + oy * py + oz * pz < 0.0
    ow = -ow if flip else ow
    ox = -ox if flip else ox
    oy = -oy if flip else oy
    oz = -oz if flip else oz
    bw = alpha * pw + (1.0 - alpha) * ow
    bx = alpha * px + (1.0 - alpha) * ox
    by = alpha * py + (1.0 - alpha) * oy
    bz = alpha * pz + (1.0 - alpha) * oz
    nq = math.sqrt(bw * bw + bx * bx + by * by + bz * bz)
    ok = ax == ax
    st[QW + s] = bw / nq if ok else pw
    st[QX + s] = bx / nq if ok else px
    st[QY + s] = by / nq if ok else py
    st[QZ + s] = bz / nq if ok else pz
