"""Linear interpolation of sampled series at precomputed positions (compiled)."""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["lerp_columns"]


def lerp_columns(x: np.ndarray, lo: np.ndarray, w: np.ndarray, *, scale: float = 1.0) -> np.ndarray:
    """``scale · (x[:, lo] + (x[:, lo + 1] − x[:, lo]) · w)`` for series ``x`` (D, N) (one series per
    row) at positions ``lo + w`` (``0 ≤ lo < N − 1``): ``(D, len(lo))``."""
    x = np.asarray(x, dtype=np.float64)
    lo = np.asarray(lo, dtype=np.int64)
    if lo.size and (lo.min() < 0 or lo.max() >= x.shape[1] - 1):
        raise ValueError(f"positions must lie between sample 0 and sample {x.shape[1] - 1}")
    out = np.empty((x.shape[0], lo.shape[0]))
    _lerp(x, lo, np.asarray(w, dtype=np.float64), float(scale), out)
    return out


@njit(cache=True, nogil=True)
def _lerp(x, lo, w, scale, out):  # pragma: no cover - compiled
    for d in range(x.shape[0]):
        for t in range(lo.shape[0]):
            a = x[d, lo[t]]
            out[d, t] = (a + (x[d, lo[t] + 1] - a) * w[t]) * scale
