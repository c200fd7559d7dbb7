"""The service: sessions, runs with streamed progress, live tuning, errors, access, storage."""

import io
import json
import math
import shutil
import sqlite3
import time
import zipfile
from pathlib import Path

import numpy as np
import pytest
from conftest import ROOT
from fastapi.testclient import TestClient

from handbench.api.app import SAMPLE_SESSION, create_app
from handbench.api.encoding import decode_array
from handbench.api.settings import Settings
from handbench.api.storage import Store
from handbench.pipeline import Evaluator, make_params


def zip_of(folder: Path) -> bytes:
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_STORED) as z:
        for p in sorted(folder.rglob("*")):
            if p.is_file() and p.name != "calibration.json":
                z.write(p, Path("S01") / p.relative_to(folder))
    return buf.getvalue()


def _lists(doc):
    return {k: v.tolist() if hasattr(v, "tolist") else v for k, v in doc.items()}


@pytest.fixture(scope="module")
def sample_zip():
    return zip_of(SAMPLE_SESSION)


@pytest.fixture(scope="module")
def client(tmp_path_factory):
    app = create_app(Settings(data_dir=tmp_path_factory.mktemp("data")))
    with TestClient(app, base_url="http://localhost") as c:
        yield c


def wait(client, run_id, timeout=600):
    """A run's end (the bound only catches a hang: the first run on a fresh checkout compiles every
    kernel — minutes on 2 loaded cores — which later processes load from numba's cache)."""
    t0 = time.time()
    while time.time() - t0 < timeout:
        r = client.get(f"/api/runs/{run_id}").json()
        if r["status"] in ("done", "failed", "cancelled"):
            return r
        time.sleep(0.2)
    raise AssertionError("run did not finish")


def test_first_start_imports_the_sample(client):
    s = client.get("/api/sessions").json()
    assert len(s) == 1 and s[0]["subject"] == "S01" and len(s[0]["recordings"]) == 7
    # … and processes it, so the dashboard has results at once
    runs = client.get(f"/api/sessions/{s[0]['id']}/runs").json()
    assert len(runs) == 1 and runs[0]["params"]["filters"] == ["ekf", "gncf", "madgwick", "vqf", "chain"]
    assert wait(client, runs[0]["id"])["status"] == "done"


def test_upload_get_delete(client, sample_zip):
    r = client.post("/api/sessions?allow_duplicate=true", files={"file": ("S01.zip", sample_zip, "application/zip")})
    assert r.status_code == 201, r.text
    sid = r.json()["id"]
    assert client.get(f"/api/sessions/{sid}").json()["hand_length_m"] > 0.1
    assert client.delete(f"/api/sessions/{sid}").status_code == 204
    r = client.get(f"/api/sessions/{sid}")
    assert r.status_code == 404 and r.json() == {"code": "not_found", "message": f"no session {sid!r}", "field": "session_id"}


def test_the_same_content_twice_is_offered_as_the_existing_session(client, sample_zip):
    """The sample is stored on first start: uploading it again (as a .zip under another name, or as
    a folder's files) is refused with 409 naming that session, and stores nothing; asked for, a copy
    is stored.  Different content (another subject) is not a duplicate."""
    from handbench.simulate.session import write_subject

    first = next(s for s in client.get("/api/sessions").json() if s["name"] == "sample session")
    before = len(client.get("/api/sessions").json())
    r = client.post("/api/sessions", files={"file": ("renamed.zip", sample_zip, "application/zip")})
    assert r.status_code == 409 and r.json()["code"] == "duplicate" and r.json()["session_id"] == first["id"]
    assert r.json()["message"].startswith("This session is already stored: sample session, uploaded ")
    folder = [("files", (f"S01/{p.relative_to(SAMPLE_SESSION).as_posix()}", p.read_bytes()))
              for p in sorted(SAMPLE_SESSION.rglob("*")) if p.is_file() and p.name != "calibration.json"]
    r = client.post("/api/sessions", files=folder)
    assert r.status_code == 409 and r.json()["session_id"] == first["id"]
    assert len(client.get("/api/sessions").json()) == before
    copy = client.post("/api/sessions?allow_duplicate=true", files={"file": ("S01.zip", sample_zip, "application/zip")})
    assert copy.status_code == 201 and copy.json()["id"] != first["id"] and copy.json()["name"] is None
    # renamed: the name is the user's, the subject stays; a blank name is refused
    r = client.patch(f"/api/sessions/{copy.json()['id']}", json={"name": "  S01, second visit "})
    assert r.status_code == 200 and r.json()["name"] == "S01, second visit" and r.json()["subject"] == "S01"
    assert client.patch(f"/api/sessions/{copy.json()['id']}", json={"name": "   "}).status_code == 422
    assert client.patch("/api/sessions/nope", json={"name": "x"}).status_code == 404
    assert client.delete(f"/api/sessions/{copy.json()['id']}").status_code == 204
    import tempfile
    with tempfile.TemporaryDirectory() as tmp:
        other = write_subject(Path(tmp), 1, 3, "short")
        r = client.post("/api/sessions", files={"file": ("S02.zip", zip_of(other), "application/zip")})
        assert r.status_code == 201, r.text
        assert client.delete(f"/api/sessions/{r.json()['id']}").status_code == 204


