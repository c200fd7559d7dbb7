"""Smooth trajectories from keyframes: minimum-jerk transitions (Flash & Hogan 1985) between held
values, for vectors and for orientations; physiological tremor."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

__all__ = ["min_jerk", "interp_vectors", "interp_orientations", "tremor"]


def min_jerk(s: np.ndarray) -> np.ndarray:
    """Normalised minimum-jerk profile on [0, 1]: ``10s³ − 15s⁴ + 6s⁵``."""
    s = np.clip(s, 0.0, 1.0)
    return s ** 3 * (10.0 - 15.0 * s + 6.0 * s * s)


def _segment(t: np.ndarray, kt: np.ndarray):
    i = np.clip(np.searchsorted(kt, t, side="right") - 1, 0, len(kt) - 2)
    span = kt[i + 1] - kt[i]
    s = np.where(span > 0, (t - kt[i]) / np.where(span > 0, span, 1.0), 1.0)
    return i, min_jerk(s)


def interp_vectors(t: np.ndarray, kt: np.ndarray, kv: np.ndarray) -> np.ndarray:
    """Values at times ``t`` moving with minimum jerk from keyframe ``kv[i]`` at ``kt[i]`` to
    ``kv[i+1]`` at ``kt[i+1]`` (two equal keyframes make a hold)."""
    kt = np.asarray(kt, dtype=np.float64)
    kv = np.asarray(kv, dtype=np.float64)
    i, s = _segment(t, kt)
    return kv[i] + s[:, None] * (kv[i + 1] - kv[i])


def interp_orientations(t: np.ndarray, kt: np.ndarray, kq: np.ndarray) -> np.ndarray:
    """Orientation keyframes ``(K, 4)`` (wxyz), each transition a minimum-jerk turn about the
    fixed axis of the relative rotation (geodesic)."""
    kt = np.asarray(kt, dtype=np.float64)
    r = Rotation.from_quat(np.asarray(kq, dtype=np.float64), scalar_first=True)
    rel = (r[:-1].inv() * r[1:]).as_rotvec()
    i, s = _segment(t, kt)
    out = r[i] * Rotation.from_rotvec(s[:, None] * rel[i])
    return out.as_quat(scalar_first=True)


def tremor(n: int, rate_hz: float, dims: int, *, rng: np.random.Generator, amplitude: float,
           band_hz: tuple[float, float] = (8.0, 12.0)) -> np.ndarray:
    """Physiological tremor: per dimension two sinusoids in ``band_hz`` with slowly varying
    amplitude (peak ≈ ``amplitude``), shape ``(n, dims)``."""
    t = np.arange(n) / rate_hz
    f = rng.uniform(*band_hz, size=(2, dims))
    ph = rng.uniform(0, 2 * np.pi, size=(2, dims))
    env = 0.5 * (1.0 + np.sin(2 * np.pi * rng.uniform(0.05, 0.3, size=dims) * t[:, None]
                              + rng.uniform(0, 2 * np.pi, size=dims)))
    return amplitude * 0.5 * env * (np.sin(2 * np.pi * f[0] * t[:, None] + ph[0])
                                    + np.sin(2 * np.pi * f[1] * t[:, None] + ph[1]))
