"""``chain`` — the whole glove fused with the hand's joint constraints (beyond the paper).

Kieliba et al. (Discussion) expect that Kortier et al.'s use of "biomechanical constraints ...
would likely perform better" than their per-sensor filters.  On their glove 10 of the 18 sensors
(proximal and intermediate phalanges) have no magnetometer, so a per-sensor filter's heading of
those segments drifts, and a magnetic disturbance at a fingertip turns its heading.  ``chain``
estimates every segment's orientation of a recording at once:

1. **Tilt core, per segment.**  Each sensor's 6D orientation (gyroscope + accelerometer, gyro
   bias estimated at rest and in motion) from VQF (Laidig & Seel 2023, its authors' ``vqf``
   package) with the time constant τ_acc — the tilt is drift-free, the heading about the vertical
   is each segment's own unknown, slowly drifting offset δ_s:  ``q_s = R_z(δ_s) ⊗ q6_s``.  At the
   first sample every q6 is turned onto the pipeline's aligned initial orientation, so δ_s(0) = 0.
2. **The headings δ_s, jointly**, by a complementary update at every gyro sample (a first-order
   low-pass towards each measurement, its time constant the gain's), from three kinds of evidence:

   * *magnetometer* (only sensors that have one, only while the field is undisturbed): the
     heading ``δ_mag = −atan2(m_y, m_x)`` of the field ``m = q6 ⊗ m_s ⊗ q6*`` in the earth frame
     (NWU: x magnetic north, as the initial orientations take it); accepted while its norm and
     dip stay within ``mag_norm_tol`` and ``mag_dip_tol_deg`` of the sensor's own over the first
     2 s — VQF's rejection idea (norm and dip against the calibrated field) — time constant τ_mag;
   * *1-DoF hinges* (PIP, DIP, the thumb's MCP and IP: flexion about the segments' common z axis,
     ``shared/hand_model.json``): the joint axis is one line in the earth frame,
     ``R_p z = R_d z`` (with the distal segment's rest rotation: ``R_p R_rest z``).  Both axes'
     horizontal projections give the relative heading ``δ_d − δ_p`` directly — Laidig, Schauer &
     Seel (ICORR 2017), "Exploiting kinematic constraints to compensate magnetic disturbances when
     calculating joint angles of approximate hinge joints": there as a windowed optimisation,
     here in its recursive form — weighted by the product of the projections' lengths (an axis
     near the vertical says nothing about heading); time constant τ_joint;
   * *2-DoF joints* (the fingers' MCP, the thumb's CMC): with ``R_rel = R_x(abd) R_z(flex)``
     (:mod:`handbench.kinematics.joints`) the abduction axis x is fixed in the proximal segment and
     the flexion axis z in the distal one, and the two stay perpendicular:
     ``e(Δ) = (R_p x) · R_z(Δ) (R_d z) = 0`` with ``Δ = δ_d − δ_p`` (Laidig, Lehmann, Bégin & Seel
     2019, magnetometer-free tracking of 2-DoF joints, their constraint).  ``e`` is
     ``C cos Δ + S sin Δ + a_z b_z``; a gradient step on ``e²/2`` (``∂e/∂Δ = −C sin Δ + S cos Δ``)
     keeps the estimate in the basin it starts in (the aligned start is right), and the step's
     size is the constraint's information ``(∂e/∂Δ)²``: none when the joint is still in one DoF.

   Each relative correction is shared equally by the joint's two segments; the magnetometers
   anchor the whole hand, so a finger whose fingertip field is disturbed keeps the hand's heading
   through its MCP and the hinges, and a phalanx without a magnetometer gets the fingertip's and
   the hand's through them.

What it assumes: the segments' z axes are the joints' flexion axes (the anatomical calibration,
eqs. 4–6, makes them so — its error enters the constraints), the joints are ideal hinges and
universal joints (skin and the glove's slip make them approximate: the time constants average
it out), and the hand starts flat (the aligned initial orientations).  Where it fails: a joint
that stays still in one DoF gives no heading evidence (the estimate then holds, drifting with the
gyro's residual bias); a sensor that is not in the hand model's chain is its tilt core plus its
own magnetometer.  The hand model's joint ranges are not used as constraints.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from handbench.filters._common import FilterResult, prepare_inputs
from handbench.filters.registry import check_gains, gain
from handbench.filters.vqf_filter import _hold, _twist_z
from handbench.kinematics.frames import EarthFrame, convert_earth_frame
from handbench.kinematics.quaternion import quat_conj, quat_mul, quat_rotate

__all__ = ["ChainParams", "chain", "constraints"]

#: the first seconds over which each magnetometer's undisturbed field (norm, dip) is taken
_REFERENCE_S = 2.0
HINGE, UNIVERSAL = 0, 1


@dataclass(frozen=True)
class ChainParams:
    """Settings of the hand-chain fusion (module docstring).

    Attributes
    ----------
    tau_acc:
        Time constant of each segment's tilt correction (VQF's τ_acc), s.  3.0.
    tau_mag:
        Time constant of the magnetometer heading correction, s.  9.0 (VQF's τ_mag).
    tau_joint:
        Time constant of the joint constraints' heading correction, s.  1.0.
    mag_norm_tol:
        The field's norm may differ from the sensor's undisturbed one by this fraction.  0.1.
    mag_dip_tol_deg:
        The field's dip may differ from the sensor's undisturbed one by this much, °.  5.
    """

    # the optimiser's grid: the heading's two time constants (9 points); τ_acc stays VQF's
    tau_acc: float = gain(3.0, label="τ_acc (tilt correction time constant)", unit="s", lo=0.1, hi=30.0, scale="log",
                          accepts=(0.0, 1e4), open_low=True)
    tau_mag: float = gain(9.0, label="τ_mag (magnetometer heading time constant)", unit="s", lo=0.3, hi=100.0,
                          scale="log", grid=(3.0, 9.0, 30.0), accepts=(0.0, 1e4), open_low=True)
    tau_joint: float = gain(1.0, label="τ_joint (joint-constraint heading time constant)", unit="s", lo=0.05,
                            hi=30.0, scale="log", grid=(0.3, 1.0, 3.0), accepts=(0.0, 1e4), open_low=True)
    mag_norm_tol: float = gain(0.1, label="accepted field norm deviation", unit="", lo=0.01, hi=0.5,
                               accepts=(0.0, 10.0), open_low=True)
    mag_dip_tol_deg: float = gain(5.0, label="accepted field dip deviation", unit="°", lo=0.5, hi=30.0,
                                  accepts=(0.0, 90.0), open_low=True)

    def __post_init__(self) -> None:
        check_gains(self)


def constraints(sensors) -> list[tuple[int, int, int, np.ndarray]]:
    """The joints between the given sensors' segments: ``(kind, proximal index, distal index,
    distal rest rotation)`` — a :data:`HINGE` for each 1-DoF joint, :data:`UNIVERSAL` for each
    2-DoF joint of :data:`~handbench.kinematics.joints.JOINT_CHAIN` whose two sensors are both there."""
    from handbench.kinematics.joints import JOINT_CHAIN
    from handbench.model.hand import load_hand_model

    m = load_hand_model()
    idx = {s: i for i, s in enumerate(sensors)}
    seg_of = {s: m.sensor_segment[i] for i, s in enumerate(m.sensor_names)}
    out, seen = [], set()
    for name, (prox, dist) in JOINT_CHAIN.items():
        if prox not in idx or dist not in idx or (prox, dist) in seen:
            continue
        seen.add((prox, dist))
        two_dof = f"{name.rsplit('_', 1)[0]}_abd" in JOINT_CHAIN
        rest = m.segment_rest[seg_of[dist]] if dist in seg_of else np.array([1.0, 0.0, 0.0, 0.0])
        out.append((UNIVERSAL if two_dof else HINGE, idx[prox], idx[dist], np.asarray(rest, dtype=np.float64)))
    return out


def _six_d(p, tau_acc: float) -> tuple[np.ndarray, np.ndarray]:
    """Each sensor's VQF 6D orientation (NWU, turned onto ``q0``'s heading) and gyro bias."""
    from vqf import VQF

    s, n, _ = p.gyr.shape
    q6 = np.empty((s, n, 4))
    bias = np.empty((s, n, 3))
    for si in range(s):
        f = VQF(p.dt, p.dt, p.dt, tauAcc=float(tau_acc), motionBiasEstEnabled=True, restBiasEstEnabled=True)
        res = f.updateBatch(np.ascontiguousarray(p.gyr[si]), _hold(p.acc[si], p.k, n))
        q = convert_earth_frame(res["quat6D"], EarthFrame.ENU, EarthFrame.NWU)
        q6[si] = quat_mul(_twist_z(quat_mul(p.q0[si], quat_conj(q[0]))), q)
        bias[si] = res["bias"]
    return q6, bias


def _core(p, tau_acc: float, sensors):
    """The tilt cores and the joints' axes in their frame: the part of a run that depends on τ_acc
    alone.  Kept with the inputs (the latest τ_acc only: a live tune of the other gains — the
    heading's time constants, the field's tolerances — reuses it and costs the heading pass)."""
    found = p._derived.get("chain_core")
    if found is not None and found[0] == (tau_acc, sensors):
        return found[1]
    n = p.gyr.shape[1]
    q6, bias = _six_d(p, tau_acc)
    joints = constraints(sensors) if sensors is not None else []
    kind = np.array([j[0] for j in joints], dtype=np.int64)
    prox = np.array([j[1] for j in joints], dtype=np.int64)
    dist = np.array([j[2] for j in joints], dtype=np.int64)
    u = np.empty((len(joints), n, 3))
    v = np.empty((len(joints), n, 3))
    z, x = np.array([0.0, 0.0, 1.0]), np.array([1.0, 0.0, 0.0])
    for e, (kd, pi, di, rest) in enumerate(joints):
        axis = quat_rotate(rest, z if kd == HINGE else x)  # in the proximal segment's frame
        u[e] = quat_rotate(q6[pi], np.broadcast_to(axis, (n, 3)))
        v[e] = quat_rotate(q6[di], np.broadcast_to(z, (n, 3)))
    core = (q6, bias, kind, prox, dist, u, v)
    p._derived["chain_core"] = ((tau_acc, sensors), core)  # one entry: replaced, never grown
    return core


def _mag_evidence(p, q6: np.ndarray, params: ChainParams) -> tuple[np.ndarray, np.ndarray]:
    """``(δ_mag, accepted)`` per sensor and accelerometer-rate sample ``(S, M)``: the field's
    heading in the tilt core's frame, and whether its norm and dip are the undisturbed ones."""
    s, m, _ = p.mag.shape
    at = np.minimum(np.arange(m) * p.k, q6.shape[1] - 1)
    heading = np.zeros((s, m))
    ok = np.zeros((s, m), bool)
    ref_n = max(1, min(m, int(round(_REFERENCE_S / (p.dt * p.k)))))
    for si in range(s):
        mag = p.mag[si]
        finite = np.all(np.isfinite(mag), axis=1)
        if not finite.any():
            continue
        me = quat_rotate(q6[si, at], np.where(finite[:, None], mag, 0.0))
        norm = np.linalg.norm(me, axis=1)
        dip = np.arctan2(-me[:, 2], np.hypot(me[:, 0], me[:, 1]))
        first = finite[:ref_n]
        if not first.any():
            continue
        n0 = float(np.median(norm[:ref_n][first]))
        d0 = float(np.median(dip[:ref_n][first]))
        heading[si] = -np.arctan2(me[:, 1], me[:, 0])
        ok[si] = (finite & (np.abs(norm / max(n0, 1e-12) - 1.0) <= params.mag_norm_tol)
                  & (np.abs(dip - d0) <= np.radians(params.mag_dip_tol_deg)) & (norm > 0))
    return heading, ok


