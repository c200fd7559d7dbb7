"""Kieliba et al.'s outcome measures (§II.E.3), on joint-angle traces.

* repeatability (after Wise et al.): per DoF, the range (highest − lowest) and the standard
  deviation of the joint angle over a posture's phases, one value per phase (its mean), then
  averaged over the DoFs;
* static accuracy: absolute DoF error ``|x_optical − x_algorithm|`` (eq. 7) per grasp trial and
  DoF, and the pose error, their mean over the DoFs of a trial (eq. 8) — a trial with any DoF
  missing optically counts for the DoF errors only; grasps the paper excluded (bag, hammer) are
  left out;
* dynamic accuracy: RMS difference of the index MCP flexion over a pointing trial, averaged
  over the trials.
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["phase_means", "repeatability", "static_errors", "rmse", "recording_metrics", "metric_samples",
           "PAPER_EXCLUDED_GRASPS"]

PAPER_EXCLUDED_GRASPS = ("hook_bag", "power_hammer")


def phase_means(t: np.ndarray, x: np.ndarray, phases: list[tuple[float, float]], *, trim_s: float = 0.5) -> np.ndarray:
    """Mean of ``x`` (N, D) over each ``(start, end)`` phase, ``trim_s`` cut from both ends
    (transitions); ``(P, D)``, NaN where a phase has no finite sample."""
    out = np.full((len(phases), x.shape[1]), np.nan)
    if np.all(t[1:] >= t[:-1]):  # time series are: then each phase is one run of samples
        a = np.array([p[0] + trim_s for p in phases], dtype=np.float64)
        b = np.array([p[1] - trim_s for p in phases], dtype=np.float64)
        _run_means(x.T, np.searchsorted(t, a, side="left"), np.searchsorted(t, b, side="right"), out)
        return out
    for i, (a, b) in enumerate(phases):
        seg = x[(t >= a + trim_s) & (t <= b - trim_s)]
        ok = np.isfinite(seg)
        n = ok.sum(axis=0)
        out[i] = np.where(n > 0, np.where(ok, seg, 0.0).sum(axis=0) / np.maximum(n, 1), np.nan)
    return out


def flat_baseline(t: np.ndarray, optical: np.ndarray, flat_phases: list[tuple[float, float]]) -> np.ndarray:
    """The optical angles of the flat hand, ``(D,)``: the mean over the flat phases'
    :func:`phase_means` (each phase one vote, phases without a finite sample left out; 0 for a DoF
    never seen) — subtracted from the optical angles, so that the flat hand reads zero, as the IMU
    angles do after the anatomical calibration (eqs. 4–6)."""
    per = phase_means(t, optical, flat_phases)
    ok = np.isfinite(per)
    n = ok.sum(axis=0)
    return np.where(n > 0, np.where(ok, per, 0.0).sum(axis=0) / np.maximum(n, 1), 0.0)


@njit(cache=True, nogil=True)
def _run_means(xt, lo, hi, out):  # pragma: no cover - compiled
    """``out[p, d]``: mean of the finite ``xt[d, lo[p]:hi[p]]`` (left NaN when there is none);
    ``xt`` one series per row (the joint angles' own layout: each row contiguous)."""
    for p in range(lo.shape[0]):
        for d in range(xt.shape[0]):
            row = xt[d]
            s = 0.0
            n = 0
            for i in range(lo[p], hi[p]):
                v = row[i]
                ok = v - v == 0.0  # finite
                s += v if ok else 0.0
                n += 1 if ok else 0
            if n > 0:
                out[p, d] = s / n


def repeatability(values: np.ndarray) -> tuple[float, float, np.ndarray, np.ndarray]:
    """From per-phase values ``(P, D)``: mean over DoFs of the range and of the SD (ddof 1), and the
    per-DoF range and SD (NaN for a DoF with fewer than two phases with data)."""
    v = np.asarray(values, dtype=np.float64)
    if v.shape[0] < 2:
        raise ValueError("repeatability needs at least two phases")
    ok = np.isfinite(v)
    n = ok.sum(axis=0)
    two = n >= 2
    if not two.any():
        raise ValueError("repeatability: no DoF has two phases with data")
    rng = np.where(two, np.where(ok, v, -np.inf).max(axis=0) - np.where(ok, v, np.inf).min(axis=0), np.nan)
    mean = np.where(ok, v, 0.0).sum(axis=0) / np.maximum(n, 1)
    dev = np.where(ok, v - mean, 0.0)
    sd = np.where(two, np.sqrt((dev * dev).sum(axis=0) / np.maximum(n - 1, 1)), np.nan)
    return float(rng[two].mean()), float(sd[two].mean()), rng, sd


def static_errors(optical: np.ndarray, algorithm: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per-trial values ``(T, D)`` → absolute DoF errors ``(T, D)`` (eq. 7, NaN where optical data
    are missing) and pose errors ``(T,)`` (eq. 8, NaN for a trial with any DoF missing)."""
    err = np.abs(np.asarray(optical) - np.asarray(algorithm))
    pose = np.where(np.all(np.isfinite(err), axis=1), np.mean(np.where(np.isfinite(err), err, 0.0), axis=1), np.nan)
    return err, pose


def rmse(a: np.ndarray, b: np.ndarray) -> float:
    d = np.asarray(a) - np.asarray(b)
    d = d[np.isfinite(d)]
    if d.size == 0:
        raise ValueError("no overlapping finite samples for the RMSE")
    return float(np.sqrt(np.mean(d * d)))


def metric_samples(kind: str, t_glove: np.ndarray, events, t_optical: np.ndarray | None = None) -> np.ndarray:
    """Which IMU samples :func:`recording_metrics` reads for a recording of ``kind``: ``(N,)`` bool.
    Given only those (``t_glove[m]``, ``imu[m]``) it returns the same numbers — every sample of
    each phase it averages (repeatability, static grasps), and for the pointing the two glove
    samples around each optical instant of a trial (its interpolation); all of them for glove
    times that are not increasing; none for a kind without metrics (or a pointing without its
    optical instants)."""
    t = np.asarray(t_glove, dtype=np.float64)
    need = np.zeros(t.shape[0], dtype=bool)
    if kind in ("repeatability_flat", "repeatability_clenched", "static_grasps"):
        name = {"repeatability_flat": "flat", "repeatability_clenched": "clenched", "static_grasps": "grasp"}[kind]
        for e in events:  # phase_means trims its phases: the whole phase is more than it reads
            if e.name == name and not (kind == "static_grasps" and e.label in PAPER_EXCLUDED_GRASPS):
                need |= (t >= e.start_s) & (t <= e.end_s)
    elif kind == "circular_pointing" and t.shape[0] and t_optical is not None:
        if not np.all(t[1:] > t[:-1]):
            need[:] = True
            return need
        t_o = np.asarray(t_optical, dtype=np.float64)
        for e in events:
            if e.name == "trial":
                lo = np.searchsorted(t, t_o[(t_o >= e.start_s) & (t_o <= e.end_s)], side="right") - 1
                need[np.clip(lo, 0, t.shape[0] - 1)] = True
                need[np.clip(lo + 1, 0, t.shape[0] - 1)] = True
    return need


def recording_metrics(kind: str, joint_names, t_glove: np.ndarray, imu: np.ndarray, events,
                      optical: tuple[np.ndarray, np.ndarray, list[str]] | None = None) -> dict:
    """The Table II metrics one recording contributes, by its ``kind`` — a pure function of the
    IMU joint angles ``imu`` (N, DoFs) rad on glove time ``t_glove``, the recording's ``events``
    and, for the static grasps and the pointing, the optical reference ``(t on the glove's clock,
    angles (F, D) rad, their DoF names)``.  Degrees out; per-DoF and per-trial detail beside the
    Table II values."""
    names = list(joint_names)
    out: dict = {}
    if kind in ("repeatability_flat", "repeatability_clenched"):
        key, phase = ("repeat_flat", "flat") if kind == "repeatability_flat" else ("repeat_clenched", "clenched")
        flex_all = [j for j in names if not j.endswith("_abd")]
        # phase means of every DoF, then the columns (not the columns of every sample first)
        per = phase_means(t_glove, imu, [(e.start_s, e.end_s) for e in events if e.name == phase])
        per = per[:, [names.index(j) for j in flex_all]]
        r, s, r_dof, s_dof = repeatability(np.degrees(per))
        out[f"{key}_range_deg"], out[f"{key}_sd_deg"] = r, s
        out[f"{key}_per_dof"] = {"dofs": flex_all, "range_deg": r_dof.tolist(), "sd_deg": s_dof.tolist(),
                                 # each trial's mean, per DoF (P, D): the internal consistency's tables (ICC)
                                 "phase_means_deg": np.degrees(per).tolist()}
    elif kind == "static_grasps":
        t_o, opt, opt_dofs = optical
        # the fingers' flexion DoFs (the thumb was not analysed optically, as in the paper)
        dofs = [j for j in opt_dofs if j[0] in "IMRL" and not j.endswith("_abd")]
        trials = [e for e in events if e.name == "grasp" and e.label not in PAPER_EXCLUDED_GRASPS]
        phases = [(e.start_s, e.end_s) for e in trials]
        opt_means = phase_means(t_o, opt[:, [opt_dofs.index(d) for d in dofs]], phases)
        imu_means = phase_means(t_glove, imu, phases)[:, [names.index(d) for d in dofs]]
        err, pose = static_errors(opt_means, imu_means)
        err, pose = np.degrees(err), np.degrees(pose)
        # each grasp's values (T, D), filter and optical: the agreement between the two (ICC)
        out["static_trials"] = {"dofs": dofs, "imu_deg": np.degrees(imu_means).tolist(),
                                "optical_deg": np.degrees(opt_means).tolist()}
        out["static_dof_error_deg"] = float(np.nanmean(err)) if np.isfinite(err).any() else float("nan")
        out["static_pose_error_deg"] = float(np.nanmean(pose)) if np.isfinite(pose).any() else float("nan")
        n = np.isfinite(err).sum(axis=0)
        per_dof = np.where(n > 0, np.where(np.isfinite(err), err, 0).sum(axis=0) / np.maximum(n, 1), np.nan)
        out["static_per_dof"] = {"dofs": dofs, "error_deg": per_dof.tolist()}
        out["static_per_grasp"] = [{"label": e.label, "trial": e.trial, "pose_error_deg": p,
                                    "dof_error_deg": row.tolist()} for e, p, row in zip(trials, pose.tolist(), err)]
    elif kind == "circular_pointing":
        t_o, opt, opt_dofs = optical
        imu_on_opt = np.interp(t_o, t_glove, imu[:, names.index("I_MCP_flex")], left=np.nan, right=np.nan)
        opt_i = opt[:, opt_dofs.index("I_MCP_flex")]
        per_trial, windows = [], []
        for e in events:
            if e.name == "trial":
                sel = (t_o >= e.start_s) & (t_o <= e.end_s)
                per_trial.append(float(np.degrees(rmse(imu_on_opt[sel], opt_i[sel]))))
                windows.append((e.start_s, e.end_s))
        out["pointing_rmse_deg"] = float(np.mean(per_trial))
        out["pointing_rmse_per_trial_deg"] = per_trial
        out["pointing_trials"] = windows
    return out
