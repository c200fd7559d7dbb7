"""The service's security probes (issue #20): manifest paths confined to the upload, Host
allow-list, cross-site requests refused even without a token, body and header limits answered
413/431 (read by a real client from a real server), security headers, the start-up refusal to
serve beyond loopback without a token, and messages that carry no server path."""

import io
import json
import socket
import threading
import time
import zipfile
from pathlib import Path

import httpx
import pytest
import uvicorn
from fastapi.testclient import TestClient
from test_api import zip_of

from handbench.api.app import SAMPLE_SESSION, create_app
from handbench.api.serving import Protocol
from handbench.api.settings import Settings


def manifest_zip(manifest: dict, extra: dict[str, bytes] | None = None, top: str = "S") -> bytes:
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr(f"{top}/session.json", json.dumps(manifest))
        for name, data in (extra or {}).items():
            z.writestr(f"{top}/{name}", data)
    return buf.getvalue()


def sample_manifest() -> dict:
    return json.loads((SAMPLE_SESSION / "session.json").read_text())


@pytest.fixture(scope="module")
def client(tmp_path_factory):
    app = create_app(Settings(data_dir=tmp_path_factory.mktemp("data"), import_sample=False,
                              allowed_hosts="lab.example.org"))
    with TestClient(app, base_url="http://localhost") as c:
        yield c


@pytest.fixture(scope="module")
def stored(client):
    """The sample uploaded once; its folder's path on the server's disk (what an attacker aims at)."""
    r = client.post("/api/sessions?allow_duplicate=true", files={"file": ("S01.zip", zip_of(SAMPLE_SESSION), "application/zip")})
    assert r.status_code == 201, r.text
    sid = r.json()["id"]
    return sid, client.app.state.store.session_dir(sid)


def upload(client, data: bytes, name="s.zip", **kw):
    return client.post("/api/sessions?allow_duplicate=true", files={"file": (name, data, "application/zip")}, **kw)


# ---- the manifest's paths --------------------------------------------------------------------
@pytest.mark.parametrize("field", ["glove", "vicon"])
def test_manifest_paths_outside_the_upload_are_refused_without_an_oracle(client, stored, tmp_path, field):
    sid, folder = stored
    secret = tmp_path / "secret.csv"
    secret.write_text("t_s,DB_PASSWORD\n0,hunter2\n")
    before = client.get("/api/sessions").json()
    messages = set()
    real = {"glove": "glove/static_grasps.parquet", "vicon": "vicon/static_grasps.c3d"}[field]
    for target in (str(folder / real),  # another stored session, by absolute path
                   f"../../sessions/{sid}/{real}",  # … and by climbing out
                   str(secret), "/etc/shadow", "/no/such/file", "glove/../../x.csv", "C:/x.csv"):
        man = sample_manifest()
        rec = next(r for r in man["recordings"] if r["id"] == "static_grasps")
        rec[field] = target
        r = upload(client, manifest_zip(man))
        assert r.status_code == 422, (target, r.text)
        body = r.json()
        assert "hunter2" not in r.text and "DB_PASSWORD" not in r.text
        i = next(i for i, x in enumerate(man["recordings"]) if x["id"] == "static_grasps")
        assert f"session.json: recordings[{i}].{field}: must be a relative path inside the session folder" \
               in body["message"], body
        messages.add(body["message"].split(f"recordings[{i}].{field}: ")[1].split(";")[0])
    # the same answer whether the file exists or not: no existence oracle
    assert len(messages) == 1
    assert client.get("/api/sessions").json() == before


