"""The BROAD benchmark's procedure and error metric.

From the dataset's example code (dlaidig/broad, ``example_code``): the filter runs over the whole
trial from an initial state built from the first accelerometer and magnetometer sample; its NWU
output is turned into ENU by ``[cos 45°, 0, 0, sin 45°] ⊗ q``; the error quaternion in the earth
frame is ``e = q_imu ⊗ q_opt⁻¹``; per sample, total ``2·acos|e_w|``, heading ``2·atan|e_z/e_w|``,
inclination ``2·acos√(e_w² + e_z²)``; a trial's RMSE is ``√nanmean(err²)`` over the samples where
``movement`` is true (NaN optical rows drop out).  No alignment or time shift is applied.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
from numba import njit

from handbench.kinematics.frames import EarthFrame, convert_earth_frame
from handbench.kinematics.quaternion import quat_from_matrix

__all__ = ["BroadErrors", "BroadTrialResult", "broad_errors", "broad_initial_state", "run_broad"]


@dataclass(frozen=True)
class BroadErrors:
    total_rmse_deg: float
    heading_rmse_deg: float
    inclination_rmse_deg: float


def broad_initial_state(acc: np.ndarray, mag: np.ndarray) -> np.ndarray:
    """The benchmark's initial quaternion from one acc and one mag sample (its ``quatFromAccMag``).

    It builds ``z = acc``, ``x = (z × −mag) × z``, ``y = z × x`` and takes the quaternion of the
    matrix with columns ``[x̂, ŷ, ẑ]``.  That matrix maps earth to sensor coordinates, so the result
    is the *inverse* of the sensor→earth orientation composed with a half turn about z
    (``quat_from_acc_mag(a, m) ⊗ q = [0, 0, 0, ±1]``): right only for a sensor lying flat.  It is
    reproduced as the benchmark defines it, because its published figures include the transient;
    BROAD's trials start flat and at rest, so the filter converges from it before ``movement``.
    """
    z = np.asarray(acc, dtype=np.float64)
    m = np.asarray(mag, dtype=np.float64)
    x = np.cross(np.cross(z, -m), z)
    y = np.cross(z, x)
    r = np.column_stack([x / np.linalg.norm(x), y / np.linalg.norm(y), z / np.linalg.norm(z)])
    return quat_from_matrix(r)


def broad_errors(q_nwu: np.ndarray, opt_quat_enu: np.ndarray, movement: np.ndarray) -> BroadErrors:
    """The benchmark's total/heading/inclination RMSE in degrees (see the module docstring)."""
    q = np.asarray(q_nwu, dtype=np.float64)
    opt = np.asarray(opt_quat_enu, dtype=np.float64)
    mv = np.asarray(movement, dtype=bool).reshape(-1)
    if q.ndim != 2 or q.shape[1] != 4 or opt.shape != q.shape or mv.shape != q.shape[:1]:
        raise ValueError(f"broad_errors needs (N, 4) estimates, (N, 4) references and (N,) movement flags, got "
                         f"{q.shape}, {opt.shape} and {mv.shape}")
    sums, counts = _squared_error_sums(q, opt, mv, _NWU_TO_ENU)
    if np.any(counts == 0):
        raise ValueError("no movement sample has optical reference data")
    rmse = np.degrees(np.sqrt(sums / counts))
    return BroadErrors(total_rmse_deg=float(rmse[0]), heading_rmse_deg=float(rmse[1]),
                       inclination_rmse_deg=float(rmse[2]))


#: NWU → ENU, the ``[cos 45°, 0, 0, sin 45°] ⊗ q`` of the benchmark (:func:`convert_earth_frame`'s own)
_NWU_TO_ENU = convert_earth_frame(np.array([1.0, 0.0, 0.0, 0.0]), EarthFrame.NWU, EarthFrame.ENU)


