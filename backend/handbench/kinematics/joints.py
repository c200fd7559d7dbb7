"""Joint angles from segment orientations (vectorised).

Anatomical decomposition of the relative rotation ``q_rel = q_prox* ⊗ q_dist`` (both sensor→earth
after the anatomical calibration, i.e. segment→earth): the hand model's joint order, abduction
about x then flexion about z, ``R_rel = R_x(abd) R_z(flex)``, so

    flex = atan2(−R₀₁, R₀₀),   abd = atan2(−R₁₂, R₂₂).

Three methods (``imu_joint_angles(method=…)``):

* ``"relative"`` takes ``q_rel`` as the filters give it.  It trusts the two segments' headings:
  sensors without a magnetometer (the glove's proximal and intermediate phalanges) drift in
  heading, and a relative heading error δ about the vertical turns into flexion and abduction
  error wherever the joint's axes are not level.
* ``"anatomical"`` (the default) keeps the relative heading error out of the fingers' flexion.
  The tilt of each segment (from gravity) is drift-free, the relative heading is not.  A finger
  joint's flexion (MCP, PIP, DIP of the index to little finger: about z) is taken from the two
  tilts alone — the angle between the earth vertical's projections on each segment's plane ⊥ z,
  the difference of Kieliba et al.'s roll angles ``atan2(R₂₀, R₂₁)`` (the vertical in each
  segment's frame is the third row of its ``R``) — exact for a hinge whatever the headings, and
  off only to second order by an MCP's abduction (0.8° at 14° of abduction with the hand pitched
  30°: tested).  Where the flexion axis is near vertical the tilts cannot see the flexion (a tilt
  error δ gives ≈ δ / sin θ of flexion error, θ the axis' angle from the vertical); there it is
  faded into the relative decomposition's with the weight ``w = min(1, s²/s₀²)``, s the product
  of the two projections' lengths, ``s₀ = sin 10°`` (where the tilt error is amplified ×6),
  mixing unit vectors ``(cos, sin)`` of the two answers.  Abduction and the thumb's joints (whose
  flexion axes are near vertical in the flat hand and most grasps) come from the relative
  decomposition.  Pointwise, branch-free arithmetic (no trigonometry but ``atan2``), so the
  streamed Madgwick path keeps it.

  Measured against the simulator's truth (``bench/joint_methods.py``, 2 full-protocol subjects,
  mean absolute error of the fingers' flexion in the static grasps, EKF / GN+CF / Madgwick /
  VQF): at ``--realism paper`` 3.74 / 7.31 / 3.93 / 3.67° against 4.49 / 14.95 / 5.12 / 4.44°
  (``relative``) and 4.45 / 4.47 / 4.64 / 4.46° (``paper``); ideal 1.26 / 3.38 / 1.32 / 0.77°
  against 2.09 / 7.28 / 2.41 / 0.81 and 1.31 / 1.33 / 1.45 / 1.29°.  Two forms measured and
  dropped: a turn of ``q_rel`` about the vertical by the heading error a hinge or a twist-free
  MCP reveals (exact on exact joint motion, but at ``--realism paper`` its abduction was 8–40°
  off where the relative one is 6–16°, and a hinge's flexion 3–9× worse than the tilts': it
  carries the calibration's axis errors into the angle), and the tilts for the thumb (12–21° off
  where the relative decomposition is 4–7°).  GN+CF, whose phalanges drift most in heading, has
  its fingers' flexion best with ``"paper"`` (no fade to a drifting relative rotation).
* ``"paper"``: Kieliba et al.'s difference of roll angles for every joint (flexion only; see
  :func:`paper_roll`): for a finger joint the above without the fade.
* ``"opensense"`` (beyond the paper): OpenSim's ``IMUPlacer`` and orientation-tracking inverse
  kinematics on the subject's hand model — every DoF at once, least squares over all the sensors,
  with the model's joint constraints (hinges, two-DoF MCPs, no twist).  Needs the optional
  ``opensim`` package and the model and times, so it is not computed here:
  :mod:`handbench.export.opensense` (the :class:`~handbench.pipeline.Evaluator` calls it).
  Measured as above (``bench/joint_methods.py --methods anatomical opensense --stride 8``): the
  fingers' flexion at ``--realism paper`` 4.60 / 17.24 / 5.39 / 4.59°, ideal 2.16 / 8.37 / 2.70 /
  0.83° — it fits whole orientations, so the phalanges' heading drift enters as in ``"relative"``
  — but the static grasps' abduction better than the relative decomposition's (paper 5.10 / 16.68 /
  6.29 / 4.97° against 5.78 / 28.35 / 6.86 / 7.32°); ≈ 8,700× the anatomical method's CPU.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
from numba import njit

from handbench.kinematics._atan2 import atan2
from handbench.kinematics.quaternion import quat_to_matrix

__all__ = ["flexion_abduction", "imu_joint_angles", "JointPairs", "JOINT_CHAIN", "METHODS", "OPENSIM_METHODS",
           "joint_angles_kernel", "method_problem"]

#: proximal and distal sensor of each DoF (the hand unit a finger's MCP is measured against)
JOINT_CHAIN = {
    **{f"{f}_MCP_flex": (h, f"{f}_PRX") for f, h in (("I", "H_IM"), ("M", "H_IM"), ("R", "H_RL"), ("L", "H_RL"))},
    **{f"{f}_MCP_abd": (h, f"{f}_PRX") for f, h in (("I", "H_IM"), ("M", "H_IM"), ("R", "H_RL"), ("L", "H_RL"))},
    **{f"{f}_PIP": (f"{f}_PRX", f"{f}_INT") for f in "IMRL"},
    **{f"{f}_DIP": (f"{f}_INT", f"{f}_DST") for f in "IMRL"},
    "T_CMC_flex": ("H_T", "T_MCP"), "T_CMC_abd": ("H_T", "T_MCP"),
    "T_MCP": ("T_MCP", "T_PRX"), "T_IP": ("T_PRX", "T_DST"),
}
#: segment pairs whose joint has two DoFs (flexion and abduction); the others are hinges
#: the joint-angle methods (module docstring); the first is the default
METHODS = ("anatomical", "relative", "paper", "opensense")
#: the methods solved by OpenSim (:mod:`handbench.export.opensense`), not by :func:`imu_joint_angles`
OPENSIM_METHODS = ("opensense",)
#: the ones that decompose the relative rotation
DECOMPOSITIONS = ("anatomical", "relative")


def flexion_abduction(q_prox: np.ndarray, q_dist: np.ndarray, rest: np.ndarray | None = None, *,
                      abduction: bool = True, mode: int = 0) -> tuple[np.ndarray, np.ndarray | None]:
    """Flexion and abduction (rad) of the joint between two segments, shapes ``(..., 4)`` → ``(...)``.

    ``rest`` (4,), if given, is the distal segment's rest rotation in the proximal frame: the
    relative rotation is then ``(q_prox ⊗ rest)* ⊗ q_dist``.  ``abduction=False`` returns
    None for the abduction.  ``mode``: :data:`RELATIVE` (the default) or :data:`TILTS` (the
    flexion from the two tilts, faded into the relative one; module docstring).  (The evaluation takes all pairs
    at once: :func:`imu_joint_angles`.)"""
    qp, qd = np.broadcast_arrays(np.asarray(q_prox, dtype=np.float64), np.asarray(q_dist, dtype=np.float64))
    shape = qp.shape[:-1]
    qs = np.ascontiguousarray(np.stack([qp.reshape(-1, 4), qd.reshape(-1, 4)]).transpose(0, 2, 1))  # (2, 4, N)
    r = np.array([1.0, 0.0, 0.0, 0.0]) if rest is None else np.asarray(rest, dtype=np.float64).reshape(4)
    out = np.empty((2, qs.shape[2]))
    joint_angles_kernel(qs, np.array([0]), np.array([1]), r[None], np.array([0]), np.array([1 if abduction else -1]),
                  np.array([mode], dtype=np.int64), out, qs.shape[2])
    return out[0].reshape(shape), out[1].reshape(shape) if abduction else None


@njit(cache=True, inline="always")
def _times(aw, ax, ay, az, rw, rx, ry, rz):  # pragma: no cover - compiled
    """``a ⊗ r``."""
    return (aw * rw - ax * rx - ay * ry - az * rz, aw * rx + ax * rw + ay * rz - az * ry,
            aw * ry - ax * rz + ay * rw + az * rx, aw * rz + ax * ry - ay * rx + az * rw)


#: the fade-out scale s₀ of the flexion from the tilts (module docstring): sin 10°
_S0_SQ = math.sin(math.radians(10.0)) ** 2

#: per-pair modes of the decomposition: the relative rotation as it is, or the flexion from the tilts
RELATIVE, TILTS = 0, 1


@njit(cache=True, inline="always", error_model="numpy")
def _decompose(pw, px, py, pz, bw, bx, by, bz, mode):  # pragma: no cover - compiled
    """Flexion and abduction of ``p* ⊗ q_dist`` (the module docstring's formulas), ``p`` the
    proximal orientation (times the distal segment's rest rotation, if it has one); with
    :data:`TILTS` the flexion from the two segments' tilts (:func:`_tilt_flexion`)."""
    # q_rel = p* ⊗ q_dist
    w = pw * bw + px * bx + py * by + pz * bz
    x = pw * bx - px * bw - py * bz + pz * by
    y = pw * by + px * bz - py * bw - pz * bx
    z = pw * bz - px * by + py * bx - pz * bw
    # the four entries of R(q_rel) the decomposition R_x(abd) R_z(flex) needs
    r00 = 1.0 - 2.0 * (y * y + z * z)
    r01 = 2.0 * (x * y - w * z)
    r12 = 2.0 * (y * z - w * x)
    r22 = 1.0 - 2.0 * (x * x + y * y)
    if mode == TILTS:
        return _tilt_flexion(pw, px, py, pz, bw, bx, by, bz, r00, -r01), atan2(-r12, r22)
    return atan2(-r01, r00), atan2(-r12, r22)


@njit(cache=True, inline="always", error_model="numpy")
def _tilt_flexion(pw, px, py, pz, bw, bx, by, bz, rc, rs):  # pragma: no cover - compiled
    """A joint's flexion from the two segments' tilts alone: the angle between the earth vertical's
    projections on each segment's plane ⊥ z (the hinge axis), i.e. the difference of Kieliba et
    al.'s roll angles, ``atan2(R₂₀, R₂₁)`` of each — exact for a hinge, whatever the headings.
    Faded into the relative decomposition's ``(rc, rs) ∝ (cos, sin)`` where the axis is near
    vertical (module docstring)."""
    cp, sp = 2.0 * (py * pz + pw * px), 2.0 * (px * pz - pw * py)  # R₂₁, R₂₀ of p
    cd, sd = 2.0 * (by * bz + bw * bx), 2.0 * (bx * bz - bw * by)  # of the distal segment
    c = cp * cd + sp * sd
    s = cp * sd - sp * cd
    obs = (cp * cp + sp * sp) * (cd * cd + sd * sd)
    wt = min(obs / _S0_SQ, 1.0)
    nr = math.sqrt(c * c + s * s)
    nr = nr if nr > 0.0 else 1.0
    nl = math.sqrt(rc * rc + rs * rs)
    nl = nl if nl > 0.0 else 1.0
    # the blend of the unit vectors (c, s)/nr and (rc, rs)/nl, scaled by nr·nl > 0 (atan2 does
    # not change): no division
    return atan2(wt * s * nl + (1.0 - wt) * rs * nr, wt * c * nl + (1.0 - wt) * rc * nr)


@njit(cache=True, inline="always", error_model="numpy")
def _pair(a, b, r, fo, ao, rotated, abduction, mode, m):  # pragma: no cover - compiled
    """One segment pair over the first ``m`` samples; ``rotated``, ``abduction`` and ``mode`` are
    constants at every call, so each combination is compiled without their branches."""
    for i in range(m):
        pw, px, py, pz = a[0, i], a[1, i], a[2, i], a[3, i]
        if rotated:
            pw, px, py, pz = _times(pw, px, py, pz, r[0], r[1], r[2], r[3])
        f, ab = _decompose(pw, px, py, pz, b[0, i], b[1, i], b[2, i], b[3, i], mode)
        fo[i] = f
        if abduction:
            ao[i] = ab


@njit(cache=True, inline="always", error_model="numpy")
def _moded(a, b, r, fo, ao, rotated, abduction, mode, m):  # pragma: no cover - compiled
    if mode == TILTS:
        _pair(a, b, r, fo, ao, rotated, abduction, TILTS, m)
    else:
        _pair(a, b, r, fo, ao, rotated, abduction, RELATIVE, m)


@njit(cache=True, nogil=True, error_model="numpy")
def joint_angles_kernel(qs, prox, dist, rest, flex_row, abd_row, mode, out, m):  # pragma: no cover - compiled
    """Every segment pair's flexion (and abduction where ``abd_row ≥ 0``) into rows of ``out``,
    for the first ``m`` samples.
    ``qs`` is component-major ``(S, 4, N)`` and ``out`` DoF-major, so every load and store in the
    inner loop has unit stride and the loop vectorises.  (An offset into ``out`` stops the
    vectorisation: 2.3× slower.)  A pair without a rest rotation skips the product with the
    identity (most pairs: 28 of the ≈ 130 operations per sample).  ``mode[k]``: the pair's
    decomposition (:data:`RELATIVE`, :data:`TILTS`)."""
    for k in range(prox.shape[0]):
        a = qs[prox[k]]
        b = qs[dist[k]]
        r = rest[k]
        fo = out[flex_row[k]]
        ao = out[max(abd_row[k], 0)]
        md = mode[k]
        rotated = not (r[0] == 1.0 and r[1] == 0.0 and r[2] == 0.0 and r[3] == 0.0)
        if abd_row[k] >= 0:
            if rotated:
                _moded(a, b, r, fo, ao, True, True, md, m)
            else:
                _moded(a, b, r, fo, ao, False, True, md, m)
        elif rotated:
            _moded(a, b, r, fo, ao, True, False, md, m)
        else:
            _moded(a, b, r, fo, ao, False, False, md, m)


def aligned_initial_orientations(acc0: np.ndarray, mag0: np.ndarray, references) -> np.ndarray:
    """Initial segment→earth orientations ``(S, 4)`` for a hand whose segments are aligned (the flat
    hand at the start of a recording): tilt from each sensor's own accelerometer sample ``acc0``
    (S, 3), heading from the magnetometer sample of sensor ``references[i]`` (``mag0``, NaN rows for
    sensors without one) — a sensor with a magnetometer uses its own, one without borrows it from a
    segment aligned with it.  Sensors without a magnetometer then start in the same earth frame as
    those with one, so relative rotations between them mean something.  ``references`` may be one
    index for all."""
    from handbench.kinematics.quaternion import quat_from_acc_mag

    acc0 = np.asarray(acc0, dtype=np.float64)
    mag0 = np.asarray(mag0, dtype=np.float64)
    refs = np.broadcast_to(np.asarray(references), (acc0.shape[0],))
    ref = mag0[refs]
    if not np.all(np.isfinite(ref)):
        raise ValueError("a reference sensor has no magnetometer sample")
    return quat_from_acc_mag(acc0, ref)


def heading_references(sensors, has_mag) -> list[int]:
    """For each sensor, the sensor whose magnetometer gives its initial heading: its own if it has
    one, else its digit's distal phalanx (aligned with it while the hand lies flat), else the first
    hand unit with one."""
    idx = {s: i for i, s in enumerate(sensors)}
    fallback = next(i for i, s in enumerate(sensors) if s.startswith("H_") and has_mag[i])
    out = []
    for i, s in enumerate(sensors):
        if has_mag[i]:
            out.append(i)
            continue
        dst = f"{s[0]}_DST"
        out.append(idx[dst] if s[0] in "TIMRL" and s[1] == "_" and dst in idx and has_mag[idx[dst]] else fallback)
    return out


# segment frame → the frame whose x is the flexion axis (x' = z, y' = x, z' = y)
_P = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]])


