"""``handbench import``: a glove's recordings written by pandas, csv and ezc3d in logger-like
layouts the importer did not produce (per-sensor files, one wide file, a different column order,
deg/s and g, int16 counts with their scale, a time column in ms or a rate, TSV, a decimal comma,
a Nexus-like C3D with IMU analog channels beside the markers) come back as a session whose
samples equal the originals (the bundled sample session, in SI) and that ``check`` accepts;
broken inputs get errors naming the file and the column."""

from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest

from handbench.api.app import SAMPLE_SESSION
from handbench.io.importer import ImporterError, Mapping, import_folder, propose
from handbench.io.importer.detect import parse_column
from handbench.io.importer.tables import read_table
from handbench.io.session import load_session

G = 9.80665
SECONDS = 6.0  # of each recording, to keep the files small
SENSORS = ("H_IM", "H_RL", "H_T", "T_MCP", "T_PRX", "T_DST", "I_PRX", "I_INT", "I_DST", "M_PRX", "M_INT", "M_DST",
           "R_PRX", "R_INT", "R_DST", "L_PRX", "L_INT", "L_DST")
# the sample's registers: int16 counts of ±2000 °/s, ±8 g, ±9830.4 µT (its session.json)
GYR_PER_COUNT_DEG = 2000.0 / 32768
ACC_PER_COUNT_G = 8.0 / 32768
MAG_PER_COUNT_UT = 9830.4 / 32768


@pytest.fixture(scope="module")
def original():
    return originals(SECONDS)


