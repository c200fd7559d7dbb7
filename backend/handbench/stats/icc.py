"""Intraclass correlation (beyond the paper: its "internal consistency of reconstruction" future work).

For a complete table ``Y`` of ``n`` targets (rows: subjects, or subject × grasp) by ``k`` raters
(columns: repeated trials, or a filter and the optical reference), the two-way ANOVA's mean
squares — rows ``MSR``, columns ``MSC``, residual ``MSE`` — give (Shrout & Fleiss 1979, Psychol.
Bull. 86:420, Table 1; McGraw & Wong 1996, Psychol. Methods 1:30, their case 2A and 3 single
measures):

* ``ICC(2,1) = (MSR − MSE) / (MSR + (k − 1) MSE + k (MSC − MSE) / n)`` — two-way random effects,
  absolute agreement: a systematic offset between the trials (or between a filter and VICON)
  lowers it;
* ``ICC(3,1) = (MSR − MSE) / (MSR + (k − 1) MSE)`` — two-way mixed effects, consistency: an offset
  does not.

Their 95 % confidence intervals are McGraw & Wong's: for ICC(3,1) from ``F = MSR / MSE`` with
``(n − 1, (n − 1)(k − 1))`` degrees of freedom, for ICC(2,1) with Satterthwaite's degrees of
freedom ``v`` for the mixture of ``MSC`` and ``MSE`` (their Table 7).  pingouin's
``intraclass_corr`` is the test oracle (GPL, never imported here).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import stats

__all__ = ["ICC", "icc"]


@dataclass(frozen=True)
class ICC:
    icc2: float  # ICC(2,1): absolute agreement
    icc2_ci: tuple[float, float]
    icc3: float  # ICC(3,1): consistency
    icc3_ci: tuple[float, float]
    n: int  # targets
    k: int  # raters
    F: float  # MSR / MSE
    df1: int
    df2: int
    p: float  # of F against the targets being alike


def icc(y, *, alpha: float = 0.05) -> ICC:
    """ICC(2,1) and ICC(3,1) with their ``1 − alpha`` confidence intervals of a complete
    ``(targets, raters)`` table (≥ 2 × 2, finite)."""
    y = np.asarray(y, dtype=np.float64)
    if y.ndim != 2 or y.shape[0] < 2 or y.shape[1] < 2:
        raise ValueError(f"ICC needs a targets × raters table of at least 2 × 2, got shape {y.shape}")
    if not np.all(np.isfinite(y)):
        raise ValueError("ICC needs every target rated by every rater (the table has missing values)")
    n, k = y.shape
    grand = y.mean()
    ss_r = k * np.sum((y.mean(axis=1) - grand) ** 2)
    ss_c = n * np.sum((y.mean(axis=0) - grand) ** 2)
    ss_e = np.sum((y - grand) ** 2) - ss_r - ss_c
    df_r, df_c, df_e = n - 1, k - 1, (n - 1) * (k - 1)
    msr, msc, mse = ss_r / df_r, ss_c / df_c, ss_e / df_e
    if not (mse > 0 or msr > 0):
        raise ValueError("ICC is undefined: every value of the table is the same")
    icc3 = (msr - mse) / (msr + (k - 1) * mse)
    icc2 = (msr - mse) / (msr + (k - 1) * mse + k * (msc - mse) / n)
    f = msr / mse if mse > 0 else math.inf
    p = float(stats.f.sf(f, df_r, df_e)) if math.isfinite(f) else 0.0
    q = 1.0 - alpha / 2.0
    # ICC(3,1): McGraw & Wong, case 3 (consistency), single measure
    if math.isfinite(f):
        f_l = f / stats.f.ppf(q, df_r, df_e)
        f_u = f * stats.f.ppf(q, df_e, df_r)
        ci3 = ((f_l - 1.0) / (f_l + k - 1.0), (f_u - 1.0) / (f_u + k - 1.0))
    else:
        ci3 = (1.0, 1.0)
    # ICC(2,1): McGraw & Wong, case 2A (absolute agreement), single measure; Satterthwaite's v
    if icc2 >= 1.0 or not math.isfinite(f):
        ci2 = (1.0, 1.0)
    else:
        a = k * icc2 / (n * (1.0 - icc2))
        b = 1.0 + k * icc2 * (n - 1) / (n * (1.0 - icc2))
        with np.errstate(divide="ignore", invalid="ignore"):  # a degenerate table: the CI is undefined (NaN)
            v = (a * msc + b * mse) ** 2 / ((a * msc) ** 2 / df_c + (b * mse) ** 2 / df_e)
            f_star = stats.f.ppf(q, df_r, v)
            f_star_u = stats.f.ppf(q, v, df_r)
            lo = np.float64(n * (msr - f_star * mse)) / np.float64(f_star * (k * msc + (k * n - k - n) * mse) + n * msr)
            hi = np.float64(n * (f_star_u * msr - mse)) / np.float64(k * msc + (k * n - k - n) * mse + n * f_star_u * msr)
        ci2 = (float(lo), float(hi)) if np.isfinite(lo) and np.isfinite(hi) else (math.nan, math.nan)
    return ICC(icc2=float(icc2), icc2_ci=(float(ci2[0]), float(ci2[1])), icc3=float(icc3),
               icc3_ci=(float(ci3[0]), float(ci3[1])), n=n, k=k, F=float(f), df1=df_r, df2=df_e, p=p)
