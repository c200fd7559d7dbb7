"""Hostile and clumsy input (issue #20): every case that once answered 500, then generated ones —
hypothesis over manifests and glove tables, byte flips over a zip and over a C3D file.  Each
asserts: no 5xx, a JSON error body without a traceback or a server path, the server still answers,
and every stored session byte-identical before and after.  ``bench/fuzz.py`` runs thousands."""

import hashlib
import io
import json
import struct
import zipfile
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from fastapi.testclient import TestClient
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from test_session_io import make_session

from handbench.api.app import create_app
from handbench.api.settings import Settings


def tree(folder: Path) -> dict[str, str]:
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file()}


def zip_dir(folder: Path, top: str = "S") -> bytes:
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as z:
        for p in sorted(folder.rglob("*")):
            if p.is_file():
                z.write(p, f"{top}/{p.relative_to(folder)}")
    return buf.getvalue()


@pytest.fixture(scope="module")
def small(tmp_path_factory) -> Path:
    """A small valid session (3 sensors, 2 s, a C3D): the base every case mutates."""
    return make_session(tmp_path_factory.mktemp("small") / "S")


@pytest.fixture(scope="module")
def service(tmp_path_factory, small):
    app = create_app(Settings(data_dir=tmp_path_factory.mktemp("data"), import_sample=False))
    with TestClient(app, base_url="http://localhost", raise_server_exceptions=False) as c:
        r = c.post("/api/sessions?allow_duplicate=true", files={"file": ("small.zip", zip_dir(small), "application/zip")})
        assert r.status_code == 201, r.text
        yield c


@pytest.fixture
def guarded(service):
    """The client; after the test, every stored session is as it was and the server answers."""
    store = service.app.state.store
    before = {s["id"]: tree(store.session_dir(s["id"])) for s in store.sessions()}
    yield service
    after = {s["id"]: tree(store.session_dir(s["id"])) for s in store.sessions() if s["id"] in before}
    assert after == before
    assert service.get("/api/health").status_code == 200


def assert_clean_4xx(r, *codes):
    assert 400 <= r.status_code < 500, (r.status_code, r.text[:400])
    if codes:
        assert r.status_code in codes, (r.status_code, r.text[:400])
    body = r.json()
    assert set(body) == {"code", "message", "field"} and body["message"]
    for leak in ("Traceback", "File \"", "/tmp/", "site-packages", "handbench-data"):
        assert leak not in r.text, r.text[:400]
    return body


def upload(client, data: bytes, name="s.zip"):
    return client.post("/api/sessions?allow_duplicate=true", files={"file": (name, data, "application/zip")})


def remove_uploaded(client, r):
    if r.status_code == 201:
        assert client.delete(f"/api/sessions/{r.json()['id']}").status_code == 204


# ---- zip archives that lie ----------------------------------------------------------------------
def _header(data: bytes, name: bytes, *, central: bool) -> int:
    """Offset of ``name``'s central-directory (``central``) or local header."""
    sig, at = (b"PK\x01\x02", 28) if central else (b"PK\x03\x04", 26)  # where the name's length is
    start = at + 18 if central else at + 4  # where the name begins
    i = data.index(sig)
    while True:
        n = struct.unpack("<H", data[i + at:i + at + 2])[0]
        if data[i + start:i + start + n] == name:
            return i
        i = data.index(sig, i + 4)


def patched(data: bytes, name: bytes, **fields) -> bytes:
    """The zip with ``name``'s header fields overwritten in the local and the central header:
    ``version`` (needed to extract), ``flags``, ``method``, ``size`` (uncompressed, declared)."""
    b = bytearray(data)
    c, lo = _header(data, name, central=True), _header(data, name, central=False)
    for off, base in ((c, {"version": 6, "flags": 8, "method": 10, "size": 24}),
                      (lo, {"version": 4, "flags": 6, "method": 8, "size": 22})):
        for k, v in fields.items():
            struct.pack_into("<H" if k != "size" else "<I", b, off + base[k], v)
    return bytes(b)


