"""Compiled loops behind :func:`handbench.kinematics.quaternion.quat_mul` and
:func:`~handbench.kinematics.quaternion.quat_rotate`: each element the numpy expression's
operations in its order (no fused multiply-add), so the results are the numpy path's bits.
Operands are ``(I, J, 4)`` / ``(I, J, 3)`` with any strides; an axis of length 1 is repeated
(numpy's broadcasting, without copying the operand)."""

from __future__ import annotations

from numba import njit

__all__ = ["mul", "rotate"]


@njit(cache=True, nogil=True, error_model="numpy")
def mul(p, q, out):  # pragma: no cover - compiled
    """``out[i, j] = p[i, j] ⊗ q[i, j]`` (Hamilton product)."""
    for i in range(out.shape[0]):
        ip = 0 if p.shape[0] == 1 else i
        iq = 0 if q.shape[0] == 1 else i
        for j in range(out.shape[1]):
            jp = 0 if p.shape[1] == 1 else j
            jq = 0 if q.shape[1] == 1 else j
            pw, px, py, pz = p[ip, jp, 0], p[ip, jp, 1], p[ip, jp, 2], p[ip, jp, 3]
            qw, qx, qy, qz = q[iq, jq, 0], q[iq, jq, 1], q[iq, jq, 2], q[iq, jq, 3]
            out[i, j, 0] = pw * qw - px * qx - py * qy - pz * qz
            out[i, j, 1] = pw * qx + px * qw + py * qz - pz * qy
            out[i, j, 2] = pw * qy - px * qz + py * qw + pz * qx
            out[i, j, 3] = pw * qz + px * qy - py * qx + pz * qw


@njit(cache=True, nogil=True, error_model="numpy")
def rotate(q, v, out):  # pragma: no cover - compiled
    """``out[i, j] = q ⊗ [0, v] ⊗ q*`` of ``q[i, j]``, ``v[i, j]``: ``t = 2 u × v``, ``v' = v + w t + u × t``."""
    for i in range(out.shape[0]):
        iq = 0 if q.shape[0] == 1 else i
        iv = 0 if v.shape[0] == 1 else i
        for j in range(out.shape[1]):
            jq = 0 if q.shape[1] == 1 else j
            jv = 0 if v.shape[1] == 1 else j
            w, x, y, z = q[iq, jq, 0], q[iq, jq, 1], q[iq, jq, 2], q[iq, jq, 3]
            vx, vy, vz = v[iv, jv, 0], v[iv, jv, 1], v[iv, jv, 2]
            tx = 2.0 * (y * vz - z * vy)
            ty = 2.0 * (z * vx - x * vz)
            tz = 2.0 * (x * vy - y * vx)
            out[i, j, 0] = vx + w * tx + (y * tz - z * ty)
            out[i, j, 1] = vy + w * ty + (z * tx - x * tz)
            out[i, j, 2] = vz + w * tz + (x * ty - y * tx)
