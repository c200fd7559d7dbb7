"""Gain optimisation on simulated studies whose better gains are known, its cross-validation, the
executor seam on a real Dask LocalCluster (identical numbers to local processes), and the CLI."""

import json

import numpy as np
import pytest

from handbench.cli import main
from handbench.executor import DaskExecutor, LocalExecutor, make_executor
from handbench.metrics.table_ii import TABLE_II_FIELDS
from handbench.optimise import _grid_points, optimise_filter, optimise_study, select_gains, sweep
from handbench.simulate.session import simulate_study
from handbench.study import find_sessions, run_study

GRID = {"beta": [0.02, 0.041, 0.1], "zeta": [0.0, 0.01, 0.05, 0.2]}


@pytest.fixture(scope="module")
def studies(tmp_path_factory):
    """Three subjects each: the MPU-9150's gyro-bias drift (0.005 °/s/√s), and twenty times it —
    after the calibration removed the turn-on bias, only the larger drift leaves a bias for ζ."""
    root = tmp_path_factory.mktemp("studies")
    simulate_study(root / "low", 3, 11, "short", workers=2, gyro_bias_rw_deg=0.005)
    simulate_study(root / "high", 3, 11, "short", workers=2, gyro_bias_rw_deg=0.1)
    return root


@pytest.fixture(scope="module")
def executor():
    ex = LocalExecutor(2)
    yield ex
    ex.close()


@pytest.fixture(scope="module")
def tuned(studies, executor):
    return {k: optimise_filter(find_sessions([studies / k]), "madgwick", grid=GRID, executor=executor)
            for k in ("low", "high")}


def test_a_larger_gyro_bias_drift_moves_the_optimum_to_a_larger_zeta(tuned):
    low, high = tuned["low"], tuned["high"]
    # little drift: the bias term only adds noise, the optimum switches it off
    assert low["in_sample"]["params"]["zeta"] <= 0.005
    # large drift: ζ must track it — every fold and the all-subject optimum choose ζ ≥ 0.01
    assert high["in_sample"]["params"]["zeta"] >= 0.01
    assert all(f["params"]["zeta"] >= 0.01 for f in high["cv"]["folds"])
    # and ζ recovers part of what the larger drift costs: at ζ = 0 the drift adds Δ₀ to the best
    # error; the tuned gains add less.  (Were ζ of no use at large drift, the tuned error there would
    # be ζ = 0's, and its increase over the low-drift tuned error at least Δ₀.)  Measured with the
    # anatomical joint angles: 2.02° − 0.87° = 1.15° against Δ₀ = 3.08° − 0.89° = 2.19°.
    def best_at_zeta0(r):
        E = np.asarray(r["errors_deg"])
        return np.mean(E[:, [i for i, p in enumerate(r["points"]) if p["zeta"] == 0.0]], axis=0).min()

    delta0 = best_at_zeta0(high) - best_at_zeta0(low)
    assert delta0 > 0
    assert high["in_sample"]["error_deg"] - low["in_sample"]["error_deg"] < delta0


def test_cross_validated_error_is_at_least_the_in_sample_error(tuned):
    for r in tuned.values():
        E = np.asarray(r["errors_deg"])
        assert E.shape == (3, len(r["points"])) and r["n_grid_points"] == 3 * 5  # the paper's ζ = 0.02 added
        assert len(r["points"]) > r["n_grid_points"]  # the refinement added points
        # each fold chooses among the grid and its own refinement; the in-sample optimum among its own
        assert all(f["candidates"] > r["n_grid_points"] for f in r["cv"]["folds"])
        assert r["cv"]["error_deg"] >= r["in_sample"]["error_deg"]


def _synthetic(optima, fail=None):
    """Errors of subjects whose best gains are ``optima`` [(β, ζ)]: a bowl in (log β, ζ)."""
    def evaluate(pts, label):
        E = np.array([[np.log(p["beta"] / b) ** 2 + 10 * (p["zeta"] - z) ** 2 for p in pts] for b, z in optima])
        if fail:
            s, bad = fail
            for i, p in enumerate(pts):
                if p == bad:
                    E[s, i] = np.nan
        return E
    return evaluate


