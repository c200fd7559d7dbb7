"""The export route: a stored session's angles as a zip whose files parse (ezc3d, OpenSim), and
4xx with a message on bad input."""

from __future__ import annotations

import io
import zipfile

import ezc3d
import numpy as np
import pytest
from fastapi.testclient import TestClient
from test_api import zip_of

from handbench.api.app import SAMPLE_SESSION, create_app
from handbench.api.settings import Settings


@pytest.fixture(scope="module")
def api(tmp_path_factory):
    app = create_app(Settings(data_dir=tmp_path_factory.mktemp("data"), import_sample=False))
    with TestClient(app, base_url="http://localhost") as c:
        r = c.post("/api/sessions?allow_duplicate=true", files={"file": ("S01.zip", zip_of(SAMPLE_SESSION), "application/zip")})
        assert r.status_code == 201, r.text
        yield c, app, r.json()["id"]


def _post(c, sid, **body):
    return c.post(f"/api/sessions/{sid}/export", json=body)


def test_export_route_returns_a_zip_whose_files_parse(api, tmp_path):
    c, app, sid = api
    r = _post(c, sid, format="c3d", recordings=["static_grasps"], filters=["madgwick"], overrides={"madgwick": {"beta": 0.05}})
    assert r.status_code == 200, r.text
    assert r.headers["content-type"] == "application/zip"
    assert 'filename="handbench-S01-c3d.zip"' in r.headers["content-disposition"]
    z = zipfile.ZipFile(io.BytesIO(r.content))
    assert sorted(z.namelist()) == ["S01-c3d/export.json", "S01-c3d/static_grasps.c3d"]
    z.extractall(tmp_path)
    c3d = ezc3d.c3d(str(tmp_path / "S01-c3d" / "static_grasps.c3d"))
    labels = list(c3d["parameters"]["POINT"]["ANGLES"]["value"])
    assert labels[:2] == ["madgwick_I_MCP_flex", "madgwick_I_MCP_abd"] and len(labels) == 20 + 16
    # the angles the service's evaluator has for those gains, to float32
    from handbench.filters import make_params

    ev = app.state.jobs.evaluator(sid)
    want = np.degrees(ev.imu_angles("madgwick", make_params("madgwick", {"beta": 0.05}), "static_grasps")[:, 0])
    assert np.array_equal(c3d["data"]["points"][0, 0], want.astype(np.float32).astype(np.float64))
    assert list((app.state.store.root / "tmp").iterdir()) == []  # the build folder went with the response


def test_export_route_mot_holds_the_model_and_parses_in_opensim(api, tmp_path):
    from handbench.export import require_opensim

    osim = require_opensim()
    c, _, sid = api
    r = _post(c, sid, format="mot", recordings=["static_grasps"], filters=["madgwick"])
    assert r.status_code == 200, r.text
    zipfile.ZipFile(io.BytesIO(r.content)).extractall(tmp_path)
    d = tmp_path / "S01-mot"
    assert sorted(p.name for p in d.iterdir()) == ["export.json", "hand.osim", "static_grasps_madgwick.mot",
                                                   "static_grasps_optical.mot"]
    table = osim.TimeSeriesTable(str(d / "static_grasps_madgwick.mot"))
    model = osim.Model(str(d / "hand.osim"))
    cs = model.getCoordinateSet()
    assert set(table.getColumnLabels()) == {cs.get(i).getName() for i in range(cs.getSize())}


def test_export_route_refuses_bad_input_with_a_message(api):
    c, app, sid = api
    cases = [
        (_post(c, "nope", format="csv"), 404, "session_id"),
        (_post(c, sid, format="csv", recordings=["../session.json"]), 404, "recording"),
        (_post(c, sid, format="xls"), 422, "format"),
        (_post(c, sid, format="csv", filters=["kalman9"]), 422, "filters.0"),
        (_post(c, sid, format="csv", filters=["madgwick"], overrides={"gncf": {"alpha": 0.1}}), 422, "overrides"),
        (_post(c, sid, format="csv", filters=["madgwick"], overrides={"madgwick": {"nope": 1}}), 422, "overrides.madgwick"),
        (_post(c, sid, format="csv", recordings=[]), 422, "recordings"),
    ]
    for r, status, field in cases:
        assert r.status_code == status, (r.status_code, r.text)
        body = r.json()
        assert body["field"] == field and body["message"], body
    # one export per session at a time
    from handbench.api.routes.exports import _one_at_a_time

    with _one_at_a_time(app, sid, f"session {sid}", "session_id"):  # as a build in progress holds it
        r = _post(c, sid, format="csv", recordings=["static_grasps"], filters=["madgwick"])
        assert r.status_code == 409 and r.json()["code"] == "busy", r.text
    r = _post(c, sid, format="csv", recordings=["static_grasps"], filters=["madgwick"])
    assert r.status_code == 200, r.text  # and let go of once it is done


def test_a_study_exports_every_session_in_one_zip(api, tmp_path):
    """A study's export: one folder per subject at the study's gains and method, the files parse;
    a deleted session is named in excluded.json; a filter the study did not run is a 422."""
    import json

    import pandas as pd

    from handbench.simulate.session import write_subject

    c, app, sid = api
    other = c.post("/api/sessions", files={"file": ("S02.zip", zip_of(write_subject(tmp_path / "sim", 1, 5, "short")),
                                                     "application/zip")})
    assert other.status_code == 201, other.text
    gone = c.post("/api/sessions", files={"file": ("S03.zip", zip_of(write_subject(tmp_path / "sim", 2, 6, "short")),
                                                    "application/zip")}).json()["id"]
    params = {"filters": ["madgwick", "ekf"], "overrides": {"madgwick": {"beta": 0.05}}, "method": "anatomical",
              "name": "pilot", "session_ids": [sid, other.json()["id"], gone]}
    stid = app.state.store.add_study("pilot", params)
    assert c.delete(f"/api/sessions/{gone}").status_code == 204
    r = c.post(f"/api/studies/{stid}/export", json={"format": "csv", "filters": ["madgwick"]})
    assert r.status_code == 200, r.text
    assert 'filename="handbench-pilot-csv.zip"' in r.headers["content-disposition"]
    z = zipfile.ZipFile(io.BytesIO(r.content))
    z.extractall(tmp_path / "out")
    root = tmp_path / "out" / "pilot-csv"
    assert sorted(p.name for p in root.iterdir()) == ["S01", "S02", "excluded.json"]
    assert json.loads((root / "excluded.json").read_text()) == [{"session": gone, "reason": "deleted after the study was made"}]
    for subject in ("S01", "S02"):
        meta = json.loads((root / subject / "export.json").read_text())
        assert meta["subject"] == subject and meta["joint_angles_method"] == "anatomical"
        assert set(meta["algorithms"]) <= {"madgwick", "optical"} and meta["algorithms"]["madgwick"]["params"]["beta"] == 0.05
        angles = pd.read_csv(root / subject / "angles.csv")
        assert set(angles["algorithm"]) == set(meta["algorithms"]) and np.isfinite(angles["angle_deg"]).mean() > 0.9
    r = c.post(f"/api/studies/{stid}/export", json={"format": "csv", "filters": ["gncf"]})
    assert r.status_code == 422 and "did not evaluate gncf" in r.json()["message"]
    assert c.post("/api/studies/nope/export", json={"format": "csv"}).status_code == 404
