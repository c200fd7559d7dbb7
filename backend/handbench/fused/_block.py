"""The joint-angle half of a fused kernel's block, shared by the filters' kernels
(:mod:`handbench.fused.madgwick_angles` and its siblings): a block's kept steps turned
component-major, decomposed and stored."""

from __future__ import annotations

import numpy as np
from numba import njit

from handbench.filters._lanes import BLOCK, store_block
from handbench.kinematics.joints import joint_angles_kernel

__all__ = ["angle_buffers", "decompose"]


@njit(cache=True, inline="always")
def angle_buffers(n_sensors, n_rows):  # pragma: no cover - compiled
    """``(qc, ob, sens)``: a block's kept steps as the joint angles read them (component-major),
    their angles (written at an offset into the output, the joint-angle loop would not vectorise;
    rows no pair writes stay NaN), and every sensor's index."""
    return np.empty((n_sensors, 4, BLOCK)), np.full((n_rows, BLOCK), np.nan), np.arange(n_sensors)


@njit(cache=True, inline="always", error_model="numpy")
def decompose(qb, i0, at, k0, k1, sens, pos, qc, ob, prox, dist, rest, flex_row, abd_row, mode, out):  # pragma: no cover - compiled
    """The steps ``at[k0:k1]`` of a filtered block ``qb`` (lane-major, from step ``i0``; sensor
    ``s`` at lane ``pos[s]``) decomposed into the columns ``k0:k1`` of ``out``."""
    if k1 > k0:
        store_block(qb, i0, at, k0, k1, k0, sens, pos, qc)
        joint_angles_kernel(qc, prox, dist, rest, flex_row, abd_row, mode, ob, k1 - k0)
        for r in range(out.shape[0]):
            for k in range(k1 - k0):
                out[r, k0 + k] = ob[r, k]