def originals(seconds: float) -> dict:
    """The sample's first three recordings (the calibrations), cut to ``seconds``, in SI units."""
    s = load_session(SAMPLE_SESSION, read_vicon=False)
    out = {}
    for r in s.recordings[:3]:
        g = r.glove
        n = int(seconds * g.gyr_rate_hz)
        k = int(g.gyr_rate_hz // g.acc_rate_hz)
        out[r.id] = {"t": g.t_s[:n], "gyr": g.gyr_rad_s[:, :n], "acc": g.acc_m_s2[:, :n // k],
                     "mag": g.mag_uT[:, :n // k], "has_mag": g.has_mag, "k": k, "kind": r.kind,
                     "events": [e for e in r.events if e.end_s <= g.t_s[n - 1]]}
    return out


def _events_csv(path, events):
    pd.DataFrame([{"name": e.name, "start_s": e.start_s, "end_s": e.end_s, "label": e.label or "",
                   "trial": "" if e.trial is None else e.trial} for e in events]).to_csv(path, index=False)


def write_per_sensor(original, src):
    """One folder per recording, one ';'-separated, decimal-comma file per sensor (``H_IM.csv``),
    ``Time (ms)``, deg/s, g and µT in the column names, the columns in reverse alphabetical order,
    the accelerometer on every other row, and ``events.csv``."""
    for rid, o in original.items():
        d = src / rid
        d.mkdir(parents=True)
        n, k = o["t"].size, o["k"]
        for si, s in enumerate(SENSORS):
            cols = {"Time (ms)": o["t"] * 1000.0}
            for a, ax in enumerate("XYZ"):
                acc = np.full(n, np.nan)
                acc[::k] = o["acc"][si, :, a] / G
                cols[f"Acc{ax} (g)"] = acc
                cols[f"Gyro{ax} (deg/s)"] = np.degrees(o["gyr"][si, :, a])
                if o["has_mag"][si]:
                    mag = np.full(n, np.nan)
                    mag[::k] = o["mag"][si, :, a]
                    cols[f"Mag{ax} [µT]"] = mag
            order = ["Time (ms)"] + sorted(c for c in cols if c != "Time (ms)")[::-1]
            pd.DataFrame(cols)[order].to_csv(d / f"{s}.csv", index=False, sep=";", decimal=",", float_format="%.17g")
        _events_csv(d / "events.csv", o["events"])
    return src


def _assert_same(session_dir, original, *, gyr_step=1, atol=1e-12, rtol=0.0):
    """Every sample of every recording equals the original's (SI), and ``check`` accepts the session."""
    s = load_session(session_dir)
    assert {r.id for r in s.recordings} == set(original)
    for r in s.recordings:
        o = original[r.id]
        g = r.glove
        assert g.sensors == SENSORS
        assert list(g.has_mag) == list(o["has_mag"])
        np.testing.assert_allclose(g.gyr_rad_s, o["gyr"][:, ::gyr_step], atol=atol, rtol=rtol)
        np.testing.assert_allclose(g.acc_m_s2, o["acc"], atol=atol, rtol=rtol)
        np.testing.assert_allclose(g.mag_uT[g.has_mag], o["mag"][o["has_mag"]], atol=atol, rtol=rtol)
        assert np.all(np.isnan(g.mag_uT[~g.has_mag]))
        assert len(r.events) == len(o["events"]) and r.kind == o["kind"]
        assert g.stream.clean, g.stream.summary()
    check = subprocess.run([sys.executable, "-m", "handbench.cli", "check", str(session_dir), "--json"],
                           capture_output=True, text=True, timeout=120)
    assert check.returncode == 0, check.stderr
    assert json.loads(check.stdout)["valid"] is True
    return s


def test_per_sensor_files_semicolons_decimal_comma_ms_deg_g(original, tmp_path):
    """One folder per recording, one file per sensor named by the hand model, columns in another
    order than handbench's, ``Time (ms)``, deg/s, g and µT written in the names, ';' and ','
    decimals as a European spreadsheet writes them, the accelerometer on every other row."""
    src = write_per_sensor(original, tmp_path / "S07")
    out, mapping, proposal = import_folder(src, tmp_path / "session", detect=True, hand_length_m=0.1954)
    assert proposal.open == [] and proposal.guessed == {}  # every unit was in the names
    assert mapping.time.column == "Time (ms)" and mapping.time.unit == "ms"
    assert mapping.sensor_files == {s: s for s in SENSORS}
    s = _assert_same(out, original, atol=1e-12)
    assert s.subject_id == "S07"
    # the saved mapping imports the next recording in one step, to the same session
    again, _, none = import_folder(src, tmp_path / "again", mapping=Mapping.loads(mapping.dumps()), hand_length_m=0.1954)
    assert none is None
    _assert_same(again, original, atol=1e-12)


def test_wide_tsv_counts_with_scale_and_a_rate(original, tmp_path):
    """One wide TSV per recording as a logger streams its registers: int16 counts, device-style
    column names (``imu04.GYRX``), no time column (the rate in the mapping), the mapping written
    by hand, the magnetometers' offset-binary (unsigned) counts."""
    src = tmp_path / "logger"
    src.mkdir()
    names = {s: f"imu{i:02d}" for i, s in enumerate(SENSORS)}
    cols_map = []
    for rid, o in original.items():
        n, k = o["t"].size, o["k"]
        cols = {"sample": np.arange(n)}
        for si, s in enumerate(SENSORS):
            for a, ax in enumerate("XYZ"):
                cols[f"{names[s]}.GYR{ax}"] = np.rint(np.degrees(o["gyr"][si, :, a]) / GYR_PER_COUNT_DEG).astype(int)
                acc = np.full(n, np.nan)
                acc[::k] = np.rint(o["acc"][si, :, a] / G / ACC_PER_COUNT_G)
                cols[f"{names[s]}.ACC{ax}"] = acc
                if o["has_mag"][si]:
                    mag = np.full(n, np.nan)
                    mag[::k] = np.rint(o["mag"][si, :, a] / MAG_PER_COUNT_UT) + 32768
                    cols[f"{names[s]}.MAG{ax}"] = mag
        df = pd.DataFrame(cols)
        with open(src / f"{rid}.tsv", "w") as f:
            f.write("# glove logger 2.1\n# sampling 200 Hz\n")
            df.to_csv(f, sep="\t", index=False, float_format="%.0f")
        _events_csv(src / f"{rid}.events.csv", o["events"])
    for s in SENSORS:
        for ax in "XYZ":
            cols_map.append({"column": f"{names[s]}.GYR{ax}", "sensor": s, "quantity": "gyr", "axis": ax.lower(),
                             "unit": "counts", "scale": GYR_PER_COUNT_DEG, "scale_unit": "deg/s"})
            cols_map.append({"column": f"{names[s]}.ACC{ax}", "sensor": s, "quantity": "acc", "axis": ax.lower(),
                             "unit": "counts", "scale": ACC_PER_COUNT_G, "scale_unit": "g"})
            if s in ("H_IM", "H_RL", "H_T", "T_DST", "I_DST", "M_DST", "R_DST", "L_DST"):
                cols_map.append({"column": f"{names[s]}.MAG{ax}", "sensor": s, "quantity": "mag", "axis": ax.lower(),
                                 "unit": "counts", "scale": MAG_PER_COUNT_UT, "scale_unit": "uT", "offset": 32768})
    doc = {"format": "handbench-import-mapping", "version": 1, "time": {"rate_hz": 200}, "rates": {"acc_hz": 100},
           "columns": cols_map}
    (tmp_path / "glove.json").write_text(json.dumps(doc))
    r = subprocess.run([sys.executable, "-m", "handbench.cli", "import", str(src), "--mapping", str(tmp_path / "glove.json"),
                        "--out", str(tmp_path / "session"), "--hand-length", "0.1954", "--subject", "S01",
                        "--save-mapping", str(tmp_path / "saved.json")], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert "valid" in r.stdout.splitlines()[-1] and "sensor_calibration" in r.stdout
    # the sample's values are counts × scale: the originals, to the float error of the scaling
    s = _assert_same(tmp_path / "session", original, atol=1e-9)
    assert s.recordings[0].glove.t_s[1] == pytest.approx(1 / 200, abs=1e-12)
    saved = Mapping.loads((tmp_path / "saved.json").read_bytes())
    assert saved.kinds == {rid: o["kind"] for rid, o in original.items()} and len(saved.columns) == len(cols_map)


def test_c3d_analog_imu_channels_beside_markers(tmp_path):
    """A C3D as Vicon Nexus writes wireless IMUs beside the markers: one analog device per sensor,
    its channels labelled ``accel.x``, ``gyro.x``, ``mag.x`` (the same labels for every device, the
    device named in ANALOG:DESCRIPTIONS), units in ANALOG:UNITS (mm/s², deg/s, T); written with
    ezc3d, at the markers' 100 Hz.  The markers are kept as the recording's VICON file and the
    clock is the C3D's own (vicon_sync 0)."""
    import ezc3d

    from handbench.io.c3d import read_c3d

    s = load_session(SAMPLE_SESSION)
    rec = s.recording("circular_pointing")
    g = rec.glove
    k = int(g.gyr_rate_hz // g.acc_rate_hz)
    frames = min(rec.vicon.points_m.shape[0], g.acc_m_s2.shape[1], 900)
    gyr = g.gyr_rad_s[:, :frames * k:k]  # the gyroscope at the markers' rate
    acc = g.acc_m_s2[:, :frames]
    mag = g.mag_uT[:, :frames]
    labels, descs, units, rows = [], [], [], []
    for si, sen in enumerate(SENSORS):
        for q, arr, unit, f in (("accel", acc, "mm/s^2", 1000.0), ("gyro", gyr, "deg/s", 180 / math.pi),
                                ("mag", mag, "T", 1e-6)):
            if q == "mag" and not g.has_mag[si]:
                continue
            for a, ax in enumerate("xyz"):
                labels.append(f"{q}.{ax}")
                descs.append(f"Vicon BlueTrident [{si + 1},{q}] {sen}")
                units.append(unit)
                rows.append(arr[si, :, a] * f)
    c = ezc3d.c3d()
    c["parameters"]["POINT"]["RATE"]["value"] = [100.0]
    c["parameters"]["POINT"]["LABELS"]["value"] = list(rec.vicon.labels)
    c["parameters"]["POINT"]["UNITS"]["value"] = ["mm"]
    pts = np.ones((4, len(rec.vicon.labels), frames))
    pts[:3] = np.transpose(np.nan_to_num(rec.vicon.points_m[:frames]) * 1000.0, (2, 1, 0))
    c["data"]["points"] = pts
    c["parameters"]["ANALOG"]["RATE"]["value"] = [100.0]
    c["parameters"]["ANALOG"]["LABELS"]["value"] = labels
    c["parameters"]["ANALOG"]["UNITS"]["value"] = units
    c.add_parameter("ANALOG", "DESCRIPTIONS", descs)
    c["data"]["analogs"] = np.asarray(rows)[None]
    src = tmp_path / "nexus"
    src.mkdir()
    c.write(str(src / "circular_pointing.c3d"))
    out, mapping, prop = import_folder(src, tmp_path / "session", detect=True, hand_length_m=s.hand_length_m)
    assert prop.open == []
    assert {c.unit for c in mapping.columns} == {"mm/s^2", "deg/s", "T"}
    got = load_session(out)
    r = got.recording("circular_pointing")
    gg = r.glove
    assert gg.gyr_rate_hz == 100 and gg.acc_rate_hz == 100 and gg.sensors == SENSORS
    # a C3D stores float32: the originals to its precision
    np.testing.assert_allclose(gg.gyr_rad_s, gyr, rtol=1e-6, atol=1e-7)
    np.testing.assert_allclose(gg.acc_m_s2, acc, rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(gg.mag_uT[gg.has_mag], mag[g.has_mag], rtol=1e-6, atol=1e-6)
    assert r.vicon is not None and r.vicon_sync == {"offset_s": 0.0, "drift": 0.0}
    np.testing.assert_allclose(r.vicon.points_m, read_c3d(src / "circular_pointing.c3d").points_m, atol=1e-9,
                               equal_nan=True)


def test_dropped_and_jittered_rows_are_placed_on_the_grid(original, tmp_path):
    """A wide CSV with a time column in seconds whose rows lost 2 % of their packets and jitter by
    up to ±0.4 ms: the samples that arrived land on their own instants, the others are counted
    missing by the loader (not shifted, not refused)."""
    rng = np.random.default_rng(3)
    rid = "sensor_calibration"
    o = original[rid]
    n, k = o["t"].size, o["k"]
    cols = {"timestamp [s]": o["t"] + rng.uniform(-4e-4, 4e-4, n)}
    for si, s in enumerate(SENSORS):
        for a, ax in enumerate("xyz"):
            cols[f"{s}_gyr_{ax} [rad/s]"] = o["gyr"][si, :, a]
            acc = np.full(n, np.nan)
            acc[::k] = o["acc"][si, :, a]
            cols[f"{s}_acc_{ax} [m/s^2]"] = acc
            if o["has_mag"][si]:
                mag = np.full(n, np.nan)
                mag[::k] = o["mag"][si, :, a]
                cols[f"{s}_mag_{ax} [uT]"] = mag
    keep = np.ones(n, bool)
    keep[rng.choice(np.arange(1, n - 1), size=n // 50, replace=False)] = False
    src = tmp_path / "wide"
    src.mkdir()
    pd.DataFrame(cols)[keep].to_csv(src / f"{rid}.csv", index=False, float_format="%.17g")
    out, _, _ = import_folder(src, tmp_path / "session", detect=True, hand_length_m=0.19)
    g = load_session(out).recording(rid).glove
    assert g.stream.missing_samples == n - int(keep.sum())
    assert g.t_s.size == n
    got = np.flatnonzero(keep)
    np.testing.assert_allclose(g.gyr_rad_s[:, got], o["gyr"][:, got], atol=1e-12)
    acc_kept = got[got % k == 0] // k
    np.testing.assert_allclose(g.acc_m_s2[:, acc_kept], o["acc"][:, acc_kept], atol=1e-12)
    assert np.all(np.isnan(g.acc_m_s2[:, np.setdiff1d(np.arange(n // k), acc_kept)]))


@pytest.mark.parametrize(("name", "sensor", "quantity", "axis", "unit"), [
    ("gyr_x", None, "gyr", "x", None), ("GyroX", None, "gyr", "x", None), ("acc.y [g]", None, "acc", "y", "g"),
    ("H_IM_gx", "H_IM", "gyr", "x", None), ("I_PRX.ACCX", "I_PRX", "acc", "x", None),
    ("AngularVelocity.Z", None, "gyr", "z", None), ("gx_deg/s", None, "gyr", "x", "deg/s"),
    ("ax_m/s/s", None, "acc", "x", "m/s^2"), ("MagZ (µT)", None, "mag", "z", "uT"),
    ("L_DST gyroscope y (dps)", "L_DST", "gyr", "y", "deg/s"), ("T_MCP-Mag-X [mG]", "T_MCP", "mag", "x", "mG"),
])
def test_column_names(name, sensor, quantity, axis, unit):
    g = parse_column(name, SENSORS)
    assert (g.role, g.sensor, g.quantity, g.axis, g.unit) == ("data", sensor, quantity, axis, unit)


@pytest.mark.parametrize(("name", "role"), [("Time (ms)", "time"), ("t_s", "time"), ("timestamp", "time"),
                                            ("sample", "index"), ("Frame", "index"), ("battery_v", "unknown")])
def test_time_and_other_columns(name, role):
    assert parse_column(name, SENSORS).role == role


def test_units_from_the_values(tmp_path):
    """No unit in the names: an accelerometer whose median norm is 4096 integer counts is ±8 g
    int16 (1/4096 g per count), one near 1 is in g; a magnetometer near 0.45 is in gauss; the
    gyroscope cannot be told and is left open, named."""
    rng = np.random.default_rng(0)
    n = 400
    u = rng.normal(size=(n, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    f = tmp_path / "H_IM.csv"
    pd.DataFrame({"t": np.arange(n) / 100, "ax": np.rint(u[:, 0] * 4096), "ay": np.rint(u[:, 1] * 4096),
                  "az": np.rint(u[:, 2] * 4096), "mx": u[:, 0] * 0.45, "my": u[:, 1] * 0.45, "mz": u[:, 2] * 0.45,
                  "gx": rng.normal(size=n), "gy": rng.normal(size=n), "gz": rng.normal(size=n)}).to_csv(f, index=False)
    f2 = tmp_path / "H_RL.csv"
    pd.DataFrame({"t": np.arange(n) / 100, "ax": u[:, 0], "ay": u[:, 1], "az": u[:, 2]}).to_csv(f2, index=False)
    p = propose({"r": [read_table(f, "H_IM.csv"), read_table(f2, "H_RL.csv")]}, SENSORS)
    ax = next(c for c in p.mapping.columns if c.column == "ax" and c.unit == "counts")
    assert ax.scale == pytest.approx(1 / 4096) and ax.scale_unit == "g"
    assert {c.unit for c in p.mapping.columns if c.quantity == "mag"} == {"G"}
    assert {c.unit for c in p.mapping.columns if c.quantity == "acc"} == {"counts", "g"}
    assert sorted(o.split(":")[1].strip() for o in p.open) == ["gx", "gy", "gz"]
    assert all("which unit" in o and o.startswith("H_IM.csv") for o in p.open)
    assert p.mapping.time.column == "t" and p.mapping.time.unit == "s"


def test_mapping_json_round_trip_and_refusals():
    m = Mapping.loads(json.dumps({"format": "handbench-import-mapping", "version": 1, "time": {"column": "T", "unit": "ms"},
                                  "columns": [{"column": "GyroX", "quantity": "gyr", "axis": "x", "unit": "counts",
                                               "scale": 0.07, "scale_unit": "deg/s"}],
                                  "sensor_files": {"imu1": "H_IM"}, "kinds": {"cal": "sensor_calibration"}}))
    assert Mapping.loads(m.dumps()) == m
    assert m.columns[0].factor() == pytest.approx(0.07 * math.pi / 180)
    bad = {"format": "handbench-import-mapping", "version": 1, "time": {"column": "T", "unit": "hours"},
           "columns": [{"column": "a", "quantity": "gyr", "axis": "w", "unit": "deg/s"},
                       {"column": "b", "sensor": "THUMB", "quantity": "acc", "axis": "x", "unit": "g"},
                       {"column": "c", "quantity": "mag", "axis": "x", "unit": "deg/s"},
                       {"column": "d", "quantity": "acc", "axis": "x", "unit": "counts"}],
           "sensor_files": {"../etc": "NOPE"}}
    with pytest.raises(ImporterError) as e:
        Mapping.loads(json.dumps(bad))
    text = str(e.value)
    for part in ("time.unit: unknown unit 'hours'", "columns[0] (a): axis 'w'", "unknown sensor 'THUMB'",
                 "columns[2] (c): unit 'deg/s' is not a mag unit", "counts need a positive scale", "sensor_files"):
        assert part in text
    with pytest.raises(ImporterError, match="not a JSON number"):
        Mapping.loads('{"format": "handbench-import-mapping", "version": 1, "time": {"rate_hz": NaN}, "columns": []}')


def _cli_import(src, out, *extra):
    return subprocess.run([sys.executable, "-m", "handbench.cli", "import", str(src), "--out", str(out),
                           "--hand-length", "0.19", *extra], capture_output=True, text=True, timeout=120)


def test_broken_inputs_get_errors_naming_file_and_column(tmp_path):
    src = tmp_path / "bad"
    (src / "static_grasps").mkdir(parents=True)
    t = np.arange(50) / 100
    base = {"t": t, "gx [deg/s]": t, "gy [deg/s]": t, "gz [deg/s]": t, "ax [g]": 1 + 0 * t, "ay [g]": 0 * t,
            "az [g]": 0 * t}
    pd.DataFrame(base).to_csv(src / "static_grasps" / "H_IM.csv", index=False)
    df = pd.DataFrame(base).astype(object)
    df.loc[17, "gy [deg/s]"] = "12.5°"
    df.to_csv(src / "static_grasps" / "H_RL.csv", index=False)
    r = _cli_import(src, tmp_path / "o1", "--detect")
    assert r.returncode == 1 and "Traceback" not in r.stderr
    assert "static_grasps/H_RL.csv: gy [deg/s]: holds a value that is not a number at data row 18: '12.5°'" in r.stderr
    assert not (tmp_path / "o1").exists()
    # per-sensor files of different lengths and no time column cannot be aligned
    short = {k: v[:40] for k, v in base.items() if k != "t"}
    pd.DataFrame(short).to_csv(src / "static_grasps" / "H_RL.csv", index=False)
    pd.DataFrame({k: v for k, v in base.items() if k != "t"}).to_csv(src / "static_grasps" / "H_IM.csv", index=False)
    mapping = tmp_path / "m.json"
    r = _cli_import(src, tmp_path / "o2", "--detect")
    assert r.returncode == 1 and "no time column: give the rows' rate (Hz)" in r.stderr
    doc = {"format": "handbench-import-mapping", "version": 1, "time": {"rate_hz": 100},
           "columns": [{"column": f"{q}{a} [{u}]", "quantity": {"g": "gyr", "a": "acc"}[q], "axis": a, "unit": u2}
                       for q, u, u2 in (("g", "deg/s", "deg/s"), ("a", "g", "g")) for a in "xyz"]}
    mapping.write_text(json.dumps(doc))
    r = _cli_import(src, tmp_path / "o2", "--mapping", str(mapping))
    assert r.returncode == 1
    assert "different numbers of rows (static_grasps/H_IM.csv: 50, static_grasps/H_RL.csv: 40)" in r.stderr
    # a ragged line, a recording of unknown kind, an output folder in use
    rows = [f"{i},{i + 1}" for i in range(30)]
    rows[20] += ",7"
    (src / "static_grasps" / "H_RL.csv").write_text("gx [deg/s],gy [deg/s]\n" + "\n".join(rows) + "\n")
    r = _cli_import(src, tmp_path / "o3", "--mapping", str(mapping))
    assert r.returncode == 1 and "H_RL.csv: not a readable table (line 22 does not have the header's 2 columns)" in r.stderr
    other = tmp_path / "other"
    (other / "trial7").mkdir(parents=True)
    pd.DataFrame({k: v for k, v in base.items() if k != "t"}).to_csv(other / "trial7" / "H_IM.csv", index=False)
    r = _cli_import(other, tmp_path / "o4", "--mapping", str(mapping))
    assert r.returncode == 1 and "trial7: kind: which kind of recording?" in r.stderr
    (tmp_path / "o5").mkdir()
    (tmp_path / "o5" / "keep.txt").write_text("mine")
    r = _cli_import(other, tmp_path / "o5", "--mapping", str(mapping), "--kind", "trial7=static_grasps")
    assert r.returncode == 1 and "the output folder exists and is not empty" in r.stderr
    assert (tmp_path / "o5" / "keep.txt").read_text() == "mine"
    r = _cli_import(other, tmp_path / "o6", "--mapping", str(mapping), "--kind", "trial7=static_grasps")
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip().endswith("valid")
    r = _cli_import(other, tmp_path / "o7")
    assert r.returncode == 2 and "give --mapping FILE, or --detect" in r.stderr


def test_a_sensor_that_starts_late_is_joined_on_the_clock(original, tmp_path):
    """Per-sensor files whose sensor joined 0.1 s late (its file's first 20 rows absent): the
    files are joined on their timestamps, so its samples land on their own instants and the
    loader counts the 20 gyroscope samples it bridged — every other sensor is untouched."""
    one = {"sensor_calibration": original["sensor_calibration"]}
    src = write_per_sensor(one, tmp_path / "S07")
    f = src / "sensor_calibration" / "I_PRX.csv"
    lines = f.read_text().splitlines(keepends=True)
    f.write_text(lines[0] + "".join(lines[21:]))
    out, _, _ = import_folder(src, tmp_path / "session", detect=True, hand_length_m=0.19)
    g = load_session(out).recording("sensor_calibration").glove
    o = one["sensor_calibration"]
    i = SENSORS.index("I_PRX")
    assert g.stream.gyr_bridged["I_PRX"] == 20 and g.stream.gyr_bridged["H_IM"] == 0
    np.testing.assert_allclose(g.gyr_rad_s[i, 20:], o["gyr"][i, 20:], atol=1e-12)
    np.testing.assert_allclose(np.delete(g.gyr_rad_s, i, axis=0), np.delete(o["gyr"], i, axis=0), atol=1e-12)
    assert np.all(np.isnan(g.acc_m_s2[i, :10])) and np.allclose(g.acc_m_s2[i, 10:], o["acc"][i, 10:], atol=1e-12)


def test_a_vicon_c3d_beside_a_wide_file_is_kept_as_the_recordings_markers(tmp_path):
    """``<id>.csv`` with ``<id>.c3d`` (markers only, no analog channels) beside it: the C3D is the
    recording's VICON file, byte for byte, and its clock is left to the synchronisation."""
    import shutil

    s = load_session(SAMPLE_SESSION, read_vicon=False)
    g = s.recording("circular_pointing").glove
    n, k = 1000, int(g.gyr_rate_hz // g.acc_rate_hz)
    cols = {"t [s]": g.t_s[:n]}
    for si, sen in enumerate(SENSORS):
        for a, ax in enumerate("xyz"):
            cols[f"{sen}.gyr_{ax} [rad/s]"] = g.gyr_rad_s[si, :n, a]
            acc = np.full(n, np.nan)
            acc[::k] = g.acc_m_s2[si, :n // k, a]
            cols[f"{sen}.acc_{ax} [m/s^2]"] = acc
    src = tmp_path / "lab"
    src.mkdir()
    pd.DataFrame(cols).to_csv(src / "circular_pointing.csv", index=False, float_format="%.17g")
    shutil.copyfile(SAMPLE_SESSION / "vicon" / "circular_pointing.c3d", src / "circular_pointing.c3d")
    out, _, _ = import_folder(src, tmp_path / "session", detect=True, hand_length_m=s.hand_length_m)
    rec = load_session(out).recording("circular_pointing")
    assert rec.vicon is not None and len(rec.vicon.labels) == 40 and rec.vicon_sync is None
    assert (out / rec.vicon_file).read_bytes() == (src / "circular_pointing.c3d").read_bytes()
    assert not rec.glove.has_mag.any()
    np.testing.assert_allclose(rec.glove.gyr_rad_s, g.gyr_rad_s[:, :n], atol=1e-12)


@pytest.mark.parametrize("shift_ms", [2e7, 1e12, -1e12])
def test_a_sensor_on_another_clock_is_refused_before_the_grid_is_allocated(original, tmp_path, shift_ms):
    """One sensor's time column shifted by ``shift_ms`` (the other 17 are right): the joined grid
    would span 2e4 s (4 million gyro samples × 18 sensors) or 1e9 s for 600 rows; the import is
    refused naming that file, and what it allocates stays that of reading the 3 s of tables —
    the grid is bounded from the rows and the time span before any array is made (issue #34)."""
    import tracemalloc

    one = {"sensor_calibration": {**original["sensor_calibration"]}}
    o = one["sensor_calibration"]
    n = int(3.0 / (o["t"][1] - o["t"][0]))
    one["sensor_calibration"] = {**o, "t": o["t"][:n], "gyr": o["gyr"][:, :n], "acc": o["acc"][:, :n // o["k"]],
                                 "mag": o["mag"][:, :n // o["k"]], "events": []}
    src = write_per_sensor(one, tmp_path / "S07")
    f = src / "sensor_calibration" / "M_INT.csv"
    df = pd.read_csv(f, sep=";", decimal=",")
    df["Time (ms)"] += shift_ms
    df.to_csv(f, index=False, sep=";", decimal=",", float_format="%.17g")
    tracemalloc.start()
    try:
        with pytest.raises(ImporterError) as e:
            import_folder(src, tmp_path / "session", detect=True, hand_length_m=0.19)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    text = str(e.value)
    assert "sensor_calibration/M_INT.csv" in text and "do not overlap" in text, text
    assert not (tmp_path / "session").exists()
    assert peak < 64 * 1024**2, f"{peak / 1024**2:.0f} MiB for 3 s of 18 sensors"
    r = _cli_import(src, tmp_path / "o", "--detect")
    assert r.returncode == 1 and "Traceback" not in r.stderr and "M_INT.csv" in r.stderr


def test_a_mapping_naming_what_the_folder_lacks_is_refused_not_ignored(original, tmp_path):
    """Issue #34 finding 5: a mapping entry for a column no file has (a typo: ``GyroX (deg/s)`` for
    ``Gyro X (deg/s)``), a kind for a recording that is not there and a sensor file that does not
    exist were ignored without a word — the typo dropping that axis's data.  Each is named."""
    one = {"sensor_calibration": original["sensor_calibration"]}
    src = write_per_sensor(one, tmp_path / "S07")
    _, mapping, _ = import_folder(src, tmp_path / "ok", detect=True, hand_length_m=0.19)
    doc = json.loads(mapping.dumps())
    doc["columns"][0]["column"] = doc["columns"][0]["column"].replace(" ", "", 1) + "?"  # a typo
    doc["kinds"]["static_grasp"] = "static_grasps"
    doc["sensor_files"] = {"H_IMX": "H_IM"}
    with pytest.raises(ImporterError) as e:
        import_folder(src, tmp_path / "bad", mapping=Mapping.loads(json.dumps(doc)), hand_length_m=0.19)
    text = str(e.value)
    assert f"mapping: {doc['columns'][0]['column']}: no file has this column" in text
    assert "mapping: kinds: no recording 'static_grasp' in the folder" in text
    assert "mapping: sensor_files: no file named 'H_IMX' in the folder" in text
    assert not (tmp_path / "bad").exists()
