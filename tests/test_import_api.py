"""The import routes: a folder of a glove's per-sensor files uploaded as a browser sends it, the
proposed mapping, the confirmed session stored and checked (its samples equal the originals);
hostile uploads (a path out of the folder, an upload over the limit, a cell that is no number,
a wrong mapping, another site's form) are refused with a 4xx naming the problem."""

from __future__ import annotations

import json

import numpy as np
import pytest
from fastapi.testclient import TestClient
from test_import import originals, write_per_sensor

from handbench.api.app import create_app
from handbench.api.settings import Settings
from handbench.io.session import load_session


@pytest.fixture(scope="module")
def original():
    return originals(3.0)


@pytest.fixture(scope="module")
def client(tmp_path_factory):
    app = create_app(Settings(data_dir=tmp_path_factory.mktemp("data"), import_sample=False, max_upload_mb=20))
    with TestClient(app, base_url="http://localhost") as c:
        yield c


def _files(folder):
    """A browser's folder upload: every file named by its path, the folder's own name first."""
    return [("files", (p.relative_to(folder.parent).as_posix(), p.read_bytes(), "text/csv"))
            for p in sorted(folder.rglob("*")) if p.is_file()]


def test_upload_propose_confirm(client, original, tmp_path):
    src = write_per_sensor(original, tmp_path / "S07")
    (src / "notes.docx").write_bytes(b"not read")
    r = client.post("/api/imports", files=_files(src))
    assert r.status_code == 201, r.text
    p = r.json()
    assert p["folder"] == "S07" and p["open"] == [] and p["guessed"] == {}
    assert {x["id"]: x["kind"] for x in p["recordings"]} == {rid: o["kind"] for rid, o in original.items()}
    assert {k: v for k, v in p["mapping"]["time"].items() if v is not None} == {"column": "Time (ms)", "unit": "ms"}
    assert len(p["mapping"]["columns"]) == 9 and all(c["sensor"] is None for c in p["mapping"]["columns"])
    assert p["columns_by_file"]["sensor_calibration/H_IM.csv"][0] == "Time (ms)"
    # the saved mapping, uploaded again, proposes the same
    again = client.post(f"/api/imports/{p['id']}/proposal", json=p["mapping"])
    assert again.status_code == 200 and again.json()["mapping"] == p["mapping"]
    # a wrong unit on the page: 422 naming the column
    bad = json.loads(json.dumps(p["mapping"]))
    bad["columns"][0]["unit"] = "furlong/s"
    r = client.post(f"/api/imports/{p['id']}/session", json={"mapping": bad, "subject": "S07", "hand_length_m": 0.19})
    assert r.status_code == 422 and "unit 'furlong/s' is not a" in r.json()["message"]
    assert client.get(f"/api/imports/{p['id']}/progress").status_code == 404  # not being written
    r = client.post(f"/api/imports/{p['id']}/session", json={"mapping": p["mapping"], "subject": "S07",
                                                              "hand_length_m": 0.1954})
    assert r.status_code == 201, r.text
    res = r.json()
    assert res["valid"] is True and res["check_text"][-1] == "valid"
    assert [x["id"] for x in res["recordings"]] == list(original)
    assert res["mapping"]["kinds"] == {rid: o["kind"] for rid, o in original.items()}
    sid = res["session"]["id"]
    assert any(s["id"] == sid for s in client.get("/api/sessions").json())
    stored = load_session(client.app.state.store.session_dir(sid))
    for rec in stored.recordings:
        np.testing.assert_allclose(rec.glove.gyr_rad_s, original[rec.id]["gyr"], atol=1e-12)
        np.testing.assert_allclose(rec.glove.acc_m_s2, original[rec.id]["acc"], atol=1e-12)
    # the upload is gone once imported
    assert client.post(f"/api/imports/{p['id']}/proposal", json=p["mapping"]).status_code == 404