def test_a_folder_upload_cannot_name_files_outside_either(client, stored):
    sid, folder = stored
    man = sample_manifest()
    man["recordings"][0]["glove"] = str(folder / man["recordings"][0]["glove"])
    r = client.post("/api/sessions?allow_duplicate=true", files=[("files", ("session.json", json.dumps(man).encode(), "application/json"))])
    assert r.status_code == 422 and "must be a relative path inside the session folder" in r.json()["message"]
    for bad, why in (("../x/session.json", "'..' in the path"), ("/etc/session.json", "an absolute path"),
                     ("x" * 300, "a name part longer than 200 bytes"), ("a/b/" * 10 + "c", "more than 8 folders deep")):
        r = client.post("/api/sessions?allow_duplicate=true", files=[("files", (bad, b"{}", "application/json"))])
        assert r.status_code == 422 and r.json()["code"] == "unsafe_path" and why in r.json()["message"], r.text
    # a NUL byte in a multipart file name (httpx would escape it: the body is written by hand)
    body = (b'--b\r\nContent-Disposition: form-data; name="files"; filename="se\x00ssion.json"\r\n'
            b"Content-Type: application/json\r\n\r\n{}\r\n--b--\r\n")
    r = client.post("/api/sessions", content=body, headers={"Content-Type": "multipart/form-data; boundary=b"})
    assert r.status_code == 422 and r.json()["code"] == "unsafe_path", r.text
    # a file and a folder of the same name, and a name twice
    for names in (("session.json", "glove", "glove/a.csv"), ("session.json", "session.json")):
        r = client.post("/api/sessions?allow_duplicate=true", files=[("files", (n, b"{}", "application/json")) for n in names])
        assert r.status_code == 422 and r.json()["code"] == "unsafe_path", r.text


def test_only_the_files_the_manifest_names_are_stored(client):
    # beside the session: a junk file and a member that would expand to 1 GiB (never decompressed)
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as z:
        for p in sorted(SAMPLE_SESSION.rglob("*")):
            if p.is_file() and p.name != "calibration.json":
                z.write(p, Path("S01") / p.relative_to(SAMPLE_SESSION))
        z.writestr("S01/notes.txt", "not named by the manifest")
        with z.open("S01/bomb.bin", "w", force_zip64=True) as w:
            block = bytes(1 << 20)
            for _ in range(1024):
                w.write(block)
    assert len(buf.getvalue()) < 60 * 1024**2
    r = upload(client, buf.getvalue())
    assert r.status_code == 201, r.text
    folder = client.app.state.store.session_dir(r.json()["id"])
    stored = sorted(str(p.relative_to(folder)) for p in folder.rglob("*") if p.is_file())
    man = sample_manifest()
    named = {"session.json"} | {r[k] for r in man["recordings"] for k in ("glove", "vicon") if r.get(k)}
    assert stored == sorted(named)  # no truth/, no notes.txt, no bomb.bin
    assert client.delete(f"/api/sessions/{r.json()['id']}").status_code == 204


def test_error_messages_name_the_users_file_not_the_servers_paths(client):
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as z:
        z.writestr("S/readme.txt", "no manifest here")
    r = upload(client, buf.getvalue(), name="my-session.zip")
    assert r.status_code == 422
    assert r.json()["message"] == "my-session.zip: session.json: no session.json in the archive"
    data_dir = str(client.app.state.store.root)
    man = sample_manifest()
    man["recordings"][0]["glove"] = "glove/missing.csv"
    r = upload(client, manifest_zip(man))
    assert r.status_code == 422 and "glove/missing.csv: file: missing file" in r.json()["message"]
    assert data_dir not in r.text and "/tmp" not in r.text


# ---- what an upload may make the service hold -------------------------------------------------
def test_a_member_that_inflates_like_a_zip_bomb_is_refused_as_it_streams(client, stored):
    """A 40 MB CSV of "0" rows deflates ≈ 1000× (the audit's 195 kB upload was 200 MB of CSV and
    3.4 GB of memory to parse): extraction stops at 100× its compressed size."""
    from handbench.io.archive import MAX_RATIO, RATIO_FREE_BYTES

    man = sample_manifest()
    man["recordings"][0]["glove"] = "glove/bomb.csv"
    rows = b"t_s\n" + b"0\n" * (20 * 1024**2)
    data = manifest_zip(man, {"glove/bomb.csv": rows})
    assert len(data) < 100 * 1024 and len(rows) > RATIO_FREE_BYTES
    r = upload(client, data)
    assert r.status_code == 422, r.text
    assert r.json()["message"].startswith(f"s.zip: S/glove/bomb.csv: expands more than {MAX_RATIO}× its compressed size")
    # a real recording deflates ≈ 3× (CSV) or not at all (Parquet): the sample is stored as it was
    assert client.get(f"/api/sessions/{stored[0]}").status_code == 200


