"""Studies through the service: three simulated subjects uploaded, evaluated together, their
statistics equal the pipeline's, and the report comes back as HTML, PDF and a CSV zip."""

import io
import time
import zipfile
from pathlib import Path

import pytest
from fastapi.testclient import TestClient

from handbench.api.app import create_app
from handbench.api.settings import Settings
from handbench.optimise import optimise_study
from handbench.simulate.session import simulate_study
from handbench.study import run_study


def zip_of(folder: Path) -> bytes:
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_STORED) as z:
        for p in sorted(folder.rglob("*")):
            if p.is_file():
                z.write(p, Path(folder.name) / p.relative_to(folder))
    return buf.getvalue()


@pytest.fixture(scope="module")
def setup(tmp_path_factory):
    sim = tmp_path_factory.mktemp("sim")
    paths = simulate_study(sim, 3, 33, "short", workers=2)
    app = create_app(Settings(data_dir=tmp_path_factory.mktemp("data"), import_sample=False))
    with TestClient(app, base_url="http://localhost") as c:
        ids = [c.post("/api/sessions?allow_duplicate=true", files={"file": (f"{p.name}.zip", zip_of(p), "application/zip")}).json()["id"]
               for p in paths]
        yield c, ids, paths


def test_study_statistics_and_reports(setup):
    c, ids, paths = setup
    r = c.post("/api/studies", json={"name": "three", "session_ids": ids, "filters": ["madgwick", "ekf"]})
    assert r.status_code == 202, r.text
    stid = r.json()["id"]
    t0 = time.time()
    while c.get(f"/api/studies/{stid}").json()["status"] not in ("done", "failed") and time.time() - t0 < 180:
        time.sleep(0.3)
    info = c.get(f"/api/studies/{stid}").json()
    assert info["status"] == "done", info
    st = c.get(f"/api/studies/{stid}/statistics").json()
    direct = run_study(paths, ["madgwick", "ekf"])
    assert st["subjects"] == direct["subjects"] == ["S01", "S02", "S03"]
    assert st["tables"]["static_dof_error_deg"] == direct["tables"]["static_dof_error_deg"]
    assert st["statistics"]["pointing_rmse_deg"]["bf_anova"] == pytest.approx(direct["statistics"]["pointing_rmse_deg"]["bf_anova"])
    html = c.get(f"/api/studies/{stid}/report")
    assert html.status_code == 200 and 'id="table-ii"' in html.text and 'id="replay"' not in html.text
    html = c.get(f"/api/studies/{stid}/report", params={"replay": "true"})
    assert html.status_code == 200 and 'id="replay"' in html.text and "__VISER_EMBED_DATA__" in html.text
    pdf = c.get(f"/api/studies/{stid}/report", params={"format": "pdf"})
    assert pdf.content.startswith(b"%PDF")
    z = zipfile.ZipFile(io.BytesIO(c.get(f"/api/studies/{stid}/report", params={"format": "csv"}).content))
    assert {"table_ii.csv", "statistics.csv", "table_ii_per_subject.csv", "study.json"} <= set(z.namelist())

    # the study-page action: optimise the gains, in the background with progress
    body = {"objective": "pointing_rmse", "filters": ["madgwick", "ekf"],
            "grids": {"madgwick": {"beta": [0.02, 0.1], "zeta": [0.0]}, "ekf": {"acc_noise": [0.01]}}}
    r = c.post(f"/api/studies/{stid}/optimisations", json=body)
    assert r.status_code == 202, r.text
    oid = r.json()["id"]
    seen = set()
    t0 = time.time()
    while (o := c.get(f"/api/optimisations/{oid}").json())["status"] not in ("done", "failed"):
        assert time.time() - t0 < 300
        seen.add(o["step"])
        time.sleep(0.2)
    assert o["status"] == "done", o
    assert any(s.startswith("madgwick: ") for s in seen)
    res = c.get(f"/api/optimisations/{oid}/result").json()
    direct = optimise_study(paths, ["madgwick", "ekf"], objective="pointing_rmse", grids=body["grids"])
    for f in ("madgwick", "ekf"):
        assert res["filters"][f]["cv"]["error_deg"] == pytest.approx(direct["filters"][f]["cv"]["error_deg"], abs=1e-12)
        assert res["filters"][f]["in_sample"]["params"] == direct["filters"][f]["in_sample"]["params"]
    assert set(res["figures"]) == {"surface-madgwick", "surface-ekf"} and len(res["table_ii_tuned"]) == 8
    assert [o["id"] for o in c.get(f"/api/studies/{stid}/optimisations").json()] == [oid]
    rep = c.get(f"/api/optimisations/{oid}/report")
    assert rep.status_code == 200 and 'id="tuning"' in rep.text and 'id="compare"' in rep.text
    r = c.post(f"/api/studies/{stid}/optimisations", json={"grids": {"madgwick": {"gamma": [1.0]}}})
    assert r.status_code == 422 and "no gain 'gamma'" in r.json()["message"]
    r = c.post(f"/api/studies/{stid}/optimisations", json={"grids": {"madgwick": {"beta": [-1.0]}}})
    assert r.status_code == 422 and r.json()["code"] == "invalid_gain"
    assert c.post("/api/studies/nope/optimisations", json={}).status_code == 404
    assert c.delete(f"/api/studies/{stid}").status_code == 204
    assert c.get(f"/api/optimisations/{oid}").status_code == 404
    assert c.get(f"/api/studies/{stid}").status_code == 404