SYN_GRID = {"beta": [0.01, 0.02, 0.04, 0.08, 0.16], "zeta": [0.0, 0.05, 0.1, 0.2]}
SYN_PAPER = {"beta": 0.04, "zeta": 0.05}


def _chosen(sel, i):
    return sel["points"][i]


def test_a_fold_never_sees_its_held_out_subject():
    base = [(0.02, 0.0), (0.03, 0.05), (0.05, 0.1), (0.1, 0.05)]
    moved = [(0.16, 0.2)] + base[1:]  # subject 0 wants something else entirely
    a = select_gains(_grid_points(SYN_GRID, SYN_PAPER), _synthetic(base), SYN_GRID, SYN_PAPER, log={"beta"})
    b = select_gains(_grid_points(SYN_GRID, SYN_PAPER), _synthetic(moved), SYN_GRID, SYN_PAPER, log={"beta"})
    # fold 0: the same candidate points and the same choice, whatever subject 0's data …
    cand = lambda sel, s: {tuple(sorted(sel["points"][i].items())) for i in sel["candidates"][s]}  # noqa: E731
    assert cand(a, 0) == cand(b, 0) and _chosen(a, a["folds"][0]) == _chosen(b, b["folds"][0])
    # … only its score on subject 0 changes; the in-sample choice sees everyone and moves
    assert a["errors"][0, a["folds"][0]] != b["errors"][0, b["folds"][0]]
    assert _chosen(a, a["best"]) != _chosen(b, b["best"])
    # the refinement found gains between the grid values: subject 2's fold-free optimum (0.05, 0.1)
    assert any(p["beta"] not in SYN_GRID["beta"] for p in a["points"])


def test_gains_that_fail_for_one_subject_are_never_chosen():
    base = [(0.02, 0.0), (0.02, 0.0), (0.02, 0.0)]
    ok = select_gains(_grid_points(SYN_GRID, SYN_PAPER), _synthetic(base), SYN_GRID, SYN_PAPER, refine=False)
    assert _chosen(ok, ok["best"]) == {"beta": 0.02, "zeta": 0.0}
    bad = select_gains(_grid_points(SYN_GRID, SYN_PAPER), _synthetic(base, (2, {"beta": 0.02, "zeta": 0.0})),
                       SYN_GRID, SYN_PAPER, refine=False)
    assert _chosen(bad, bad["best"]) != {"beta": 0.02, "zeta": 0.0}
    assert all(_chosen(bad, f) != {"beta": 0.02, "zeta": 0.0} for f in bad["folds"])


def test_dask_local_cluster_gives_the_local_numbers(studies, executor):
    distributed = pytest.importorskip("distributed")
    sessions = find_sessions([studies / "low"])
    points = [{"beta": b, "zeta": z} for b in (0.03, 0.06) for z in (0.0, 0.02)]
    local = sweep(sessions, "madgwick", points, executor=executor)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster, \
            distributed.Client(cluster) as client:
        dask = DaskExecutor(client)
        assert len(client.scheduler_info()["workers"]) == 2
        remote = sweep(sessions, "madgwick", points, executor=dask)
        study_remote = run_study(sessions, ["gncf", "madgwick"], executor=dask)
    assert np.array_equal(local, remote) and np.all(np.isfinite(local))
    study_local = run_study(sessions, ["gncf", "madgwick"], executor=executor)
    for f in TABLE_II_FIELDS:
        if f != "cpu_time_s":  # a measured time, not a result
            assert study_local["tables"][f] == study_remote["tables"][f], f


def test_make_executor_and_bad_addresses():
    assert isinstance(make_executor(None, 1), LocalExecutor)
    assert LocalExecutor(1).map(abs, [-1, 2, -3]) == [1, 2, 3]
    pytest.importorskip("distributed")
    with pytest.raises(ValueError, match="cannot reach the Dask scheduler"):
        make_executor("tcp://127.0.0.1:1")