def test_an_oversized_manifest_is_refused_before_it_is_inflated(client, monkeypatch):
    import handbench.io.archive as archive

    inflated = []
    real = archive._extract
    monkeypatch.setattr(archive, "_extract", lambda z, info, *a: inflated.append(info.filename) or real(z, info, *a))
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr("S/session.json", b" " * (5 * 1024**2) + b"{}")
    r = upload(client, buf.getvalue())
    assert r.status_code == 422 and "a manifest may have at most 4 MiB" in r.json()["message"], r.text
    assert inflated == []


def test_the_directory_is_bounded_from_the_end_record_before_zipfile_parses_it(client, tmp_path, monkeypatch):
    import struct

    import handbench.io.archive as archive
    from handbench.io.archive import MAX_MEMBERS, _declared_directory

    class NotParsed:  # zipfile must not be reached: it parses the whole directory, whatever the count says
        def __init__(self, *a, **kw):
            raise AssertionError("the central directory was parsed")

    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as z:
        for i in range(MAX_MEMBERS + 1):
            z.writestr(f"S/{i}", b"")
    # and a record that claims one entry for a directory of 25,000: its size gives it away
    big = io.BytesIO()
    with zipfile.ZipFile(big, "w") as z:
        for i in range(25_000):
            z.writestr(f"S/{i:0>150}", b"")
    data = bytearray(big.getvalue())
    struct.pack_into("<HH", data, data.rfind(b"PK\x05\x06") + 8, 1, 1)
    with monkeypatch.context() as m:
        m.setattr(archive.zipfile, "ZipFile", NotParsed)  # (the module's: any ZipFile made here fails)
        r = upload(client, buf.getvalue())
        assert r.status_code == 422 and r.json()["message"] == f"s.zip: entries: {MAX_MEMBERS + 1} entries; at most {MAX_MEMBERS}"
        r = upload(client, bytes(data))
        assert r.status_code == 422 and "a central directory of" in r.json()["message"] and "at most 4 MiB" in r.json()["message"]
    # more than 65,535 entries: the count is in the Zip64 record (zipfile writes one past 0xFFFF)
    path = tmp_path / "many.zip"
    with zipfile.ZipFile(path, "w") as z:
        for i in range(0x10000 + 3):
            z.writestr(str(i), b"")
    assert _declared_directory(path)[0] == 0x10000 + 3
    path.write_bytes(b"not a zip")
    assert _declared_directory(path) is None


@pytest.mark.parametrize("method", [zipfile.ZIP_BZIP2, zipfile.ZIP_LZMA], ids=["bzip2", "lzma"])
def test_methods_zipfile_inflates_without_a_limit_are_refused(client, method):
    """Python's zipfile inflates a bzip2 or LZMA read whole (a 1.4 kB member reached 3.0 GB)."""
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", method) as z:
        z.writestr("S/session.json", json.dumps(sample_manifest()))
    r = upload(client, buf.getvalue())
    assert r.status_code == 422 and r.json()["message"] == (f"s.zip: S/session.json: compression method {method} is "
                                                            f"not supported (use stored or deflate)")