def test_zip_headers_that_lie(guarded, small):
    good = zip_dir(small)
    name = b"S/glove/rest.csv"
    cases = {
        "declares 1 KiB, holds more": (patched(good, name, size=1024), "glove/rest.csv"),
        "encrypted": (patched(good, name, flags=1), "encrypted"),
        "compression method 99": (patched(good, name, method=99), "compression method 99 is not supported"),
        "needs zip version 14.8 (found by bench/fuzz.py)": (patched(good, name, version=148), "not a readable .zip file"),
    }
    for what, (data, expect) in cases.items():
        body = assert_clean_4xx(upload(guarded, data), 422)
        assert expect in body["message"], (what, body)
    # corrupt deflate stream, and a bad CRC
    lo = _header(good, name, central=False)
    start = lo + 30 + len(name)
    for off in (start + 5, start + 200):
        b = bytearray(good)
        b[off] ^= 0xFF
        body = assert_clean_4xx(upload(guarded, bytes(b)), 422)
        assert "S/glove/rest.csv: corrupt" in body["message"] or "readable" in body["message"], body


def test_zip_names_clashes_and_counts(guarded):
    def z(members):
        import warnings

        buf = io.BytesIO()
        with zipfile.ZipFile(buf, "w") as f, warnings.catch_warnings():
            warnings.simplefilter("ignore")  # a duplicate name is the point of one case
            for n, d in members:
                f.writestr(n, d)
        return buf.getvalue()

    cases = [([("S/" + "x" * 300 + ".csv", "a"), ("S/session.json", "{}")], "longer than 200 bytes"),
             ([("S/session.json", "{}"), ("S/glove", "a"), ("S/glove/a.csv", "b")], "both a file and a folder"),
             ([("S/session.json", "{}"), ("S/session.json", "{}")], "holds this name twice"),
             ([("S/session.json", "{}")] + [(f"S/j{i}", "") for i in range(2001)], "at most 2000"),
             ([("/".join(["d"] * 12) + "/session.json", "{}")], "folders deep")]
    for members, expect in cases:
        body = assert_clean_4xx(upload(guarded, z(members)), 422)
        assert expect in body["message"], (expect, body)


# ---- manifests ----------------------------------------------------------------------------------
def manifest_of(small: Path) -> dict:
    return json.loads((small / "session.json").read_text())


def with_manifest(small: Path, text: str | bytes) -> bytes:
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as z:
        for p in sorted(small.rglob("*")):
            if p.is_file() and p.name != "session.json":
                z.write(p, f"S/{p.relative_to(small)}")
        z.writestr("S/session.json", text)
    return buf.getvalue()


def test_manifests_that_once_answered_500(guarded, small):
    base = manifest_of(small)

    def edited(fn):
        m = json.loads(json.dumps(base))
        fn(m)
        return json.dumps(m)

    raw = json.dumps(base)
    cases = {
        "acc rate 0": (edited(lambda m: m["glove"].update(acc_rate_hz=0)), "glove.acc_rate_hz"),
        "gyro rate NaN": (raw.replace('"gyr_rate_hz": 200', '"gyr_rate_hz": NaN'), "NaN is not a JSON number"),
        "gyro rate Infinity": (raw.replace('"gyr_rate_hz": 200', '"gyr_rate_hz": Infinity'), "Infinity"),
        "gyro rate 1e999": (raw.replace('"gyr_rate_hz": 200', '"gyr_rate_hz": 1e999'), "out of range"),
        "huge rate ratio": (edited(lambda m: m["glove"].update(gyr_rate_hz=10000, acc_rate_hz=0.001)), "whole multiple"),
        "nested 100,000 deep": ("[" * 100_000 + "]" * 100_000, "nested deeper"),
        "nested inside a valid manifest": (raw[:-1] + ', "x": ' + "[" * 100_000 + "]" * 100_000 + "}", "nested deeper"),
        "unhashable sensor": (edited(lambda m: m["glove"]["sensors"].append(["H_IM"])), "glove.sensors"),
        "5000-digit integer": (edited(lambda m: m["subject"].update(hand_length_m=1)).replace(
            '"hand_length_m": 1', '"hand_length_m": ' + "9" * 5000), "a number of 5000 characters"),
        "zero sensors": (edited(lambda m: m["glove"].update(sensors=[], magnetometers=[])), "lists no sensor"),
        "1 MB subject id": (edited(lambda m: m["subject"].update(id="x" * 1_000_000)), "subject.id"),
        "20,000 events": (edited(lambda m: m["recordings"][0].update(
            events=[{"name": "grasp", "start_s": 0.1, "end_s": 0.2, "label": "book"}] * 20_000)), "at most 10000"),
        "100 MB manifest": (raw[:-1] + ', "pad": "' + "x" * (100 * 1024**2) + '"}', "at most 4 MiB"),
        "not UTF-8": (b"\xff\xfe" + raw.encode("utf-16-le"), "not UTF-8"),
        "an event time that is true": (edited(lambda m: m["recordings"][0]["events"][0].update(start_s=True)),
                                       "start_s and end_s must be numbers"),
        "a list as a label": (edited(lambda m: m["recordings"][0]["events"][0].update(label=["book"])), "label"),
        "counts with full scale true": (edited(lambda m: m["glove"]["units"]["gyr"].update(full_scale=True)),
                                        "glove.units.gyr"),
    }
    for what, (text, expect) in cases.items():
        body = assert_clean_4xx(upload(guarded, with_manifest(small, text)), 422)
        assert expect in body["message"], (what, body["message"][:300])


