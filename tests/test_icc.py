"""ICC(2,1) and ICC(3,1) with their 95 % CIs (``handbench.stats.icc``) against the published
example and against pingouin 0.7.0's ``intraclass_corr`` (the test oracle; GPL, never imported by
handbench): Shrout & Fleiss (1979), Table 2 — 6 targets, 4 judges — ICC(2,1) = 0.29, ICC(3,1) =
0.71; pingouin's ICC and F to 1e-12, its CIs (printed to 2 decimals) to their decimals, on random
tables of several shapes."""

import warnings

import numpy as np
import pandas as pd
import pytest

from handbench.stats.icc import icc

SHROUT_FLEISS = np.array([[9, 2, 5, 8], [6, 1, 3, 2], [8, 4, 6, 8], [7, 1, 2, 6], [10, 5, 6, 9], [6, 2, 4, 7]], float)


def test_shrout_and_fleiss_table_2():
    r = icc(SHROUT_FLEISS)
    assert (round(r.icc2, 2), round(r.icc3, 2)) == (0.29, 0.71)
    assert (r.n, r.k, r.df1, r.df2) == (6, 4, 5, 15)


@pytest.mark.parametrize("n,k,seed", [(6, 4, 0), (12, 3, 1), (3, 5, 2), (20, 2, 3), (8, 8, 4)])
def test_against_pingouin(n, k, seed):
    import pingouin as pg

    rng = np.random.default_rng(seed)
    y = rng.normal(size=(n, 1)) * 2.0 + rng.normal(size=(n, k)) + np.linspace(0.0, 1.0, k)
    df = pd.DataFrame([(i, j, y[i, j]) for i in range(n) for j in range(k)], columns=["t", "r", "v"])
    with warnings.catch_warnings():  # the oracle's own pandas deprecations, not ours
        warnings.simplefilter("ignore")
        ref = pg.intraclass_corr(df, targets="t", raters="r", ratings="v").set_index("Type")
    r = icc(y)
    assert r.icc2 == pytest.approx(ref.loc["ICC(A,1)", "ICC"], rel=1e-12)
    assert r.icc3 == pytest.approx(ref.loc["ICC(C,1)", "ICC"], rel=1e-12)
    assert r.F == pytest.approx(ref.loc["ICC(C,1)", "F"], rel=1e-12)
    assert r.p == pytest.approx(ref.loc["ICC(C,1)", "pval"], rel=1e-9)
    assert [round(v, 2) for v in r.icc2_ci] == list(ref.loc["ICC(A,1)", "CI95"])
    assert [round(v, 2) for v in r.icc3_ci] == list(ref.loc["ICC(C,1)", "CI95"])


def test_closed_form_cases_and_bad_tables():
    y = np.array([[1.0, 1.0], [2.0, 2.0], [3.0, 3.0]])  # raters agree exactly
    r = icc(y)
    assert r.icc2 == 1.0 and r.icc3 == 1.0 and r.icc3_ci == (1.0, 1.0)
    r = icc(y + np.array([0.0, 1.0]))  # a constant offset: consistent, not in absolute agreement
    assert r.icc3 == 1.0 and r.icc2 == pytest.approx(2.0 / 3.0)  # MSR 2, MSC 1.5, MSE 0: 2 / (2 + 2·1.5/3)
    with pytest.raises(ValueError, match="at least 2 × 2"):
        icc([[1.0, 2.0]])
    with pytest.raises(ValueError, match="missing values"):
        icc([[1.0, np.nan], [2.0, 3.0]])
    with pytest.raises(ValueError, match="every value of the table is the same"):
        icc(np.ones((3, 2)))


def test_a_studys_internal_consistency_from_its_trials(tmp_path):
    """#32.2 end to end: a 3-subject study's ICC rows are the ICC of the tables made from each
    subject's per-trial values (the same numbers by another assembly), for the repeated flat and
    clenched trials and against the optical reference; ``icc.csv`` holds them, the report a summary."""
    import csv

    from handbench.report import write_csv
    from handbench.report.html import render_html
    from handbench.simulate.session import simulate_study
    from handbench.study import run_study

    simulate_study(tmp_path / "s", 3, 13, "short", workers=2)
    st = run_study([tmp_path / "s"], ["madgwick", "ekf"])
    rows = st["icc"]
    assert {r["analysis"] for r in rows} == {"repeatability_flat", "repeatability_clenched", "against_optical"}
    r = next(r for r in rows if r["analysis"] == "repeatability_flat" and r["algorithm"] == "ekf" and r["dof"] == "I_PIP")
    per = [s["algorithms"]["ekf"]["metrics"]["repeat_flat_per_dof"] for s in st["per_subject"]]
    j = per[0]["dofs"].index("I_PIP")
    k = min(len(p["phase_means_deg"]) for p in per)
    want = icc([[p["phase_means_deg"][t][j] for t in range(k)] for p in per])
    assert (r["icc2"], r["icc3"], r["n"], r["k"]) == (want.icc2, want.icc3, 3, k)
    o = next(r for r in rows if r["analysis"] == "against_optical" and r["algorithm"] == "madgwick" and r["dof"] == "M_DIP")
    tr = [s["algorithms"]["madgwick"]["metrics"]["static_trials"] for s in st["per_subject"]]
    jj = tr[0]["dofs"].index("M_DIP")
    table = np.array([[a[jj], b[jj]] for t in tr for a, b in zip(t["imu_deg"], t["optical_deg"])], dtype=float)
    table = table[np.all(np.isfinite(table), axis=1)]
    assert o["icc3"] == icc(table).icc3 and o["n"] == table.shape[0] and o["k"] == 2
    write_csv(st, tmp_path / "csv")
    with open(tmp_path / "csv" / "icc.csv") as f:
        got = list(csv.DictReader(f))
    assert len(got) == len(rows) and float(got[0]["icc2_1"]) == rows[0]["icc2"]
    assert 'id="icc"' in render_html(st)


def test_a_degenerate_table_gives_an_undefined_ci_not_a_warning():
    """Found by a 3-subject study with 4 filters: a table whose ICC(2,1) is negative with the
    mixture of MSC and MSE cancelling gives Satterthwaite's v ≈ 0, an infinite F quantile and
    ∞/∞ in the CI — a RuntimeWarning (an error in the suite), not a number.  (This table was found
    by a random search against the formula as it was.)  The ICCs stay defined; the CI is NaN."""
    y = np.array([[12.7, -14.1, -9.1], [2.6, -12.4, -1.6], [-2.6, -2.4, -1.4]])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        r = icc(y)
    assert np.isfinite(r.icc2) and np.isfinite(r.icc3) and r.icc2 < 0
    assert all(np.isnan(v) for v in r.icc2_ci) or all(np.isfinite(v) for v in r.icc2_ci)
