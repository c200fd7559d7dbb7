"""Synchronisation of glove and VICON by cross-correlation of joint angles (Kieliba et al. §II.E.3:
"post-hoc cross-correlation of the calculated joint angles")."""

from __future__ import annotations

import numpy as np
from scipy.signal import correlate

__all__ = ["estimate_offset", "estimate_clock"]


def _rates(x: np.ndarray) -> np.ndarray:
    """Each DoF's first difference (gaps filled linearly first).  Correlating rates, not angles:
    a posture change is then a pulse at its instant rather than a step whose correlation peak the
    two systems' different start and end times would bias; and the DoFs that move most carry the
    correlation, a still finger's noise does not."""
    x = np.array(x, dtype=np.float64, copy=True)
    for j in range(x.shape[1]):
        col = x[:, j]
        ok = np.isfinite(col)
        if ok.sum() < 2:
            x[:, j] = 0.0
            continue
        col[~ok] = np.interp(np.flatnonzero(~ok), np.flatnonzero(ok), col[ok])
        x[:, j] = col
    return np.diff(x, axis=0, prepend=x[:1])


def estimate_offset(imu: np.ndarray, t_imu: np.ndarray, optical: np.ndarray, rate_hz: float,
                    *, max_lag_s: float = 5.0) -> tuple[float, float]:
    """Glove time of optical frame 0 (s) and the peak correlation coefficient.

    ``imu`` (N, D) joint angles at glove times ``t_imu``; ``optical`` (F, D) the same DoFs at
    ``rate_hz`` from the optical system's start (NaN allowed).  The IMU angles are resampled onto
    the optical grid; the lag maximising the summed correlation of the DoFs' rates is refined to a
    fraction of a frame by a parabola through the peak."""
    dt = 1.0 / rate_hz
    grid = np.arange(t_imu[0], t_imu[-1], dt)
    a = _rates(np.column_stack([np.interp(grid, t_imu, imu[:, j]) for j in range(imu.shape[1])]))
    b = _rates(optical)
    c = np.zeros(len(a) + len(b) - 1)
    for j in range(a.shape[1]):
        c += correlate(a[:, j], b[:, j], mode="full", method="fft")
    lags = np.arange(-(len(b) - 1), len(a))  # c[k] = Σ_i a[i + lags[k]] b[i]
    idx = np.flatnonzero(np.abs(lags * dt) <= max_lag_s)
    k = idx[np.argmax(c[idx])]
    frac = 0.0
    if 0 < k < len(c) - 1:
        y0, y1, y2 = c[k - 1], c[k], c[k + 1]
        den = y0 - 2 * y1 + y2
        frac = 0.5 * (y0 - y2) / den if den != 0 else 0.0
    norm = np.sqrt(np.sum(a * a) * np.sum(b * b))
    return float(grid[0] + (lags[k] + frac) * dt), float(c[k] / norm) if norm > 0 else 0.0


def estimate_clock(imu: np.ndarray, t_imu: np.ndarray, optical: np.ndarray, rate_hz: float,
                   *, drift: float | None = None, max_lag_s: float = 5.0) -> tuple[float, float]:
    """Offset and drift of the optical clock: optical frame ``j`` lies at glove time
    ``offset + j / (rate_hz · (1 + drift))``.

    Without a given ``drift`` it is measured from the lags of the recording's two halves (worth it
    for a recording of a few minutes: 50 ppm is 15 ms over 300 s); the offset is then estimated on
    the drift-corrected optical time base."""
    n = optical.shape[0]
    if drift is None:
        h = n // 2
        o1, _ = estimate_offset(imu, t_imu, optical[:h], rate_hz, max_lag_s=max_lag_s)
        o2, _ = estimate_offset(imu, t_imu, optical[h:], rate_hz, max_lag_s=max_lag_s + h / rate_hz)
        # the second half starts at optical time h / rate: its "offset" is its glove start time
        span = h / rate_hz
        drift = span / (o2 - o1) - 1.0 if o2 != o1 else 0.0
    t_v = np.arange(n) / (rate_hz * (1.0 + drift))
    grid = np.arange(n) / rate_hz
    resampled = np.column_stack([np.interp(grid, t_v, optical[:, j]) for j in range(optical.shape[1])])
    offset, _ = estimate_offset(imu, t_imu, resampled, rate_hz, max_lag_s=max_lag_s)
    return offset, float(drift)
