"""The statistics against reference values (``tests/reference/README.md``): an 8 subjects × 3
algorithms table (``tests/reference/stats_table.csv``), computed with R BayesFactor 0.9.12 and
pingouin 0.7.0 (``stats_reference.py`` and ``.R`` make them again).  Frequentist values must match
to the printed decimals; paired BF10 to 3 decimals; the Bayesian RM-ANOVA between R's two
Monte-Carlo runs (142.3 ± 0.6 % and 144.0 ± 0.3 %)."""

import sys
from pathlib import Path

import numpy as np
import pytest

from handbench.stats import bf_anova_rm, bf_paired_t, bf_robustness, friedman, paired_posthoc, rm_anova, shapiro

REFERENCE = Path(__file__).parent / "reference"
TABLE = np.loadtxt(REFERENCE / "stats_table.csv", delimiter=",", skiprows=1)[:, 1:]
NAMES = ["EKF", "GNC", "Madgwick"]


def test_the_reference_values_are_what_pingouin_gives():
    """The figures below (typed from the reference) are what the reference script makes now."""
    sys.path.insert(0, str(REFERENCE))
    try:
        from stats_reference import reference
    finally:
        sys.path.remove(str(REFERENCE))
    ref = reference()
    assert TABLE.shape == (8, 3) and TABLE[0].tolist() == [6.30, 6.10, 6.48]
    assert (round(ref["F"], 4), round(ref["p"], 6), round(ref["eps_gg"], 4), round(ref["p_gg"], 6)) == \
        (18.8526, 0.000107, 0.9483, 0.000152)
    assert (round(ref["mauchly_w"], 4), round(ref["mauchly_p"], 4)) == (0.9454, 0.8451)
    assert (ref["friedman_chi2"], round(ref["friedman_p"], 6)) == (14.25, 0.000805)
    assert [round(ref[f"t_{a}"], 3) for a in ("EKF_GNC", "EKF_Madgwick", "GNC_Madgwick")] == [2.705, -3.341, -6.137]
    assert [round(ref[f"p_bonferroni_{a}"], 4) for a in ("EKF_GNC", "EKF_Madgwick", "GNC_Madgwick")] == \
        [0.0912, 0.0372, 0.0014]
    assert [round(ref[f"bf10_{a}"], 2) for a in ("EKF_GNC", "EKF_Madgwick", "GNC_Madgwick")] == [2.76, 5.52, 75.89]


def test_rm_anova_with_sphericity_and_greenhouse_geisser():
    r = rm_anova(TABLE)
    assert (r.df1, r.df2) == (2, 14)
    assert round(r.F, 4) == 18.8526
    assert round(r.p, 6) == 0.000107
    assert round(r.eps_gg, 4) == 0.9483
    assert round(r.p_gg, 6) == 0.000152
    assert round(r.mauchly_w, 4) == 0.9454
    assert round(r.mauchly_p, 4) == 0.8451
    assert r.sphericity


def test_friedman():
    chi2, p = friedman(TABLE)
    assert chi2 == 14.25
    assert round(p, 6) == 0.000805


def test_posthoc_paired_t_with_bonferroni():
    res = {(d["a"], d["b"]): d for d in paired_posthoc(TABLE, NAMES)}
    expected = {("EKF", "GNC"): (2.705, 0.0304, 0.0912), ("EKF", "Madgwick"): (-3.341, 0.0124, 0.0372),
                ("GNC", "Madgwick"): (-6.137, 0.0005, 0.0014)}
    for pair, (t, p, pb) in expected.items():
        assert round(res[pair]["t"], 3) == t
        assert round(res[pair]["p"], 4) == p
        assert round(res[pair]["p_bonferroni"], 4) == pb


def test_bayesian_paired_t_jzs():
    assert round(bf_paired_t(TABLE[:, 0], TABLE[:, 1]), 3) == 2.762
    assert round(bf_paired_t(TABLE[:, 0], TABLE[:, 2]), 3) == 5.516
    assert bf_paired_t(TABLE[:, 1], TABLE[:, 2]) == pytest.approx(75.89, abs=0.01)  # printed to 2 decimals
    # BF01 = 1 / BF10 and a zero-width prior is the null itself
    assert bf_paired_t(TABLE[:, 1], TABLE[:, 0]) == pytest.approx(bf_paired_t(TABLE[:, 0], TABLE[:, 1]))
    assert bf_paired_t(TABLE[:, 0], TABLE[:, 1], r=0.0) == 1.0


def test_bayesian_rm_anova_between_the_two_r_runs():
    bf = bf_anova_rm(TABLE)
    assert 142.3 <= bf <= 144.0
    assert bf == pytest.approx(143.4, abs=0.1)  # the 2-D quadrature value in REFERENCES


def test_robustness_over_prior_widths():
    rob = bf_robustness(TABLE[:, 1], TABLE[:, 2])
    widths = [w for w, _ in rob]
    assert widths[0] == 0.0 and widths[-1] == 1.5 and len(rob) == 16
    assert rob[0][1] == 1.0
    w7, bf7 = rob[7]
    assert w7 == pytest.approx(0.7) and bf7 == pytest.approx(bf_paired_t(TABLE[:, 1], TABLE[:, 2], r=0.7))
    assert all(bf > 10 for w, bf in rob if w >= 0.3)  # the strong GNC–Madgwick evidence holds for every width


