"""The exports read back with each field's own library: pandas (tidy CSV), OpenSim's
``TimeSeriesTable`` / ``TimeSeriesTableQuaternion`` / ``Model`` (.mot, .sto, .osim), ezc3d (C3D).
Every value comes back to the precision it was written with (6 decimals of a degree or second,
9 of a quaternion component, float32 in C3D); the generated model, posed from a .mot row, puts
every fingertip and marker where handbench's forward kinematics does (≤ 1 mm; it does to 1e-12 m).

The fixture exports a copy of the bundled sample session (two filters, a recording with VICON and
events and one without) once per module."""

from __future__ import annotations

import json
import shutil

import ezc3d
import numpy as np
import pandas as pd
import pytest

from handbench.api.app import SAMPLE_SESSION
from handbench.export import require_opensim
from handbench.export.collect import OPTICAL, collect
from handbench.export.files import check_out_dir, safe_name, unique_names
from handbench.export.mot import write_mot
from handbench.export.osim import fingertip_names, marker_locations, tip_locations, write_osim
from handbench.exporting import export_session, write_export
from handbench.kinematics.quaternion import quat_rotate
from handbench.model import load_hand_model
from handbench.pipeline import Evaluator

osim = require_opensim()  # absent: an ImportError saying how to install the extra (CI installs it)

FILTERS = ("madgwick", "gncf")
RECORDINGS = ("static_grasps", "repeatability_flat")
HALF_ULP6 = 0.5e-6 + 1e-9  # half of the last written decimal (6 decimals), plus float64 rounding of the text


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    root = tmp_path_factory.mktemp("export")
    session = root / "S01"
    shutil.copytree(SAMPLE_SESSION, session, ignore=shutil.ignore_patterns("calibration.json"))
    ev = Evaluator(session)
    sa = collect(ev, FILTERS, None, RECORDINGS, orientations=True)
    out = {}
    for fmt in ("csv", "mot", "sto", "c3d"):
        (root / fmt).mkdir()
        out[fmt] = write_export(sa, root / fmt, fmt)
    return {"sa": sa, "ev": ev, "root": root, "files": out, "session": session}


def _rec(sa, rid):
    return next(r for r in sa.recordings if r.id == rid)


# ---- tidy CSV ---------------------------------------------------------------------------------

def test_tidy_csv_reads_back_with_pandas(exported):
    sa, root = exported["sa"], exported["root"]
    df = pd.read_csv(root / "csv" / "angles.csv")
    assert list(df.columns) == ["recording", "time_s", "dof", "algorithm", "angle_deg"]
    n_expected = 0
    for rec in sa.recordings:
        for algo in (*FILTERS, OPTICAL):
            if algo == OPTICAL:
                if rec.optical_rad is None:
                    assert not ((df.recording == rec.id) & (df.algorithm == OPTICAL)).any()
                    continue
                t, dofs, rad = rec.optical_t_s, rec.optical_dofs, rec.optical_rad
            else:
                t, dofs, rad = rec.t_s, rec.dofs, rec.imu_rad[algo]
            for j in (0, 1, len(dofs) - 1):  # flexion, abduction, the last DoF
                sel = df[(df.recording == rec.id) & (df.algorithm == algo) & (df.dof == dofs[j])]
                assert len(sel) == t.shape[0]
                np.testing.assert_allclose(sel.time_s.to_numpy(), t, rtol=0, atol=HALF_ULP6)
                want = np.degrees(rad[:, j])
                got = sel.angle_deg.to_numpy()
                assert np.array_equal(np.isnan(got), np.isnan(want))  # an unmeasured angle stays unmeasured
                ok = ~np.isnan(want)
                assert np.max(np.abs(got[ok] - want[ok])) <= HALF_ULP6
            n_expected += t.shape[0] * len(dofs)
    assert len(df) == n_expected
    assert df[df.algorithm == OPTICAL].angle_deg.isna().any()  # hidden markers in the sample: empty cells
    meta = json.loads((root / "csv" / "export.json").read_text())
    assert meta["units"]["angle"] == "deg" and meta["units"]["time"].startswith("s ")
    assert set(meta["algorithms"]) == {*FILTERS, OPTICAL}
    assert meta["algorithms"]["madgwick"]["params"]["beta"] == sa.params["madgwick"]["beta"]
    assert meta["files"] == ["angles.csv"]