def test_study_optimisation_reruns_the_comparison_and_the_cli(studies, executor, tmp_path, capsys):
    r = optimise_study([studies / "high"], ["gncf", "madgwick"], objective="pointing_rmse",
                       grids={"gncf": {"alpha": [0.7, 0.95]}, "madgwick": {"beta": [0.041], "zeta": [0.0]}},
                       executor=executor)
    g = r["filters"]["gncf"]
    assert r["tuned"]["provenance"]["params"]["gncf"]["alpha"] == g["in_sample"]["params"]["alpha"]
    assert r["paper"]["provenance"]["params"]["gncf"]["alpha"] == 0.85
    # the comparison's pointing RMSE at the tuned gains is the optimiser's in-sample error
    j = r["tuned"]["algorithms"].index("gncf")
    tuned_rmse = [row[j] for row in r["tuned"]["tables"]["pointing_rmse_deg"]]
    assert np.mean(tuned_rmse) == pytest.approx(g["in_sample"]["error_deg"], abs=1e-9)
    out, js = tmp_path / "t.html", tmp_path / "t.json"
    assert main(["optimise", str(studies / "high"), "--filters", "gncf", "--objective", "pointing_rmse",
                 "--grid", "gncf.alpha=0.7,0.95", "--workers", "2", "--out", str(out), "--json", str(js)]) == 0
    text = capsys.readouterr().out
    doc = json.loads(js.read_text())
    assert doc["filters"]["gncf"]["errors_deg"] == g["errors_deg"]  # the CLI's numbers are the library's
    assert "tuned" not in doc  # one filter: no comparison of algorithms
    assert f"{g['cv']['error_deg']:>10.3f}" in text and 'Plotly.newPlot("fig-surface-gncf"' in out.read_text()
    assert main(["tune", str(studies / "high"), "--grid", "kalman.q=1"]) == 2  # the old name still works
    assert "--grid expects" in capsys.readouterr().err
    assert main(["tune", str(studies / "high"), "--filters", "gncf", "--grid", "gncf.gamma=1,2"]) == 2
    assert "has no gain" in capsys.readouterr().err


def test_an_optimum_on_the_grids_edge_is_warned_about():
    """The in-sample optimum at the lowest or highest value searched of a gain: one warning naming
    the gain and the bound; inside the grid, none (also on the figure)."""
    from handbench.optimise import edge_warnings
    from handbench.viz.tuning import tuning_figures

    def result(beta, zeta):
        return {"grid": {"beta": [0.01, 0.041, 0.1], "zeta": [0.0, 0.02, 0.05]}, "in_sample": {"params": {"beta": beta, "zeta": zeta}}}

    assert edge_warnings(result(0.041, 0.02)) == []
    w = edge_warnings(result(0.1, 0.0))
    assert w == ["The optimum of beta is the highest value searched (0.1): the best gain may lie beyond the grid; widen it there.",
                 "The optimum of zeta is the lowest value searched (0): the best gain may lie beyond the grid; widen it there."]
    assert edge_warnings({"grid": {"alpha": [0.85]}, "in_sample": {"params": {"alpha": 0.85}}}) == []  # nothing searched
    # on the figure of a one-gain curve
    r = {"filters": {"gncf": {"gains": ["alpha"], "grid": {"alpha": [0.5, 0.85, 0.99]}, "points": [{"alpha": a} for a in (0.5, 0.85, 0.99)],
                              "n_grid_points": 3, "errors_deg": [[3.0, 2.0, 1.0], [3.1, 2.1, 1.1]], "subjects": ["S1", "S2"],
                              "objective": "static_dof", "paper": {"params": {"alpha": 0.85}, "error_deg": 2.05},
                              "in_sample": {"params": {"alpha": 0.99}, "error_deg": 1.05}}}}
    fig = tuning_figures(r)["surface-gncf"]
    assert "highest value searched (0.99)" in fig["layout"]["annotations"][0]["text"]
    assert fig["layout"]["xaxis"]["title"]["text"].startswith("α")  # the registry's label, with its unit if any