def test_bad_uploads_are_4xx_and_lose_nothing(client, sample_zip, tmp_path):
    before = client.get("/api/sessions").json()
    r = client.post("/api/sessions?allow_duplicate=true", files={"file": ("x.zip", b"not a zip", "application/zip")})
    assert r.status_code == 400 and r.json()["code"] == "not_a_zip"
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as z:
        z.writestr("../../evil.txt", "x")
        z.writestr("session.json", "{}")
    r = client.post("/api/sessions?allow_duplicate=true", files={"file": ("evil.zip", buf.getvalue(), "application/zip")})
    assert r.status_code == 422 and r.json()["message"] == "evil.zip: ../../evil.txt: unsafe entry: '..' in the path"
    # a session whose glove file is missing
    broken = tmp_path / "S01"
    shutil.copytree(SAMPLE_SESSION, broken)
    (broken / "glove" / "static_grasps.parquet").unlink()
    r = client.post("/api/sessions?allow_duplicate=true", files={"file": ("b.zip", zip_of(broken), "application/zip")})
    assert r.status_code == 422 and r.json()["code"] == "invalid_session"
    assert "glove/static_grasps.parquet: file: missing file" in r.json()["message"]
    r = client.post("/api/sessions")
    assert r.status_code == 422 and r.json()["field"] == "file"
    assert client.get("/api/sessions").json() == before


def test_run_with_streamed_progress_and_result(client):
    sid = client.get("/api/sessions").json()[0]["id"]
    r = client.post(f"/api/sessions/{sid}/runs", json={"filters": ["madgwick", "ekf"],
                                                      "overrides": {"madgwick": {"beta": 0.05}}})
    assert r.status_code == 202, r.text
    rid = r.json()["id"]
    events = []
    with client.stream("GET", f"/api/runs/{rid}/events") as s:
        for line in s.iter_lines():
            if line.startswith("event:"):
                events.append(line.split(":", 1)[1].strip())
            if events and events[-1] == "end":
                break
    assert events[0] == "progress" and events[-1] == "end" and events.count("progress") >= 2
    run = wait(client, rid)
    assert run["status"] == "done" and run["progress"] == 1.0
    res = client.get(f"/api/runs/{rid}/result").json()
    assert res["algorithms"]["madgwick"]["params"]["beta"] == 0.05
    assert set(res["algorithms"]) == {"madgwick", "ekf"}
    assert [x["id"] for x in client.get(f"/api/sessions/{sid}/runs").json()][-1] == rid
    # the run's traces, compact: they decode to the evaluator's own (float32 precision)
    r = client.get(f"/api/runs/{rid}/traces", params={"recording": "circular_pointing"})
    assert r.status_code == 200, r.text
    tr = r.json()
    assert set(tr["filters"]) == {"madgwick", "ekf"}
    ev = Evaluator(SAMPLE_SESSION)
    want = ev.traces("madgwick", make_params("madgwick", {"beta": 0.05}), "circular_pointing")
    got = tr["filters"]["madgwick"]
    imu = decode_array(got["imu_deg"])
    assert imu.shape == (20, got["n"]) == (20, len(want["t_s"])) and got["rate_hz"] == 20.0
    np.testing.assert_allclose(imu, want["imu_deg"].T, rtol=1e-6, atol=1e-4)
    opt = decode_array(got["optical_deg"])
    assert np.array_equal(np.isnan(opt), np.isnan(want["optical_deg"].T))
    assert got["t0_s"] == want["t_s"][0]
    # float32 + base64: ≈ 4/3 × 4 bytes per value, a third of the JSON numbers
    assert len(json.dumps(got)) < 0.5 * len(json.dumps(_lists(want)))
    # the session's comparison report carries the result's own numbers
    r = client.get(f"/api/runs/{rid}/report")
    assert r.status_code == 200 and "attachment" in r.headers["content-disposition"]
    v = res["algorithms"]["ekf"]["table_ii"]["static_dof_error_deg"]
    assert f"<td class=num>{v:.2f}</td>" in r.text and 'Plotly.newPlot("fig-dof_errors"' in r.text
    r = client.get(f"/api/runs/{rid}/traces", params={"recording": "nope"})
    assert r.status_code == 404 and r.json()["field"] == "recording"


