"""The joint-angle method ``opensense`` (OpenSim's IMUPlacer + orientation-tracking IK on the hand
model, :mod:`handbench.export.opensense`) against known answers: sensor orientations made by
handbench's forward kinematics from known joint angles come back as those angles; the in-memory IK
is what OpenSim's own ``IMUInverseKinematicsTool`` computes from the same files; the method is
selectable from the CLI and the API; without the ``opensim`` package every way in says how to
install it.  (The accuracy against the simulator's truth and the cost: bench/joint_methods.py.)"""

from __future__ import annotations

import sys

import numpy as np
import pytest

from handbench.export import require_opensim
from handbench.export.opensense import opensense_joint_angles, placement_offsets
from handbench.kinematics.quaternion import quat_from_axis_angle, quat_mul
from handbench.model import load_hand_model

osim = require_opensim()  # absent: an ImportError saying how to install the extra (CI installs it)


def _known_motion(model, n=300, rate=100.0, seed=3, start_flat=True):
    """Joint angles from the flat hand (the calibration pose) to a random posture within the
    model's limits and back, the whole hand turning in the earth frame meanwhile; the sensors'
    orientations (calibrated: their segment's axes) by the model's forward kinematics."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) / rate
    lim = model.joint_limits_rad
    far = np.where(np.abs(lim[:, 1]) >= np.abs(lim[:, 0]), lim[:, 1], lim[:, 0])  # each DoF's wider side
    target = far * rng.uniform(0.3, 0.8, lim.shape[0])
    s = np.clip((t - 0.3) / (t[-1] - 0.3), 0.0, 1.0)[:, None]
    angles = target * np.sin(np.pi * s) ** 2 if start_flat else target * (0.5 + 0.5 * np.sin(np.pi * s))
    q_seg, _ = model.forward_kinematics(angles)  # segment → hand
    hand = quat_mul(quat_from_axis_angle([0.0, 0.0, 1.0], 0.7 + 0.4 * t),  # heading turns, the hand tilts
                    quat_from_axis_angle([1.0, 0.0, 0.0], 0.3 * np.sin(2.0 * t)))
    q = quat_mul(hand[:, None], q_seg[:, list(model.sensor_segment)]).transpose(1, 0, 2)  # (S, N, 4) sensor → earth
    return t, angles, q


def test_recovers_the_joint_angles_it_was_made_from():
    """Exact data: the IK's optimum is the true posture, so what is left is the solver's stopping
    tolerance.  At accuracy 1e-10 every DoF comes back to 1e-5 rad (the placement is exact too:
    the motion starts flat, the model's default pose); at the tool's 1e-4 to 0.1° — the size of
    the step the assembler still takes at that tolerance (measured 0.034°)."""
    model = load_hand_model(0.19)
    t, angles, q = _known_motion(model)
    tight = opensense_joint_angles(q, model.sensor_names, model, t, accuracy=1e-10)
    assert np.max(np.abs(tight - angles)) < 1e-5
    default = opensense_joint_angles(q, model.sensor_names, model, t)
    assert np.max(np.abs(default - angles)) < np.radians(0.1)
    assert np.all(np.ptp(angles, axis=0) > np.radians(3))  # every DoF moved: each one's sign and axis tested


def test_placement_keeps_the_anatomical_calibrations_zero():
    """A recording that starts in another posture than the flat hand: the default placement takes
    the start pose from the calibrated orientations (their segment's axes), so the true angles come
    back whatever the start; OpenSense's own (``first_frames``: the model's neutral pose) makes the
    start pose the zero instead — every angle is zero at the start, where the truth is not."""
    model = load_hand_model(0.19)
    t, angles, q = _known_motion(model, start_flat=False)
    assert np.max(np.abs(angles[0])) > np.radians(10)
    keep = {}
    got = opensense_joint_angles(q, model.sensor_names, model, t, accuracy=1e-10, calibration_s=0.01, keep=keep)
    assert np.max(np.abs(got - angles)) < 1e-5
    # exact calibrated data: the placer leaves every sensor on its segment's axes
    off = placement_offsets(keep["model"], model.sensor_names)
    assert max(1.0 - abs(v[0]) for v in off.values()) < 1e-12
    zeroed = opensense_joint_angles(q, model.sensor_names, model, t, accuracy=1e-10, calibration_s=0.01,
                                    placement="first_frames", keep=keep)
    assert np.max(np.abs(zeroed[0])) < 1e-5
    # … because the placer turned the sensors by the start pose (the thumb's: its CMC abduction and more)
    off = placement_offsets(keep["model"], model.sensor_names)
    assert np.degrees(2 * np.arccos(abs(off["T_DST"][0]))) > 10
    with pytest.raises(ValueError, match="placement"):
        opensense_joint_angles(q, model.sensor_names, model, t, placement="nope")


def test_in_memory_ik_is_opensims_imu_inverse_kinematics_tool(tmp_path):
    """The same placed model and orientation file through OpenSim's IMUInverseKinematicsTool
    (its .mot, degrees) give the angles of the in-memory solver (same solver, same accuracy)."""
    model = load_hand_model(0.21)
    t, _, q = _known_motion(model, n=120, seed=5)
    ours = opensense_joint_angles(q, model.sensor_names, model, t, workdir=tmp_path)
    placed = osim.Model(str(tmp_path / "hand_placed.osim"))  # kept: the tool holds a reference only
    tool = osim.IMUInverseKinematicsTool()
    tool.setModel(placed)
    tool.set_orientations_file(str(tmp_path / "orientations.sto"))
    tool.set_results_directory(str(tmp_path / "ik"))
    tool.set_sensor_to_opensim_rotations(osim.Vec3(0.0, 0.0, 0.0))
    tool.run(False)
    mot = osim.TimeSeriesTable(str(tmp_path / "ik" / "ik_orientations.mot"))
    labels = list(mot.getColumnLabels())
    got = mot.getMatrix().to_numpy()
    theirs = np.radians(np.column_stack([got[:, labels.index(n)] for n in model.joint_names]))
    assert theirs.shape == ours.shape
    assert np.max(np.abs(theirs - ours)) < 1e-6  # the .mot's printed precision


def test_a_dof_without_its_sensors_is_nan():
    model = load_hand_model(0.19)
    t, angles, q = _known_motion(model, n=60)
    keep = [i for i, s in enumerate(model.sensor_names) if s != "R_INT"]
    got = opensense_joint_angles(q[keep], [model.sensor_names[i] for i in keep], model, t, accuracy=1e-10)
    names = model.joint_names
    for j, n in enumerate(names):
        if n in ("R_PIP", "R_DIP"):
            assert np.all(np.isnan(got[:, j]))
        elif n[0] != "R":
            assert np.max(np.abs(got[:, j] - angles[:, j])) < 1e-4


def test_bad_input_is_refused():
    model = load_hand_model(0.19)
    t, _, q = _known_motion(model, n=20)
    with pytest.raises(ValueError, match="orientations must be"):
        opensense_joint_angles(q[:, :10], model.sensor_names, model, t)
    with pytest.raises(ValueError, match="not on the hand model"):
        opensense_joint_angles(q, ["X_Y", *model.sensor_names[1:]], model, t)
    with pytest.raises(ValueError, match="stride"):
        opensense_joint_angles(q, model.sensor_names, model, t, stride=0)
    with pytest.raises(ValueError, match="times must increase"):
        opensense_joint_angles(q, model.sensor_names, model, t[::-1])
    bad = q.copy()
    bad[3, 5, 0] = np.nan
    with pytest.raises(ValueError, match="not finite"):
        opensense_joint_angles(bad, model.sensor_names, model, t)


# ---- without OpenSim ------------------------------------------------------------------------------

def test_without_opensim_every_way_in_says_how_to_install_it(monkeypatch, tmp_path):
    from fastapi.testclient import TestClient
    from test_api import zip_of

    from handbench.api.app import SAMPLE_SESSION, create_app
    from handbench.api.settings import Settings
    from handbench.cli import main
    from handbench.kinematics.joints import method_problem
    from handbench.pipeline import Evaluator

    monkeypatch.setitem(sys.modules, "opensim", None)  # `import opensim` now fails, as when it is absent
    with pytest.raises(ImportError, match=r"pip install"):
        require_opensim()
    assert "backend[opensim]" in method_problem("opensense")
    assert method_problem("anatomical") is None
    with pytest.raises(ValueError, match=r"opensense.*needs OpenSim.*pip install"):
        Evaluator(SAMPLE_SESSION, method="opensense")
    assert main(["evaluate", str(SAMPLE_SESSION), "--method", "opensense", "--json", str(tmp_path / "r.json")]) != 0
    assert not (tmp_path / "r.json").exists()
    app = create_app(Settings(data_dir=tmp_path / "data", import_sample=False))
    with TestClient(app, base_url="http://localhost") as c:
        sid = c.post("/api/sessions", files={"file": ("S01.zip", zip_of(SAMPLE_SESSION), "application/zip")}).json()["id"]
        for path, body in ((f"/api/sessions/{sid}/runs", {"filters": ["madgwick"], "method": "opensense"}),
                           (f"/api/sessions/{sid}/retune", {"filter": "madgwick", "recording": "circular_pointing",
                                                            "method": "opensense"})):
            r = c.post(path, json=body)
            assert r.status_code == 409, r.text
            assert r.json()["code"] == "method_unavailable" and r.json()["field"] == "method"
            assert "pip install" in r.json()["message"]
        assert c.get(f"/api/sessions/{sid}/runs").json() == []  # nothing was started


# ---- through the evaluation, the CLI, the API and the report ----------------------------------------

@pytest.fixture(scope="module")
def short_subject(tmp_path_factory):
    from handbench.simulate.session import write_subject

    return write_subject(tmp_path_factory.mktemp("sim"), 0, 7, "short")


def test_table_ii_and_the_report_with_opensense(short_subject, tmp_path):
    """``handbench evaluate --method opensense`` on a simulated short-protocol session: Table II of
    the OpenSense angles, which are OpenSense's (the traces are opensense_joint_angles of the
    filter's orientations) and near the simulator's truth — the fingers' flexion in the static
    grasps within 3° on average in this ideal profile (measured 0.9°, the anatomical method 0.75°:
    the filters' orientation error is about a degree; a wrong sign or axis anywhere is tens of degrees), — and the session report
    names the method."""
    import json

    from handbench.cli import main
    from handbench.kinematics.resample import lerp_columns
    from handbench.pipeline import Evaluator, make_params
    from handbench.report.session_html import render_session_html
    from handbench.simulate.truth import load_truth

    out = tmp_path / "r.json"
    assert main(["evaluate", str(short_subject), "--filters", "madgwick", "--method", "opensense", "--json", str(out)]) == 0
    doc = json.loads(out.read_text())
    assert doc["method"] == "opensense" and doc["provenance"]["joint_angles"] == "opensense"
    table = doc["algorithms"]["madgwick"]["table_ii"]
    assert all(v is not None and np.all(np.isfinite(v)) for v in table.values())

    tr = doc["traces"]["madgwick"]["static_grasps"]
    imu = np.radians(np.array(tr["imu_deg"]))
    ev = Evaluator(short_subject)  # the anatomical evaluator: its orientations are the filter's, method-free
    g = ev.glove("static_grasps")
    q, _ = ev.orientations("madgwick", make_params("madgwick"), "static_grasps")
    direct = opensense_joint_angles(q, g.sensors, ev.model, g.t_s, rate_hz=g.gyr_rate_hz)
    t = np.array(tr["t_s"])
    lo = np.clip(np.searchsorted(g.t_s, t, side="right") - 1, 0, g.t_s.shape[0] - 2)
    w = (t - g.t_s[lo]) / (g.t_s[lo + 1] - g.t_s[lo])
    want = lerp_columns(np.ascontiguousarray(direct.T), lo, w, scale=1.0).T
    assert np.max(np.abs(imu - want)) < 1e-9  # the run's angles are OpenSense's

    truth = load_truth(short_subject / "truth" / "static_grasps.npz")
    true = lerp_columns(np.ascontiguousarray(truth["joint_angles_rad"].T), lo, w, scale=1.0).T
    names = ev.model.joint_names
    fingers = [j for j, n in enumerate(names) if n[0] in "IMRL" and not n.endswith("_abd")]
    err = np.degrees(np.nanmean(np.abs(imu[:, fingers] - true[:, fingers])))
    assert err < 3.0, err

    html = render_session_html(doc)
    assert "Joint angles: opensense" in html


def test_the_api_retunes_with_opensense(tmp_path):
    """The method chosen in the API is the one computed: the dashboard's live retune with
    ``opensense`` gives the OpenSense angles of the filter's orientations at the new gains."""
    from fastapi.testclient import TestClient
    from test_api import zip_of

    from handbench.api.app import SAMPLE_SESSION, create_app
    from handbench.api.encoding import decode_array
    from handbench.api.settings import Settings
    from handbench.kinematics.resample import lerp_columns
    from handbench.pipeline import make_params

    app = create_app(Settings(data_dir=tmp_path / "data", import_sample=False))
    with TestClient(app, base_url="http://localhost") as c:
        sid = c.post("/api/sessions", files={"file": ("S01.zip", zip_of(SAMPLE_SESSION), "application/zip")}).json()["id"]
        r = c.post(f"/api/sessions/{sid}/retune", json={"filter": "madgwick", "params": {"beta": 0.05},
                                                       "recording": "circular_pointing", "method": "opensense"})
        assert r.status_code == 200, r.text
        body = r.json()
        assert body["metrics"]["pointing_rmse_deg"] > 0
        imu = decode_array(body["traces"]["imu_deg"])  # (20, T) float32
        ev = app.state.jobs.evaluator(sid, "opensense")
        q, _ = ev.orientations("madgwick", make_params("madgwick", {"beta": 0.05}), "circular_pointing")
        g = ev.glove("circular_pointing")
        direct = opensense_joint_angles(q, g.sensors, ev.model, g.t_s, rate_hz=g.gyr_rate_hz)
        tr = body["traces"]
        t = tr["t0_s"] + np.arange(tr["n"]) / tr["rate_hz"]
        lo = np.clip(np.searchsorted(g.t_s, t, side="right") - 1, 0, g.t_s.shape[0] - 2)
        w = (t - g.t_s[lo]) / (g.t_s[lo + 1] - g.t_s[lo])
        want = lerp_columns(np.ascontiguousarray(direct.T), lo, w, scale=180.0 / np.pi)
        assert np.max(np.abs(imu - want)) < 1e-3  # float32 of degrees
        anat = c.post(f"/api/sessions/{sid}/retune", json={"filter": "madgwick", "params": {"beta": 0.05},
                                                          "recording": "circular_pointing"}).json()
        assert np.max(np.abs(decode_array(anat["traces"]["imu_deg"]) - imu)) > 1.0  # another method's angles
