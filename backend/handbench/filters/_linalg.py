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


@njit(cache=True, inline="always")
def d_rot_t(w, x, y, z, vx, vy, vz):  # pragma: no cover - compiled
    """:func:`d_rot` as values, row-major ``(∂r₀/∂w, ∂r₀/∂x, ∂r₀/∂y, ∂r₀/∂z, ∂r₁/∂w, …)`` — the
    same expressions, for code that keeps everything in registers (the SIMD lanes)."""
    return (2.0 * (w * vx - z * vy + y * vz), 2.0 * (x * vx + y * vy + z * vz),
            2.0 * (-y * vx + x * vy + w * vz), 2.0 * (-z * vx - w * vy + x * vz),
            2.0 * (z * vx + w * vy - x * vz), 2.0 * (y * vx - x * vy - w * vz),
            2.0 * (x * vx + y * vy + z * vz), 2.0 * (w * vx - z * vy + y * vz),
            2.0 * (-y * vx + x * vy + w * vz), 2.0 * (z * vx + w * vy - x * vz),
            2.0 * (-w * vx + z * vy - y * vz), 2.0 * (x * vx + y * vy + z * vz))


@njit(cache=True, inline="always")
def chol3_solve(a00, a10, a11, a20, a21, a22, b0, b1, b2):  # pragma: no cover - compiled
    """:func:`chol_solve_inplace` for a 3×3 system given by its lower triangle, without branches:
    ``(ok, x0, x1, x2)``; ``ok`` False (and ``x`` meaningless) if it is not positive definite.
    The operations are the loop's, in its order."""
    d = a00
    ok = d > 0.0
    l00 = math.sqrt(d)
    l10 = a10 / l00
    l20 = a20 / l00
    d = a11 - l10 * l10
    ok &= d > 0.0
    l11 = math.sqrt(d)
    l21 = (a21 - l20 * l10) / l11
    d = a22 - l20 * l20 - l21 * l21
    ok &= d > 0.0
    l22 = math.sqrt(d)
    y0 = b0 / l00
    y1 = (b1 - l10 * y0) / l11
    y2 = (b2 - l20 * y0 - l21 * y1) / l22
    x2 = y2 / l22
    x1 = (y1 - l21 * x2) / l11
    x0 = (y0 - l10 * x1 - l20 * x2) / l00
    return ok, x0, x1, x2


@njit(cache=True, inline="always")
def chol4_solve(a00, a10, a11, a20, a21, a22, a30, a31, a32, a33, b0, b1, b2, b3):  # pragma: no cover - compiled
    """:func:`chol3_solve` for 4×4: ``(ok, x0, x1, x2, x3)``."""
    d = a00
    ok = d > 0.0
    l00 = math.sqrt(d)
    l10 = a10 / l00
    l20 = a20 / l00
    l30 = a30 / l00
    d = a11 - l10 * l10
    ok &= d > 0.0
    l11 = math.sqrt(d)
    l21 = (a21 - l20 * l10) / l11
    l31 = (a31 - l30 * l10) / l11
    d = a22 - l20 * l20 - l21 * l21
    ok &= d > 0.0
    l22 = math.sqrt(d)
    l32 = (a32 - l30 * l20 - l31 * l21) / l22
    d = a33 - l30 * l30 - l31 * l31 - l32 * l32
    ok &= d > 0.0
    l33 = math.sqrt(d)
    y0 = b0 / l00
    y1 = (b1 - l10 * y0) / l11
    y2 = (b2 - l20 * y0 - l21 * y1) / l22
    y3 = (b3 - l30 * y0 - l31 * y1 - l32 * y2) / l33
    x3 = y3 / l33
    x2 = (y2 - l32 * x3) / l22
    x1 = (y1 - l21 * x2 - l31 * x3) / l11
    x0 = (y0 - l10 * x1 - l20 * x2 - l30 * x3) / l00
    return ok, x0, x1, x2, x3