def test_hostile_uploads(client, original, tmp_path):
    row = "t,gx [deg/s],gy [deg/s],gz [deg/s],ax [g],ay [g],az [g]\n" + "".join(
        f"{i / 100},{i},0,0,1,0,0\n" for i in range(40))
    r = client.post("/api/imports", files=[("files", ("glove/../../../etc/H_IM.csv", row.encode(), "text/csv"))])
    assert r.status_code == 422 and r.json()["code"] == "unsafe_path"
    r = client.post("/api/imports", files=[("files", ("/etc/H_IM.csv", row.encode(), "text/csv"))])
    assert r.status_code == 422 and r.json()["code"] == "unsafe_path"
    r = client.post("/api/imports", files=[("files", ("g/a.csv", row.encode(), "text/csv")),
                                           ("files", ("g/a.csv", row.encode(), "text/csv"))])
    assert r.status_code == 422 and "sent twice" in r.json()["message"]
    for order in (1, -1):  # a name that is a file and a folder of another (the file system refuses one)
        pair = [("files", ("S1/a.csv", row.encode(), "text/csv")), ("files", ("S1/a.csv/H_IM.csv", row.encode(), "text/csv"))]
        r = client.post("/api/imports", files=pair[::order])
        assert r.status_code == 422 and r.json() == {"code": "unsafe_path", "field": "files",
                                                     "message": "'a.csv' is both a file and a folder"}, r.text
    # more values than one table may hold (bounded before the values are parsed): the table's
    # lines (41 newlines + 1) × 7 columns against a limit of 200
    import handbench.io.limits as limits

    old_limit, limits.MAX_TABLE_VALUES = limits.MAX_TABLE_VALUES, 200
    try:
        r = client.post("/api/imports", files=[("files", ("S1/static_grasps/H_IM.csv", row.encode(), "text/csv"))])
    finally:
        limits.MAX_TABLE_VALUES = old_limit
    assert r.status_code == 422 and "42 rows × 7 columns: more than the 200 values" in r.json()["message"], r.text
    r = client.post("/api/imports", files=[("files", ("g/readme.md", b"# hi", "text/plain"))])
    assert r.status_code == 422 and "no .csv, .tsv, .txt or .c3d" in r.json()["message"]
    broken = row.replace("\n5,", "\n5x,", 1).replace("0.05,5,", "0.05,5°,")
    r = client.post("/api/imports", files=[("files", ("S1/static_grasps/H_IM.csv", broken.encode(), "text/csv"))])
    assert r.status_code == 422
    assert r.json()["message"] == "static_grasps/H_IM.csv: gx [deg/s]: holds a value that is not a number at data row 6: '5°'"
    # over the upload limit (20 MB here): refused from Content-Length before it is read
    big = b"t,gx\n" + b"0.0,1.0\n" * (3 * 1024 * 1024)
    r = client.post("/api/imports", files=[("files", ("S1/r/H_IM.csv", big, "text/csv"))])
    assert r.status_code == 413
    # a mapping that is not one
    r = client.post("/api/imports", files=[("files", ("S1/static_grasps/H_IM.csv", row.encode(), "text/csv")),
                                           ("mapping", ("m.json", b'{"format": "x", "columns": []}', "application/json"))])
    assert r.status_code == 422 and "m.json: format: must be 'handbench-import-mapping'" in r.json()["message"]
    r = client.post("/api/imports/0123456789ab/proposal", json={"columns": []})
    assert r.status_code == 404 and "no import '0123456789ab'" in r.json()["message"]
    for bad in ("..%2F..%2Fsessions", "x" * 12, "..", "0123456789ab%00"):  # never a path: no such import
        assert client.post(f"/api/imports/{bad}/proposal", json={"columns": []}).status_code in (404, 405)
    # another site's form may not post here
    r = client.post("/api/imports", files=[("files", ("S1/a/H_IM.csv", row.encode(), "text/csv"))],
                    headers={"Sec-Fetch-Site": "cross-site"})
    assert r.status_code == 403
    # an out-of-range hand length and an unknown kind
    ok = client.post("/api/imports", files=[("files", ("S1/static_grasps/H_IM.csv", row.encode(), "text/csv"))])
    assert ok.status_code == 201, ok.text
    m = ok.json()["mapping"]
    r = client.post(f"/api/imports/{ok.json()['id']}/session", json={"mapping": m, "subject": "S1", "hand_length_m": 1.9})
    assert r.status_code == 422 and r.json()["field"] == "hand_length_m"
    r = client.post(f"/api/imports/{ok.json()['id']}/session",
                    json={"mapping": m, "subject": "S1", "hand_length_m": 0.19, "kinds": {"static_grasps": "yoga"}})
    assert r.status_code == 422 and "unknown kind 'yoga'" in r.json()["message"]
    assert client.delete(f"/api/imports/{ok.json()['id']}").status_code == 204


