"""Bayes factors by numerical integration (no Monte Carlo).

* JZS paired t-test (Rouder, Speckman, Sun, Morey, Iverson 2009, doi:10.3758/PBR.16.2.225): effect
  size δ ~ Cauchy(0, r), as a g-prior ``δ | g ~ N(0, g)``, ``g ~ IG(1/2, r²/2)``:

      BF10 = ∫ (1 + n g)^(−1/2) (1 + t² / ((1 + n g) ν))^(−(ν+1)/2) p(g) dg / (1 + t²/ν)^(−(ν+1)/2)

  with ``n`` pairs, ``ν = n − 1``; R's ``BayesFactor::ttestBF(paired=TRUE)`` computes the same.
* Bayesian repeated-measures ANOVA (Rouder, Morey, Speckman, Province 2012,
  doi:10.1016/j.jmp.2012.08.001) with JASP's defaults: the fixed factor's effects (coded by a−1
  orthonormal contrasts) with ``g_a ~ IG(1/2, r_a²/2)``, r_a = 0.5; subjects as a random factor
  with ``g_s ~ IG(1/2, r_s²/2)``, r_s = 1.  For a linear model with centred design ``X`` and
  ``G = diag(g)`` (their eq. for Jeffreys priors on μ and σ²):

      BF(M : intercept) = ∫ |G|^(−1/2) |XᵀX + G⁻¹|^(−1/2) (1 − yᵀX (XᵀX + G⁻¹)⁻¹ Xᵀy / yᵀy)^(−(N−1)/2) p(g) dg

  and the factor's Bayes factor is BF(factor + subjects : intercept) / BF(subjects : intercept),
  integrated here by adaptive quadrature over log g (R's ``anovaBF`` samples it by Monte Carlo).
  In a complete (balanced) table the contrasts are orthogonal to the centred subject columns,
  ``X_aᵀX_a = n I``, ``X_sᵀX_s = a (I − J/n)``, and the integrand has a closed form:

      log BF = −(a−1)/2 log(1 + n g_a) − (n−1)/2 log(1 + a g_s)
               − (N−1)/2 log(1 − [Q_a g_a/(1 + n g_a) + Q_s g_s/(1 + a g_s)] / yᵀy)

  with ``Q = ‖Xᵀy‖²`` per factor — :func:`bf_anova_rm` integrates that; :func:`_bf_anova_rm_matrix`
  keeps the general matrix form as a check.
"""

from __future__ import annotations

import math

import numpy as np
from scipy import integrate

__all__ = ["bf_paired_t", "bf_anova_rm", "bf_robustness"]


def _log_ig_half(g: float, r: float) -> float:
    """log density of the inverse-gamma(1/2, r²/2) prior on g."""
    return math.log(r) - 0.5 * math.log(2 * math.pi) - 1.5 * math.log(g) - r * r / (2 * g)


def bf_paired_t(x, y=None, *, r: float = math.sqrt(2) / 2) -> float:
    """BF10 of the JZS paired (or one-sample, if ``y`` is None) t-test with Cauchy scale ``r``
    (0.707 = "medium", the paper's and JASP's default).  ``r = 0`` gives 1."""
    d = np.asarray(x, dtype=np.float64) - (0.0 if y is None else np.asarray(y, dtype=np.float64))
    d = d[np.isfinite(d)]
    n = d.size
    if n < 2:
        raise ValueError("a t-test needs at least 2 pairs")
    if r == 0:
        return 1.0
    nu = n - 1
    t = d.mean() / (d.std(ddof=1) / math.sqrt(n))
    log_null = -(nu + 1) / 2 * math.log1p(t * t / nu)

    def integrand(u):  # g = e^u
        g = math.exp(u)
        lik = -0.5 * math.log1p(n * g) - (nu + 1) / 2 * math.log1p(t * t / ((1 + n * g) * nu))
        return math.exp(lik - log_null + _log_ig_half(g, r) + u)

    val, _ = integrate.quad(integrand, -30, 30, limit=200, epsabs=0, epsrel=1e-10)
    return float(val)


def _design(n: int, a: int):
    subj = np.repeat(np.arange(n), a)
    cond = np.tile(np.arange(a), n)
    q, _ = np.linalg.qr(np.column_stack([np.ones(a), np.eye(a)[:, : a - 1]]))
    xa = np.eye(a)[cond] @ q[:, 1:]  # a−1 orthonormal contrasts: the fixed effect
    xs = np.eye(n)[subj]  # one column per subject: the random effect
    return xa, xs