# ---- OpenSim: .mot and .osim --------------------------------------------------------------------

def test_mot_reads_back_with_opensim(exported):
    sa, root = exported["sa"], exported["root"]
    for rec in sa.recordings:
        for algo in (*FILTERS, OPTICAL):
            path = root / "mot" / f"{rec.id}_{algo}.mot"
            if algo == OPTICAL and rec.optical_rad is None:
                assert not path.exists()
                continue
            t, dofs, rad = (rec.optical_t_s, rec.optical_dofs, rec.optical_rad) if algo == OPTICAL \
                else (rec.t_s, rec.dofs, rec.imu_rad[algo])
            table = osim.TimeSeriesTable(str(path))
            assert table.getTableMetaDataAsString("inDegrees") == "yes"
            assert list(table.getColumnLabels()) == list(dofs)
            got_t = np.array(table.getIndependentColumn())
            got = table.getMatrix().to_numpy()
            np.testing.assert_allclose(got_t, t, rtol=0, atol=HALF_ULP6)
            want = np.degrees(rad)
            assert np.array_equal(np.isnan(got), np.isnan(want))
            ok = ~np.isnan(want)
            assert np.max(np.abs(got[ok] - want[ok])) <= HALF_ULP6


def test_osim_model_matches_the_hand_model(exported):
    sa, root = exported["sa"], exported["root"]
    model = osim.Model(str(root / "mot" / "hand.osim"))
    state = model.initSystem()
    hm = sa.model
    assert model.getBodySet().getSize() == len(hm.segment_names) == 16
    cs = model.getCoordinateSet()
    assert sorted(cs.get(i).getName() for i in range(cs.getSize())) == sorted(hm.joint_names)
    assert cs.getSize() == 20
    for j, lim in zip(hm.joints, hm.joint_limits_rad):  # the limits, to the float
        c = cs.get(j.name)
        assert (c.getRangeMin(), c.getRangeMax()) == (lim[0], lim[1])
        assert not c.getClamped(state)
    # the .mot columns are the model's coordinates
    mot = osim.TimeSeriesTable(str(root / "mot" / "static_grasps_madgwick.mot"))
    assert set(mot.getColumnLabels()) == {cs.get(i).getName() for i in range(cs.getSize())}
    # one frame per glove sensor (OpenSense's <name>_imu), on its segment
    for k, s in enumerate(hm.sensor_names):
        f = model.getComponent(f"/bodyset/{hm.segment_names[hm.sensor_segment[k]]}/{s}_imu")
        assert f.getName() == f"{s}_imu"


def _osim_points(model, state, names_locs):
    out = []
    for seg, loc in names_locs:
        p = model.getBodySet().get(seg).findStationLocationInGround(state, osim.Vec3(*loc))
        out.append([p.get(0), p.get(1), p.get(2)])
    return np.array(out)


def _fk_tips_and_markers(hm, angles_rad):
    q, p = hm.forward_kinematics(angles_rad)
    tips = []
    for seg, loc in tip_locations(hm).values():
        i = hm.segment_names.index(seg)
        tips.append(p[i] + quat_rotate(q[i], loc))
    return np.array(tips), hm.marker_positions(angles_rad)


def _posed_errors(osim_path, mot_path, hm, rows):
    """Set the model's coordinates from .mot rows (degrees, read by OpenSim), realise the
    positions, and return the largest fingertip and marker distance to handbench's FK (m), and
    the largest fingertip displacement from the flat hand (m, that the poses are not trivial)."""
    model = osim.Model(str(osim_path))
    state = model.initSystem()
    table = osim.TimeSeriesTable(str(mot_path))
    labels = list(table.getColumnLabels())
    values = table.getMatrix().to_numpy()
    cs = model.getCoordinateSet()
    tips = list(tip_locations(hm).values())
    marks = [marker_locations(hm)[n] for n in hm.marker_names]
    flat_tips, _ = _fk_tips_and_markers(hm, np.zeros(20))
    tip_err = mark_err = moved = 0.0
    for r in rows:
        deg = values[r]
        for name, v in zip(labels, deg):
            cs.get(name).setValue(state, np.radians(v), False)
        model.realizePosition(state)
        angles = np.zeros(20)
        for name, v in zip(labels, deg):
            angles[hm.joint_index(name)] = np.radians(v)
        want_tips, want_marks = _fk_tips_and_markers(hm, angles)
        tip_err = max(tip_err, np.max(np.linalg.norm(_osim_points(model, state, tips) - want_tips, axis=1)))
        mark_err = max(mark_err, np.max(np.linalg.norm(_osim_points(model, state, marks) - want_marks, axis=1)))
        moved = max(moved, np.max(np.linalg.norm(want_tips - flat_tips, axis=1)))
    return tip_err, mark_err, moved


