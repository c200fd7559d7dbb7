"""Two-way repeated-measures statistics: both factors within subjects, a complete float64 table
``x[subject, i, j]`` (factor A level i × factor B level j, e.g. DoF or pose × algorithm).

* :func:`rm_anova2` — the univariate F tests of A, B and A×B, each against its own
  effect × subject error term.  Every effect is a set of k orthonormal contrasts ``K`` of the
  a·b cells (A: ``C_A ⊗ 1_b/√b``, B: ``1_a/√a ⊗ C_B``, A×B: ``C_A ⊗ C_B``).  With the subjects'
  scores ``Z = X K`` (n × k), ``z̄`` their mean and ``S = cov(Z)``: ``SS_effect = n ‖z̄‖²``,
  ``SS_error = (n−1) tr S``, so ``F = n ‖z̄‖² / tr S`` on ``(k, k(n−1))`` df; the
  Greenhouse–Geisser ``ε = (tr S)² / (k tr S²)`` ∈ [1/k, 1] (Greenhouse & Geisser 1959,
  doi:10.1007/BF02289823) scales both df; Mauchly's ``W = |S| / (tr S / k)^k`` with the
  first-order χ² of :mod:`handbench.stats.frequentist`.  With n − 1 < k, S is singular: W and its
  p are undefined (nan, sphericity not assumed) while ε stays well defined.
* :func:`bf_anova_rm2` — the Bayesian RM-ANOVA of Rouder, Morey, Speckman & Province 2012
  (doi:10.1016/j.jmp.2012.08.001) as JASP / ``BayesFactor::anovaBF(y ~ A*B + subject,
  whichRandom="subject")`` define it: one g-prior per term, ``g_A, g_B, g_AB ~ IG(1/2, r_f²/2)``,
  ``g_s ~ IG(1/2, r_s²/2)``, Jeffreys priors on μ and σ², effects coded by orthonormal contrasts
  (as :mod:`handbench.stats.bayes`).  In a complete table the centred design blocks are mutually
  orthogonal with ``X_kᵀX_k = c_k I`` on their range (c = n·b, n·a, n, a·b for A, B, A×B,
  subjects; df_k = a−1, b−1, (a−1)(b−1), n−1) and ``Q_k = ‖X_kᵀy‖² = c_k SS_k``, so the
  integrand of Rouder et al.'s eq. for BF(model : intercept) is, with ``ρ_k = SS_k / SS_total``,

      log BF(M | g) = Σ_k −(df_k/2) log(1 + c_k g_k) − ((N−1)/2) log(1 − Σ_k ρ_k c_k g_k/(1 + c_k g_k)).

  The g_k are coupled only through ``(1 − S)^(−m)``, ``m = (N−1)/2``, ``S = Σ_k s_k(g_k) < 1``,
  ``s_k(g) = ρ_k c_k g/(1 + c_k g)``.
  The Gamma integral ``(1 − S)^(−m) = Γ(m)⁻¹ ∫₀^∞ t^(m−1) e^(−t(1−S)) dt`` factorises it exactly:

      BF(M) = Γ(m)⁻¹ ∫ t^(m−1) e^(−t) Π_{k∈M} I_k(t) dt,   I_k(t) = ∫ p(g_k) (1 + c_k g_k)^(−df_k/2) e^(t s_k(g_k)) dg_k,

  so the up-to-4-D integral becomes 1-D integrals over u = log g inside one over v = log t, each
  by the trapezoid rule (geometric convergence for these smooth, fast-decaying integrands) on
  ranges cut where the integrand has fallen by e^(−40); BF10 is BF(M) / BF(subjects).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import optimize, special, stats

from handbench.stats.frequentist import RMAnova, _contrasts, mauchly

__all__ = ["RMAnova2", "rm_anova2", "bf_anova_rm2", "two_way"]

_TAIL = 40.0  # integration ranges end where the integrand is below e^−40 of its peak
_H_U = 0.25  # trapezoid step in u = log g: error ~ exp(−2π·(π/2)/h) ≈ e^−39 (analytic strip |Im u| < π/2)
_H_V = 0.5  # step in v = log t, in units of the Gamma(m) log-scale sd: error ~ exp(−2π²/0.5²) ≈ e^−79


@dataclass(frozen=True)
class RMAnova2:
    a: RMAnova  # main effect of A
    b: RMAnova  # main effect of B
    ab: RMAnova  # the A × B interaction


def _table3(x, min_levels: int = 2) -> np.ndarray:
    x = np.asarray(x, dtype=np.float64)
    if x.ndim != 3 or x.shape[0] < 3 or min(x.shape[1:]) < min_levels or x.shape[1] * x.shape[2] < 2:
        raise ValueError("need a subjects × A levels × B levels table with ≥ 3 subjects and "
                         f"≥ {min_levels} levels of each factor, got shape {x.shape}")
    if not np.all(np.isfinite(x)):
        raise ValueError("the table has missing or non-finite values (every subject needs every A × B cell)")
    return x


def _bases(a: int, b: int) -> dict[str, np.ndarray]:
    """Orthonormal contrasts of the a·b cells (row-major: B varies fastest) for A, B and A×B."""
    ca, cb = _contrasts(a), _contrasts(b)
    return {"a": np.kron(ca, np.full((b, 1), 1 / math.sqrt(b))),
            "b": np.kron(np.full((a, 1), 1 / math.sqrt(a)), cb),
            "ab": np.kron(ca, cb)}


def _effect(z: np.ndarray, ss_total: float, name: str) -> RMAnova:
    """F, ε and Mauchly's test of one effect from the subjects' scores ``z`` (n × k) on its contrasts."""
    n, k = z.shape
    zbar = z.mean(axis=0)
    s = np.cov(z, rowvar=False).reshape(k, k)
    tr = float(np.trace(s))
    if not (n - 1) * tr > 1e-12 * ss_total:
        raise ValueError(f"the {name} × subject error term has no variance: F is undefined")
    f = float(n * (zbar @ zbar) / tr)
    df1, df2 = k, k * (n - 1)
    eps = float(np.clip(tr * tr / (k * np.sum(s * s)), 1 / k, 1.0))  # tr S² = Σ s_ij² (S symmetric)
    if k == 1:
        w, chi2, mp = 1.0, 0.0, 1.0
    else:
        sign, logdet = np.linalg.slogdet(s)
        if n - 1 < k or sign <= 0:  # singular contrast covariance: Mauchly's test is undefined
            w = chi2 = mp = math.nan
        else:
            log_w = logdet - k * math.log(tr / k)
            w = math.exp(log_w)
            chi2, mp = mauchly(log_w, k, n - 1)  # to second order, as R's mauchly.test
    return RMAnova(F=f, df1=df1, df2=df2, p=float(stats.f.sf(f, df1, df2)), eps_gg=eps,
                   p_gg=float(stats.f.sf(f, df1 * eps, df2 * eps)), mauchly_w=w, mauchly_chi2=chi2,
                   mauchly_p=mp, sphericity=bool(mp > 0.05))


def rm_anova2(x) -> RMAnova2:
    """Two-way repeated-measures ANOVA of a complete subjects × A × B table (both factors within)."""
    x = _table3(x)
    n, a, b = x.shape
    cells = x.reshape(n, a * b)
    ss_total = float(np.sum((cells - cells.mean()) ** 2))
    return RMAnova2(**{name: _effect(cells @ k, ss_total, name) for name, k in _bases(a, b).items()})


def _effects(x: np.ndarray) -> tuple[dict[str, tuple[int, float, float]], int]:
    """(df_k, c_k, ρ_k = SS_k / SS_total) of A, B, A×B and subjects, and N."""
    n, a, b = x.shape
    y = x.reshape(n, a * b) - x.mean()
    ss_total = float(np.sum(y * y))
    ss = {name: float(n * np.sum((y @ k).mean(axis=0) ** 2)) for name, k in _bases(a, b).items()}
    ss["s"] = float(a * b * np.sum(y.mean(axis=1) ** 2))
    if not ss_total - sum(ss.values()) > 1e-12 * ss_total:
        raise ValueError("the table has no residual variance: the Bayes factors are undefined")
    df = {"a": a - 1, "b": b - 1, "ab": (a - 1) * (b - 1), "s": n - 1}
    c = {"a": n * b, "b": n * a, "ab": n, "s": a * b}
    return {k: (df[k], float(c[k]), ss[k] / ss_total) for k in df}, n * a * b


def _log_bf_given_g(effects, nobs: int, g: dict[str, np.ndarray]) -> np.ndarray:
    """The closed-form log BF(model : intercept) at fixed g (model = the keys of ``g``; vectorised)."""
    out, s = 0.0, 0.0
    for name, gk in g.items():
        df, c, rho = effects[name]
        out = out - df / 2 * np.log1p(c * gk)
        s = s + rho * c * gk / (1 + c * gk)
    return out - (nobs - 1) / 2 * np.log1p(-s)


def _log_prior_u(u: np.ndarray, r: float) -> np.ndarray:
    """log density of u = log g for g ~ IG(1/2, r²/2) (that of g times the Jacobian g)."""
    return math.log(r) - 0.5 * math.log(2 * math.pi) - u / 2 - r * r / 2 * np.exp(-u)


def _log_bfs(x: np.ndarray, r_fixed: float, r_random: float, refine: int = 1) -> dict[str, float]:
    """log BF(model : intercept) of the subjects-only, A, B, A+B and A+B+A:B models (all + subjects);
    ``refine`` divides both trapezoid steps (a convergence check)."""
    effects, nobs = _effects(x)
    m = (nobs - 1) / 2
    s_max = sum(rho for df, _, rho in effects.values() if df)
    # v = log t: the t-integrand is a mixture over S ∈ [0, s_max] of Gamma(m, rate 1 − S) densities
    lo = optimize.brentq(lambda d: m * (d + math.expm1(-d)) - _TAIL, 0.0, _TAIL / m + 2)
    hi = optimize.brentq(lambda d: m * (math.expm1(d) - d) - _TAIL, 0.0, _TAIL / m + 2)
    h_v = _H_V * math.sqrt(special.polygamma(1, m)) / refine
    v = np.arange(math.log(m) - lo, math.log(m) - math.log1p(-s_max) + hi + h_v, h_v)
    t = np.exp(v)
    log_i = {}
    for name, (df, c, rho) in effects.items():  # one row of I_k(t) per t node, vectorised over u
        if df == 0:  # a one-level factor: no effect, its prior integrates to 1
            log_i[name] = np.zeros_like(v)
            continue
        r = r_random if name == "s" else r_fixed
        # the u-integrand peaks near log(t ρ / c) at most, then falls like e^(−(1 + df) u / 2)
        u_peak = max(math.log(max(t[-1] * rho / c, 1e-300)), 2 * math.log(r), -math.log(c))
        u = np.arange(2 * math.log(r) - 5, u_peak + 2 * (_TAIL + 2) / (1 + df) + 2, _H_U / refine)
        lc = math.log(c) + u
        f = _log_prior_u(u, r) - df / 2 * np.logaddexp(0.0, lc)
        log_i[name] = special.logsumexp(f + np.outer(t, rho * special.expit(lc)), axis=1) + math.log(_H_U / refine)
    base = m * v - t - special.gammaln(m) + math.log(h_v)
    models = {"s": ("s",), "A": ("s", "a"), "B": ("s", "b"), "A+B": ("s", "a", "b"), "A+B+A:B": ("s", "a", "b", "ab")}
    return {name: float(special.logsumexp(base + sum(log_i[k] for k in terms))) for name, terms in models.items()}


def bf_anova_rm2(x, *, r_fixed: float = 0.5, r_random: float = 1.0) -> dict[str, float]:
    """Bayes factors of the two-way repeated-measures design, subjects random.

    ``"A"``, ``"B"``, ``"A+B"``, ``"A+B+A:B"``: BF10 of each model (with subjects) against the
    subjects-only model; ``"a"`` = BF(A+B)/BF(B), ``"b"`` = BF(A+B)/BF(A) (the main effects) and
    ``"interaction"`` = BF(A+B+A:B)/BF(A+B).  A one-level factor is allowed here (its effects get
    BF 1, and ``"B"`` of a 1 × b table is the one-way :func:`~handbench.stats.bayes.bf_anova_rm`)."""
    lb = _log_bfs(_table3(x, min_levels=1), r_fixed, r_random)
    logs = {k: lb[k] - lb["s"] for k in ("A", "B", "A+B", "A+B+A:B")}
    logs |= {"a": lb["A+B"] - lb["B"], "b": lb["A+B"] - lb["A"], "interaction": lb["A+B+A:B"] - lb["A+B"]}
    with np.errstate(over="ignore"):
        return {k: float(np.exp(v)) for k, v in logs.items()}


def _num(v: float) -> float | None:
    return float(v) if math.isfinite(v) else None  # JSON has no nan / inf


def two_way(x, names_a, names_b) -> dict:
    """The JSON-ready two-way report: per effect F, df, p, ε, Mauchly and BF, and the values to
    report (GG-corrected df and p when Mauchly rejects sphericity or is undefined)."""
    x = _table3(x)
    if len(names_a) != x.shape[1] or len(names_b) != x.shape[2]:
        raise ValueError(f"{len(names_a)} × {len(names_b)} level names for a table of {x.shape[1]} × {x.shape[2]} cells")
    aov, bf = rm_anova2(x), bf_anova_rm2(x)
    out = {}
    for key, r, b in (("a", aov.a, bf["a"]), ("b", aov.b, bf["b"]), ("interaction", aov.ab, bf["interaction"])):
        corrected = not r.sphericity
        scale = r.eps_gg if corrected else 1.0
        out[key] = {"F": r.F, "df1": r.df1, "df2": r.df2, "p": r.p, "eps_gg": r.eps_gg, "p_gg": r.p_gg,
                    "mauchly_W": _num(r.mauchly_w), "mauchly_p": _num(r.mauchly_p), "corrected": corrected,
                    "p_reported": r.p_gg if corrected else r.p, "df1_reported": r.df1 * scale,
                    "df2_reported": r.df2 * scale, "bf": _num(b)}
    return out | {"n_subjects": x.shape[0], "levels_a": [str(s) for s in names_a], "levels_b": [str(s) for s in names_b]}
