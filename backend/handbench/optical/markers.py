"""Marker trajectories as the paper prepares them (§II.B.2, §II.E.1): gaps shorter than 20 frames
filled with a cubic spline, a 4th-order zero-phase Butterworth low-pass (1.5 Hz for static poses,
3 Hz for the pointing task), and the frames where every finger marker is visible."""

from __future__ import annotations

import numpy as np
from scipy.interpolate import CubicSpline
from scipy.signal import butter, sosfiltfilt

__all__ = ["fill_gaps", "lowpass", "visible_frames", "prepare_markers"]


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    d = np.diff(np.r_[0, mask.astype(np.int8), 0])
    return list(zip(np.flatnonzero(d == 1), np.flatnonzero(d == -1)))


def fill_gaps(points: np.ndarray, max_gap: int = 20) -> np.ndarray:
    """Fill gaps of fewer than ``max_gap`` frames with a cubic spline through each marker's visible
    frames; longer gaps (and gaps at the ends) stay NaN.  ``points`` (F, M, 3)."""
    p = np.array(points, dtype=np.float64, copy=True)
    f = np.arange(p.shape[0])
    for m in range(p.shape[1]):
        miss = np.isnan(p[:, m, 0])
        if not miss.any() or miss.all():
            continue
        seen = ~miss
        if seen.sum() < 4:
            continue
        spline = CubicSpline(f[seen], p[seen, m], axis=0)
        for a, b in _runs(miss):
            if b - a < max_gap and a > 0 and b < p.shape[0]:
                p[a:b, m] = spline(f[a:b])
    return p


def lowpass(points: np.ndarray, rate_hz: float, cutoff_hz: float, order: int = 4) -> np.ndarray:
    """Zero-phase Butterworth low-pass along time of every visible stretch (NaN gaps kept).
    ``order`` is the design order (filtfilt doubles the attenuation, as a zero-phase filter does)."""
    p = np.array(points, dtype=np.float64, copy=True)
    sos = butter(order, cutoff_hz, btype="low", fs=rate_hz, output="sos")
    pad = 3 * (2 * len(sos) + 1)
    for m in range(p.shape[1]):
        for a, b in _runs(~np.isnan(p[:, m, 0])):
            if b - a > pad:
                p[a:b, m] = sosfiltfilt(sos, p[a:b, m], axis=0)
            else:
                p[a:b, m] = p[a:b, m].mean(axis=0)
    return p


def visible_frames(points: np.ndarray, markers: list[int]) -> np.ndarray:
    """Frames where all of ``markers`` are visible."""
    return ~np.any(np.isnan(points[:, markers, 0]), axis=1)


def prepare_markers(points: np.ndarray, rate_hz: float, cutoff_hz: float, max_gap: int = 20) -> np.ndarray:
    return lowpass(fill_gaps(points, max_gap), rate_hz, cutoff_hz)
