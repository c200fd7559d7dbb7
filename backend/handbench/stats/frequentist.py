"""Frequentist tests on a subjects × conditions table (rows subjects, columns algorithms).

* One-way repeated-measures ANOVA: ``F = MS_conditions / MS_error`` with ``(a−1, (a−1)(n−1))``
  degrees of freedom; Mauchly's test of sphericity on orthonormal contrasts (W and its χ²
  approximation); the Greenhouse–Geisser ε from the double-centred covariance of the conditions
  and the corrected p (Greenhouse & Geisser 1959; as SPSS and pingouin report them).
* Friedman's test (scipy), Shapiro–Wilk (scipy).
* Post-hoc paired t-tests with Bonferroni correction (scipy's ``ttest_rel``; p × number of pairs,
  capped at 1).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np
from scipy import stats

__all__ = ["RMAnova", "rm_anova", "friedman", "paired_posthoc", "shapiro"]


@dataclass(frozen=True)
class RMAnova:
    F: float
    df1: int
    df2: int
    p: float
    eps_gg: float
    p_gg: float
    mauchly_w: float
    mauchly_chi2: float
    mauchly_p: float
    sphericity: bool  # Mauchly's p > 0.05


def _table(x) -> np.ndarray:
    x = np.asarray(x, dtype=np.float64)
    if x.ndim != 2 or x.shape[0] < 3 or x.shape[1] < 2:
        raise ValueError(f"need a subjects × conditions table with ≥ 3 subjects and ≥ 2 conditions, got {x.shape}")
    if not np.all(np.isfinite(x)):
        raise ValueError("the table has missing or non-finite values (the test needs every subject in every condition)")
    return x


def _contrasts(a: int) -> np.ndarray:
    """Orthonormal contrasts (a × (a−1)), each column orthogonal to the unit vector."""
    q, _ = np.linalg.qr(np.column_stack([np.ones(a), np.eye(a)[:, : a - 1]]))
    return q[:, 1:]


def rm_anova(x) -> RMAnova:
    x = _table(x)
    n, a = x.shape
    grand = x.mean()
    ss_cond = n * np.sum((x.mean(axis=0) - grand) ** 2)
    ss_subj = a * np.sum((x.mean(axis=1) - grand) ** 2)
    ss_err = np.sum((x - grand) ** 2) - ss_cond - ss_subj
    df1, df2 = a - 1, (a - 1) * (n - 1)
    f = (ss_cond / df1) / (ss_err / df2)
    p = float(stats.f.sf(f, df1, df2))
    s = np.cov(x, rowvar=False)
    c = np.eye(a) - np.ones((a, a)) / a
    sc = c @ s @ c
    eps = float(np.trace(sc) ** 2 / ((a - 1) * np.trace(sc @ sc)))
    p_gg = float(stats.f.sf(f, df1 * eps, df2 * eps))
    m = _contrasts(a)
    sig = m.T @ s @ m
    k = a - 1
    if k == 1:
        w, chi2, mp = 1.0, 0.0, 1.0
    else:
        sign, logdet = np.linalg.slogdet(sig)
        if n - 1 < k or sign <= 0:
            # fewer subjects than the contrasts need (3 subjects, 4 algorithms): the contrasts'
            # covariance is singular and Mauchly's test undefined — R's mauchly.test and pingouin
            # give no W either; the Greenhouse–Geisser correction is then applied (not sphericity)
            w = chi2 = mp = math.nan
        else:
            log_w = logdet - k * math.log(float(np.trace(sig)) / k)
            d = 1.0 - (2 * k * k + k + 2) / (6.0 * k * (n - 1))
            w, chi2 = math.exp(log_w), float(-(n - 1) * d * log_w)
            mp = float(stats.chi2.sf(chi2, k * (k + 1) / 2 - 1))
    return RMAnova(F=float(f), df1=df1, df2=df2, p=p, eps_gg=eps, p_gg=p_gg, mauchly_w=w,
                   mauchly_chi2=chi2, mauchly_p=mp, sphericity=bool(mp > 0.05))


def friedman(x) -> tuple[float, float]:
    """Friedman χ² and p (scipy), conditions in columns."""
    x = _table(x)
    r = stats.friedmanchisquare(*x.T)
    return float(r.statistic), float(r.pvalue)


def shapiro(v) -> tuple[float, float]:
    v = np.asarray(v, dtype=np.float64)
    v = v[np.isfinite(v)]
    if v.size < 3:
        raise ValueError("Shapiro–Wilk needs at least 3 values")
    r = stats.shapiro(v)
    return float(r.statistic), float(r.pvalue)


def paired_posthoc(x, names) -> list[dict]:
    """Paired t-test of every pair of columns; ``p_bonferroni = min(1, p · pairs)``."""
    x = _table(x)
    pairs = list(itertools.combinations(range(x.shape[1]), 2))
    out = []
    for i, j in pairs:
        r = stats.ttest_rel(x[:, i], x[:, j])
        out.append({"a": names[i], "b": names[j], "t": float(r.statistic), "df": x.shape[0] - 1,
                    "p": float(r.pvalue), "p_bonferroni": float(min(1.0, r.pvalue * len(pairs)))})
    return out
