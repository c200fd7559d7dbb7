"""A skinned hand mesh generated from the hand model (so it is rigged to the 20-DoF model and scaled
to the subject's hand length by construction).

Written for handbench; it carries the project's licence (no third-party mesh is used).

* every digit segment is a capsule (a cylinder with hemispherical ends — a rounded phalanx) from its
  proximal joint along its +y axis, its radius a fraction of the hand length that tapers distally;
* the palm is a rounded slab (a superellipsoid) bound to the hand segment, spanning the metacarpals;
* one bone per segment, in the bind pose of forward kinematics at zero angles (the flat hand);
  a capsule's vertices within one radius of its proximal joint blend smoothly with the parent
  segment's bone, so joints bend like skin, not like hinged tubes.

Coordinates are the hand frame (x dorsal, y distal, z radial; metres).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from handbench.kinematics.quaternion import quat_rotate

__all__ = ["SkinnedHand", "hand_mesh"]

# capsule radius as a fraction of hand length, per digit (proximal phalanx; thumb: metacarpal)
_RADIUS = {"T": 0.04, "I": 0.033, "M": 0.034, "R": 0.032, "L": 0.028}
_TAPER = {"PRX": 1.0, "MCP": 1.1, "INT": 0.9, "DST": 0.8}  # relative to the digit's radius
# palm: centre and semi-axes (fractions of hand length), superellipsoid exponent (< 1: boxier)
_PALM_CENTRE = (0.0, 0.2, 0.0)
_PALM_AXES = (0.06, 0.215, 0.14)
_PALM_EXP = 0.35


@dataclass(frozen=True)
class SkinnedHand:
    """``vertices`` (V, 3) and ``faces`` (F, 3) in the bind pose, ``skin_weights`` (V, B) summing
    to 1 per vertex, and the bind pose of the B = 16 bones (segment order of the model)."""

    vertices: np.ndarray
    faces: np.ndarray
    skin_weights: np.ndarray
    bone_names: tuple[str, ...]
    bind_wxyz: np.ndarray  # (B, 4)
    bind_position: np.ndarray  # (B, 3)


def _capsule(radius: float, length: float, n_around: int = 14, n_cap: int = 5, n_body: int = 4):
    """A capsule along +y from 0 to ``length``: vertices (V, 3), faces (F, 3), and each vertex's
    y before stretching (for the skin weights)."""
    rings = []  # (y, ring radius)
    for k in range(n_cap + 1):  # proximal hemisphere, pole to equator
        a = -np.pi / 2 + (np.pi / 2) * k / n_cap
        rings.append((radius * np.sin(a), radius * np.cos(a)))
    for k in range(1, n_body):
        rings.append((length * k / n_body, radius))
    for k in range(n_cap + 1):  # distal hemisphere, equator to pole
        a = (np.pi / 2) * k / n_cap
        rings.append((length + radius * np.sin(a), radius * np.cos(a)))
    phi = 2 * np.pi * np.arange(n_around) / n_around
    verts = []
    for y, r in rings:
        verts.append(np.column_stack([r * np.cos(phi), np.full(n_around, y), r * np.sin(phi)]))
    v = np.concatenate(verts)
    faces = []
    n_r = len(rings)
    for i in range(n_r - 1):
        for j in range(n_around):
            a, b = i * n_around + j, i * n_around + (j + 1) % n_around
            c, d = a + n_around, b + n_around
            faces += [(a, c, b), (b, c, d)]
    return v, np.asarray(faces, dtype=np.int64)


def _palm(hand_length: float, n_u: int = 24, n_v: int = 16):
    """A superellipsoid ``|x/a|^(2/e) + |y/b|^(2/e) + |z/c|^(2/e) = 1`` around the palm centre."""
    a, b, c = (hand_length * s for s in _PALM_AXES)
    centre = hand_length * np.asarray(_PALM_CENTRE)

    def spow(t, e):
        return np.sign(t) * np.abs(t) ** e

    verts = []
    for i in range(n_v + 1):
        eta = -np.pi / 2 + np.pi * i / n_v
        for j in range(n_u):
            om = 2 * np.pi * j / n_u
            verts.append((a * spow(np.cos(eta), _PALM_EXP) * spow(np.cos(om), _PALM_EXP),
                          b * spow(np.sin(eta), _PALM_EXP),
                          c * spow(np.cos(eta), _PALM_EXP) * spow(np.sin(om), _PALM_EXP)))
    v = np.asarray(verts) + centre
    faces = []
    for i in range(n_v):
        for j in range(n_u):
            p, q = i * n_u + j, i * n_u + (j + 1) % n_u
            faces += [(p, q, p + n_u), (q, q + n_u, p + n_u)]
    return v, np.asarray(faces, dtype=np.int64)


def hand_mesh(model) -> SkinnedHand:
    """The skinned hand of a :class:`~handbench.model.hand.HandModel` (its hand length)."""
    hl = model.hand_length_m
    names = model.segment_names
    q_bind, p_bind = model.forward_kinematics(np.zeros(len(model.joints)))
    n_b = len(names)
    verts, faces, weights = [], [], []
    offset = 0

    def add(v, f, w):
        nonlocal offset
        verts.append(v)
        faces.append(f + offset)
        weights.append(w)
        offset += v.shape[0]

    pv, pf = _palm(hl)
    w = np.zeros((pv.shape[0], n_b))
    w[:, names.index("hand")] = 1.0
    add(pv, pf, w)
    for si, name in enumerate(names):
        if model.segment_parent[si] < 0:
            continue
        digit, part = name.split("_")
        radius = hl * _RADIUS[digit] * _TAPER[part]
        v_local, f = _capsule(radius, float(model.segment_length_m[si]))
        # blend with the parent over one radius either side of the proximal joint (smoothstep)
        s = np.clip((v_local[:, 1] + radius) / (2 * radius), 0.0, 1.0)
        s = s * s * (3 - 2 * s)
        w = np.zeros((v_local.shape[0], n_b))
        w[:, si] = s
        w[:, model.segment_parent[si]] += 1.0 - s
        add(quat_rotate(q_bind[si], v_local) + p_bind[si], f, w)
    return SkinnedHand(vertices=np.concatenate(verts), faces=np.concatenate(faces),
                       skin_weights=np.concatenate(weights), bone_names=tuple(names),
                       bind_wxyz=q_bind, bind_position=p_bind)