@njit(cache=True, nogil=True, error_model="numpy")
def _wrap(a):  # pragma: no cover - compiled
    return (a + np.pi) % (2.0 * np.pi) - np.pi


@njit(cache=True, nogil=True, error_model="numpy")
def _headings(kind, prox, dist, u, v, mag_heading, mag_ok, k, g_joint, g_mag, delta):  # pragma: no cover - compiled
    """The heading offsets ``delta`` (S, N) by the recursive update of the module docstring.
    ``u``, ``v`` (E, N, 3): each joint's proximal axis (hinge: z; 2-DoF: x) and distal axis (z) in
    the tilt core's earth frame."""
    s_n, n = delta.shape
    e_n = kind.shape[0]
    d = np.zeros(s_n)
    for i in range(n):
        for e in range(e_n):
            p = prox[e]
            q = dist[e]
            rel = d[q] - d[p]
            ux, uy, uz = u[e, i, 0], u[e, i, 1], u[e, i, 2]
            vx, vy, vz = v[e, i, 0], v[e, i, 1], v[e, i, 2]
            if kind[e] == 0:  # hinge: R_z(Δ) v_h ∥ u_h
                w = np.sqrt((ux * ux + uy * uy) * (vx * vx + vy * vy))
                if w > 1e-9:
                    meas = np.arctan2(vx * uy - vy * ux, vx * ux + vy * uy)
                    step = 0.5 * g_joint * w * _wrap(meas - rel)
                    d[q] += step
                    d[p] -= step
            else:  # 2-DoF: u · R_z(Δ) v = 0
                c = ux * vx + uy * vy
                sn = uy * vx - ux * vy
                cr, sr = np.cos(rel), np.sin(rel)
                err = c * cr + sn * sr + uz * vz
                de = -c * sr + sn * cr
                step = 0.5 * g_joint * err * de
                d[q] -= step
                d[p] += step
        if i % k == 0:
            j = i // k
            if j < mag_ok.shape[1]:
                for s in range(s_n):
                    if mag_ok[s, j]:
                        d[s] += g_mag * _wrap(mag_heading[s, j] - d[s])
        for s in range(s_n):
            delta[s, i] = d[s]


