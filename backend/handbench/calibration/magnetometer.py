"""Magnetometer hard- and soft-iron calibration by ellipsoid-specific least squares
(Li & Griffiths, "Least squares ellipsoid specific fitting", GMP 2004, doi:10.1109/GMAP.2004.1290055;
Kieliba et al. §II.E.2 [17]).

Model: ``m_raw = A m + h`` with ``|m|`` constant while the sensor turns in one field; ``h`` hard
iron, ``A`` soft iron (symmetric positive definite: a rotation part cannot be told apart from the
sensor's own axes).  The fit finds the quadric ``vᵀ D = 0`` closest to the samples under the
ellipsoid constraint ``4J − I² = 1`` (k = 4), a generalised eigenproblem; then
``h = −Q⁻¹ q`` and ``A ∝ (Q / c)^(−1/2)``, scaled so that the corrected field keeps the data's
mean magnitude (the unit stays the input's).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import sqrtm

from handbench.calibration.inertial import CalibrationDataError

__all__ = ["MagnetometerCalibration", "fit_ellipsoid"]


@dataclass(frozen=True)
class MagnetometerCalibration:
    soft_iron: np.ndarray  # (3, 3) A, symmetric
    hard_iron: np.ndarray  # (3,) h, in the input unit
    field_norm: float  # magnitude of the corrected field
    residual_rms: float  # RMS of ‖m_cal‖ − field_norm, input unit
    norm_spread_before: float  # std/mean of ‖m_raw‖
    norm_spread_after: float  # std/mean of ‖m_cal‖
    n_samples: int
    sample_raw: np.ndarray  # (≤ 400, 3) evenly spaced samples, raw …
    sample_cal: np.ndarray  # … and corrected (for the ellipsoid figure)

    def apply(self, raw: np.ndarray) -> np.ndarray:
        return (np.asarray(raw) - self.hard_iron) @ np.linalg.inv(self.soft_iron).T


_C1 = np.array([[-1, 1, 1, 0, 0, 0], [1, -1, 1, 0, 0, 0], [1, 1, -1, 0, 0, 0],
                [0, 0, 0, -4, 0, 0], [0, 0, 0, 0, -4, 0], [0, 0, 0, 0, 0, -4]], dtype=float)


def fit_ellipsoid(mag: np.ndarray, *, sensor: str = "") -> MagnetometerCalibration:
    """Fit one sensor's samples ``(N, 3)`` (NaN rows ignored).  Raises
    :class:`CalibrationDataError` if they do not determine an ellipsoid."""
    who = f"sensor {sensor}: " if sensor else ""
    m = np.asarray(mag, dtype=np.float64)
    m = m[np.all(np.isfinite(m), axis=1)]
    if m.shape[0] < 50:
        raise CalibrationDataError(f"{who}too few magnetometer samples for an ellipsoid fit ({m.shape[0]} < 50)")
    # conditioning: centre and scale before the fit
    c0 = m.mean(axis=0)
    s0 = float(np.sqrt(np.mean(np.sum((m - c0) ** 2, axis=1))))
    if s0 <= 0:
        raise CalibrationDataError(f"{who}the magnetometer did not change: turn the sensor in all directions")
    spread = np.sqrt(np.linalg.eigvalsh(np.cov((m - c0).T)))
    if spread[0] < 0.15 * spread[-1]:
        raise CalibrationDataError(f"{who}degenerate magnetometer data: the samples lie near a plane "
                                   f"(spread {spread[0]:.3g} vs {spread[-1]:.3g}); turn the sensor about all three axes")
    x, y, z = ((m - c0) / s0).T
    d = np.array([x * x, y * y, z * z, 2 * y * z, 2 * x * z, 2 * x * y, 2 * x, 2 * y, 2 * z, np.ones_like(x)])
    s = d @ d.T
    s11, s12, s22 = s[:6, :6], s[:6, 6:], s[6:, 6:]
    try:
        t = np.linalg.solve(s22, s12.T)
        ev, evec = np.linalg.eig(np.linalg.solve(_C1, s11 - s12 @ t))
    except np.linalg.LinAlgError:
        raise CalibrationDataError(f"{who}degenerate magnetometer data: the samples lie on a plane or a line "
                                   f"(turn the sensor about all three axes)") from None
    ev = np.real(ev)
    pos = np.flatnonzero(ev > 0)
    if pos.size == 0:
        raise CalibrationDataError(f"{who}degenerate ellipsoid: the magnetometer samples do not cover enough "
                                   f"orientations (turn the sensor about all three axes)")
    v1 = np.real(evec[:, pos[np.argmax(ev[pos])]])
    v2 = -t @ v1
    a, b, c, f, g, h = v1
    p, q, r, dd = v2
    quad = np.array([[a, h, g], [h, b, f], [g, f, c]])
    lin = np.array([p, q, r])
    if np.any(np.linalg.eigvalsh(quad * np.sign(a)) <= 0):
        raise CalibrationDataError(f"{who}degenerate ellipsoid: the fitted quadric is not an ellipsoid")
    centre_n = -np.linalg.solve(quad, lin)
    k = centre_n @ quad @ centre_n - dd
    shape = quad / k  # (u - c)ᵀ shape (u - c) = 1 in the normalised coordinates
    if np.any(np.linalg.eigvalsh(shape) <= 0):
        raise CalibrationDataError(f"{who}degenerate ellipsoid: the fitted quadric is not an ellipsoid")
    axes = 1.0 / np.sqrt(np.linalg.eigvalsh(shape))
    if axes.max() > 3.0 * axes.min():
        raise CalibrationDataError(f"{who}degenerate ellipsoid: axis ratio {axes.max() / axes.min():.1f} is not "
                                   f"soft iron (the samples do not cover enough orientations)")
    w = np.real(sqrtm(shape))  # maps the ellipsoid onto the unit sphere
    hard = c0 + s0 * centre_n
    raw_norm = float(np.mean(np.linalg.norm(m - hard, axis=1)))
    soft = np.linalg.inv(w) * s0 / raw_norm  # so that ‖A⁻¹(m − h)‖ ≈ the data's mean radius
    soft = 0.5 * (soft + soft.T)
    cal = (m - hard) @ np.linalg.inv(soft).T
    cn = np.linalg.norm(cal, axis=1)
    rn = np.linalg.norm(m, axis=1)
    return MagnetometerCalibration(soft_iron=soft, hard_iron=hard, field_norm=float(cn.mean()),
                                   residual_rms=float(np.sqrt(np.mean((cn - cn.mean()) ** 2))),
                                   norm_spread_before=float(rn.std() / rn.mean()),
                                   norm_spread_after=float(cn.std() / cn.mean()), n_samples=int(m.shape[0]),
                                   sample_raw=m[:: max(1, m.shape[0] // 400)], sample_cal=cal[:: max(1, m.shape[0] // 400)])