def paper_roll(q_seg: np.ndarray) -> np.ndarray:
    """The roll angle of Kieliba et al.'s flexion (rad): the first angle of the ZYX Euler
    decomposition of the segment's orientation in the frame whose x axis is the flexion axis."""
    r = quat_to_matrix(q_seg) @ _P
    return np.arctan2(r[..., 2, 1], r[..., 2, 2])


@dataclass(frozen=True)
class JointPairs:
    """The anatomical decomposition's work list: each segment pair once (MCP flexion and abduction
    share one) as sensor indices ``prox``, ``dist``, the distal rest rotations ``rest`` (P, 4) and
    the rows of a DoF-major ``(n_joints + 1, N)`` array its flexion and abduction (−1: none) go
    to — a pair asked only for its abduction writes its flexion into the spare last row; ``mode``
    its decomposition (:data:`TILTS` for a finger joint with ``"anatomical"``, else
    :data:`RELATIVE`)."""
    prox: np.ndarray
    dist: np.ndarray
    rest: np.ndarray
    flex_row: np.ndarray
    abd_row: np.ndarray
    mode: np.ndarray
    n_joints: int

    @classmethod
    def of(cls, sensors, joint_names, rest: dict[str, np.ndarray] | None = None, *,
           method: str = "anatomical") -> JointPairs:
        if method not in DECOMPOSITIONS:
            raise ValueError(f"a decomposition is one of {DECOMPOSITIONS}, got {method!r}")
        idx = {s: i for i, s in enumerate(sensors)}
        pairs: dict[tuple[str, str], list[int]] = {}
        for j, name in enumerate(joint_names):
            prox, dist = JOINT_CHAIN[name]
            if prox in idx and dist in idx:
                rows = pairs.setdefault((prox, dist), [-1, -1])
                rows[1 if name.endswith("_abd") else 0] = j
        n_j = len(joint_names)
        one = np.array([1.0, 0.0, 0.0, 0.0])
        return cls(prox=np.array([idx[p] for p, _ in pairs], dtype=np.int64),
                   dist=np.array([idx[d] for _, d in pairs], dtype=np.int64),
                   rest=np.array([np.asarray((rest or {}).get(d, one), dtype=np.float64).reshape(4) for _, d in pairs]).reshape(-1, 4),
                   flex_row=np.array([r[0] if r[0] >= 0 else n_j for r in pairs.values()], dtype=np.int64),
                   abd_row=np.array([r[1] for r in pairs.values()], dtype=np.int64),
                   mode=np.array([TILTS if method == "anatomical" and d[0] in "IMRL" else RELATIVE
                                  for _, d in pairs], dtype=np.int64), n_joints=n_j)

    def empty(self, n: int) -> np.ndarray:
        """The DoF-major output for ``n`` samples, NaN where no pair writes."""
        return np.full((self.n_joints + 1, n), np.nan)

    def compute(self, qs: np.ndarray, out: np.ndarray) -> None:
        """The angles of component-major orientations ``qs`` (S, 4, N) into ``out``."""
        joint_angles_kernel(qs, self.prox, self.dist, self.rest, self.flex_row, self.abd_row, self.mode, out, qs.shape[2])

    def halves(self) -> tuple[JointPairs, JointPairs]:
        """The pairs in two alternating halves, whose angles two threads compute side by side
        (each writes rows of its own; a pair asked only for its abduction writes its flexion into
        the spare last row, which both may — it is dropped)."""
        return tuple(replace(self, prox=self.prox[i::2].copy(), dist=self.dist[i::2].copy(),
                                         rest=self.rest[i::2].copy(), flex_row=self.flex_row[i::2].copy(),
                                         abd_row=self.abd_row[i::2].copy(), mode=self.mode[i::2].copy())
                     for i in (0, 1))

    def unwritten_rows(self) -> np.ndarray:
        """The rows of the DoF-major output no pair writes (NaN in :meth:`empty`)."""
        rows = np.ones(self.n_joints + 1, bool)
        rows[self.flex_row] = False
        rows[self.abd_row[self.abd_row >= 0]] = False
        rows[self.n_joints] = True  # the spare row: written or not, it is dropped
        return np.flatnonzero(rows)

    def angles(self, out: np.ndarray) -> np.ndarray:
        """``(N, n_joints)``: the caller's view of ``out``."""
        return out[:self.n_joints].T


