"""The session format: every validation error on a crafted bad session, zip handling, C3D input."""

import json
import shutil
import zipfile
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from handbench.cli import main
from handbench.io.c3d import read_c3d, write_c3d
from handbench.io.session import SessionError, load_session
from handbench.io.session_write import write_glove_table, write_manifest
from handbench.model import load_hand_model

DATA = Path(__file__).parent / "data"
SENSORS = ["H_IM", "I_PRX", "I_DST"]
MAGS = ["H_IM", "I_DST"]
UNITS = {"gyr": {"unit": "counts", "full_scale": 2000.0, "full_scale_unit": "deg/s"},
         "acc": {"unit": "counts", "full_scale": 8.0, "full_scale_unit": "g"},
         "mag": {"unit": "counts", "full_scale": 9830.4, "full_scale_unit": "uT"}}


def make_session(root: Path, fmt="csv", n=400, with_vicon=True) -> Path:
    """A small valid session: 3 sensors at rest, 2 s, gyro 200 Hz, acc/mag 100 Hz, int16 counts."""
    rng = np.random.default_rng(0)
    (root / "glove").mkdir(parents=True)
    t = np.arange(n) / 200.0
    gyr = rng.integers(-3, 4, size=(3, n, 3)).astype(np.int16)
    acc = np.tile(np.array([0, 0, 4096], np.int16), (3, n // 2, 1)) + rng.integers(-5, 6, size=(3, n // 2, 3)).astype(np.int16)
    mag = np.tile(np.array([64, 0, -150], np.int16), (3, n // 2, 1))
    write_glove_table(root / f"glove/rest.{fmt}", t, SENSORS, MAGS, gyr, acc, mag, 2)
    rec = {"id": "rest", "kind": "static_grasps", "glove": f"glove/rest.{fmt}", "vicon": None,
           "events": [{"name": "grasp", "start_s": 0.5, "end_s": 1.5, "label": "book", "trial": 1}]}
    if with_vicon:
        model = load_hand_model(0.19)
        pts = np.tile(model.marker_positions(np.zeros(20)), (150, 1, 1))
        (root / "vicon").mkdir()
        write_c3d(root / "vicon/rest.c3d", list(model.marker_names), pts, 100.0)
        rec["vicon"] = "vicon/rest.c3d"
    write_manifest(root / "session.json", {
        "format": "handbench-session", "version": 1,
        "subject": {"id": "T1", "hand_length_m": 0.19, "handedness": "right"},
        "glove": {"sensors": SENSORS, "magnetometers": MAGS, "gyr_rate_hz": 200, "acc_rate_hz": 100, "units": UNITS},
        "recordings": [rec]})
    return root


@pytest.fixture
def session_dir(tmp_path):
    return make_session(tmp_path / "S")


def issues_of(path) -> str:
    with pytest.raises(SessionError) as e:
        load_session(path)
    return "\n".join(str(i) for i in e.value.issues)


def edit_manifest(root, fn):
    doc = json.loads((root / "session.json").read_text())
    fn(doc)
    (root / "session.json").write_text(json.dumps(doc))


def edit_table(root, fn):
    p = root / "glove/rest.csv"
    df = pd.read_csv(p)
    fn(df)
    df.to_csv(p, index=False)


@pytest.mark.parametrize("fmt", ["csv", "parquet"])
def test_valid_session_loads_in_si_units(tmp_path, fmt):
    s = load_session(make_session(tmp_path / "S", fmt))
    r = s.recording("rest")
    g = r.glove
    assert g.gyr_rad_s.shape == (3, 400, 3) and g.acc_m_s2.shape == (3, 200, 3)
    # 4096 counts at ±8 g full scale is exactly 1 g
    assert np.median(g.acc_m_s2[0, :, 2]) == pytest.approx(9.80665, abs=5 * 8 * 9.80665 / 32768)
    np.testing.assert_allclose(g.mag_uT[0, 0], [64 * 0.3, 0, -150 * 0.3])
    assert np.all(np.isnan(g.mag_uT[1])) and not g.has_mag[1]
    assert r.vicon.points_m.shape == (150, 40, 3) and r.events[0].label == "book"
    assert g.duration_s == pytest.approx(2.0)


def test_missing_file(session_dir):
    (session_dir / "glove/rest.csv").unlink()
    assert "glove/rest.csv: file: missing file" in issues_of(session_dir)


def test_unknown_sensor_in_manifest_and_in_columns(session_dir):
    edit_manifest(session_dir, lambda d: d["glove"]["sensors"].append("X_TOE"))
    assert "unknown sensor(s) X_TOE" in issues_of(session_dir)
    edit_manifest(session_dir, lambda d: d["glove"]["sensors"].remove("X_TOE"))
    edit_table(session_dir, lambda df: df.insert(1, "M_PRX_gx", 0))
    assert "unknown sensor or column(s): M_PRX" in issues_of(session_dir)


def test_imperfect_streams_are_data_placed_on_the_grid(session_dir, capsys):
    """What a wireless glove writes: 5 % of the rows dropped, 10 duplicated, timestamps jittered by
    up to ±1 ms, two rows swapped, a sensor silent for 0.3 s, a few NaN samples.  The loader puts
    every row back on its instant of the 200 Hz grid, bridges the gyro linearly, leaves acc/mag NaN,
    and counts all of it."""
    clean = load_session(session_dir).recording("rest").glove
    rng = np.random.default_rng(7)
    original = pd.read_csv(session_dir / "glove/rest.csv")
    df = original.copy()
    df.loc[200:259, ["I_PRX_gx", "I_PRX_gy", "I_PRX_gz", "I_PRX_ax", "I_PRX_ay", "I_PRX_az"]] = np.nan  # 0.3 s silent
    df.loc[[30, 76], "H_IM_ax"] = np.nan  # acc rows (every 2nd): acc samples 15 and 38
    dropped = np.sort(rng.choice(np.arange(1, 399), size=20, replace=False))
    df = df.drop(index=dropped)
    df["t_s"] = df["t_s"] + rng.uniform(-1e-3, 1e-3, len(df))
    dups = df.iloc[rng.choice(len(df), size=10, replace=False)]
    df = pd.concat([df, dups]).sort_index(kind="stable")
    df.iloc[[50, 51]] = df.iloc[[51, 50]].to_numpy()  # out of order
    df.to_csv(session_dir / "glove/rest.csv", index=False)

    g = load_session(session_dir).recording("rest").glove
    rep = g.stream
    assert g.gyr_rad_s.shape == clean.gyr_rad_s.shape == (3, 400, 3)
    np.testing.assert_allclose(g.t_s, clean.t_s, atol=2e-4)  # the grid, to the jitter's mean
    assert (rep.rows, rep.duplicates, rep.missing_samples, rep.out_of_order) == (390, 10, 20, 1)
    assert rep.max_jitter_ms <= 1.2 and rep.gaps == len(np.split(dropped, np.flatnonzero(np.diff(dropped) > 1) + 1))
    present = np.setdiff1d(np.arange(400), dropped)
    np.testing.assert_array_equal(g.gyr_rad_s[0, present], clean.gyr_rad_s[0, present])  # rows untouched
    for i in dropped[:3]:  # a dropped instant is the line between its neighbours
        lo, hi = present[present < i].max(), present[present > i].min()
        w = (i - lo) / (hi - lo)
        np.testing.assert_allclose(g.gyr_rad_s[0, i], (1 - w) * clean.gyr_rad_s[0, lo] + w * clean.gyr_rad_s[0, hi])
    silent = set(range(200, 260))
    assert rep.gyr_bridged == {"H_IM": 20, "I_PRX": len(silent | set(dropped.tolist())), "I_DST": 20}
    acc_gone = {i // 2 for i in dropped.tolist() if i % 2 == 0}
    assert rep.acc_missing == {"H_IM": len(acc_gone | {15, 38}), "I_PRX": len(acc_gone | set(range(100, 130))),
                               "I_DST": len(acc_gone)}
    assert np.isnan(g.acc_m_s2[1, 100:130]).all() and np.isnan(g.acc_m_s2[0, [15, 38]]).all()
    kept = sorted(set(range(200)) - acc_gone - {15, 38})
    np.testing.assert_array_equal(g.acc_m_s2[0, kept], clean.acc_m_s2[0, kept])
    assert main(["check", str(session_dir)]) == 0
    out = capsys.readouterr().out
    assert "20 of 400 samples missing" in out and "10 duplicated rows dropped" in out and "I_PRX" in out


def test_a_calibration_recording_with_too_little_data_is_refused(session_dir):
    edit_manifest(session_dir, lambda d: d["recordings"][0].update(kind="sensor_calibration", events=[]))
    edit_table(session_dir, lambda df: df.__setitem__("I_DST_gx", df["I_DST_gx"].where(~df.index.isin(range(100, 250)))))
    text = issues_of(session_dir)
    assert "glove/rest.csv: I_DST_g*: too little data for a calibration recording: 37.5 % of the gyroscope " \
           "samples missing, the longest gap 0.75 s" in text


def test_timestamps_that_are_not_a_stream(session_dir):
    edit_table(session_dir, lambda df: df.__setitem__("t_s", df["t_s"].where(df.index < 200, df["t_s"] + 100.0)))
    assert "a clock jump, not dropped packets" in issues_of(session_dir)
    shutil.rmtree(session_dir)
    make_session(session_dir)
    edit_table(session_dir, lambda df: df.__setitem__("t_s", np.nan))
    assert "t_s: fewer than two rows with a timestamp" in issues_of(session_dir)


def test_wrong_rate(session_dir):
    edit_manifest(session_dir, lambda d: d["glove"].update(gyr_rate_hz=400, acc_rate_hz=200))
    assert "sampled at 200.00 Hz, but the manifest says gyr_rate_hz = 400" in issues_of(session_dir)


def test_acc_between_its_rows_means_a_wrong_rate(session_dir):
    edit_table(session_dir, lambda df: df.__setitem__("I_DST_ax", df["I_DST_ax"].ffill()))
    assert "acc values on rows between the 100 Hz samples" in issues_of(session_dir)


def test_unit_mismatch(session_dir):
    edit_manifest(session_dir, lambda d: d["glove"]["units"]["acc"].update(full_scale=2.0))
    assert "unit mismatch: median accelerometer norm is 2.45 m/s²" in issues_of(session_dir)
    edit_manifest(session_dir, lambda d: d["glove"]["units"]["acc"].update(full_scale=8.0))
    edit_table(session_dir, lambda df: df.__setitem__("I_PRX_gy", df["I_PRX_gy"] + 0.5))
    assert "declared as int16 counts but holds non-integer" in issues_of(session_dir)
    shutil.rmtree(session_dir)
    make_session(session_dir)
    edit_manifest(session_dir, lambda d: d["glove"]["units"].update(gyr={"unit": "furlongs"}))
    assert "unknown unit 'furlongs'" in issues_of(session_dir)


def test_c3d_labels_must_match(session_dir):
    model = load_hand_model(0.19)
    labels = [n if n != "I_DST_2" else "IDST2" for n in model.marker_names]
    write_c3d(session_dir / "vicon/rest.c3d", labels, np.zeros((10, 40, 3)) + 0.1, 100.0)
    assert "labels do not match the hand model: missing I_DST_2" in issues_of(session_dir)
    # a subject prefix (Vicon Nexus writes "Subject:Marker") is not a mismatch
    write_c3d(session_dir / "vicon/rest.c3d", [f"T1:{n}" for n in model.marker_names],
              np.zeros((10, 40, 3)) + 0.1, 100.0)
    assert load_session(session_dir).recording("rest").vicon.labels[0] == model.marker_names[0]


def test_truncated_c3d_and_broken_json(session_dir):
    shutil.copy(DATA / "c3d/ezc3d_Optotrak.c3d", session_dir / "vicon/rest.c3d")
    assert "truncated C3D file: the header announces 1149 frames, the file holds 29" in issues_of(session_dir)
    (session_dir / "session.json").write_text("{not json")
    assert "session.json: json: not valid JSON" in issues_of(session_dir)


def test_events_outside_and_unknown_grasp(session_dir):
    def bad(d):
        d["recordings"][0]["events"] = [{"name": "grasp", "start_s": 1.0, "end_s": 9.0, "label": "book"},
                                        {"name": "grasp", "start_s": 0.1, "end_s": 0.2, "label": "spoon"}]
    edit_manifest(session_dir, bad)
    text = issues_of(session_dir)
    assert "[1.0, 9.0] s lies outside the recording" in text and "unknown grasp 'spoon'" in text


def test_zip_round_trip_and_zip_slip(session_dir, tmp_path):
    z = tmp_path / "s.zip"
    with zipfile.ZipFile(z, "w") as f:
        for p in session_dir.rglob("*"):
            f.write(p, Path("S") / p.relative_to(session_dir))
    assert load_session(z).subject_id == "T1"
    evil = tmp_path / "evil.zip"
    with zipfile.ZipFile(evil, "w") as f:
        f.writestr("../outside.txt", "x")
        f.writestr("session.json", "{}")
    assert "unsafe entry: '..' in the path" in issues_of(evil)
    assert not (tmp_path.parent / "outside.txt").exists()


def test_check_cli(session_dir, capsys):
    assert main(["check", str(session_dir)]) == 0
    out = capsys.readouterr().out
    assert "session T1" in out and "rest" in out and "40 markers @ 100 Hz, 150 frames" in out and "valid" in out
    assert main(["check", str(session_dir), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["valid"] and doc["recordings"][0]["vicon"]["gaps"] == 0
    (session_dir / "glove/rest.csv").unlink()
    assert main(["check", str(session_dir)]) == 1
    assert "missing file" in capsys.readouterr().err


def test_real_c3d_files():
    m = read_c3d(DATA / "c3d/ezc3d_Vicon.c3d")
    assert (len(m.labels), m.rate_hz, m.points_m.shape) == (51, 100.0, (580, 51, 3))
    assert {"STYLr", "STYLu", "WRIST"} <= set(m.labels)  # hand markers, subject prefix stripped
    # mm → m: the markers lie within a few metres of the lab origin
    assert 0.05 < np.nanmax(np.abs(m.points_m)) < 5.0
    with pytest.raises(ValueError, match="truncated"):
        read_c3d(DATA / "c3d/ezc3d_Optotrak.c3d")


def test_garbage_c3d_is_an_error_not_a_crash(tmp_path):
    bad = tmp_path / "bad.c3d"
    bad.write_bytes(b"\x02\x50" + bytes(range(256)) * 20)
    with pytest.raises(ValueError, match="bad.c3d: (not a readable C3D file|truncated)"):
        read_c3d(bad)


def test_si_units_are_accepted(tmp_path):
    """A session exported in physical units (rad/s, g, nT) instead of counts."""
    root = tmp_path / "si"
    (root / "glove").mkdir(parents=True)
    n = 200
    t = np.arange(n) / 200.0
    gyr = np.full((3, n, 3), 0.01)
    acc = np.tile([0.0, 0.0, 1.0], (3, n // 2, 1))  # in g
    mag = np.tile([20000.0, 0.0, -45000.0], (3, n // 2, 1))  # in nT
    write_glove_table(root / "glove/r.csv", t, SENSORS, MAGS, gyr, acc, mag, 2)
    write_manifest(root / "session.json", {
        "format": "handbench-session", "version": 1,
        "subject": {"id": "SI", "hand_length_m": 0.2, "handedness": "right"},
        "glove": {"sensors": SENSORS, "magnetometers": MAGS, "gyr_rate_hz": 200, "acc_rate_hz": 100,
                  "units": {"gyr": {"unit": "rad/s"}, "acc": {"unit": "g"}, "mag": {"unit": "nT"}}},
        "recordings": [{"id": "r", "kind": "repeatability_flat", "glove": "glove/r.csv", "events": []}]})
    g = load_session(root).recording("r").glove
    np.testing.assert_allclose(g.acc_m_s2[:, :, 2], 9.80665)
    np.testing.assert_allclose(g.mag_uT[0, 0], [20.0, 0.0, -45.0])
    np.testing.assert_allclose(g.gyr_rad_s, 0.01)
    # the same numbers declared as m/s^2 are a unit mismatch
    edit_manifest(root, lambda d: d["glove"]["units"].update(acc={"unit": "m/s^2"}))
    assert "median accelerometer norm is 1 m/s²" in issues_of(root)


@pytest.mark.parametrize("value", ["inf", "-inf", "1e400"])
def test_an_infinite_sample_is_refused_naming_column_and_row(session_dir, value):
    """Issue #34 finding 5: ``inf`` and ``1e400`` (which parses to inf) in an uploaded glove table
    were accepted — the gyroscope's bridged, the accelerometer's dropped — while the importer
    refuses them; a session's table now says where, as the importer does."""
    p = session_dir / "glove/rest.csv"
    lines = p.read_text().splitlines()
    head = lines[0].split(",")
    col = head.index("I_PRX_gy")
    row = lines[41].split(",")
    row[col] = value
    lines[41] = ",".join(row)
    p.write_text("\n".join(lines) + "\n")
    text = issues_of(session_dir)
    assert "glove/rest.csv: I_PRX_gy: holds an infinite value at data row 41 (1 in all)" in text, text