def test_a_sensor_file_on_another_clock_answers_422_naming_it(client, original, tmp_path):
    """Issue #34's finding: 3 s of 18 per-sensor files, one's time column shifted by +2e7 ms, the
    proposed mapping confirmed — a 422 naming the file (the joined grid is bounded before it is
    allocated: it took ≈ 10 GB for ≈ 15 s before), and nothing stored."""
    import pandas as pd

    one = {"sensor_calibration": original["sensor_calibration"]}
    src = write_per_sensor(one, tmp_path / "S08")
    f = src / "sensor_calibration" / "R_DST.csv"
    df = pd.read_csv(f, sep=";", decimal=",")
    df["Time (ms)"] += 2e7
    df.to_csv(f, index=False, sep=";", decimal=",", float_format="%.17g")
    before = {s["id"] for s in client.get("/api/sessions").json()}
    r = client.post("/api/imports", files=_files(src))
    assert r.status_code == 201, r.text
    p = r.json()
    r = client.post(f"/api/imports/{p['id']}/session", json={"mapping": p["mapping"], "subject": "S08",
                                                              "hand_length_m": 0.19})
    assert r.status_code == 422, r.text
    assert "sensor_calibration/R_DST.csv" in r.json()["message"] and "do not overlap" in r.json()["message"]
    assert {s["id"] for s in client.get("/api/sessions").json()} == before
    assert client.delete(f"/api/imports/{p['id']}").status_code == 204


def test_c3d_labels_that_are_not_utf8_are_decoded_not_a_500(client, tmp_path):
    """Issue #34 finding 3: one cp1252 byte (an ``é``, a ``°``) in a C3D's analog labels answered
    500 on upload (the label reached the JSON answer as a lone surrogate).  Decoded as Windows-1252
    where it is not UTF-8: the proposal names the channels as the lab's PC wrote them."""
    import ezc3d

    c = ezc3d.c3d()
    c["parameters"]["POINT"]["RATE"]["value"] = [100.0]
    c["parameters"]["POINT"]["LABELS"]["value"] = ["m1"]
    c["data"]["points"] = np.ones((4, 1, 200))
    c["parameters"]["ANALOG"]["RATE"]["value"] = [100.0]
    c["parameters"]["ANALOG"]["LABELS"]["value"] = ["gyroXX.x", "gyroXX.y", "gyroXX.z"]
    c["parameters"]["ANALOG"]["UNITS"]["value"] = ["degXs"] * 3
    c["data"]["analogs"] = np.zeros((1, 3, 200))
    c.write(str(tmp_path / "a.c3d"))
    raw = (tmp_path / "a.c3d").read_bytes()
    for ax in b"xyz":
        raw = raw.replace(b"gyroXX." + bytes([ax]), b"gyr\xe9\xb0o." + bytes([ax]))  # cp1252 'é°', same length
    raw = raw.replace(b"degXs", b"deg\xb0s")
    r = client.post("/api/imports", files=[("files", ("S9/static_grasps.c3d", raw, "application/octet-stream"))])
    assert r.status_code == 201, r.text
    body = r.json()
    assert body["columns_by_file"]["static_grasps.c3d"] == ["gyré°o.x", "gyré°o.y", "gyré°o.z"]
    assert client.delete(f"/api/imports/{body['id']}").status_code == 204


def test_discarding_an_import_while_it_is_written_is_a_409_never_a_500(client, original, tmp_path):
    """Issue #34 finding 4: ``DELETE /api/imports/{id}`` while its confirm ran answered 500 in the
    first ≈ 0.5 s.  A discard while the import is being written is refused (409), deterministically;
    raced for real, every answer is a 2xx or 4xx and the session is stored whole or not at all."""
    import threading

    src = write_per_sensor({"sensor_calibration": original["sensor_calibration"]}, tmp_path / "S11")
    p = client.post("/api/imports", files=_files(src)).json()
    client.app.state.import_progress[p["id"]] = {"step": "reading", "progress": 0.1}  # as a confirm under way
    try:
        r = client.delete(f"/api/imports/{p['id']}")
        assert r.status_code == 409 and "is being written" in r.json()["message"]
    finally:
        client.app.state.import_progress.pop(p["id"])
    before = {s["id"] for s in client.get("/api/sessions").json()}
    answers = {}

    def confirm():
        answers["confirm"] = client.post(f"/api/imports/{p['id']}/session",
                                         json={"mapping": p["mapping"], "subject": "S11", "hand_length_m": 0.19})

    t = threading.Thread(target=confirm)
    t.start()
    deletes = []
    while t.is_alive():
        deletes.append(client.delete(f"/api/imports/{p['id']}").status_code)
    t.join()
    assert all(code in (204, 404, 409) for code in deletes), deletes
    assert answers["confirm"].status_code in (201, 404, 409), answers["confirm"].text
    after = {s["id"] for s in client.get("/api/sessions").json()} - before
    if answers["confirm"].status_code == 201:
        sid = answers["confirm"].json()["session"]["id"]
        assert after == {sid} and client.get(f"/api/sessions/{sid}").status_code == 200
    else:
        assert after == set()