def test_a_member_cannot_borrow_the_next_ones_bytes_as_room_to_expand(client):
    """Its header claims a compressed size reaching the central directory (over a 1.3 MB junk member
    it never reads): the ratio counts the bytes up to the next member's header."""
    import os
    import struct

    man = sample_manifest()
    man["recordings"][0]["glove"] = "glove/bomb.csv"
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr("S/session.json", json.dumps(man))
        z.writestr("S/glove/bomb.csv", b"t_s\n" + b"0\n" * (20 * 1024**2))
        z.writestr("S/junk.bin", os.urandom(1_300_000), compress_type=zipfile.ZIP_STORED)
    data = bytearray(buf.getvalue())
    start_dir = struct.unpack_from("<I", data, data.rfind(b"PK\x05\x06") + 16)[0]
    cd = data.find(b"PK\x01\x02", start_dir)
    while data[cd + 46:cd + 46 + 16] != b"S/glove/bomb.csv":
        cd = data.find(b"PK\x01\x02", cd + 4)
    header = struct.unpack_from("<I", data, cd + 42)[0]
    struct.pack_into("<I", data, cd + 20, start_dir - (header + 30 + 16))  # the claim: up to the directory
    r = upload(client, bytes(data))
    assert r.status_code == 422 and "S/glove/bomb.csv: expands more than 100× its compressed size" in r.json()["message"], r.text


def test_a_csv_header_is_bounded_before_pandas_reads_it(client):
    from handbench.io.limits import MAX_COLUMNS

    man = sample_manifest()
    man["recordings"][0]["glove"] = "glove/wide.csv"
    header = b",".join(b"c%d" % i for i in range(MAX_COLUMNS + 1)) + b"\n"
    r = upload(client, manifest_zip(man, {"glove/wide.csv": header}))
    assert r.status_code == 422, r.text
    assert f"glove/wide.csv: file: {MAX_COLUMNS + 1:,} columns; at most {MAX_COLUMNS:,}" in r.json()["message"]


def test_rows_are_counted_as_a_parser_ends_them_and_as_row_groups_declare_them(tmp_path):
    import struct

    import pandas as pd

    from handbench.io.limits import line_count, parquet_rows

    for text, lines in ((b"a\rb\rc", 3), (b"a\r\nb\r\n", 3), (b"a\nb", 2), (b"", 1)):
        (tmp_path / "t.csv").write_bytes(text)
        assert line_count(tmp_path / "t.csv") == lines, text
    # a footer whose file-level row count says 1 where its four row groups hold 250,000 each: the
    # reader reads the row groups (1,000,000 rows)
    path = tmp_path / "lie.parquet"
    pd.DataFrame({"t_s": range(1_000_000), "x": 1.0}).to_parquet(path, row_group_size=250_000)
    data = path.read_bytes()
    size = struct.unpack_from("<I", data, len(data) - 8)[0]
    footer = data[len(data) - 8 - size:len(data) - 8]
    old, new = b"\x16" + bytes([0x80, 0x89, 0x7A]), b"\x16\x02"  # field 3 (num_rows), zigzag varint: 1e6 → 1
    assert footer.count(old) == 1
    footer = footer.replace(old, new)
    path.write_bytes(data[:len(data) - 8 - size] + footer + struct.pack("<I", len(footer)) + b"PAR1")
    import pyarrow.parquet as pq

    assert pq.ParquetFile(path).metadata.num_rows == 1 and parquet_rows(path) == 1_000_000


@pytest.mark.parametrize("fmt", ["parquet", "csv"])
def test_a_table_with_more_values_than_one_may_hold_is_refused_before_it_is_parsed(client, monkeypatch, fmt):
    """The values (rows × columns) are bounded from the header and the row count: a 3.9 kB Parquet
    file declaring 150 million rows took 2.45 GB to read."""
    import numpy as np
    import pandas as pd
    import pyarrow.parquet as pq

    import handbench.io.limits as limits
    import handbench.io.session as session

    # the limit itself: the paper's recordings (126 s, 18 sensors) far below it, the audit's file above
    assert limits.too_many_values(25_201, 163) is None and limits.too_many_values(150_000_000, 1)
    name = "glove/repeatability_flat"
    table = pd.read_parquet(SAMPLE_SESSION / f"{name}.parquet")
    blob = io.BytesIO()
    if fmt == "parquet":  # with an index of its own: pandas stores it as a column its reader makes the index again
        table.set_axis(pd.Index(np.arange(len(table)) + 7)).to_parquet(blob)
        assert "__index_level_0__" in pq.read_schema(io.BytesIO(blob.getvalue())).names
    else:
        blob.write(table.to_csv(index=False).encode())
    man = sample_manifest()
    rec = next(r for r in man["recordings"] if r["glove"] == f"{name}.parquet")
    rec["glove"] = f"{name}.{fmt}"
    monkeypatch.setattr(limits, "MAX_TABLE_VALUES", table.size - 1)
    parsed = []
    real = session._read_table
    monkeypatch.setattr(session, "_read_table", lambda path: parsed.append(path.name) or real(path))
    r = upload(client, manifest_zip(man, {f"{name}.{fmt}": blob.getvalue()}))
    rows = len(table) + (2 if fmt == "csv" else 0)  # a CSV's lines: the header's and the last newline's
    assert r.status_code == 422, r.text
    assert (f"{name}.{fmt}: file: {rows:,} rows × {table.shape[1]} columns: more than the {table.size - 1:,} values"
            in r.json()["message"]), r.text
    assert f"repeatability_flat.{fmt}" not in parsed