def test_bad_run_requests(client):
    sid = client.get("/api/sessions").json()[0]["id"]
    r = client.post(f"/api/sessions/{sid}/runs", json={"overrides": {"madgwick": {"beta": -1}}})
    assert r.status_code == 422 and r.json()["code"] == "invalid_gain" and "beta must be" in r.json()["message"]
    r = client.post(f"/api/sessions/{sid}/runs", json={"filters": ["kalman"]})
    assert r.status_code == 422 and r.json()["field"] == "filters.0"
    assert client.post("/api/sessions/nope/runs", json={}).status_code == 404
    assert client.get("/api/runs/nope/result").status_code == 404


def test_cancel(client):
    sid = client.get("/api/sessions").json()[0]["id"]
    rid = client.post(f"/api/sessions/{sid}/runs", json={"filters": ["gncf"], "method": "paper"}).json()["id"]
    client.post(f"/api/runs/{rid}/cancel")
    run = wait(client, rid)
    assert run["status"] == "cancelled"
    r = client.get(f"/api/runs/{rid}/result")
    assert r.status_code == 409 and r.json()["code"] == "not_ready"


def test_tune(client):
    sid = client.get("/api/sessions").json()[0]["id"]
    r = client.post(f"/api/sessions/{sid}/retune", json={"filter": "madgwick", "params": {"beta": 0.08},
                                                       "recording": "circular_pointing"})
    assert r.status_code == 200, r.text
    body = r.json()
    assert body["params"]["beta"] == 0.08 and body["metrics"]["pointing_rmse_deg"] > 0
    imu = decode_array(body["traces"]["imu_deg"])
    assert imu.shape == (20, body["traces"]["n"]) and np.all(np.isfinite(imu))
    r = client.post(f"/api/sessions/{sid}/retune", json={"filter": "madgwick", "params": {"betta": 1}, "recording": "circular_pointing"})
    assert r.status_code == 422 and "unknown parameter" in r.json()["message"]
    r = client.post(f"/api/sessions/{sid}/retune", json={"filter": "madgwick", "recording": "nope"})
    assert r.status_code == 404 and r.json()["field"] == "recording"


def test_access_token_and_cors(tmp_path):
    app = create_app(Settings(data_dir=tmp_path, access_token="s3cret", cors_origin="http://localhost:5173",
                              import_sample=False))
    with TestClient(app, base_url="http://localhost") as c:
        r = c.get("/api/sessions")
        assert r.status_code == 401 and r.json()["code"] == "unauthorized"
        assert c.get("/api/sessions", headers={"Authorization": "Bearer wrong"}).status_code == 401
        assert c.get("/api/sessions", headers={"Authorization": "Bearer s3cret"}).json() == []
        r = c.options("/api/sessions", headers={"Origin": "http://localhost:5173", "Access-Control-Request-Method": "GET"})
        assert r.headers.get("access-control-allow-origin") == "http://localhost:5173"
        r = c.options("/api/sessions", headers={"Origin": "http://evil.example", "Access-Control-Request-Method": "GET"})
        assert "access-control-allow-origin" not in r.headers
    assert Settings().host == "127.0.0.1"


def test_interrupted_run_is_marked_failed(tmp_path):
    from handbench.api.routes.sessions import import_session

    store = Store(tmp_path)
    rid = store.add_run(import_session(store, SAMPLE_SESSION), {"filters": ["ekf"]})
    store.update_run(rid, status="running")
    again = Store(tmp_path)  # the server restarted
    r = again.run(rid)
    assert r["status"] == "failed" and "interrupted" in r["error"]
    assert sqlite3.connect(tmp_path / "handbench.sqlite3").execute("PRAGMA journal_mode").fetchone()[0] == "wal"


def test_openapi_schema_is_committed_and_current():
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        schema = create_app(Settings(data_dir=Path(tmp), import_sample=False)).openapi()
    committed = json.loads((ROOT / "shared" / "openapi.json").read_text())
    assert committed == json.loads(json.dumps(schema)), "shared/openapi.json drifted: run write_openapi"
    from handbench.api.app import algorithms_document

    shared = json.loads((ROOT / "shared" / "algorithms.json").read_text())
    assert shared == algorithms_document(), "shared/algorithms.json drifted: run write_openapi"
    from handbench.api.app import metrics_document

    assert json.loads((ROOT / "shared" / "metrics.json").read_text()) == metrics_document(), \
        "shared/metrics.json drifted: run write_openapi"


