"""Joint angles from markers (Kieliba et al. §II.E.1).

Hand frames IM and RL from each hand unit's three markers: x perpendicular to their plane
(pointing out of the back of the hand), y from marker 1 to marker 2, z = x × y.  Each finger
segment is the vector from its sensor's marker 1 to marker 2.  In the hand frame, flexion is
measured in the sagittal (x–y) plane and abduction in the coronal (y–z) plane:
``flex(v) = atan2(−v_x, v_y)`` (positive palmar), ``abd(v) = atan2(v_z, v_y)`` (positive radial).
A joint's flexion is the difference of the flexions of its two segments (the hand's own y for the
MCP); angles measured with the hand flat are the baseline, subtracted from every other posture.
The fingers' 16 DoFs only: the paper did not analyse the thumb optically (marker visibility).
"""

from __future__ import annotations

import numpy as np

__all__ = ["OPTICAL_DOFS", "hand_frame", "vector_angles", "optical_joint_angles", "on_model_dofs"]

OPTICAL_DOFS = tuple(f"{f}_{j}" for f in "IMRL" for j in ("MCP_flex", "MCP_abd", "PIP", "DIP"))
_HAND = {"I": "H_IM", "M": "H_IM", "R": "H_RL", "L": "H_RL"}


def hand_frame(m1: np.ndarray, m2: np.ndarray, m3: np.ndarray) -> np.ndarray:
    """Rotation matrices ``(F, 3, 3)`` whose rows are the hand frame's x, y, z in lab coordinates."""
    y = m2 - m1
    y /= np.linalg.norm(y, axis=-1, keepdims=True)
    x = np.cross(m2 - m1, m3 - m1)
    x /= np.linalg.norm(x, axis=-1, keepdims=True)
    z = np.cross(x, y)
    return np.stack([x, y, z], axis=-2)


def _wrap(a: np.ndarray) -> np.ndarray:
    return (a + np.pi) % (2 * np.pi) - np.pi


def vector_angles(frame: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Flexion (sagittal plane) and abduction (coronal plane) in rad of lab vectors ``v`` (F, 3)
    in the hand frames ``frame`` (F, 3, 3)."""
    h = np.einsum("fij,fj->fi", frame, v)
    return np.arctan2(-h[:, 0], h[:, 1]), np.arctan2(h[:, 2], h[:, 1])


def optical_joint_angles(points: np.ndarray, labels: list[str] | tuple[str, ...]) -> np.ndarray:
    """The 16 finger DoFs (rad, order :data:`OPTICAL_DOFS`) per frame, before baseline subtraction;
    NaN where a needed marker is missing.  ``points`` (F, M, 3) in any lab frame."""
    lab = {n: i for i, n in enumerate(labels)}

    def mk(name):
        if name not in lab:
            raise ValueError(f"marker {name} is missing from the optical data")
        return points[:, lab[name]]

    frames = {h: hand_frame(mk(f"{h}_1"), mk(f"{h}_2"), mk(f"{h}_3")) for h in ("H_IM", "H_RL")}
    out = np.full((points.shape[0], len(OPTICAL_DOFS)), np.nan)
    col = {d: i for i, d in enumerate(OPTICAL_DOFS)}
    for f in "IMRL":
        r = frames[_HAND[f]]
        ang = {s: vector_angles(r, mk(f"{f}_{s}_2") - mk(f"{f}_{s}_1")) for s in ("PRX", "INT", "DST")}
        flex = {s: a[0] for s, a in ang.items()}
        out[:, col[f"{f}_MCP_flex"]] = flex["PRX"]
        out[:, col[f"{f}_MCP_abd"]] = ang["PRX"][1]
        out[:, col[f"{f}_PIP"]] = _wrap(flex["INT"] - flex["PRX"])
        out[:, col[f"{f}_DIP"]] = _wrap(flex["DST"] - flex["INT"])  # a fist turns the tip past 180°
    return out


def on_model_dofs(angles: np.ndarray, dofs, joint_names) -> np.ndarray:
    """Optical angles ``(F, len(dofs))`` laid out on the hand model's DoFs ``(F, len(joint_names))``;
    DoFs the markers do not measure (the thumb's) are NaN."""
    out = np.full((angles.shape[0], len(joint_names)), np.nan)
    for j, d in enumerate(dofs):
        out[:, list(joint_names).index(d)] = angles[:, j]
    return out
