"""Kinematic synergies (#32.3, beyond the paper): the PCA by an independent route (the covariance's
eigenvalues, numpy's ``eigh``, against the SVD of :func:`handbench.stats.study._pca`), principal
angles against their definition (the arccos of the singular values of Q₁ᵀQ₂, against scipy's
``subspace_angles``), closed-form cases, and a study's synergies, CSV and report section."""

import numpy as np
import pytest

from handbench.stats.study import _pca, study_synergies


def test_pca_against_the_covariance_eigenvalues_and_closed_forms():
    rng = np.random.default_rng(3)
    x = rng.normal(size=(30, 6)) @ rng.normal(size=(6, 6))
    ve, vecs = _pca(x)
    w = np.linalg.eigvalsh(np.cov(x, rowvar=False))[::-1]
    np.testing.assert_allclose(ve, w / w.sum(), rtol=1e-10, atol=1e-14)
    np.testing.assert_allclose(vecs.T @ vecs, np.eye(6), atol=1e-12)
    # postures on a plane of two synergies: two components explain everything
    basis = np.linalg.qr(rng.normal(size=(6, 2)))[0]
    flat = rng.normal(size=(20, 2)) @ basis.T + 5.0
    ve2, v2 = _pca(flat)
    assert ve2[:2].sum() == pytest.approx(1.0, abs=1e-12)
    np.testing.assert_allclose(basis @ (basis.T @ v2[:, :2]), v2[:, :2], atol=1e-9)  # the components span the plane


def _study(per_subject_trials):
    return [{"algorithms": {a: {"metrics": {"static_trials": t}} for a, t in trials.items()}}
            for trials in per_subject_trials]


def test_synergies_principal_angles_from_their_definition():
    """Two filters: one gives the optical reference's postures exactly (angle 0, the same variance
    explained), the other turns them by a rotation within the DoFs (the angle is the one the
    definition gives)."""
    rng = np.random.default_rng(4)
    dofs = [f"D{i}" for i in range(5)]
    subjects = []
    for _ in range(3):
        opt = rng.normal(size=(9, 5)) * np.array([4.0, 2.0, 1.0, 0.5, 0.2]) + 30.0
        rot = np.linalg.qr(rng.normal(size=(5, 5)))[0]
        subjects.append({"same": {"dofs": dofs, "imu_deg": opt.tolist(), "optical_deg": opt.tolist()},
                         "turned": {"dofs": dofs, "imu_deg": ((opt - 30.0) @ rot + 30.0).tolist(),
                                    "optical_deg": opt.tolist()}})
    syn = study_synergies(_study(subjects), ["same", "turned"])
    assert syn["subjects"] == 3 and syn["dofs"] == dofs
    assert syn["principal_angle_deg"]["same"]["2"] == pytest.approx([0.0] * 3, abs=1e-5)
    assert syn["variance_explained"]["same"]["1"] == syn["variance_explained"]["optical"]["1"]
    for s, got in zip(subjects, syn["principal_angle_deg"]["turned"]["2"]):
        _, a = _pca(np.array(s["turned"]["imu_deg"]))
        _, b = _pca(np.array(s["turned"]["optical_deg"]))
        sv = np.linalg.svd(a[:, :2].T @ b[:, :2], compute_uv=False)
        assert got == pytest.approx(float(np.degrees(np.arccos(np.clip(sv.min(), -1, 1)))), abs=1e-6)
    # a rotation keeps the variance explained: the filters are alike there (no test: F undefined);
    # their angles to the reference differ, and are tested
    assert set(syn["tests"]) == {"principal_angle_deg_k1", "principal_angle_deg_k2", "principal_angle_deg_k3"}


def test_a_studys_synergies_in_its_csv_and_report(tmp_path):
    import csv

    from handbench.report import write_csv
    from handbench.report.html import render_html
    from handbench.simulate.session import simulate_study
    from handbench.study import run_study

    simulate_study(tmp_path / "s", 3, 17, "short", workers=2)
    st = run_study([tmp_path / "s"], ["madgwick", "vqf"])
    syn = st["synergies"]
    assert syn["subjects"] == 3 and set(syn["variance_explained"]) == {"madgwick", "vqf", "optical"}
    assert all(0.0 < v <= 1.0 for per_k in syn["variance_explained"].values() for vs in per_k.values() for v in vs)
    write_csv(st, tmp_path / "csv")
    with open(tmp_path / "csv" / "synergies.csv") as f:
        rows = list(csv.DictReader(f))
    assert {r["algorithm"] for r in rows} == {"madgwick", "vqf", "optical"} and len(rows) == 9
    got = next(r for r in rows if r["algorithm"] == "vqf" and r["k"] == "2")
    assert float(got["variance_explained_mean"]) == pytest.approx(np.mean(syn["variance_explained"]["vqf"]["2"]))
    assert 'id="synergies"' in render_html(st)