def imu_joint_angles(q: np.ndarray, sensors: tuple[str, ...] | list[str], joint_names: tuple[str, ...],
                     method: str = "anatomical", rest: dict[str, np.ndarray] | None = None) -> np.ndarray:
    """Joint angles ``(N, len(joint_names))`` (rad) from segment orientations ``q`` (S, N, 4).

    ``method`` (module docstring): ``"anatomical"`` — the fingers' flexion from the segments' tilts
    (independent of their headings wherever the flexion axis is not near vertical), abduction and
    the thumb from the decomposition of the relative rotation; ``"relative"`` — that decomposition
    for every DoF; ``"paper"`` — the difference of the roll angles of the
    two segments (flexion only — abduction columns are NaN, as the paper reported none), wrapped to
    (−π, π].  ``rest`` maps a distal sensor to its segment's rest rotation in the proximal
    segment's frame (the thumb metacarpal's in the hand model), which the decompositions remove
    first."""
    if method not in METHODS:
        raise ValueError(f"method must be one of {', '.join(METHODS)}, got {method!r}")
    if method in OPENSIM_METHODS:
        raise ValueError(f"{method!r} needs the hand model and the times: handbench.export.opensense")
    idx = {s: i for i, s in enumerate(sensors)}
    if method in DECOMPOSITIONS:
        spec = JointPairs.of(sensors, joint_names, rest, method=method)
        out = spec.empty(q.shape[1])
        if spec.prox.size:
            spec.compute(np.ascontiguousarray(np.asarray(q, dtype=np.float64).transpose(0, 2, 1)), out)  # no copy if q is a view of (S, 4, N)
        return spec.angles(out)
    out = np.full((q.shape[1], len(joint_names)), np.nan)
    roll: dict[str, np.ndarray] = {}
    for j, name in enumerate(joint_names):
        prox, dist = JOINT_CHAIN[name]
        if prox not in idx or dist not in idx or name.endswith("_abd"):
            continue
        for s in (prox, dist):
            if s not in roll:
                roll[s] = paper_roll(q[idx[s]])
        d = roll[dist] - roll[prox]
        out[:, j] = (d + np.pi) % (2 * np.pi) - np.pi
    return out