@settings(max_examples=60, deadline=None, derandomize=True, suppress_health_check=list(HealthCheck))
@given(path=st.sampled_from([("format",), ("version",), ("subject", "id"), ("subject", "hand_length_m"),
                             ("subject", "handedness"), ("glove", "sensors"), ("glove", "magnetometers"),
                             ("glove", "gyr_rate_hz"), ("glove", "acc_rate_hz"), ("glove", "units"),
                             ("glove", "units", "gyr"), ("glove", "units", "acc", "full_scale"), ("recordings",),
                             ("recordings", 0), ("recordings", 0, "id"), ("recordings", 0, "kind"),
                             ("recordings", 0, "glove"), ("recordings", 0, "vicon"), ("recordings", 0, "events"),
                             ("recordings", 0, "events", 0), ("recordings", 0, "events", 0, "start_s"),
                             ("recordings", 0, "events", 0, "label"), ("recordings", 0, "events", 0, "trial")]),
       value=st.recursive(st.none() | st.booleans() | st.integers(-10**30, 10**30) |
                          st.floats(allow_nan=False, allow_infinity=False) | st.text(max_size=30),
                          lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=8), inner, max_size=4),
                          max_leaves=8))
def test_generated_manifests_never_answer_5xx(guarded, small, path, value):
    m = manifest_of(small)
    node = m
    for k in path[:-1]:
        node = node[k]
    node[path[-1]] = value
    r = upload(guarded, with_manifest(small, json.dumps(m)))
    assert r.status_code < 500, (path, value, r.text[:300])
    if r.status_code >= 400:
        assert_clean_4xx(r)
    remove_uploaded(guarded, r)


# ---- glove tables -------------------------------------------------------------------------------
def with_table(small: Path, df: pd.DataFrame, fmt="csv") -> bytes:
    buf = io.BytesIO()
    m = manifest_of(small)
    m["recordings"][0]["glove"] = f"glove/rest.{fmt}"
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr("S/session.json", json.dumps(m))
        z.write(small / "vicon/rest.c3d", "S/vicon/rest.c3d")
        if fmt == "csv":
            z.writestr("S/glove/rest.csv", df.to_csv(index=False))
        else:
            b = io.BytesIO()
            df.to_parquet(b)
            z.writestr("S/glove/rest.parquet", b.getvalue())
    return buf.getvalue()


