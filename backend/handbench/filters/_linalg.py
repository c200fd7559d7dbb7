"""Tiny dense linear algebra for the compiled filter loops (no allocation per call)."""

from __future__ import annotations

import math

from numba import njit


@njit(cache=True, inline="always")
def chol_factor_inplace(a, n):  # pragma: no cover - compiled
    """Lower Cholesky factor ``L`` of the SPD ``a[:n, :n]`` written into its lower triangle;
    False if not positive definite."""
    for j in range(n):
        d = a[j, j]
        for k in range(j):
            d -= a[j, k] * a[j, k]
        if not d > 0.0:
            return False
        d = math.sqrt(d)
        a[j, j] = d
        for i in range(j + 1, n):
            s = a[i, j]
            for k in range(j):
                s -= a[i, k] * a[j, k]
            a[i, j] = s / d
    return True


@njit(cache=True, inline="always")
def forward_solve_inplace(lower, b, n, nrhs):  # pragma: no cover - compiled
    """``b[:n, :nrhs] ← L⁻¹ b`` with ``L`` the lower triangle of ``lower``."""
    for c in range(nrhs):
        for i in range(n):
            s = b[i, c]
            for k in range(i):
                s -= lower[i, k] * b[k, c]
            b[i, c] = s / lower[i, i]


@njit(cache=True, inline="always")
def chol_solve_inplace(a, b, n, nrhs):  # pragma: no cover - compiled
    """Solve ``A X = B`` for symmetric positive definite ``A`` (n×n, overwritten by its Cholesky
    factor) and ``B`` (n×nrhs, overwritten by ``X``).  Returns False if ``A`` is not positive definite."""
    if not chol_factor_inplace(a, n):
        return False
    forward_solve_inplace(a, b, n, nrhs)
    for c in range(nrhs):  # backward: Lᵀ x = y
        for i in range(n - 1, -1, -1):
            s = b[i, c]
            for k in range(i + 1, n):
                s -= a[k, i] * b[k, c]
            b[i, c] = s / a[i, i]
    return True


@njit(cache=True, inline="always")
def rot(w, x, y, z, vx, vy, vz):  # pragma: no cover - compiled
    """``R(q) v`` for a unit quaternion."""
    ox = (1.0 - 2.0 * (y * y + z * z)) * vx + 2.0 * (x * y - w * z) * vy + 2.0 * (x * z + w * y) * vz
    oy = 2.0 * (x * y + w * z) * vx + (1.0 - 2.0 * (x * x + z * z)) * vy + 2.0 * (y * z - w * x) * vz
    oz = 2.0 * (x * z - w * y) * vx + 2.0 * (y * z + w * x) * vy + (1.0 - 2.0 * (x * x + y * y)) * vz
    return ox, oy, oz


@njit(cache=True, inline="always")
def d_rot(w, x, y, z, vx, vy, vz, out, row):  # pragma: no cover - compiled
    """Jacobian of ``R(q) v`` w.r.t. ``q = (w, x, y, z)`` (quadratic form of ``R``), written to
    ``out[row:row+3, 0:4]``."""
    out[row + 0, 0] = 2.0 * (w * vx - z * vy + y * vz)
    out[row + 1, 0] = 2.0 * (z * vx + w * vy - x * vz)
    out[row + 2, 0] = 2.0 * (-y * vx + x * vy + w * vz)
    out[row + 0, 1] = 2.0 * (x * vx + y * vy + z * vz)
    out[row + 1, 1] = 2.0 * (y * vx - x * vy - w * vz)
    out[row + 2, 1] = 2.0 * (z * vx + w * vy - x * vz)
    out[row + 0, 2] = 2.0 * (-y * vx + x * vy + w * vz)
    out[row + 1, 2] = 2.0 * (x * vx + y * vy + z * vz)
    out[row + 2, 2] = 2.0 * (-w * vx + z * vy - y * vz)
    out[row + 0, 3] = 2.0 * (-z * vx - w * vy + x * vz)
    out[row + 1, 3] = 2.0 * (w * vx - z * vy + y * vz)
    out[row + 2, 3] = 2.0 * (x * vx + y * vy + z * vz)


@njit(cache=True, inline="always")
def integrate(w, x, y, z, gx, gy, gz, hdt, dw, dx, dy, dz):  # pragma: no cover - compiled
    """``normalise(q + hdt · q ⊗ [0, ω] − d)``: one step of the quaternion kinematics with
    ``hdt = Δt / 2``, less a correction ``d`` (Madgwick's β ŝ Δt; zero for gyro integration alone —
    ``v − 0.0`` is ``v``, bit for bit)."""
    nw = w + hdt * (-x * gx - y * gy - z * gz) - dw
    nx = x + hdt * (w * gx + y * gz - z * gy) - dx
    ny = y + hdt * (w * gy - x * gz + z * gx) - dy
    nz = z + hdt * (w * gz + x * gy - y * gx) - dz
    nq = math.sqrt(nw * nw + nx * nx + ny * ny + nz * nz)
    return nw / nq, nx / nq, ny / nq, nz / nq
