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


def test_non_monotonic_and_duplicated_timestamps(session_dir):
    def swap(df):
        df.loc[10, "t_s"], df.loc[11, "t_s"] = df.loc[11, "t_s"], df.loc[10, "t_s"]
    edit_table(session_dir, swap)
    assert "timestamps go backwards at rows 11" in issues_of(session_dir)
    shutil.rmtree(session_dir)
    make_session(session_dir)

    def dup(df):
        df.loc[20, "t_s"] = df.loc[19, "t_s"]
    edit_table(session_dir, dup)
    assert "duplicated timestamps at rows 20" in issues_of(session_dir)


def test_nan_runs(session_dir):
    def hole(df):
        df.loc[100:104, "I_PRX_gx"] = np.nan
        df.loc[40:48, "H_IM_ax"] = np.nan
    edit_table(session_dir, hole)
    text = issues_of(session_dir)
    assert "I_PRX_g*: NaN run(s) in gyr at rows 100–104" in text
    assert "H_IM_a*: NaN run(s) in acc at rows 40–48" in text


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