def test_glove_tables_that_once_answered_500(guarded, small):
    base = pd.read_csv(small / "glove/rest.csv")

    def edited(fn):
        df = base.copy()
        fn(df)
        return df

    def put(col, row, value):
        def fn(df):
            df[col] = df[col].astype(object)
            df.loc[row, col] = value
        return fn

    cases = [
        ("csv", edited(put("H_IM_gx", 7, "abc")), "H_IM_gx: holds a value that is not a number at row 7: 'abc'"),
        ("csv", edited(put("t_s", 3, "later")), "t_s: holds a value that is not a number at row 3"),
        ("csv", edited(lambda df: df.__setitem__("t_s", [hex(i) for i in range(len(df))])), "t_s: holds a value"),
        ("csv", edited(lambda df: df.__setitem__("I_PRX_gy", df["I_PRX_gy"] > 0)), "I_PRX_gy: holds true/false values"),
        ("parquet", edited(lambda df: df.__setitem__("H_IM_ax", [[1.0, 2.0]] * len(df))), "H_IM_ax: holds"),
        ("parquet", edited(lambda df: df.__setitem__("I_DST_mz", pd.Timestamp("2026-01-01"))), "I_DST_mz: holds"),
    ]
    for fmt, df, expect in cases:
        body = assert_clean_4xx(upload(guarded, with_table(small, df, fmt)), 422)
        assert expect in body["message"], (expect, body["message"][:300])
    for junk in (b"\x00\x01\x02binary", b"t_s,a\n1,2,3,4\n", b""):
        buf = io.BytesIO()
        with zipfile.ZipFile(buf, "w") as z:
            z.writestr("S/session.json", json.dumps(manifest_of(small)))
            z.writestr("S/glove/rest.csv", junk)
            z.write(small / "vicon/rest.c3d", "S/vicon/rest.c3d")
        body = assert_clean_4xx(upload(guarded, buf.getvalue()), 422)
        assert "glove/rest.csv" in body["message"]


@settings(max_examples=40, deadline=None, derandomize=True, suppress_health_check=list(HealthCheck))
@given(col=st.sampled_from(["t_s", "H_IM_gx", "I_PRX_az", "I_DST_my"]), rows=st.lists(st.integers(0, 399), max_size=5),
       value=st.one_of(st.text(max_size=10), st.floats(), st.integers(-2**40, 2**40), st.booleans(), st.none()))
def test_generated_glove_tables_never_answer_5xx(guarded, small, col, rows, value):
    df = pd.read_csv(small / "glove/rest.csv")
    df[col] = df[col].astype(object)
    for r in rows:
        df.loc[r, col] = value
    r = upload(guarded, with_table(small, df))
    assert r.status_code < 500, (col, rows, value, r.text[:300])
    if r.status_code >= 400:
        assert_clean_4xx(r)
    remove_uploaded(guarded, r)


# ---- byte flips -------------------------------------------------------------------------------
def flips(data: bytes, n: int, seed: int):
    rng = np.random.default_rng(seed)
    for off in rng.choice(len(data), size=n, replace=False):
        b = bytearray(data)
        b[off] ^= 1 << int(rng.integers(8))
        yield int(off), bytes(b)


def test_byte_flips_over_a_zip(guarded, small):
    good = zip_dir(small)
    for off, data in flips(good, 40, 1):
        r = upload(guarded, data)
        assert r.status_code in (201, 400, 422), (off, r.status_code, r.text[:300])
        if r.status_code != 201:
            assert_clean_4xx(r)
        remove_uploaded(guarded, r)


