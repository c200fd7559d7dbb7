"""Signal filtering before calibration (Kieliba et al. §II.E.2, step 1): Savitzky–Golay,
order 4, 15-sample window for the accelerometer and 31 for the gyroscope."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.signal import savgol_filter

from handbench.filters._common import check_gain

__all__ = ["SmoothingParams", "smooth"]


@dataclass(frozen=True)
class SmoothingParams:
    """order: polynomial order; acc_window / gyr_window: window lengths in samples (odd, > order);
    mag_window: 0 leaves the magnetometer unfiltered (the paper filters only acc and gyro)."""

    order: int = 4
    acc_window: int = 15
    gyr_window: int = 31
    mag_window: int = 0

    def __post_init__(self) -> None:
        for name in ("acc_window", "gyr_window", "mag_window"):
            w = getattr(self, name)
            if w == 0 and name == "mag_window":
                continue
            if not isinstance(w, int) or w % 2 == 0 or w <= self.order:
                raise ValueError(f"{name} must be an odd whole number larger than order ({self.order}), got {w!r}")
        check_gain("order", self.order, low=1, high=10)


def smooth(x: np.ndarray, window: int, order: int) -> np.ndarray:
    """Savitzky–Golay along time (axis ``-2`` of ``(..., N, 3)``), each sensor on its own and each
    of its runs of finite samples on its own: a sample missing (NaN, a dropped packet) leaves the
    rest of the recording smoothed, runs shorter than the window are returned unchanged, and one
    sensor's data never change another's result — not even in its last bits (a batched filter over
    all sensors rounds differently from one over each)."""
    x = np.asarray(x, dtype=np.float64)
    if window == 0 or x.shape[-2] < window:
        return x.copy()
    out = np.array(x, dtype=np.float64, copy=True, order="C")
    flat = out.reshape(-1, x.shape[-2], x.shape[-1])
    ok = np.all(np.isfinite(flat), axis=-1)
    for i in range(flat.shape[0]):
        if ok[i].all():
            flat[i] = savgol_filter(flat[i], window, order, axis=0, mode="interp")
            continue
        d = np.diff(np.r_[0, ok[i].astype(np.int8), 0])
        for a, b in zip(np.flatnonzero(d == 1), np.flatnonzero(d == -1)):
            if b - a >= window:
                flat[i, a:b] = savgol_filter(flat[i, a:b], window, order, axis=0, mode="interp")
    return out
