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

__all__ = ["RMAnova", "rm_anova", "friedman", "friedman_exact", "mauchly", "paired_posthoc", "shapiro"]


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


def mauchly(log_w: float, k: int, dof: int) -> tuple[float, float]:
    """Mauchly's χ² and p from ``log W`` of ``k`` orthonormal contrasts' covariance with ``dof``
    degrees of freedom (subjects − 1), to second order as R's ``mauchly.test`` gives it (Anderson
    1958, §10.7; Muirhead 1982, Thm. 8.3.7): with ``ρ = 1 − (2k² + k + 2) / (6 k dof)`` and
    ``ω₂ = (k + 2)(k − 1)(k − 2)(2k³ + 6k² + 3k + 2) / (288 (dof k ρ)²)``, ``z = −dof ρ log W`` and
    ``f = k (k + 1) / 2 − 1``:  ``p = P(χ²_f > z) + ω₂ (P(χ²_{f+4} > z) − P(χ²_f > z))``.  For
    three conditions (k = 2) ω₂ is 0: the first-order p."""
    rho = 1.0 - (2 * k * k + k + 2) / (6.0 * k * dof)
    w2 = (k + 2) * (k - 1) * (k - 2) * (2 * k**3 + 6 * k * k + 3 * k + 2) / (288.0 * (dof * k * rho) ** 2)
    z = -dof * rho * log_w
    f = k * (k + 1) / 2 - 1
    p1, p2 = float(stats.chi2.sf(z, f)), float(stats.chi2.sf(z, f + 4))
    return float(z), float(min(1.0, max(0.0, p1 + w2 * (p2 - p1))))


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
            w = math.exp(log_w)
            chi2, mp = mauchly(log_w, k, n - 1)
    return RMAnova(F=float(f), df1=df1, df2=df2, p=p, eps_gg=eps, p_gg=p_gg, mauchly_w=w,
                   mauchly_chi2=chi2, mauchly_p=mp, sphericity=bool(mp > 0.05))


def friedman(x) -> tuple[float, float]:
    """Friedman χ² and its asymptotic p (scipy), conditions in columns (:func:`friedman_exact` gives
    the exact p where it can be computed)."""
    x = _table(x)
    r = stats.friedmanchisquare(*x.T)
    return float(r.statistic), float(r.pvalue)


#: the exact null distribution is enumerated while a step costs at most this many updates (states × k!)
_EXACT_WORK = 500_000


def friedman_exact(x) -> float | None:
    """The exact p of Friedman's test of a table without ties within a subject: under the null
    hypothesis each subject's ranks are one of the k! orders, all equally likely, so the
    distribution of the rank sums is the n-fold convolution of the orders — enumerated by dynamic
    programming over the vectors of rank sums — and p is the probability of a statistic at least
    the observed one.  None with ties, or when a step would cost more than :data:`_EXACT_WORK`
    updates (then the χ² approximation is good: many subjects)."""
    import itertools

    x = _table(x)
    n, k = x.shape
    if any(len(set(row)) < k for row in x.tolist()):
        return None
    ranks = np.argsort(np.argsort(x, axis=1), axis=1) + 1
    observed = int(np.sum(ranks.sum(axis=0) ** 2))  # Σ R_j²: the statistic up to constants
    orders = [tuple(p) for p in itertools.permutations(range(1, k + 1))]
    counts = {tuple([0] * k): 1}
    for _ in range(n):
        if len(counts) * len(orders) > _EXACT_WORK:
            return None  # many subjects or filters: the χ² approximation is good there
        nxt: dict[tuple[int, ...], int] = {}
        for sums, c in counts.items():
            for o in orders:
                key = tuple(a + b for a, b in zip(sums, o))
                nxt[key] = nxt.get(key, 0) + c
        counts = nxt
    total = math.factorial(k) ** n
    at_least = sum(c for sums, c in counts.items() if sum(v * v for v in sums) >= observed)
    return at_least / total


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
