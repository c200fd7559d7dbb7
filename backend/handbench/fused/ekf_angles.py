"""Joint angles straight from the EKF, one block of samples at a time (a fused kernel, as
:mod:`handbench.fused.madgwick_angles` for Madgwick): each block of
:data:`~handbench.filters._lanes.BLOCK` gyro steps is filtered (:func:`handbench.filters.ekf.advance`),
laid out component-major in a small buffer and decomposed into joint angles while it is still in
the L1 cache.  The arithmetic is that of :func:`~handbench.filters.ekf.ekf` followed by
:func:`~handbench.kinematics.joints.imu_joint_angles`: the same bits (tested).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from handbench.filters._common import Prepared
from handbench.filters._lanes import BLOCK, CAP, Part, lanes, store_block
from handbench.filters.ekf import EKFParams, advance, ekf, gains, initial_state
from handbench.fused import filter_then_angles
from handbench.kinematics.joints import JointPairs, _joint_angles

__all__ = ["ekf_joint_angles", "ekf_part"]


def ekf_joint_angles(p: Prepared, params: EKFParams, pairs: JointPairs) -> np.ndarray:
    """Joint angles ``(N, n_joints)`` (rad, NaN where no pair gives one) of the EKF
    orientations of prepared inputs — without the orientations."""
    if not isinstance(params, EKFParams):
        raise ValueError(f"params must be EKFParams, got {type(params).__name__}")
    ln = lanes(p)
    if not pairs.prox.size:
        return pairs.angles(pairs.empty(ln.gyr.shape[0]))
    if ln.src.size > CAP:
        return filter_then_angles(ekf, p, params, pairs)
    out = np.empty((pairs.n_joints + 1, ln.gyr.shape[0]))  # every row written: rows no pair gives, NaN
    _kernel(ln.gyr, ln.acc, ln.mag, ln.q0, ln.pos, ln.n_mag, gains(params, p), pairs.prox, pairs.dist, pairs.rest,
            pairs.flex_row, pairs.abd_row, pairs.mode, out)
    return pairs.angles(out)


@njit(cache=True, nogil=True, error_model="numpy")
def _kernel(gyr, acc, mag, q0, pos, n_mag, c, prox, dist, rest, flex_row, abd_row, mode, out):  # pragma: no cover - compiled
    n, _, n_lanes = gyr.shape
    st = initial_state(q0, c)
    qb = np.empty((BLOCK, 4, n_lanes))  # a block as the filter leaves it: lane-major
    bb = np.empty((BLOCK, 3, n_lanes))  # the bias's and residuals' places (not written: the angles need neither)
    rb = np.empty((BLOCK, n_lanes))
    qc = np.empty((pos.shape[0], 4, BLOCK))  # as the joint angles read it: component-major
    ob = np.full((out.shape[0], BLOCK), np.nan)  # its angles; rows no pair writes stay NaN
    full = n - n % BLOCK
    for i0 in range(0, full, BLOCK):
        _block(gyr, acc, mag, n_mag, c, st, i0, qb, bb, rb, qc, ob, pos, prox, dist, rest, flex_row, abd_row, mode, out)
    if full < n:  # the last, short block: arrays of its own size (see madgwick_angles)
        _block(gyr, acc, mag, n_mag, c, st, full, qb, bb, rb, np.empty((pos.shape[0], 4, n - full)),
               np.full((out.shape[0], n - full), np.nan), pos, prox, dist, rest, flex_row, abd_row, mode, out)


@njit(cache=True, inline="always", error_model="numpy")
def _block(gyr, acc, mag, n_mag, c, st, i0, qb, bb, rb, qc, ob, pos, prox, dist, rest, flex_row, abd_row, mode, out):  # pragma: no cover - compiled
    """Steps ``i0 … i0 + qc.shape[2] - 1``: filtered, turned component-major, decomposed, stored."""
    m = qc.shape[2]
    advance(gyr, acc, mag, acc.shape[0], n_mag, c, st, i0, i0 + m, 0, 0, qb, bb, rb, False)
    for s in range(qc.shape[0]):
        lane = pos[s]
        for j in range(4):
            for i in range(m):
                qc[s, j, i] = qb[i, j, lane]
    _joint_angles(qc, prox, dist, rest, flex_row, abd_row, mode, ob)
    for r in range(out.shape[0]):
        for i in range(m):
            out[r, i0 + i] = ob[r, i]


def ekf_part(p: Prepared, params: EKFParams, part: Part, q: np.ndarray) -> None:
    """The orientations of one :class:`~handbench.filters._lanes.Part` of the lanes into the rows
    ``q[part.sens]`` of a component-major ``(S, 4, N)`` buffer — the first half of the two-thread
    form of :func:`ekf_joint_angles` (:func:`handbench.fused.two_threads`); the same bits."""
    ln = part.lanes
    _quats(ln.gyr, ln.acc, ln.mag, ln.q0, part.sens, part.lane, ln.n_mag, gains(params, p), q)


@njit(cache=True, nogil=True, error_model="numpy")
def _quats(gyr, acc, mag, q0, sens, lane, n_mag, c, q):  # pragma: no cover - compiled
    n, _, n_lanes = gyr.shape
    st = initial_state(q0, c)
    qb = np.empty((BLOCK, 4, n_lanes))
    bb = np.empty((BLOCK, 3, n_lanes))  # the bias's and residuals' places (not written)
    rb = np.empty((BLOCK, n_lanes))
    for i0 in range(0, n, BLOCK):
        i1 = min(i0 + BLOCK, n)
        advance(gyr, acc, mag, acc.shape[0], n_mag, c, st, i0, i1, 0, 0, qb, bb, rb, False)
        store_block(qb, i0, i1, sens, lane, q)