def test_model_at_exported_angles_puts_fingertips_where_handbench_does(exported):
    """Rows of an exported .mot: the static grasps (flexed poses) of one filter."""
    sa, root = exported["sa"], exported["root"]
    rec = _rec(sa, "static_grasps")
    flex = np.nansum(np.abs(rec.imu_rad["madgwick"]), axis=1)
    rows = [0, int(np.argmax(flex)), int(np.argsort(flex)[len(flex) // 2]), len(flex) - 1]
    tip, mark, moved = _posed_errors(root / "mot" / "hand.osim", root / "mot" / "static_grasps_madgwick.mot", sa.model, rows)
    assert moved > 0.03  # the grasp moves a fingertip by more than 3 cm
    assert tip <= 1e-3 and mark <= 1e-3, (tip, mark)


def test_model_of_another_hand_length_at_extreme_poses(tmp_path):
    """A 17 cm hand at poses spanning the limits — every DoF at once, abduction with full flexion
    (where the order of the rotations matters) — written as a .mot and read back by OpenSim."""
    hm = load_hand_model(0.17)
    lim = hm.joint_limits_rad
    rng = np.random.default_rng(18)
    poses = [np.zeros(20), lim[:, 0], lim[:, 1], *(lim[:, 0] + rng.random((6, 20)) * (lim[:, 1] - lim[:, 0]))]
    abd = np.array([j.axis == "x" for j in hm.joints])
    for side in (0, 1):  # full abduction one way or the other, every flexion at its upper limit
        poses.append(np.where(abd, lim[:, side], lim[:, 1]))
    poses = np.array(poses)
    write_osim(hm, tmp_path / "hand.osim")
    write_mot(tmp_path / "poses.mot", np.arange(len(poses)) * 0.01, hm.joint_names, poses, title="poses")
    tip, mark, moved = _posed_errors(tmp_path / "hand.osim", tmp_path / "poses.mot", hm, range(len(poses)))
    assert moved > 0.08
    assert tip <= 1e-3 and mark <= 1e-3, (tip, mark)
    # scaled by the hand length: the flat middle fingertip at 0.975 hand lengths (0.42 + 0.277 + 0.17 + 0.108)
    model = osim.Model(str(tmp_path / "hand.osim"))
    state = model.initSystem()
    model.realizePosition(state)
    m_tip = _osim_points(model, state, [tip_locations(hm)["M_tip"]])[0]
    np.testing.assert_allclose(m_tip[1], 0.975 * 0.17, rtol=0, atol=1e-12)
    assert fingertip_names(hm) == ["I_tip", "M_tip", "R_tip", "L_tip", "T_tip"]


# ---- OpenSense .sto ---------------------------------------------------------------------------

def test_sto_reads_back_as_opensense_quaternions(exported):
    sa, root = exported["sa"], exported["root"]
    for rec in sa.recordings:
        for algo in FILTERS:
            path = root / "sto" / f"{rec.id}_{algo}_orientations.sto"
            head = path.read_text().split("endheader")[0].splitlines()
            assert head[:4] == [f"DataRate={rec.rate_hz:.6f}", "DataType=Quaternion", "version=3", "OpenSimVersion=4.6"]
            table = osim.TimeSeriesTableQuaternion(str(path))
            assert list(table.getColumnLabels()) == [f"{s}_imu" for s in rec.sensors]
            assert float(table.getTableMetaDataAsString("DataRate")) == rec.rate_hz
            np.testing.assert_allclose(np.array(table.getIndependentColumn()), rec.t_s, rtol=0, atol=HALF_ULP6)
            flat_table = table.flatten()  # (N, 4 S): w, x, y, z of each sensor in turn (kept: a temporary
            flat = flat_table.getMatrix().to_numpy()  # table's matrix would be freed under the view)
            got = flat.reshape(flat.shape[0], len(rec.sensors), 4).transpose(1, 0, 2)
            want = rec.orientations[algo]
            # the text holds each component to 9 decimals ...
            raw = pd.read_csv(path, sep="\t", skiprows=len(head) + 1)
            text = np.array([raw[c].str.split(",", expand=True).astype(float).to_numpy() for c in raw.columns[1:]])
            assert np.max(np.abs(text - want)) <= 0.5e-9 + 1e-12
            # ... and OpenSim's reader (SimTK::Quaternion) normalises what it parses: exactly that
            np.testing.assert_allclose(got, text / np.linalg.norm(text, axis=-1, keepdims=True), rtol=0, atol=1e-15)
            # one cell as OpenSim parses it: the quaternion's w first
            row = table.getRowAtIndex(7)
            q = row.getElt(0, 3)
            np.testing.assert_allclose([q.get(i) for i in range(4)], want[3, 7], rtol=0, atol=2e-9)
    model = osim.Model(str(root / "sto" / "hand.osim"))  # the frames the columns name
    for s in _rec(sa, "static_grasps").sensors:
        seg = sa.model.segment_names[sa.model.sensor_segment[sa.model.sensor_names.index(s)]]
        assert model.getComponent(f"/bodyset/{seg}/{s}_imu").getName() == f"{s}_imu"


# ---- C3D -----------------------------------------------------------------------------------

def test_c3d_angle_points_and_events_read_back_with_ezc3d(exported):
    sa, root = exported["sa"], exported["root"]
    for rec in sa.recordings:
        c = ezc3d.c3d(str(root / "c3d" / f"{rec.id}.c3d"))
        pt = c["parameters"]["POINT"]
        labels = [f"{a}_{d}" for a in FILTERS for d in rec.dofs]
        if rec.optical_rad is not None:
            labels += [f"optical_{d}" for d in rec.optical_dofs]
        assert list(pt["LABELS"]["value"]) == labels
        assert list(pt["ANGLES"]["value"]) == labels  # every point is an angle (Vicon's model outputs)
        assert list(pt["ANGLE_UNITS"]["value"]) == ["deg"]
        assert pt["RATE"]["value"][0] == rec.rate_hz
        data = c["data"]["points"]
        assert data.shape == (4, len(labels), rec.t_s.shape[0])
        want = np.concatenate([rec.imu_rad[a] for a in FILTERS]
                              + ([rec.optical_on_glove_grid()] if rec.optical_rad is not None else []), axis=1)
        want = np.degrees(want).T
        x = data[0]
        assert np.array_equal(np.isnan(x), np.isnan(want))  # an unmeasured angle is an invalid point
        ok = ~np.isnan(want)
        assert np.array_equal(x[ok], want[ok].astype(np.float32).astype(np.float64))  # float32, exactly
        assert np.all(data[1][ok] == 0) and np.all(data[2][ok] == 0)
        hb = c["parameters"]["HANDBENCH"]
        assert hb["TIME_ZERO"]["value"][0] == np.float32(rec.t_s[0])
        assert list(hb["RECORDING"]["value"]) == [rec.id]
        ev = c["parameters"].get("EVENT")
        if not rec.events:
            assert ev is None or ev["USED"]["value"][0] == 0
            continue
        assert ev["USED"]["value"][0] == 2 * len(rec.events)
        names = [f"{e.name} {w}" for e in rec.events for w in ("start", "end")]
        times = np.array([t for e in rec.events for t in (e.start_s, e.end_s)]) - rec.t_s[0]
        assert list(ev["LABELS"]["value"]) == names
        assert set(ev["CONTEXTS"]["value"]) == {"General"}
        got = ev["TIMES"]["value"]
        assert np.all(got[0] == 0)
        assert np.array_equal(got[1], times.astype(np.float32).astype(np.float64))
        describe = lambda e: ", ".join(([e.label] if e.label else []) + ([f"trial {e.trial}"] if e.trial is not None else []))
        assert list(ev["DESCRIPTIONS"]["value"]) == [describe(e) for e in rec.events for _ in (0, 1)]
    static = _rec(sa, "static_grasps")  # the sample's grasps: VICON and labelled events both exercised
    assert static.optical_rad is not None and any(e.label for e in static.events)


# ---- the session-level call, inputs and the output folder -----------------------------------------

def test_export_session_refuses_bad_input_and_a_full_folder(exported, tmp_path):
    session, ev = exported["session"], exported["ev"]
    with pytest.raises(ValueError, match="unknown format"):
        export_session(session, tmp_path / "a", "xls", evaluator=ev)
    with pytest.raises(ValueError, match="unknown filter"):
        export_session(session, tmp_path / "a", "csv", filters=["madgwick", "kalman9"], evaluator=ev)
    with pytest.raises(ValueError, match="has no recording '../../etc'"):
        export_session(session, tmp_path / "a", "csv", recordings=["../../etc"], filters=FILTERS, evaluator=ev)
    with pytest.raises(ValueError, match="not exported"):
        export_session(session, tmp_path / "a", "csv", filters=["madgwick"], overrides={"gncf": {}}, evaluator=ev)
    assert not (tmp_path / "a").exists()  # nothing made for a refused export
    full = tmp_path / "full"
    full.mkdir()
    (full / "mine.txt").write_text("keep")
    with pytest.raises(ValueError, match="not empty"):
        export_session(session, full, "c3d", recordings=["static_grasps"], filters=FILTERS, evaluator=ev)
    files = export_session(session, full, "c3d", recordings=["static_grasps"], filters=["madgwick"], evaluator=ev,
                           force=True)
    assert sorted(p.name for p in files) == ["export.json", "static_grasps.c3d"]
    assert (full / "mine.txt").read_text() == "keep"  # --force replaces its own names only
    assert sorted(p.name for p in full.iterdir()) == ["export.json", "mine.txt", "static_grasps.c3d"]  # no temporaries
    (tmp_path / "afile").write_text("x")
    with pytest.raises(ValueError, match="not a folder"):
        check_out_dir(tmp_path / "afile")


def test_names_from_data_stay_inside_the_folder():
    assert safe_name("../../etc/passwd") == "_.._etc_passwd"  # one name, no separator left
    assert safe_name("..") == "_" and safe_name("") == "_" and safe_name("a b/c") == "a_b_c"
    assert unique_names(["a/b", "a_b", "A_B", "ok"]) == {"a/b": "a_b", "a_b": "a_b-2", "A_B": "A_B-3", "ok": "ok"}


# ---- the command line ----------------------------------------------------------------------------

def test_cli_exports_a_session_and_a_study(exported, tmp_path, capsys):
    from handbench.cli import main

    session = exported["session"]
    out = tmp_path / "one"
    assert main(["export", str(session), "--format", "mot", "--recording", "static_grasps", "--filters", "madgwick",
                 "--set", "madgwick.beta=0.05", "--out", str(out)]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["export.json", "hand.osim", "static_grasps_madgwick.mot",
                                                     "static_grasps_optical.mot"]
    assert json.loads((out / "export.json").read_text())["algorithms"]["madgwick"]["params"]["beta"] == 0.05
    assert "written: 4 files" in capsys.readouterr().out
    # clear errors, exit 2, nothing written
    assert main(["export", str(session), "--format", "mot", "--filters", "madgwick", "--out", str(out)]) == 2
    assert "not empty" in capsys.readouterr().err
    assert main(["export", str(session), "--format", "c3d", "--recording", "nope", "--out", str(tmp_path / "x")]) == 2
    assert "has no recording 'nope'" in capsys.readouterr().err
    assert main(["export", str(tmp_path / "missing"), "--format", "c3d", "--out", str(tmp_path / "x")]) == 2
    assert "no such session" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()
    with pytest.raises(SystemExit) as e:
        main(["export", str(session), "--format", "xls", "--out", str(tmp_path / "x")])
    assert e.value.code == 2
    # a study: each session into its subject's folder; a broken one left out with its reason (exit 3)
    study = tmp_path / "study"
    study.mkdir()
    (study / "A").symlink_to(session, target_is_directory=True)
    (study / "B").mkdir()
    (study / "B" / "session.json").write_text("{not json")
    assert main(["export", str(study), "--format", "c3d", "--filters", "madgwick", "--out", str(tmp_path / "st")]) == 3
    err = capsys.readouterr().err
    assert "excluded" in err and "B" in err
    assert sorted(p.name for p in (tmp_path / "st" / "S01").iterdir()) == [
        "circular_pointing.c3d", "export.json", "repeatability_clenched.c3d", "repeatability_flat.c3d", "static_grasps.c3d"]