def test_an_unexpected_error_carries_the_security_headers(tmp_path, monkeypatch):
    app = create_app(Settings(data_dir=tmp_path, import_sample=False))
    with TestClient(app, base_url="http://localhost", raise_server_exceptions=False) as c:
        monkeypatch.setattr(app.state.store, "session", lambda sid: 1 / 0)
        r = c.get("/api/sessions/abc")
    assert r.status_code == 500 and r.json()["code"] == "internal_error"
    assert r.headers["x-content-type-options"] == "nosniff" and "default-src 'none'" in r.headers["content-security-policy"]


# ---- Host and cross-site requests ---------------------------------------------------------------
def test_host_allow_list(client):
    assert client.get("/api/health").status_code == 200  # Host: localhost
    for host in ("evil.example", "evil.example:8000", "127.0.0.1.evil.example", "", "localhost@evil", "a b"):
        r = client.get("/api/sessions", headers={"Host": host})
        assert r.status_code == 400 and r.json()["code"] == "invalid_host", host
    for host in ("127.0.0.1:8000", "[::1]:8000", "LOCALHOST", "lab.example.org", "lab.example.org:443"):
        assert client.get("/api/sessions", headers={"Host": host}).status_code == 200, host


def test_cross_site_requests_cannot_change_anything_without_a_token(client, stored):
    sid, folder = stored
    before = client.get("/api/sessions").json()
    forged = [{"Origin": "http://evil.example"},
              {"Origin": "null"},
              {"Sec-Fetch-Site": "cross-site", "Origin": "http://evil.example"},
              {"Sec-Fetch-Site": "same-site", "Origin": "http://dashboard.localhost"},
              {"Sec-Fetch-Site": "cross-site"}]
    for headers in forged:
        # the "simple" multipart POST a foreign page can send without a preflight
        r = upload(client, zip_of(SAMPLE_SESSION), headers=headers)
        assert r.status_code == 403 and r.json()["code"] == "cross_site", (headers, r.text)
        assert client.delete(f"/api/sessions/{sid}", headers=headers).status_code == 403
        assert client.post(f"/api/sessions/{sid}/runs", json={}, headers=headers).status_code == 403
    assert client.get("/api/sessions").json() == before and folder.is_dir()
    # the dashboard's own requests (same origin) and clients that are not browsers pass
    r = client.post(f"/api/sessions/{sid}/runs", json={"filters": ["madgwick"]},
                    headers={"Origin": "http://localhost", "Sec-Fetch-Site": "same-origin"})
    assert r.status_code == 202, r.text
    assert client.post(f"/api/runs/{r.json()['id']}/cancel", headers={"Origin": "http://localhost"}).status_code == 200
    # reading is not changing: a cross-site GET is answered (and unreadable to the page without CORS)
    r = client.get("/api/sessions", headers={"Sec-Fetch-Site": "cross-site", "Origin": "http://evil.example"})
    assert r.status_code == 200 and "access-control-allow-origin" not in r.headers