def test_bad_study_requests(setup):
    c, ids, _ = setup
    r = c.post("/api/studies", json={"name": "x", "session_ids": ids[:2]})
    assert r.status_code == 422 and r.json()["field"] == "session_ids"
    r = c.post("/api/studies", json={"name": "x", "session_ids": ids[:2] + ["nope"]})
    assert r.status_code == 404 and "nope" in r.json()["message"]
    r = c.post("/api/studies", json={"name": "x", "session_ids": [ids[0], ids[0], ids[1]]})
    assert r.status_code == 422 and "twice" in r.json()["message"]
    r = c.post("/api/studies", json={"name": "x", "session_ids": ids, "overrides": {"ekf": {"acc_noise": 0}}})
    assert r.status_code == 422 and r.json()["code"] == "invalid_gain"
    r = c.get("/api/studies/nope/statistics")
    assert r.status_code == 404


def broken_copy(src: Path, dest: Path) -> Path:
    """A fourth subject that passes the upload's checks but cannot be evaluated: its static-grasp
    VICON recording holds a hand that never moves, so nothing synchronises it with the glove."""
    import json
    import shutil

    import numpy as np

    from handbench.io.c3d import read_c3d, write_c3d
    from handbench.model import load_hand_model

    shutil.copytree(src, dest, ignore=shutil.ignore_patterns("calibration.json"))
    man = json.loads((dest / "session.json").read_text())
    man["subject"]["id"] = "S99"
    (dest / "session.json").write_text(json.dumps(man))
    v = read_c3d(dest / "vicon/static_grasps.c3d")
    still = np.tile(load_hand_model(man["subject"]["hand_length_m"]).marker_positions(np.zeros(20)),
                    (v.points_m.shape[0], 1, 1))
    write_c3d(dest / "vicon/static_grasps.c3d", list(load_hand_model(0.19).marker_names), still, v.rate_hz)
    return dest


def test_a_study_survives_a_session_that_cannot_be_evaluated(setup, tmp_path):
    from handbench.cli import main

    c, ids, paths = setup
    bad = broken_copy(paths[0], tmp_path / "S99")
    r = c.post("/api/sessions?allow_duplicate=true", files={"file": ("S99.zip", zip_of(bad), "application/zip")})
    assert r.status_code == 201, r.text
    bad_id = r.json()["id"]
    r = c.post("/api/studies", json={"name": "four", "session_ids": [*ids, bad_id], "filters": ["madgwick", "gncf"]})
    assert r.status_code == 202, r.text
    stid = r.json()["id"]
    t0 = time.time()
    while c.get(f"/api/studies/{stid}").json()["status"] not in ("done", "failed") and time.time() - t0 < 240:
        time.sleep(0.3)
    assert c.get(f"/api/studies/{stid}").json()["status"] == "done"
    st = c.get(f"/api/studies/{stid}/statistics").json()
    assert st["subjects"] == ["S01", "S02", "S03"] and st["provenance"]["sessions"] == ids
    [ex] = st["excluded"]
    assert ex["session"] == bad_id
    assert ex["reason"].startswith("recording static_grasps: the VICON and glove joint angles do not move together")
    html = c.get(f"/api/studies/{stid}/report").text
    assert 'id="excluded"' in html and "do not move together" in html
    # the command line: the same report, the exclusion on stderr, exit code 3
    out = tmp_path / "report.html"
    assert main(["report", *map(str, paths), str(bad), "--filters", "madgwick", "gncf", "--out", str(out)]) == 3
    assert 'id="excluded"' in out.read_text()
    # with fewer than three left, the study fails and names what it excluded
    r = c.post("/api/studies", json={"name": "two", "session_ids": [ids[0], ids[1], bad_id], "filters": ["madgwick", "gncf"]})
    stid = r.json()["id"]
    t0 = time.time()
    while (info := c.get(f"/api/studies/{stid}").json())["status"] not in ("done", "failed") and time.time() - t0 < 240:
        time.sleep(0.3)
    assert info["status"] == "failed" and "2 of 3 could be evaluated" in info["error"] and "do not move together" in info["error"]