def chain(gyr: np.ndarray, acc: np.ndarray, mag: np.ndarray | None = None, *, rate_hz: float,
          acc_rate_hz: float | None = None, params: ChainParams = ChainParams(), q0: np.ndarray | None = None,
          sensors=None) -> FilterResult:
    """Every segment's orientation of a whole recording at once (module docstring).  Shapes and
    conventions as :func:`handbench.filters.madgwick`; ``sensors``: the glove's sensor names in the
    inputs' order (the hand model's, :data:`~handbench.kinematics.joints.JOINT_CHAIN`) — without
    them, or for sensors outside the chain, each sensor is its tilt core and its magnetometer."""
    if not isinstance(params, ChainParams):
        raise ValueError(f"params must be ChainParams, got {type(params).__name__}")
    p = prepare_inputs(gyr, acc, mag, rate_hz=rate_hz, acc_rate_hz=acc_rate_hz, q0=q0)
    s, n, _ = p.gyr.shape
    if sensors is not None and len(sensors) != s:
        raise ValueError(f"{len(sensors)} sensor names for {s} sensors")
    q6, bias, kind, prox, dist, u, v = _core(p, params.tau_acc, tuple(sensors) if sensors is not None else None)
    heading, ok = _mag_evidence(p, q6, params)
    delta = np.empty((s, n))
    _headings(kind, prox, dist, u, v, heading, ok, p.k, min(1.0, p.dt / params.tau_joint),
              min(1.0, p.k * p.dt / params.tau_mag), delta)
    half = 0.5 * delta
    turn = np.stack([np.cos(half), np.zeros_like(half), np.zeros_like(half), np.sin(half)], axis=-1)
    q, b, r = p.finish(quat_mul(turn, q6), bias, np.full((s, n), np.nan))
    return FilterResult(quat_wxyz=q, gyr_bias_rad_s=b, residual=r, algorithm="chain", params=params,
                        estimates_bias=True)