def test_the_configured_frontend_origin_may_post(tmp_path):
    app = create_app(Settings(data_dir=tmp_path, import_sample=False, cors_origin="http://localhost:5173"))
    with TestClient(app, base_url="http://localhost") as c:
        h = {"Origin": "http://localhost:5173", "Sec-Fetch-Site": "same-site"}
        r = c.post("/api/sessions/nope/runs", json={}, headers=h)
        assert r.status_code == 404  # past the guard: the session does not exist
        h["Origin"] = "http://localhost:5174"
        assert c.post("/api/sessions/nope/runs", json={}, headers=h).status_code == 403


def test_websockets_from_another_origin_are_refused(client):
    from starlette.websockets import WebSocketDisconnect

    for headers in ({"Origin": "http://evil.example"}, {"Host": "evil.example"}):
        with pytest.raises(WebSocketDisconnect) as e:
            with client.websocket_connect("/viewer/abc", headers=headers) as ws:
                ws.receive_text()
        assert e.value.code == 1008


# ---- headers on every response --------------------------------------------------------------
def test_security_headers(client, stored):
    sid, _ = stored
    r = client.get("/api/sessions")
    assert r.headers["x-content-type-options"] == "nosniff" and r.headers["referrer-policy"] == "no-referrer"
    assert "frame-ancestors 'none'" in r.headers["content-security-policy"]
    r = client.get("/")
    if r.headers.get("content-type", "").startswith("text/html"):  # the dashboard is built
        csp = r.headers["content-security-policy"]
        assert "script-src 'self';" in csp and "frame-ancestors 'none'" in csp and r.headers["x-frame-options"] == "DENY"
        # a reload revalidates the page: the 304 has no Content-Type, but its headers replace the
        # cached page's, so it must carry the page's CSP (a 'none' policy blanked every reload)
        again = client.get("/", headers={"If-None-Match": r.headers["etag"]})
        assert again.status_code == 304 and again.headers["content-security-policy"] == csp


# ---- limits answered by a real server to a real client -----------------------------------------
@pytest.fixture(scope="module")
def server(tmp_path_factory):
    app = create_app(Settings(data_dir=tmp_path_factory.mktemp("srv"), import_sample=False, max_upload_mb=2,
                              max_body_kb=64, max_header_kb=16))
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    srv = uvicorn.Server(uvicorn.Config(app, host="127.0.0.1", port=port, log_level="critical", http=Protocol,
                                        h11_max_incomplete_event_size=16 * 1024))
    th = threading.Thread(target=srv.run, daemon=True)
    th.start()
    while not srv.started:
        time.sleep(0.05)
    yield port
    srv.should_exit = True
    th.join(timeout=20)


def raw_exchange(port: int, head: bytes, body_chunks=(), timeout=20.0) -> bytes:
    """Send ``head`` then ``body_chunks`` (ignoring a server that stops reading) and return what came back."""
    with socket.create_connection(("127.0.0.1", port), timeout=timeout) as s:
        try:
            s.sendall(head)
            for chunk in body_chunks:
                s.sendall(chunk)
        except (BrokenPipeError, ConnectionResetError):
            pass
        out = b""
        while True:
            try:
                got = s.recv(65536)
            except ConnectionResetError:
                break
            if not got:
                break
            out += got
        return out


def test_a_huge_header_gets_431(server):
    head = (b"GET /api/health HTTP/1.1\r\nHost: 127.0.0.1\r\nX-Junk: " + b"a" * (1024 * 1024) + b"\r\n\r\n")
    out = raw_exchange(server, head)
    assert out.startswith(b"HTTP/1.1 431 "), out[:200]
    assert json.loads(out.split(b"\r\n\r\n", 1)[1])["code"] == "headers_too_large"
    # and the service still answers
    assert httpx.get(f"http://127.0.0.1:{server}/api/health").status_code == 200


