"""Static-interval detection for the multi-position calibration (Tedaldi et al., ICRA 2014, §IV-A):
an interval is static where the magnitude of the accelerometer's per-axis variances over a
sliding window, ``ς = ‖(var a_x, var a_y, var a_z)‖``, stays below a threshold set from the
recording's initial static period.  (The variance of the *norm* would miss slow rotations.)"""

from __future__ import annotations

import numpy as np
from scipy.ndimage import uniform_filter1d

__all__ = ["detect_static_intervals"]


def detect_static_intervals(acc: np.ndarray, rate_hz: float, *, window_s: float = 0.5,
                            init_s: float = 2.0, k: float = 8.0, min_s: float = 1.0,
                            trim_s: float = 0.2) -> list[tuple[int, int]]:
    """Static intervals ``[start, stop)`` (sample indices at ``rate_hz``) of one sensor's
    accelerometer ``(N, 3)``.  Threshold: ``k`` × the windowed variance over the first ``init_s``
    seconds (which must be static, as in Tedaldi's protocol), with a floor for a noise-free sensor."""
    acc = np.asarray(acc, dtype=np.float64)
    norm = np.linalg.norm(acc, axis=1)
    w = max(3, int(round(window_s * rate_hz)))
    mean = uniform_filter1d(acc, w, axis=0, mode="nearest")
    var = np.linalg.norm(np.maximum(uniform_filter1d(acc * acc, w, axis=0, mode="nearest") - mean * mean, 0.0), axis=1)
    n_init = int(init_s * rate_hz)
    base = float(np.median(var[w:n_init])) if n_init > 2 * w else float(np.median(var))
    thr = k * max(base, 1e-10 * float(np.median(norm)) ** 2)
    still = var < thr
    d = np.diff(np.r_[0, still.astype(np.int8), 0])
    starts, stops = np.flatnonzero(d == 1), np.flatnonzero(d == -1)
    trim = int(round(trim_s * rate_hz)) + w // 2
    out = []
    for a, b in zip(starts, stops):
        a2, b2 = a + (trim if a > 0 else 0), b - (trim if b < len(norm) else 0)
        if b2 - a2 >= min_s * rate_hz:
            out.append((int(a2), int(b2)))
    return out
