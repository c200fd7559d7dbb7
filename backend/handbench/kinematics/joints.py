"""Joint angles from segment orientations (vectorised).

Anatomical decomposition of the relative rotation ``q_rel = q_prox* ⊗ q_dist`` (both sensor→earth
after the anatomical calibration, i.e. segment→earth): the hand model's joint order, abduction
about x then flexion about z, ``R_rel = R_x(abd) R_z(flex)``, so

    flex = atan2(−R₀₁, R₀₀),   abd = atan2(−R₁₂, R₂₂).

It does not depend on the global heading of the two segments as long as both segments' estimates
share one earth frame.  (Kieliba et al. used the difference of roll angles instead; see the
evaluation pipeline for that variant.)
"""

from __future__ import annotations

import numpy as np

from handbench.kinematics.quaternion import quat_conj, quat_mul, quat_to_matrix

__all__ = ["flexion_abduction", "JOINT_CHAIN"]

#: proximal and distal sensor of each DoF (the hand unit a finger's MCP is measured against)
JOINT_CHAIN = {
    **{f"{f}_MCP_flex": (h, f"{f}_PRX") for f, h in (("I", "H_IM"), ("M", "H_IM"), ("R", "H_RL"), ("L", "H_RL"))},
    **{f"{f}_MCP_abd": (h, f"{f}_PRX") for f, h in (("I", "H_IM"), ("M", "H_IM"), ("R", "H_RL"), ("L", "H_RL"))},
    **{f"{f}_PIP": (f"{f}_PRX", f"{f}_INT") for f in "IMRL"},
    **{f"{f}_DIP": (f"{f}_INT", f"{f}_DST") for f in "IMRL"},
    "T_CMC_flex": ("H_T", "T_MCP"), "T_CMC_abd": ("H_T", "T_MCP"),
    "T_MCP": ("T_MCP", "T_PRX"), "T_IP": ("T_PRX", "T_DST"),
}


def flexion_abduction(q_prox: np.ndarray, q_dist: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Flexion and abduction (rad) of the joint between two segments, shapes ``(..., 4)`` → ``(...)``."""
    r = quat_to_matrix(quat_mul(quat_conj(q_prox), q_dist))
    return np.arctan2(-r[..., 0, 1], r[..., 0, 0]), np.arctan2(-r[..., 1, 2], r[..., 2, 2])


def aligned_initial_orientations(acc0: np.ndarray, mag0: np.ndarray, reference: int) -> np.ndarray:
    """Initial segment→earth orientations ``(S, 4)`` for a hand whose segments are aligned (the flat
    hand at the start of a recording): tilt from each sensor's own accelerometer sample ``acc0``
    (S, 3), heading from the magnetometer of sensor ``reference`` (``mag0[reference]``), which all
    segments share while aligned.  Sensors without a magnetometer then start in the same earth
    frame as those with one, so relative rotations between them mean something."""
    from handbench.kinematics.quaternion import quat_from_acc_mag

    acc0 = np.asarray(acc0, dtype=np.float64)
    ref = np.asarray(mag0, dtype=np.float64)[reference]
    if not np.all(np.isfinite(ref)):
        raise ValueError(f"the reference sensor {reference} has no magnetometer sample")
    return quat_from_acc_mag(acc0, np.broadcast_to(ref, acc0.shape))