def test_byte_flips_over_a_c3d_then_processing(guarded, small):
    """A flipped C3D that the upload accepts must be one processing can use (or answer 4xx for)."""
    c3d = (small / "vicon/rest.c3d").read_bytes()
    # the header and parameter blocks (where a flip changes meaning) and the data
    offsets = list(range(0, 1024, 64)) + list(range(1024, len(c3d), max(1, (len(c3d) - 1024) // 10)))
    rng = np.random.default_rng(2)
    accepted = 0
    for off in offsets:
        b = bytearray(c3d)
        b[off] ^= 1 << int(rng.integers(8))
        buf = io.BytesIO()
        with zipfile.ZipFile(buf, "w") as z:
            z.writestr("S/session.json", json.dumps(manifest_of(small)))
            z.write(small / "glove/rest.csv", "S/glove/rest.csv")
            z.writestr("S/vicon/rest.c3d", bytes(b))
        r = upload(guarded, buf.getvalue())
        assert r.status_code in (201, 422), (off, r.status_code, r.text[:300])
        if r.status_code == 422:
            assert_clean_4xx(r)
            continue
        accepted += 1
        sid = r.json()["id"]
        # the small session has no calibration recordings: processing refuses it, with the reason
        t = guarded.post(f"/api/sessions/{sid}/retune", json={"filter": "madgwick", "recording": "rest"})
        body = assert_clean_4xx(t, 409)
        assert "sensor_calibration" in body["message"]
        remove_uploaded(guarded, r)
    assert accepted > 0  # some flips land in marker data, which any value may hold


# ---- sessions that lack what processing needs ------------------------------------------------------
def test_routes_refuse_sessions_that_cannot_be_processed(guarded):
    sid = guarded.app.state.store.sessions()[0]["id"]  # the small session: no calibration recordings
    for method, path, body in (("post", f"/api/sessions/{sid}/retune", {"filter": "ekf", "recording": "rest"}),
                               ("post", f"/api/sessions/{sid}/runs", {"filters": ["madgwick"]}),
                               ("post", f"/api/sessions/{sid}/viewer", {"recording": "rest"})):
        r = getattr(guarded, method)(path, json=body)
        msg = assert_clean_4xx(r, 409)["message"]
        assert "no sensor_calibration, magnetometer_calibration, anatomical_calibration recording" in msg, msg


def test_a_flipped_c3d_that_check_accepts_is_one_processing_can_use(tmp_path):
    """Byte flips over the sample's pointing C3D: a session the loader accepts either processes
    (tune answers) or says why with a ValueError — which the service answers 409 — never another
    exception."""
    import shutil

    from handbench.api.app import SAMPLE_SESSION
    from handbench.io.session import SessionError, load_session
    from handbench.pipeline import Evaluator

    base = tmp_path / "base"
    shutil.copytree(SAMPLE_SESSION, base, ignore=shutil.ignore_patterns("truth"))
    Evaluator(base)  # fits the calibration once (calibration.json); every copy below reuses it
    c3d = (base / "vicon/circular_pointing.c3d").read_bytes()
    rng = np.random.default_rng(3)
    offsets = sorted({*rng.integers(0, 512, 3).tolist(), *rng.integers(512, 3072, 4).tolist(),
                      *rng.integers(3072, len(c3d), 3).tolist()})
    outcomes = {}
    for off in offsets:
        case = tmp_path / f"flip{off}"
        shutil.copytree(base, case)
        b = bytearray(c3d)
        b[off] ^= 1 << int(rng.integers(8))
        (case / "vicon/circular_pointing.c3d").write_bytes(bytes(b))
        try:
            load_session(case)
        except SessionError:
            outcomes[off] = "refused by check"
            continue
        try:
            out = Evaluator(case).retune("madgwick", {}, "circular_pointing")
            outcomes[off] = f"processed: {sorted(out['metrics'])[:3]}"
        except ValueError as e:
            outcomes[off] = f"409: {e}"
        shutil.rmtree(case)
    assert len(outcomes) == len(offsets), outcomes


def test_a_one_sensor_session_is_refused_for_processing_with_the_reason(guarded, small):
    """The format allows a glove of one sensor; processing needs a joint with both of its sensors."""
    m = manifest_of(small)
    m["glove"].update(sensors=["H_IM"], magnetometers=["H_IM"])
    df = pd.read_csv(small / "glove/rest.csv")
    df = df[[c for c in df.columns if c == "t_s" or c.startswith("H_IM_")]]
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as z:
        z.writestr("S/session.json", json.dumps(m))
        z.writestr("S/glove/rest.csv", df.to_csv(index=False))
        z.write(small / "vicon/rest.c3d", "S/vicon/rest.c3d")
    r = upload(guarded, buf.getvalue())
    assert r.status_code == 201, r.text
    t = guarded.post(f"/api/sessions/{r.json()['id']}/retune", json={"filter": "madgwick", "recording": "rest"})
    assert "no joint has both of its sensors, so no joint angle can be measured" in assert_clean_4xx(t, 409)["message"]
    remove_uploaded(guarded, r)
