"""Vectorised quaternion algebra, scalar first (``wxyz``), Hamilton product.

Conventions used throughout handbench:

* ``q_earth_sensor`` rotates sensor coordinates into earth coordinates:
  ``v_E = q ⊗ [0, v_S] ⊗ q*``, i.e. ``v_E = R(q) v_S``.
* Arrays carry any leading shape; the last axis has length 4 (quaternions) or 3 (vectors).
* ``q`` and ``-q`` are the same rotation; :func:`quat_angle_between` treats them so.

:func:`quat_mul` and :func:`quat_rotate` on many rows run as one compiled pass
(:mod:`handbench.kinematics._quat_kernels`) instead of numpy's dozen temporaries: the same
operations in the same order, so the same bits (tests/test_quaternion.py).
"""

from __future__ import annotations

import math

import numpy as np

from handbench.kinematics import _quat_kernels as _k

#: rows from which quat_mul / quat_rotate run compiled (below it numpy's per-call cost is smaller)
_COMPILED_ROWS = 256

__all__ = [
    "quat_mul",
    "quat_conj",
    "quat_normalize",
    "quat_rotate",
    "quat_to_matrix",
    "quat_from_matrix",
    "quat_from_axis_angle",
    "quat_from_acc_mag",
    "quat_angle_between",
]


