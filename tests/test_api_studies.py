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
from handbench.pipeline import run_study
from handbench.simulate.session import simulate_study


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
    with TestClient(app) as c:
        ids = [c.post("/api/sessions", files={"file": (f"{p.name}.zip", zip_of(p), "application/zip")}).json()["id"]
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
    assert html.status_code == 200 and 'id="table-ii"' in html.text
    pdf = c.get(f"/api/studies/{stid}/report", params={"format": "pdf"})
    assert pdf.content.startswith(b"%PDF")
    z = zipfile.ZipFile(io.BytesIO(c.get(f"/api/studies/{stid}/report", params={"format": "csv"}).content))
    assert {"table_ii.csv", "statistics.csv", "table_ii_per_subject.csv", "study.json"} <= set(z.namelist())
    assert c.delete(f"/api/studies/{stid}").status_code == 204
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
