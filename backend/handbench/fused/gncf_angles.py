"""Joint angles straight from GN+CF, one block of samples at a time (a fused kernel, as
:mod:`handbench.fused.madgwick_angles` for Madgwick): each block of
:data:`~handbench.filters._lanes.BLOCK` gyro steps is filtered (:func:`handbench.filters.gncf.advance`),
laid out component-major in a small buffer and decomposed into joint angles while it is still in
the L1 cache.  The arithmetic is that of :func:`~handbench.filters.gncf.gncf` followed by
:func:`~handbench.kinematics.joints.imu_joint_angles`: the same bits (tested).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from handbench.filters._common import Prepared
from handbench.filters._lanes import BLOCK, CAP, Part, lanes, sample_blocks, store_block
from handbench.filters.gncf import GNCFParams, advance, gains, gncf, initial_state
from handbench.fused import filter_then_angles
from handbench.fused._block import angle_buffers, decompose
from handbench.kinematics.joints import JointPairs

__all__ = ["gncf_joint_angles", "gncf_part"]


def gncf_joint_angles(p: Prepared, params: GNCFParams, pairs: JointPairs, at: np.ndarray | None = None) -> np.ndarray:
    """Joint angles ``(N, n_joints)`` (rad, NaN where no pair gives one) of the GN+CF
    orientations of prepared inputs — without the orientations; with ``at`` (increasing sample
    indices), only at those samples: ``(len(at), n_joints)``, the same bits as there among all."""
    if not isinstance(params, GNCFParams):
        raise ValueError(f"params must be GNCFParams, got {type(params).__name__}")
    ln = lanes(p)
    at, starts = sample_blocks(ln.gyr.shape[0], at)
    if not pairs.prox.size:
        return pairs.angles(pairs.empty(at.shape[0]))
    if ln.src.size > CAP:
        return filter_then_angles(gncf, p, params, pairs, at)
    out = np.empty((pairs.n_joints + 1, at.shape[0]))  # every row written: rows no pair gives, NaN
    _kernel(ln.gyr, ln.acc, ln.mag, ln.q0, ln.pos, ln.n_mag, gains(params, p), at, starts, pairs.prox, pairs.dist,
            pairs.rest, pairs.flex_row, pairs.abd_row, pairs.mode, out)
    return pairs.angles(out)


@njit(cache=True, nogil=True, error_model="numpy")
def _kernel(gyr, acc, mag, q0, pos, n_mag, c, at, starts, prox, dist, rest, flex_row, abd_row, mode, out):  # pragma: no cover - compiled
    """Block by block: filtered, the kept steps (``at[starts[b]:starts[b + 1]]``) turned
    component-major, decomposed and stored."""
    n, _, n_lanes = gyr.shape
    st = initial_state(q0)
    qb = np.empty((BLOCK, 4, n_lanes))  # a block as the filter leaves it: lane-major
    rb = np.empty((BLOCK, n_lanes))  # the residuals' place (not written: the angles do not need them)
    qc, ob, sens = angle_buffers(pos.shape[0], out.shape[0])
    for b in range(starts.shape[0] - 1):
        i0 = b * BLOCK
        advance(gyr, acc, mag, acc.shape[0], n_mag, c, st, i0, min(i0 + BLOCK, n), 0, 0, qb, rb, False)
        decompose(qb, i0, at, starts[b], starts[b + 1], sens, pos, qc, ob, prox, dist, rest, flex_row, abd_row, mode, out)


def gncf_part(p: Prepared, params: GNCFParams, part: Part, at: np.ndarray, starts: np.ndarray, q: np.ndarray) -> None:
    """The orientations of one :class:`~handbench.filters._lanes.Part` of the lanes at the steps
    ``at`` (:func:`~handbench.filters._lanes.sample_blocks`) into the rows ``q[part.sens]`` of a
    component-major ``(S, 4, len(at))`` buffer — the first half of the two-thread form of
    :func:`gncf_joint_angles` (:func:`handbench.fused.two_threads`); the same bits."""
    ln = part.lanes
    _quats(ln.gyr, ln.acc, ln.mag, ln.q0, part.sens, part.lane, ln.n_mag, gains(params, p), at, starts, q)


@njit(cache=True, nogil=True, error_model="numpy")
def _quats(gyr, acc, mag, q0, sens, lane, n_mag, c, at, starts, q):  # pragma: no cover - compiled
    n, _, n_lanes = gyr.shape
    st = initial_state(q0)
    qb = np.empty((BLOCK, 4, n_lanes))
    rb = np.empty((BLOCK, n_lanes))  # the residuals' place (not written: the angles do not need them)
    for b in range(starts.shape[0] - 1):
        i0 = b * BLOCK
        advance(gyr, acc, mag, acc.shape[0], n_mag, c, st, i0, min(i0 + BLOCK, n), 0, 0, qb, rb, False)
        store_block(qb, i0, at, starts[b], starts[b + 1], 0, sens, lane, q)
