"""Synchronisation of glove and VICON by cross-correlation of joint angles (Kieliba et al. §II.E.3:
"post-hoc cross-correlation of the calculated joint angles")."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.signal import correlate

__all__ = ["MAX_DRIFT", "MIN_CORRELATION", "Sync", "estimate_offset", "estimate_clock", "synchronise"]


def _rates(x: np.ndarray) -> np.ndarray:
    """Each DoF's first difference (gaps filled linearly first).  Correlating rates, not angles:
    a posture change is then a pulse at its instant rather than a step whose correlation peak the
    two systems' different start and end times would bias; and the DoFs that move most carry the
    correlation, a still finger's noise does not.  Angles are unwrapped first: a DoF passing ±180°
    (a spinning estimate) would otherwise put a 360° pulse into its rate and swamp every other's."""
    x = np.array(x, dtype=np.float64, copy=True)
    for j in range(x.shape[1]):
        col = x[:, j]
        ok = np.isfinite(col)
        if ok.sum() < 2:
            x[:, j] = 0.0
            continue
        col[~ok] = np.interp(np.flatnonzero(~ok), np.flatnonzero(ok), col[ok])
        x[:, j] = np.unwrap(col)
    return np.diff(x, axis=0, prepend=x[:1])


#: the largest clock drift taken as real: crystal oscillators keep within ±100 ppm, so ten times that
#: is a failed estimate, not a clock
MAX_DRIFT = 1e-3
#: below this peak correlation of the joint-angle rates the two recordings do not share the movement
MIN_CORRELATION = 0.1


@dataclass(frozen=True)
class Sync:
    """How the VICON clock maps onto the glove's: frame ``j`` at glove time
    ``offset_s + j / (rate (1 + drift))``, with the evidence — ``correlation`` (the peak's
    normalised correlation of the rates, 0–1) and ``sharpness`` (the peak over the best other lag
    more than half a second away: near 1 means another lag fits about as well) — and ``source``
    ("estimated" or "manifest")."""
    offset_s: float
    drift: float
    correlation: float
    sharpness: float
    source: str = "estimated"
    note: str = ""

    @property
    def confidence(self) -> str:
        if self.source == "manifest":
            return "given"
        return "high" if self.correlation >= 0.5 and self.sharpness >= 1.5 else \
            "medium" if self.correlation >= 0.25 and self.sharpness >= 1.15 else "low"


def estimate_offset(imu: np.ndarray, t_imu: np.ndarray, optical: np.ndarray, rate_hz: float,
                    *, max_lag_s: float = 5.0, around_s: float | None = None) -> tuple[float, float]:
    """Glove time of optical frame 0 (s) and the peak correlation coefficient.

    ``imu`` (N, D) joint angles at glove times ``t_imu``; ``optical`` (F, D) the same DoFs at
    ``rate_hz`` from the optical system's start (NaN allowed).  The IMU angles are resampled onto
    the optical grid; the lag maximising the summed correlation of the DoFs' rates — within
    ``max_lag_s`` of the glove's start, or of ``around_s`` when given — is refined to a fraction of
    a frame by a parabola through the peak."""
    offset, corr, _ = _peak(_imu_rates(imu, t_imu, rate_hz), optical, rate_hz, max_lag_s=max_lag_s,
                            around_s=around_s)
    return offset, corr


def _imu_rates(imu, t_imu, rate_hz) -> tuple[np.ndarray, np.ndarray]:
    """``(grid, rates)``: the IMU angles resampled on the optical rate's grid from the glove's
    start, and their :func:`_rates` — the same for every window a clock is searched in."""
    dt = 1.0 / rate_hz
    grid = np.arange(t_imu[0], t_imu[-1], dt)
    return grid, _rates(np.column_stack([np.interp(grid, t_imu, imu[:, j]) for j in range(imu.shape[1])]))


def _peak(imu_rates, optical, rate_hz, *, max_lag_s, around_s):
    """``(offset, correlation, sharpness)`` of the best lag (see :func:`estimate_offset`);
    ``imu_rates`` from :func:`_imu_rates`."""
    dt = 1.0 / rate_hz
    grid, a = imu_rates
    b = _rates(optical)
    c = np.zeros(len(a) + len(b) - 1)
    for j in range(a.shape[1]):
        c += correlate(a[:, j], b[:, j], mode="full", method="fft")
    lags = np.arange(-(len(b) - 1), len(a))  # c[k] = Σ_i a[i + lags[k]] b[i]
    centre = 0.0 if around_s is None else (around_s - grid[0]) / dt
    idx = np.flatnonzero(np.abs(lags - centre) * dt <= max_lag_s)
    if idx.size == 0:
        return float(around_s if around_s is not None else grid[0]), 0.0, 1.0
    k = idx[np.argmax(c[idx])]
    frac = 0.0
    if 0 < k < len(c) - 1:
        y0, y1, y2 = c[k - 1], c[k], c[k + 1]
        den = y0 - 2 * y1 + y2
        frac = 0.5 * (y0 - y2) / den if den != 0 else 0.0
    norm = np.sqrt(np.sum(a * a) * np.sum(b * b))
    others = idx[np.abs(lags[idx] - lags[k]) * dt > 0.5]
    second = float(np.max(c[others])) if others.size else 0.0
    sharp = float(c[k] / second) if second > 0 else float("inf")
    return float(grid[0] + (lags[k] + frac) * dt), (float(c[k] / norm) if norm > 0 else 0.0), sharp