def test_shapiro_and_bad_tables():
    w, p = shapiro(TABLE[:, 0])
    assert 0 < w <= 1 and 0 < p <= 1
    with pytest.raises(ValueError, match="missing or non-finite"):
        rm_anova(np.where(TABLE == 6.30, np.nan, TABLE))
    with pytest.raises(ValueError, match="≥ 3 subjects"):
        rm_anova(TABLE[:2])


def test_closed_form_bayes_factor_equals_the_general_linear_model():
    from handbench.stats.bayes import _bf_anova_rm_matrix

    rng = np.random.default_rng(4)
    for shape, effect in (((6, 4), [0, 0.8, 0.1, 0.5]), ((10, 3), [0, 0, 0.05]), ((8, 2), [0, 1.0])):
        y = rng.normal(size=shape) + effect + rng.normal(size=(shape[0], 1))  # subject offsets
        assert bf_anova_rm(y) == pytest.approx(_bf_anova_rm_matrix(y), rel=1e-9)


def test_rm_anova_with_fewer_subjects_than_mauchly_needs():
    """3 subjects × 4 algorithms (VQF beside the paper's three): the contrasts' 3 × 3 covariance
    from 2 degrees of freedom is singular, so Mauchly's W is 0 and its test undefined (pingouin
    prints W ≈ 1e-16 and a χ² of that rounding error); handbench says undefined (NaN) and applies
    the Greenhouse–Geisser correction.  F, ε and the corrected p are pingouin 0.7.0's (typed here):
    F = 24.792627, ε = 0.443152, p = 0.000884, p_GG = 0.019931."""
    x = np.array([[5.1, 6.3, 4.2, 7.7], [4.8, 6.9, 4.9, 8.1], [6.0, 6.1, 5.5, 9.4]])
    r = rm_anova(x)
    assert (r.df1, r.df2) == (3, 6)
    assert (round(r.F, 6), round(r.eps_gg, 6), round(r.p, 6), round(r.p_gg, 6)) == (24.792627, 0.443152, 0.000884,
                                                                                    0.019931)
    assert np.isnan(r.mauchly_w) and np.isnan(r.mauchly_p) and not r.sphericity


def test_mauchly_p_to_second_order_as_r_prints_it():
    """#31: Mauchly's p was first-order only (R's mauchly.test adds Anderson's ω₂ term: for 7
    levels 0.0010 against R's 0.0031).  For three conditions ω₂ = 0 (the reference table's p is
    unchanged); for more, under sphericity (normal data, 20,000 seeded simulated studies) the
    second-order p rejects at close to the nominal rate where the first-order one rejects far too
    often — measured 0.060 against 0.087 (6 subjects, 5 levels) and 0.085 against 0.133 (8, 7)."""
    from scipy import stats as sps

    from handbench.stats.frequentist import _contrasts, mauchly

    r = rm_anova(TABLE)  # 3 conditions: the first-order p, as pingouin's
    assert round(r.mauchly_p, 4) == 0.8451
    rng = np.random.default_rng(0)
    for n, a in ((6, 5), (8, 7)):
        k, reps = a - 1, 20000
        z = rng.normal(size=(reps, n, a)) @ _contrasts(a)
        zc = z - z.mean(axis=1, keepdims=True)
        s = np.einsum("rni,rnj->rij", zc, zc) / (n - 1)
        log_w = np.linalg.slogdet(s)[1] - k * np.log(np.trace(s, axis1=1, axis2=2) / k)
        second = np.array([mauchly(lw, k, n - 1)[1] for lw in log_w])
        rho = 1 - (2 * k * k + k + 2) / (6 * k * (n - 1))
        first = sps.chi2.sf(-(n - 1) * rho * log_w, k * (k + 1) / 2 - 1)
        rate2, rate1 = (second < 0.05).mean(), (first < 0.05).mean()
        assert abs(rate2 - 0.05) < 0.5 * abs(rate1 - 0.05) and abs(rate2 - 0.05) < 0.04, (n, a, rate1, rate2)


def test_friedman_exact_p_for_small_studies():
    """#31: Friedman's p was asymptotic even at n = 3 (0.0498 where the exact is 0.028).  Three
    subjects ranking three filters alike: the largest statistic, reached by the 3! = 6 of the
    6³ = 216 equally likely rank patterns that agree — p = 6 / 216.  Random tables: the dynamic
    programme's p equals a brute-force enumeration of every rank pattern; ties give None."""
    import itertools

    from handbench.stats.frequentist import friedman, friedman_exact

    alike = np.array([[1.0, 2.0, 3.0], [1.1, 2.5, 3.2], [0.9, 1.7, 2.1]])
    assert friedman_exact(alike) == pytest.approx(6 / 216, abs=1e-15)
    assert round(friedman(alike)[1], 4) == 0.0498  # what was reported before
    rng = np.random.default_rng(5)
    for n, k in ((4, 3), (3, 4), (5, 3)):
        x = rng.normal(size=(n, k))
        ranks = np.argsort(np.argsort(x, axis=1), axis=1) + 1
        obs = np.sum(ranks.sum(axis=0) ** 2)
        orders = list(itertools.permutations(range(1, k + 1)))
        hits = sum(np.sum(np.sum(np.array(combo), axis=0) ** 2) >= obs for combo in itertools.product(orders, repeat=n))
        assert friedman_exact(x) == pytest.approx(hits / len(orders) ** n, abs=1e-15)
    assert friedman_exact(np.array([[1.0, 1.0, 2.0], [1.0, 2.0, 3.0], [3.0, 2.0, 1.0]])) is None