@njit(cache=True, nogil=True, error_model="numpy")
def _squared_error_sums(q, opt, movement, r):  # pragma: no cover - compiled
    """One pass over a trial: per error (total, heading, inclination) the sum of its squares and
    how many there are over the ``movement`` samples where it is defined (NaN optical rows, and a
    heading of 0/0, drop out as in ``nanmean``).  The module docstring's formulas, sample by sample."""
    sums = np.zeros(3)
    counts = np.zeros(3)
    rw, rx, ry, rz = r[0], r[1], r[2], r[3]
    for i in range(q.shape[0]):
        if not movement[i]:
            continue
        qw, qx, qy, qz = q[i, 0], q[i, 1], q[i, 2], q[i, 3]
        # q_imu = r ⊗ q (NWU → ENU), normalised
        aw = rw * qw - rx * qx - ry * qy - rz * qz
        ax = rw * qx + rx * qw + ry * qz - rz * qy
        ay = rw * qy - rx * qz + ry * qw + rz * qx
        az = rw * qz + rx * qy - ry * qx + rz * qw
        na = math.sqrt(aw * aw + ax * ax + ay * ay + az * az)
        aw, ax, ay, az = aw / na, ax / na, ay / na, az / na
        ow, ox, oy, oz = opt[i, 0], opt[i, 1], opt[i, 2], opt[i, 3]
        no = math.sqrt(ow * ow + ox * ox + oy * oy + oz * oz)
        ow, ox, oy, oz = ow / no, -ox / no, -oy / no, -oz / no  # q_opt⁻¹
        # e = q_imu ⊗ q_opt⁻¹, normalised
        ew = aw * ow - ax * ox - ay * oy - az * oz
        ex = aw * ox + ax * ow + ay * oz - az * oy
        ey = aw * oy - ax * oz + ay * ow + az * ox
        ez = aw * oz + ax * oy - ay * ox + az * ow
        ne = math.sqrt(ew * ew + ex * ex + ey * ey + ez * ez)
        ew, ez = ew / ne, ez / ne
        cw = abs(ew)
        cw = 1.0 if cw > 1.0 else cw  # clipped to 1; NaN stays NaN (not min/max: they would drop it)
        cwz = math.sqrt(ew * ew + ez * ez)
        cwz = 1.0 if cwz > 1.0 else cwz
        total = 2.0 * math.acos(cw)
        heading = 2.0 * math.atan(abs(ez / ew))
        incl = 2.0 * math.acos(cwz)
        if total == total:
            sums[0] += total * total
            counts[0] += 1.0
        if heading == heading:
            sums[1] += heading * heading
            counts[1] += 1.0
        if incl == incl:
            sums[2] += incl * incl
            counts[2] += 1.0
    return sums, counts


# ---- the benchmark over trials ----------------------------------------------------------------
_THREADS = 2  # the machine's cores
_AHEAD = 4  # trials in flight at most

@dataclass(frozen=True)
class BroadTrialResult:
    name: str
    total_rmse_deg: float
    heading_rmse_deg: float
    inclination_rmse_deg: float


def run_broad(paths: Sequence[str | Path], filter_name: str, overrides: dict[str, object] | None = None,
              *, progress: Callable[[str], None] | None = None) -> dict:
    """Run one filter over BROAD trials exactly as the benchmark does.

    Initial state from the first acc/mag sample (the benchmark's construction), every sample an
    update at the trial's rate, NWU output turned into ENU, errors over the ``movement`` samples.
    Returns ``{"filter", "params", "trials": [...], "mean_total_rmse_deg"}``.
    """
    from concurrent.futures import ThreadPoolExecutor

    from handbench.filters import make_params, spec
    from handbench.io.broad import check_broad_path, read_broad

    params = make_params(filter_name, overrides)
    if spec(filter_name).whole_hand:
        raise ValueError(f"{filter_name} fuses a whole glove's sensors with the hand's joint constraints; a BROAD "
                         f"trial is one sensor (use it with a session: handbench evaluate)")
    fn = spec(filter_name).run
    paths = [check_broad_path(p) for p in paths]  # a missing file or a wrong kind fails before the work

    def one(path) -> BroadTrialResult:
        t = read_broad(path)
        q0 = broad_initial_state(t.acc_m_s2[0], t.mag_uT[0])
        out = fn(t.gyr_rad_s, t.acc_m_s2, t.mag_uT, rate_hz=t.rate_hz, params=params, q0=q0)
        return BroadTrialResult(name=t.name, **asdict(broad_errors(out.quat_wxyz, t.opt_quat_enu, t.movement)))

    results = []
    # trials on two threads, each read (inflated), filtered and scored: the inflating and the
    # compiled kernels release the interpreter, so both cores work; a few trials ahead at most
    # (memory: a BROAD trial is ≈ 7 MB), the results in the files' order
    with ThreadPoolExecutor(max_workers=_THREADS, thread_name_prefix="handbench-broad") as pool:
        ahead = [pool.submit(one, p) for p in paths[:_AHEAD]]
        try:
            for i in range(len(paths)):
                r = ahead.pop(0).result()
                if i + _AHEAD < len(paths):
                    ahead.append(pool.submit(one, paths[i + _AHEAD]))
                results.append(r)
                if progress is not None:
                    progress(r.name)
        finally:
            for f in ahead:
                f.cancel()
    mean_total = sum(r.total_rmse_deg for r in results) / len(results)
    return {
        "filter": filter_name,
        "params": asdict(params),
        "trials": [asdict(r) for r in results],
        "mean_total_rmse_deg": mean_total,
    }