#: length of the windows whose lags measure the drift (s): short enough that 100 ppm smears a
#: window's lag by only 12 ms, long enough to hold several grasps (a window's lag noise falls with
#: its length: 60 s windows measured seed 5's drift 12 ppm off, 120 s ones closer)
DRIFT_WINDOW_S = 120.0


def synchronise(imu: np.ndarray, t_imu: np.ndarray, optical: np.ndarray, rate_hz: float, *,
                drift: float | None = None, max_lag_s: float = 5.0, what: str = "the recording") -> Sync:
    """The optical clock on the glove's (:class:`Sync`), with its evidence; ``ValueError`` naming
    ``what`` when the two recordings do not share the movement at any lag.

    Without a given ``drift`` it is measured from the lags of consecutive windows of
    :data:`DRIFT_WINDOW_S` (at least four windows): the first window is searched within
    ``max_lag_s`` of the glove's start, each next one only around where the ones before imply
    (± :data:`MAX_DRIFT` of the time since, at least 0.25 s) — a wider search locks onto another
    cycle of a repeated movement — and a line through the window lags (weighted by their
    correlation, outliers beyond 3 median deviations dropped) gives the drift.  A drift beyond
    ±:data:`MAX_DRIFT` is not a clock: it is taken as zero and said so in ``note``.  The offset
    is then estimated on the drift-corrected optical time base."""
    n = optical.shape[0]
    note = ""
    imu_rates = _imu_rates(imu, t_imu, rate_hz)
    if drift is None:
        drift, note = _drift(imu_rates, optical, rate_hz, max_lag_s=max_lag_s)
    t_v = np.arange(n) / (rate_hz * (1.0 + drift))
    grid = np.arange(n) / rate_hz
    resampled = np.column_stack([np.interp(grid, t_v, optical[:, j]) for j in range(optical.shape[1])])
    offset, corr, sharp = _peak(imu_rates, resampled, rate_hz, max_lag_s=max_lag_s, around_s=None)
    if not corr >= MIN_CORRELATION:
        raise ValueError(f"{what}: the VICON and glove joint angles do not move together at any lag within "
                         f"±{max_lag_s:g} s (peak correlation {corr:.2f}); give its offset as vicon_sync in "
                         f"the manifest")
    return Sync(offset_s=offset, drift=float(drift), correlation=corr, sharpness=sharp, note=note)


def _drift(imu_rates, optical, rate_hz, *, max_lag_s) -> tuple[float, str]:
    """The drift from window lags (see :func:`synchronise`) and a note when it is refused;
    ``imu_rates`` from :func:`_imu_rates`."""
    n = optical.shape[0]
    w = int(min(DRIFT_WINDOW_S * rate_hz, n // 4))
    starts = np.arange(0, n - w + 1, w)
    tau, glove_t, weight = [], [], []
    for j0 in starts:
        t0 = j0 / rate_hz
        if not tau:
            g, c, _ = _peak(imu_rates, optical[j0:j0 + w], rate_hz, max_lag_s=max_lag_s, around_s=None)
        else:
            if len(tau) >= 2:
                slope, icpt = np.polyfit(tau, glove_t, 1, w=weight)
                guess = icpt + slope * t0
            else:
                guess = glove_t[0] + (t0 - tau[0])
            g, c, _ = _peak(imu_rates, optical[j0:j0 + w], rate_hz, around_s=guess,
                            max_lag_s=max(0.25, MAX_DRIFT * (t0 - tau[0])))
        if c > 0:
            tau.append(t0)
            glove_t.append(g)
            weight.append(c)
    if len(tau) < 2:
        return 0.0, "too few windows share the movement to measure the drift: taken as 0"
    tau, glove_t, weight = map(np.asarray, (tau, glove_t, weight))
    keep = np.ones(tau.size, bool)
    for _ in range(3):
        slope, icpt = np.polyfit(tau[keep], glove_t[keep], 1, w=weight[keep])
        res = glove_t - (icpt + slope * tau)
        mad = np.median(np.abs(res[keep] - np.median(res[keep])))
        new = np.abs(res) <= max(3 * 1.4826 * mad, 0.005)
        if new.sum() < 2 or np.array_equal(new, keep):
            break
        keep = new
    drift = 1.0 / slope - 1.0
    if not abs(drift) <= MAX_DRIFT:
        return 0.0, f"the drift estimate ({drift * 1e6:.0f} ppm) is implausible: taken as 0"
    return float(drift), ""


def estimate_clock(imu: np.ndarray, t_imu: np.ndarray, optical: np.ndarray, rate_hz: float,
                   *, drift: float | None = None, max_lag_s: float = 5.0) -> tuple[float, float]:
    """``(offset, drift)`` of :func:`synchronise`."""
    s = synchronise(imu, t_imu, optical, rate_hz, drift=drift, max_lag_s=max_lag_s)
    return s.offset_s, s.drift