def quat_mul(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Hamilton product ``p ⊗ q`` of broadcastable ``(..., 4)`` arrays."""
    p = np.asarray(p, dtype=np.float64)
    q = np.asarray(q, dtype=np.float64)
    shape = _rows_shape(p, q, 4, 4)
    if shape is not None:
        out, rows = _out_rows(shape, 4)
        _k.mul(_rows(p, shape, 4), _rows(q, shape, 4), rows)
        return out
    pw, px, py, pz = np.moveaxis(p, -1, 0)
    qw, qx, qy, qz = np.moveaxis(q, -1, 0)
    return np.stack(
        [
            pw * qw - px * qx - py * qy - pz * qz,
            pw * qx + px * qw + py * qz - pz * qy,
            pw * qy - px * qz + py * qw + pz * qx,
            pw * qz + px * qy - py * qx + pz * qw,
        ],
        axis=-1,
    )


def _rows_shape(a: np.ndarray, b: np.ndarray, wa: int, wb: int) -> tuple[int, ...] | None:
    """The broadcast leading shape of ``a`` (…, wa) and ``b`` (…, wb) when it is worth a compiled
    pass (many rows, well-formed), else None (numpy does it, and raises what it raises)."""
    if a.ndim == 0 or b.ndim == 0 or a.shape[-1] != wa or b.shape[-1] != wb:
        return None
    try:
        shape = np.broadcast_shapes(a.shape[:-1], b.shape[:-1])
    except ValueError:
        return None
    return shape if math.prod(shape) >= _COMPILED_ROWS else None


def _rows(a: np.ndarray, shape: tuple[int, ...], width: int) -> np.ndarray:
    """``a`` as a ``(I, J, width)`` view of the broadcast leading ``shape`` (one or two axes; an
    axis ``a`` broadcasts along has length 1 and is repeated by the kernels) — any strides, no
    copy; a longer ``shape``: broadcast and copied into ``(1, M, width)``."""
    lead = a.shape[:-1]
    if len(shape) <= 2 and len(lead) <= len(shape):
        lead = (1,) * (len(shape) - len(lead)) + lead
        if len(shape) == 1:
            lead, shape = (1,) + lead, (1,) + shape
        return a.reshape(lead + (width,))
    return np.ascontiguousarray(np.broadcast_to(a, shape + (width,))).reshape(1, -1, width)


def _out_rows(shape: tuple[int, ...], width: int) -> tuple[np.ndarray, np.ndarray]:
    """The result ``shape + (width,)`` and its ``(I, J, width)`` view for the kernels."""
    out = np.empty(shape + (width,))
    if len(shape) == 2:
        return out, out
    return out, out.reshape(1, -1, width)


def quat_conj(q: np.ndarray) -> np.ndarray:
    """Conjugate (the inverse of a unit quaternion)."""
    q = np.array(q, dtype=np.float64, copy=True)
    q[..., 1:] *= -1.0
    return q


def quat_normalize(q: np.ndarray) -> np.ndarray:
    """Scale to unit norm; raises ``ValueError`` on a zero or non-finite quaternion."""
    q = np.asarray(q, dtype=np.float64)
    n = np.linalg.norm(q, axis=-1, keepdims=True)
    if not np.all(np.isfinite(n)) or np.any(n == 0.0):
        raise ValueError("cannot normalise a zero or non-finite quaternion")
    return q / n


def quat_to_matrix(q: np.ndarray) -> np.ndarray:
    """Rotation matrix ``R(q)`` of unit quaternions, shape ``(..., 3, 3)``; ``v' = R v``."""
    w, x, y, z = np.moveaxis(np.asarray(q, dtype=np.float64), -1, 0)
    r = np.empty(w.shape + (3, 3))
    r[..., 0, 0] = 1 - 2 * (y * y + z * z)
    r[..., 0, 1] = 2 * (x * y - w * z)
    r[..., 0, 2] = 2 * (x * z + w * y)
    r[..., 1, 0] = 2 * (x * y + w * z)
    r[..., 1, 1] = 1 - 2 * (x * x + z * z)
    r[..., 1, 2] = 2 * (y * z - w * x)
    r[..., 2, 0] = 2 * (x * z - w * y)
    r[..., 2, 1] = 2 * (y * z + w * x)
    r[..., 2, 2] = 1 - 2 * (x * x + y * y)
    return r


def quat_rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rotate vectors: ``q ⊗ [0, v] ⊗ q*`` for broadcastable ``(..., 4)`` and ``(..., 3)``."""
    q = np.asarray(q, dtype=np.float64)
    v = np.asarray(v, dtype=np.float64)
    shape = _rows_shape(q, v, 4, 3)
    if shape is not None:
        out, rows = _out_rows(shape, 3)
        _k.rotate(_rows(q, shape, 4), _rows(v, shape, 3), rows)
        return out
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    vx, vy, vz = v[..., 0], v[..., 1], v[..., 2]
    # t = 2 u × v ;  v' = v + w t + u × t
    tx = 2.0 * (y * vz - z * vy)
    ty = 2.0 * (z * vx - x * vz)
    tz = 2.0 * (x * vy - y * vx)
    return np.stack([vx + w * tx + (y * tz - z * ty),
                     vy + w * ty + (z * tx - x * tz),
                     vz + w * tz + (x * ty - y * tx)], axis=-1)


def quat_from_matrix(r: np.ndarray) -> np.ndarray:
    """Unit quaternion (``w >= 0``) of rotation matrices ``(..., 3, 3)`` (Shepperd's method)."""
    r = np.asarray(r, dtype=np.float64)
    shape = r.shape[:-2]
    m = r.reshape(-1, 3, 3)
    tr = m[:, 0, 0] + m[:, 1, 1] + m[:, 2, 2]
    # pick the largest of 4w², 4x², 4y², 4z² for numerical stability
    cand = np.stack([tr, m[:, 0, 0], m[:, 1, 1], m[:, 2, 2]], axis=1)
    k = np.argmax(cand, axis=1)
    q = np.empty((m.shape[0], 4))
    for case in range(4):
        s = k == case
        if not np.any(s):
            continue
        a = m[s]
        if case == 0:
            t = np.sqrt(1.0 + tr[s]) * 2.0
            q[s] = np.stack([0.25 * t, (a[:, 2, 1] - a[:, 1, 2]) / t,
                             (a[:, 0, 2] - a[:, 2, 0]) / t, (a[:, 1, 0] - a[:, 0, 1]) / t], axis=1)
        elif case == 1:
            t = np.sqrt(1.0 + a[:, 0, 0] - a[:, 1, 1] - a[:, 2, 2]) * 2.0
            q[s] = np.stack([(a[:, 2, 1] - a[:, 1, 2]) / t, 0.25 * t,
                             (a[:, 0, 1] + a[:, 1, 0]) / t, (a[:, 0, 2] + a[:, 2, 0]) / t], axis=1)
        elif case == 2:
            t = np.sqrt(1.0 + a[:, 1, 1] - a[:, 0, 0] - a[:, 2, 2]) * 2.0
            q[s] = np.stack([(a[:, 0, 2] - a[:, 2, 0]) / t, (a[:, 0, 1] + a[:, 1, 0]) / t,
                             0.25 * t, (a[:, 1, 2] + a[:, 2, 1]) / t], axis=1)
        else:
            t = np.sqrt(1.0 + a[:, 2, 2] - a[:, 0, 0] - a[:, 1, 1]) * 2.0
            q[s] = np.stack([(a[:, 1, 0] - a[:, 0, 1]) / t, (a[:, 0, 2] + a[:, 2, 0]) / t,
                             (a[:, 1, 2] + a[:, 2, 1]) / t, 0.25 * t], axis=1)
    q *= np.where(q[:, :1] < 0.0, -1.0, 1.0)
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    return q.reshape(shape + (4,))


def quat_from_axis_angle(axis: np.ndarray, angle_rad: np.ndarray | float) -> np.ndarray:
    """Rotation by ``angle_rad`` about ``axis`` (normalised here)."""
    axis = np.asarray(axis, dtype=np.float64)
    n = np.linalg.norm(axis, axis=-1, keepdims=True)
    if np.any(n == 0.0):
        raise ValueError("rotation axis must be non-zero")
    half = 0.5 * np.asarray(angle_rad, dtype=np.float64)[..., None]
    return np.concatenate([np.cos(half), np.sin(half) * axis / n], axis=-1)


def quat_from_acc_mag(acc: np.ndarray, mag: np.ndarray | None = None) -> np.ndarray:
    """Sensor→earth orientation in the NWU earth frame from one accelerometer (and magnetometer) sample.

    At rest the accelerometer reads +g along earth *up*; the horizontal part of the magnetic
    field points to magnetic *north*.  Without ``mag`` the heading is chosen so that the sensor's
    x axis projected on the horizontal plane points north (zero yaw).

    Shapes ``(..., 3)`` → ``(..., 4)``.  Raises ``ValueError`` if ``acc`` is zero or parallel to ``mag``.
    """
    acc = np.asarray(acc, dtype=np.float64)
    na = np.linalg.norm(acc, axis=-1, keepdims=True)
    if np.any(~np.isfinite(na)) or np.any(na == 0.0):
        raise ValueError("accelerometer sample is zero or not finite: no gravity direction")
    up = acc / na
    if mag is None:
        ref = np.broadcast_to(np.array([1.0, 0.0, 0.0]), up.shape)
        # if x is near vertical use y to define heading
        near = np.abs(np.sum(ref * up, axis=-1)) > 0.99
        ref = np.where(near[..., None], np.array([0.0, 1.0, 0.0]), ref)
    else:
        ref = np.asarray(mag, dtype=np.float64)
    north = ref - np.sum(ref * up, axis=-1, keepdims=True) * up
    nn = np.linalg.norm(north, axis=-1, keepdims=True)
    if np.any(~np.isfinite(nn)) or np.any(nn < 1e-9 * np.maximum(np.linalg.norm(ref, axis=-1, keepdims=True), 1e-300)):
        raise ValueError("magnetometer sample is zero or parallel to gravity: no heading")
    north = north / nn
    west = np.cross(up, north)
    # rows of R_earth_sensor are the earth axes expressed in sensor coordinates
    r = np.stack([north, west, up], axis=-2)
    return quat_from_matrix(r)


def quat_angle_between(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Rotation angle (rad, in [0, π]) between orientations; ``q`` and ``-q`` are equal."""
    e = quat_mul(quat_conj(quat_normalize(p)), quat_normalize(q))
    # atan2 of the vector and scalar parts: accurate near 0 as well as near π (acos is not)
    return 2.0 * np.arctan2(np.linalg.norm(e[..., 1:], axis=-1), np.abs(e[..., 0]))
