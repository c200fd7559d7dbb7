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

import numpy as np
from numba import njit

from handbench.filters._common import FilterResult, check_gain, prepare_inputs
from handbench.filters._linalg import rot

__all__ = ["MadgwickParams", "madgwick"]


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

    beta: float = 0.041
    zeta: float = 0.02
    beta_startup: float = 2.0
    startup_s: float = 1.0
    xio_compat: bool = False

    def __post_init__(self) -> None:
        check_gain("beta", self.beta, high=100.0)
        check_gain("zeta", self.zeta, high=100.0)
        check_gain("beta_startup", self.beta_startup, high=100.0)
        check_gain("startup_s", self.startup_s, high=1e6)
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
    FilterResult with NWU quaternions, the bias estimate ``ω_b`` and ``‖f‖`` per correction.
    """
    if not isinstance(params, MadgwickParams):
        raise ValueError(f"params must be MadgwickParams, got {type(params).__name__}")
    p = prepare_inputs(gyr, acc, mag, rate_hz=rate_hz, acc_rate_hz=acc_rate_hz, q0=q0)
    s, n, _ = p.gyr.shape
    out_q = np.empty((s, 4, n))  # component-major: the joint-angle kernels read it with unit stride
    out_b = np.empty((s, n, 3))
    out_r = np.empty((s, n))
    n_startup = int(math.ceil(params.startup_s * rate_hz - 1e-9))  # gyro steps in the start-up phase
    _kernel(p.gyr, p.acc, p.mag, p.q0, p.k, p.dt, float(params.beta), float(params.zeta),
            float(params.beta_startup), n_startup, 0.5 if params.xio_compat else 1.0,
            out_q, out_b, out_r)
    q, b, r = p.finish(out_q.transpose(0, 2, 1), out_b, out_r)
    return FilterResult(quat_wxyz=q, gyr_bias_rad_s=b, residual=r, algorithm="madgwick",
                        params=params, estimates_bias=params.zeta > 0)


# The kernel.  One step of one sensor is a latency chain (the update, its norm, a square root, a
# division: ≈ 70 cycles) that leaves most of the core idle, so sensors run four (then two, then
# one) at a time in one loop: their chains overlap.  Each sensor's arithmetic is unchanged, so the
# results are the same bits as one sensor at a time.

@njit(cache=True, nogil=True)
def _kernel(gyr, acc, mag, q0, k, dt, beta, zeta, beta_startup, n_startup, flux_scale,
            out_q, out_b, out_r):  # pragma: no cover - compiled
    n_sensors = gyr.shape[0]
    c = (k, dt, beta, zeta, beta_startup, n_startup, flux_scale)
    s = 0
    while n_sensors - s >= 4:
        _lanes4(gyr, acc, mag, q0, s, c, out_q, out_b, out_r)
        s += 4
    if n_sensors - s >= 2:
        _lanes2(gyr, acc, mag, q0, s, c, out_q, out_b, out_r)
        s += 2
    if n_sensors - s == 1:
        _lanes1(gyr, acc, mag, q0, s, c, out_q, out_b, out_r)


@njit(cache=True, nogil=True)
def _lanes4(gyr, acc, mag, q0, s, c, out_q, out_b, out_r):  # pragma: no cover - compiled
    n = gyr.shape[1]
    a = _start(q0, s)
    b = _start(q0, s + 1)
    d = _start(q0, s + 2)
    e = _start(q0, s + 3)
    for i in range(n):
        a = _step(a, gyr, acc, mag, s, i, c)
        b = _step(b, gyr, acc, mag, s + 1, i, c)
        d = _step(d, gyr, acc, mag, s + 2, i, c)
        e = _step(e, gyr, acc, mag, s + 3, i, c)
        _store(a, s, i, out_q, out_b, out_r)
        _store(b, s + 1, i, out_q, out_b, out_r)
        _store(d, s + 2, i, out_q, out_b, out_r)
        _store(e, s + 3, i, out_q, out_b, out_r)


@njit(cache=True, nogil=True)
def _lanes2(gyr, acc, mag, q0, s, c, out_q, out_b, out_r):  # pragma: no cover - compiled
    n = gyr.shape[1]
    a = _start(q0, s)
    b = _start(q0, s + 1)
    for i in range(n):
        a = _step(a, gyr, acc, mag, s, i, c)
        b = _step(b, gyr, acc, mag, s + 1, i, c)
        _store(a, s, i, out_q, out_b, out_r)
        _store(b, s + 1, i, out_q, out_b, out_r)


@njit(cache=True, nogil=True)
def _lanes1(gyr, acc, mag, q0, s, c, out_q, out_b, out_r):  # pragma: no cover - compiled
    n = gyr.shape[1]
    a = _start(q0, s)
    for i in range(n):
        a = _step(a, gyr, acc, mag, s, i, c)
        _store(a, s, i, out_q, out_b, out_r)


@njit(cache=True, inline="always")
def _start(q0, si):  # pragma: no cover - compiled
    """The state ``(w, x, y, z, ω_bx, ω_by, ω_bz, ‖f‖)`` before the first sample."""
    return (q0[si, 0], q0[si, 1], q0[si, 2], q0[si, 3], 0.0, 0.0, 0.0, np.nan)


@njit(cache=True, inline="always")
def _store(st, si, i, out_q, out_b, out_r):  # pragma: no cover - compiled
    out_q[si, 0, i] = st[0]
    out_q[si, 1, i] = st[1]
    out_q[si, 2, i] = st[2]
    out_q[si, 3, i] = st[3]
    out_b[si, i, 0] = st[4]
    out_b[si, i, 1] = st[5]
    out_b[si, i, 2] = st[6]
    out_r[si, i] = st[7]


@njit(cache=True, inline="always")
def _step(st, gyr, acc, mag, si, i, c):  # pragma: no cover - compiled
    """Sensor ``si``'s state after gyro sample ``i`` (with the correction when a new acc/mag
    sample arrives there)."""
    k, dt, beta, zeta, beta_startup, n_startup, flux_scale = c
    j = i // k
    if i - j * k == 0 and j < acc.shape[1]:
        return _update(st[0], st[1], st[2], st[3], st[4], st[5], st[6],
                       gyr[si, i, 0], gyr[si, i, 1], gyr[si, i, 2],
                       acc[si, j, 0], acc[si, j, 1], acc[si, j, 2], mag[si, j, 0], mag[si, j, 1], mag[si, j, 2],
                       True, i < n_startup, k * dt, dt, beta, zeta, beta_startup, flux_scale)
    return _update(st[0], st[1], st[2], st[3], st[4], st[5], st[6],
                   gyr[si, i, 0], gyr[si, i, 1], gyr[si, i, 2], 0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
                   False, i < n_startup, k * dt, dt, beta, zeta, beta_startup, flux_scale)


@njit(cache=True, inline="always")
def _update(w, x, y, z, bgx, bgy, bgz, gx, gy, gz, ax, ay, az, mx, my, mz, correct, startup,
            dta, dt, beta, zeta, beta_startup, flux_scale):  # pragma: no cover - compiled
    """One gyro step on scalars: the equations of the module docstring."""
    sw = 0.0
    sx = 0.0
    sy = 0.0
    sz = 0.0
    res = np.nan
    gain = 0.0
    if correct:
        na = math.sqrt(ax * ax + ay * ay + az * az)
        if na > 0.0 and na == na:
            ax /= na
            ay /= na
            az /= na
            # gravity residual f_g = R(q)ᵀ [0,0,1] − â   (eq. 25)
            fg0 = 2.0 * (x * z - w * y) - ax
            fg1 = 2.0 * (w * x + y * z) - ay
            fg2 = 1.0 - 2.0 * (x * x + y * y) - az
            # J_gᵀ f_g   (eq. 26)
            sw = -2.0 * y * fg0 + 2.0 * x * fg1
            sx = 2.0 * z * fg0 + 2.0 * w * fg1 - 4.0 * x * fg2
            sy = -2.0 * w * fg0 + 2.0 * z * fg1 - 4.0 * y * fg2
            sz = 2.0 * x * fg0 + 2.0 * y * fg1
            r2 = fg0 * fg0 + fg1 * fg1 + fg2 * fg2
            nm = math.sqrt(mx * mx + my * my + mz * mz)
            if nm > 0.0 and nm == nm:
                mx /= nm
                my /= nm
                mz /= nm
                # flux in the earth frame h = R(q) m̂, reference b = [‖h_xy‖, 0, h_z] (eqs. 45-46)
                hx, hy, hz = rot(w, x, y, z, mx, my, mz)
                bx = math.sqrt(hx * hx + hy * hy) * flux_scale
                bz = hz * flux_scale
                # flux residual f_b = R(q)ᵀ b − m̂   (eq. 29)
                fb0 = bx * (1.0 - 2.0 * (y * y + z * z)) + bz * 2.0 * (x * z - w * y) - mx
                fb1 = bx * 2.0 * (x * y - w * z) + bz * 2.0 * (w * x + y * z) - my
                fb2 = bx * 2.0 * (x * z + w * y) + bz * (1.0 - 2.0 * (x * x + y * y)) - mz
                # J_bᵀ f_b   (eq. 30)
                sw += -2.0 * bz * y * fb0 + (-2.0 * bx * z + 2.0 * bz * x) * fb1 + 2.0 * bx * y * fb2
                sx += 2.0 * bz * z * fb0 + (2.0 * bx * y + 2.0 * bz * w) * fb1 + (2.0 * bx * z - 4.0 * bz * x) * fb2
                sy += (-4.0 * bx * y - 2.0 * bz * w) * fb0 + (2.0 * bx * x + 2.0 * bz * z) * fb1 + (2.0 * bx * w - 4.0 * bz * y) * fb2
                sz += (-4.0 * bx * z + 2.0 * bz * x) * fb0 + (-2.0 * bx * w + 2.0 * bz * y) * fb1 + 2.0 * bx * x * fb2
                r2 += fb0 * fb0 + fb1 * fb1 + fb2 * fb2
            ns = math.sqrt(sw * sw + sx * sx + sy * sy + sz * sz)
            res = math.sqrt(r2)
            if ns > 0.0:
                sw /= ns
                sx /= ns
                sy /= ns
                sz /= ns
                if startup:
                    gain = beta_startup
                else:
                    gain = beta
                    if zeta > 0.0:
                        # ω_ε = 2 q* ⊗ ŝ ; ω_b += ζ ω_ε Δt   (report eqs. 47-48)
                        ex = 2.0 * (w * sx - x * sw - y * sz + z * sy)
                        ey = 2.0 * (w * sy + x * sz - y * sw - z * sx)
                        ez = 2.0 * (w * sz - x * sy + y * sx - z * sw)
                        bgx += zeta * ex * dta
                        bgy += zeta * ey * dta
                        bgz += zeta * ez * dta
            else:
                sw = 0.0
                sx = 0.0
                sy = 0.0
                sz = 0.0
    gx -= bgx
    gy -= bgy
    gz -= bgz
    # q̇ = ½ q ⊗ [0, ω_c] − β ŝ   (eqs. 42-43)
    hdt = 0.5 * dt
    gdt = gain * dta
    nw = w + hdt * (-x * gx - y * gy - z * gz) - gdt * sw
    nx = x + hdt * (w * gx + y * gz - z * gy) - gdt * sx
    ny = y + hdt * (w * gy - x * gz + z * gx) - gdt * sy
    nz = z + hdt * (w * gz + x * gy - y * gx) - gdt * sz
    nq = math.sqrt(nw * nw + nx * nx + ny * ny + nz * nz)
    return (nw / nq, nx / nq, ny / nq, nz / nq, bgx, bgy, bgz, res)