def test_an_over_limit_body_is_refused_from_its_header_before_it_is_sent(server):
    head = (b"POST /api/sessions HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Type: multipart/form-data; boundary=x\r\n"
            b"Content-Length: 534773760\r\n\r\n")
    t0 = time.monotonic()
    with socket.create_connection(("127.0.0.1", server), timeout=10) as s:
        s.sendall(head)  # not one byte of the 510 MB body
        reply = b""
        while not reply.endswith(b"}"):
            got = s.recv(65536)
            if not got:
                break
            reply += got
    assert reply.startswith(b"HTTP/1.1 413 "), reply[:200]
    assert b"larger than 2 MB" in reply and time.monotonic() - t0 < 5
    head = (b"POST /api/sessions/x/retune HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Type: application/json\r\n"
            b"Content-Length: 209715200\r\n\r\n")
    assert raw_exchange(server, head).startswith(b"HTTP/1.1 413 ")


def test_a_chunked_body_is_cut_off_at_the_limit_and_the_client_reads_the_413(server):
    # 3 MB sent chunked (no Content-Length) against the 2 MB upload limit: a real client reads the answer
    def chunks():
        yield b'--x\r\nContent-Disposition: form-data; name="file"; filename="a.zip"\r\n\r\n'
        for _ in range(48):
            yield b"x" * 65536
        yield b"\r\n--x--\r\n"

    r = httpx.post(f"http://127.0.0.1:{server}/api/sessions", content=chunks(),
                   headers={"Content-Type": "multipart/form-data; boundary=x"}, timeout=30)
    assert r.status_code == 413 and r.json()["code"] == "too_large"
    r = httpx.post(f"http://127.0.0.1:{server}/api/sessions/x/retune", content=b"[" * (200 * 1024),
                   headers={"Content-Type": "application/json"}, timeout=30)
    assert r.status_code == 413 and "64 KiB" in r.json()["message"]


def test_an_upload_over_the_limit_with_its_length_is_answered_413_to_httpx(server):
    # httpx sends the whole body before it reads: the server half-closes and drains, so the answer arrives
    r = httpx.post(f"http://127.0.0.1:{server}/api/sessions?allow_duplicate=true", files={"file": ("big.zip", b"\0" * (3 * 1024**2))},
                   timeout=60)
    assert r.status_code == 413 and r.json()["code"] == "too_large"


# ---- start-up ------------------------------------------------------------------------------------
def test_beyond_loopback_the_service_needs_a_real_token(tmp_path):
    for token in (None, "", "short"):
        with pytest.raises(ValueError, match="refusing to serve on 0.0.0.0"):
            create_app(Settings(data_dir=tmp_path, host="0.0.0.0", access_token=token, import_sample=False))
    app = create_app(Settings(data_dir=tmp_path, host="0.0.0.0", access_token="x" * 24, import_sample=False))
    with TestClient(app, base_url="http://localhost") as c:
        assert c.get("/api/sessions").status_code == 401
    with pytest.raises(ValueError, match="MAX_UPLOAD_MB must be positive"):
        create_app(Settings(data_dir=tmp_path, max_upload_mb=0, import_sample=False))


def test_cli_serve_refuses_an_open_network_service(tmp_path, capsys, monkeypatch):
    from handbench.cli import main

    monkeypatch.delenv("HANDBENCH_ACCESS_TOKEN", raising=False)
    assert main(["serve", "--host", "0.0.0.0", "--data-dir", str(tmp_path)]) == 2
    assert "HANDBENCH_ACCESS_TOKEN" in capsys.readouterr().err


def test_compose_requires_a_token():
    import yaml
    from conftest import ROOT

    env = yaml.safe_load((ROOT / "docker-compose.yml").read_text())["services"]["backend"]["environment"]
    assert env["HANDBENCH_ACCESS_TOKEN"].startswith("${HANDBENCH_ACCESS_TOKEN:?")
    # compose interpolates every "$" of a value: "$(" would be an invalid template, "$$" a literal
    assert "$(" not in env["HANDBENCH_ACCESS_TOKEN"] and env["HANDBENCH_ACCESS_TOKEN"].count("$") == 1