def test_staged_imports_are_bounded_in_number_and_bytes_and_swept(tmp_path, original):
    """Issue #34 finding 6: staged uploads were kept 6 h with no limit on how many (33 were left
    after a run).  With ``max_staged_imports = 3`` the fourth upload drops the oldest (its id then a
    404 that says why); a byte budget drops the oldest too, an upload older than 6 hours goes
    whatever the budget (the sweep runs on every upload and every 10 minutes); a service starting
    on the data folder finds none left (its store clears ``tmp/`` at start)."""
    import os
    import time

    from handbench.api.routes.imports import drop_staged

    settings = Settings(data_dir=tmp_path / "data", import_sample=False, max_upload_mb=20, max_staged_imports=3)
    src = write_per_sensor({"sensor_calibration": original["sensor_calibration"]}, tmp_path / "S12")
    files = _files(src)
    staged = lambda: sorted(p.name[len("import-"):] for p in (tmp_path / "data" / "tmp").glob("import-*"))  # noqa: E731
    with TestClient(create_app(settings), base_url="http://localhost") as c:
        ids = []
        for _ in range(4):
            r = c.post("/api/imports", files=files)
            assert r.status_code == 201, r.text
            ids.append(r.json()["id"])
            time.sleep(0.02)  # distinct modification times: the oldest is the first
        assert staged() == sorted(ids[1:])
        r = c.post(f"/api/imports/{ids[0]}/proposal", json={"columns": []})
        assert r.status_code == 404 and "only the newest ones are kept" in r.json()["message"]
        per = sum(f.stat().st_size for f in (tmp_path / "data" / "tmp" / f"import-{ids[1]}").rglob("*") if f.is_file())
        budget_mb = -(-per // 1024**2)  # the whole MiB at or above one upload
        assert per <= budget_mb * 1024**2 < 2 * per  # room for exactly one of them
        store = c.app.state.store
        tight = Settings(data_dir=tmp_path / "data", import_sample=False, max_staged_import_mb=budget_mb)
        assert drop_staged(store, tight) == ids[1:3] and staged() == [ids[3]]
        old = tmp_path / "data" / "tmp" / f"import-{ids[3]}"
        os.utime(old, (time.time() - 7 * 3600, time.time() - 7 * 3600))
        c.app.state.import_progress[ids[3]] = {"step": "reading", "progress": 0.5}  # being written: kept
        assert drop_staged(store, settings, busy=set(c.app.state.import_progress)) == [] and staged() == [ids[3]]
        c.app.state.import_progress.pop(ids[3])
        assert drop_staged(store, settings) == [ids[3]] and staged() == []
        r = c.post("/api/imports", files=files)
        assert r.status_code == 201
    with TestClient(create_app(settings), base_url="http://localhost"):
        assert staged() == []


def test_an_unknown_address_or_method_says_what_to_do(client):
    """Issue #34 finding 6: an address the API does not have answered 404 "Not Found", a method a
    route does not take 405 "Method Not Allowed" — nothing a person can act on.  Both now name the
    request, and the 405 the methods the route takes (its Allow header kept)."""
    r = client.get("/api/nope")
    assert r.status_code == 404
    assert r.json() == {"code": "not_found", "field": None,
                        "message": "no such address: GET /api/nope (the API's routes are listed at /docs and in "
                                   "shared/openapi.json)"}
    r = client.put("/api/imports")
    assert r.status_code == 405 and r.headers["allow"] == "POST"
    assert r.json()["message"] == "PUT is not taken by /api/imports; it takes POST"
