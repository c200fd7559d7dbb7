"""Tiny dense linear algebra for the compiled filter loops (no allocation per call)."""

from __future__ import annotations

import math

from numba import njit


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