def method_problem(method: str) -> str | None:
    """Why ``method`` cannot run here (its optional package is absent), or None."""
    if method in OPENSIM_METHODS:
        from handbench.optional import require_opensim

        try:
            require_opensim()
        except ImportError as e:
            return f"the joint-angle method {method!r} needs OpenSim: {e}"
    return None


def unmeasured_dofs(bridged: np.ndarray, sensors, joint_names, longest: int) -> np.ndarray | None:
    """``(N, DoFs)`` True where a DoF's proximal or distal sensor (:data:`JOINT_CHAIN`) is in a gap
    of its gyro stream longer than ``longest`` samples — ``bridged`` ``(S, N)`` True where a sample
    was missing and bridged for the filters, whose orientation there is the gyro's guess — or None
    when no gap is that long."""
    from handbench.io.stream import missing_runs  # the one import up into io: how a stream's gaps are found is io's

    long_gap = np.zeros_like(bridged, dtype=bool)
    for si in range(long_gap.shape[0]):  # per sensor, over its runs of bridged samples
        for a, b in missing_runs(~bridged[si]):
            if b - a > longest:
                long_gap[si, a:b] = True
    if not long_gap.any():
        return None
    idx = {s: i for i, s in enumerate(sensors)}
    out = np.zeros((long_gap.shape[1], len(joint_names)), bool)
    for j, name in enumerate(joint_names):
        for sensor in JOINT_CHAIN[name]:
            if sensor in idx:
                out[:, j] |= long_gap[idx[sensor]]
    return out