def _log_bf_linear(xtx: np.ndarray, xty: np.ndarray, yy: float, nobs: int, gdiag: np.ndarray) -> float:
    """log BF of a centred linear model against the intercept-only model for fixed g
    (``xtx = XᵀX``, ``xty = Xᵀy``, ``yy = yᵀy``)."""
    lw = np.linalg.cholesky(xtx + np.diag(1.0 / gdiag))
    b = np.linalg.solve(lw, xty)
    r2 = (b @ b) / yy
    return (-0.5 * np.sum(np.log(gdiag)) - np.sum(np.log(np.diag(lw)))
            - (nobs - 1) / 2 * math.log1p(-r2))


def bf_anova_rm(x, *, r_fixed: float = 0.5, r_random: float = 1.0) -> float:
    """BF10 of the condition effect in a one-way repeated-measures design (subjects × conditions
    table), subjects random: JASP's / R ``anovaBF(y ~ cond + subject, whichRandom="subject")``."""
    t = np.asarray(x, dtype=np.float64)
    if t.ndim != 2 or not np.all(np.isfinite(t)):
        raise ValueError("need a complete subjects × conditions table")
    n, a = t.shape
    nobs = n * a
    y = t - t.mean()
    yy = float(np.sum(y * y))
    qa = float(n * n * np.sum(y.mean(axis=0) ** 2))  # ‖X_aᵀy‖²: X_aᵀy = n Qᵀ(column means)
    qs = float(a * a * np.sum(y.mean(axis=1) ** 2))  # ‖X_sᵀy‖²: X_sᵀy = a (row means)
    k = -(nobs - 1) / 2

    def log_subj(us):
        gs = math.exp(us)
        return (-(n - 1) / 2 * math.log1p(a * gs) + k * math.log1p(-qs * gs / ((1 + a * gs) * yy))
                + _log_ig_half(gs, r_random) + us)

    def log_full(ua, us):
        ga, gs = math.exp(ua), math.exp(us)
        r2 = (qa * ga / (1 + n * ga) + qs * gs / (1 + a * gs)) / yy
        return (-(a - 1) / 2 * math.log1p(n * ga) - (n - 1) / 2 * math.log1p(a * gs) + k * math.log1p(-r2)
                + _log_ig_half(ga, r_fixed) + ua + _log_ig_half(gs, r_random) + us)

    return _ratio(log_full, log_subj)


def _ratio(log_full, log_subj) -> float:
    """∫∫ exp(log_full) / ∫ exp(log_subj) over log g, scaled by the maxima on a grid."""
    grid = np.linspace(-15, 15, 121)
    ref_s = max(log_subj(u) for u in grid)
    ref_f = max(log_full(ua, us) for ua in grid[::4] for us in grid[::4])
    bf_s, _ = integrate.quad(lambda u: math.exp(log_subj(u) - ref_s), -30, 30, limit=200, epsrel=1e-10)
    bf_f, _ = integrate.dblquad(lambda us, ua: math.exp(log_full(ua, us) - ref_f), -20, 20, -20, 20,
                                epsabs=0, epsrel=1e-7)
    return float(math.exp(math.log(bf_f) - math.log(bf_s) + ref_f - ref_s))


def _bf_anova_rm_matrix(x, *, r_fixed: float = 0.5, r_random: float = 1.0) -> float:
    """:func:`bf_anova_rm` through the general linear-model integrand (matrices, any design)."""
    t = np.asarray(x, dtype=np.float64)
    if t.ndim != 2 or not np.all(np.isfinite(t)):
        raise ValueError("need a complete subjects × conditions table")
    n, a = t.shape
    y = t.ravel() - t.mean()
    xa, xs = _design(n, a)
    xa = xa - xa.mean(axis=0)
    xs = xs - xs.mean(axis=0)
    full = np.hstack([xa, xs])
    ka, ks = xa.shape[1], xs.shape[1]
    yy, nobs = float(y @ y), y.size
    s_xtx, s_xty = xs.T @ xs, xs.T @ y
    f_xtx, f_xty = full.T @ full, full.T @ y

    # reference values at the prior modes keep the exponentials in range
    def log_f_subj(us):
        gs = math.exp(us)
        return _log_bf_linear(s_xtx, s_xty, yy, nobs, np.full(ks, gs)) + _log_ig_half(gs, r_random) + us

    def log_f_full(ua, us):
        ga, gs = math.exp(ua), math.exp(us)
        g = np.r_[np.full(ka, ga), np.full(ks, gs)]
        return (_log_bf_linear(f_xtx, f_xty, yy, nobs, g) + _log_ig_half(ga, r_fixed) + ua
                + _log_ig_half(gs, r_random) + us)

    return _ratio(log_f_full, log_f_subj)


def bf_robustness(x, y, widths=None) -> list[tuple[float, float]]:
    """BF10 of the paired t-test over prior widths (the paper's robustness check, 0 to 1.5)."""
    widths = np.linspace(0.0, 1.5, 16) if widths is None else widths
    return [(float(w), bf_paired_t(x, y, r=float(w))) for w in widths]