def test_upload_as_files_in_one_request(client):
    files = [("files", (f"S01/{p.relative_to(SAMPLE_SESSION).as_posix()}", p.read_bytes()))
             for p in sorted(SAMPLE_SESSION.rglob("*")) if p.is_file() and p.name != "calibration.json"]
    r = client.post("/api/sessions?allow_duplicate=true", files=files)
    assert r.status_code == 201, r.text
    sid = r.json()["id"]
    assert client.get(f"/api/sessions/{sid}").json()["subject"] == "S01"
    client.delete(f"/api/sessions/{sid}")
    r = client.post("/api/sessions?allow_duplicate=true", files=[("files", ("../session.json", b"{}"))])
    assert r.status_code == 422 and r.json()["code"] == "unsafe_path"
    r = client.post("/api/sessions?allow_duplicate=true", files=[("files", ("glove/x.csv", b"t_s\n0\n"))])
    assert r.status_code == 422 and "session.json" in r.json()["message"]


def test_filters_describe_the_paper_gains(client):
    info = {f["name"]: f for f in client.get("/api/filters").json()}
    assert set(info) == {"ekf", "gncf", "madgwick", "vqf", "chain"}
    assert [n for n, f in info.items() if f["beyond_paper"]] == ["vqf", "chain"] and "beyond the paper" in info["vqf"]["label"]
    for name, f in info.items():
        p = make_params(name)
        for g in f["gains"]:
            assert g["default"] == getattr(p, g["name"]) and g["min"] <= g["default"] <= g["max"]
    assert {g["name"] for g in info["madgwick"]["gains"]} >= {"beta", "zeta", "beta_startup"}
    # the accepted range the dashboard checks typed-in values against is the one the filter enforces
    for name, f in info.items():
        for g in f["gains"]:
            lo, hi, is_open = g["accepts_min"], g["accepts_max"], g["accepts_min_open"]
            assert lo <= g["min"] and (hi is None or g["max"] <= hi)
            beyond = g["max"] * 2 if hi is None else hi
            assert getattr(make_params(name, {g["name"]: beyond}), g["name"]) == beyond  # beyond the slider: taken
            if hi is not None:
                with pytest.raises(ValueError, match=g["name"]):
                    make_params(name, {g["name"]: math.nextafter(hi, math.inf)})
            if is_open:
                with pytest.raises(ValueError, match=g["name"]):
                    make_params(name, {g["name"]: lo})
            else:
                make_params(name, {g["name"]: lo})
                with pytest.raises(ValueError, match=g["name"]):
                    make_params(name, {g["name"]: math.nextafter(lo, -math.inf)})
    assert [(g["accepts_min"], g["accepts_max"]) for g in info["madgwick"]["gains"]][0] == (0.0, 100.0)
    assert [g["name"] for g in info["gncf"]["gains"]] == ["alpha"]
    from handbench.filters.registry import colors, labels

    assert {n: f["color"] for n, f in info.items()} == {n: c for n, c in colors().items() if n != "optical"}
    assert {n: f["label"] for n, f in info.items()} == labels(optical=False)


def test_download_names_survive_any_subject_id():
    from handbench.api.routes import attachment

    h = attachment('handbench-Łukasz "x"\n.html')["Content-Disposition"]
    h.encode("latin-1")  # an HTTP header must be; the subject id need not
    assert 'filename="handbench-_ukasz_x_.html"' in h and "filename*=UTF-8''handbench-%C5%81ukasz%20%22x%22%0A.html" in h


def test_the_service_compiles_the_live_kernels_before_it_says_ready(tmp_path):
    """Serving starts the warm-up: /api/health says ready once every streamed (live-path) kernel
    is compiled or loaded, so that the first gain change does not wait for a compiler."""
    from handbench import runner
    from handbench.filters.registry import registry

    streamed = {f"{n}:streamed" for n, s in registry().items() if s.streamed is not None}
    assert streamed >= {"ekf:streamed", "gncf:streamed", "madgwick:streamed"}
    with TestClient(create_app(Settings(data_dir=tmp_path, import_sample=False)), base_url="http://localhost") as c:
        t0 = time.time()
        while not c.get("/api/health").json()["ready"]:
            assert time.time() - t0 < 900, "the warm-up did not end"
            time.sleep(0.2)
        assert streamed <= runner._COMPILED
