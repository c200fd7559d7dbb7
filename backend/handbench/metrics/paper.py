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

__all__ = ["phase_means", "repeatability", "static_errors", "rmse", "PAPER_EXCLUDED_GRASPS"]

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
