"""The evaluation pipeline: joint angles (IMU and optical) against the simulator's truth, the
synchronisation, the metrics on hand-made traces, Table II, and real optical data."""

import dataclasses
import json
import shutil

import numpy as np
import pytest
from conftest import ROOT

from handbench.cli import main
from handbench.io.qualisys import read_qualisys_tsv
from handbench.kinematics import quat_from_axis_angle, quat_mul, quat_normalize
from handbench.kinematics.joints import imu_joint_angles
from handbench.metrics.paper import phase_means, repeatability, rmse, static_errors
from handbench.metrics.sync import estimate_clock, estimate_offset
from handbench.optical.angles import OPTICAL_DOFS, hand_frame, vector_angles
from handbench.optical.markers import fill_gaps, lowpass, prepare_markers
from handbench.pipeline import TABLE_II_FIELDS, Evaluator, make_params
from handbench.simulate.truth import load_truth


@pytest.fixture(scope="module")
def evaluated(full_subject):
    ev = Evaluator(full_subject)
    return ev, ev.evaluate(traces=False)


def test_table_ii_fields_present_and_finite(evaluated):
    _, r = evaluated
    assert set(r["algorithms"]) == {"ekf", "gncf", "madgwick"}
    for name, a in r["algorithms"].items():
        assert set(a["table_ii"]) == set(TABLE_II_FIELDS)
        assert all(np.isfinite(v) for v in a["table_ii"].values()), (name, a["table_ii"])
        assert a["params"] == dataclasses.asdict(make_params(name))  # the paper's gains, as it ran them
    assert r["provenance"]["input_sha256"] and r["provenance"]["software"].startswith("handbench")


def test_sync_recovers_the_clock_within_one_frame(evaluated, full_subject):
    ev, r = evaluated
    truth = load_truth(full_subject / "truth" / "static_grasps.npz")
    for rid in ("static_grasps", "circular_pointing"):
        assert abs(r["sync"][rid]["offset_s"] - float(truth["vicon_clock_offset_s"])) < 0.010  # 1 frame at 100 Hz
    # drift from the 11-minute static-grasp recording: a few ms of lag noise over 5 min ≈ 10 ppm
    assert abs(r["sync"]["static_grasps"]["drift"] - float(truth["vicon_clock_drift"])) < 30e-6


def test_imu_and_optical_joint_angles_against_truth(evaluated, full_subject):
    """Bounds.  Optical flexion: < 1.5° — 0.2 mm marker noise over 10-mm marker pairs is 1.6° a
    frame before the 1.5-Hz low-pass averages ~30 frames, and the flat-hand baseline removes the
    sensors' mounting offsets to first order.  IMU flexion (EKF, Madgwick): < 9.7°, the smallest
    static DoF error the paper measured on real data (Table II, Madgwick 9.7 ± 1.3°): the
    simulator has no skin motion and no marker-to-bone offset, so a correct chain must do better.
    Measured: optical 0.4–1.0°, EKF 0.3–4.3°, Madgwick 0.3–5°."""
    ev, _ = evaluated
    truth = load_truth(full_subject / "truth" / "static_grasps.npz")
    names = ev.model.joint_names
    t_g = ev.glove("static_grasps").t_s
    t_o, opt, _ = ev.optical_on_glove_time("static_grasps")
    flex = [d for d in OPTICAL_DOFS if not d.endswith("_abd")]
    for d in flex:
        j, k = names.index(d), OPTICAL_DOFS.index(d)
        true_on_opt = np.interp(t_o, t_g, truth["joint_angles_rad"][:, j])
        assert np.degrees(np.nanmean(np.abs(opt[:, k] - true_on_opt))) < 1.5, d
        for name in ("ekf", "madgwick", "vqf"):  # vqf: beyond the paper, through the same chain
            imu = ev.imu_angles(name, make_params(name), "static_grasps")[:, j]
            assert np.degrees(np.mean(np.abs(imu - truth["joint_angles_rad"][:, j]))) < 9.7, (name, d)


def test_vqf_runs_through_the_same_pipeline(evaluated):
    ev, paper = evaluated
    r = ev.evaluate(["ekf", "vqf"], traces=False)
    assert set(r["algorithms"]["vqf"]["table_ii"]) == set(TABLE_II_FIELDS)
    assert all(np.isfinite(v) for v in r["algorithms"]["vqf"]["table_ii"].values())
    assert r["algorithms"]["vqf"]["params"]["tau_acc"] == 3.0
    assert r["algorithms"]["ekf"]["metrics"] == paper["algorithms"]["ekf"]["metrics"]  # cached, unchanged


def test_changed_gains_recompute_only_that_filter(evaluated):
    ev, before = evaluated
    n_cached = len(ev._orient)
    after = ev.evaluate(overrides={"madgwick": {"beta": 0.2}}, traces=False)
    new_keys = len(ev._orient) - n_cached
    assert new_keys == 4  # madgwick at β = 0.2 on the two repeatability, the grasp and the pointing recordings
    assert after["algorithms"]["ekf"]["table_ii"] == before["algorithms"]["ekf"]["table_ii"]
    assert after["algorithms"]["madgwick"]["params"]["beta"] == 0.2
    assert after["algorithms"]["madgwick"]["table_ii"] != before["algorithms"]["madgwick"]["table_ii"]
    with pytest.raises(ValueError, match="unknown parameter"):
        ev.evaluate(overrides={"madgwick": {"betta": 0.2}}, traces=False)


def test_metrics_closed_form():
    t = np.arange(0, 10, 0.01)
    x = np.column_stack([np.where(t < 5, 1.0, 3.0), np.full_like(t, np.nan)])
    per = phase_means(t, x, [(0.0, 5.0), (5.0, 10.0)], trim_s=0.5)
    np.testing.assert_allclose(per[:, 0], [1.0, 3.0])
    assert np.all(np.isnan(per[:, 1]))
    r, sd, r_dof, sd_dof = repeatability(np.array([[1.0, 10.0], [2.0, 10.0], [4.0, 16.0]]))
    np.testing.assert_allclose(r_dof, [3.0, 6.0])
    np.testing.assert_allclose(sd_dof, [np.std([1, 2, 4], ddof=1), np.std([10, 10, 16], ddof=1)])
    assert r == pytest.approx(4.5) and sd == pytest.approx(sd_dof.mean())
    err, pose = static_errors(np.array([[10.0, 20.0], [5.0, np.nan]]), np.array([[12.0, 17.0], [6.0, 1.0]]))
    np.testing.assert_allclose(err, [[2.0, 3.0], [1.0, np.nan]])
    np.testing.assert_allclose(pose, [2.5, np.nan])  # a trial with a DoF missing counts for DoF errors only
    assert rmse(np.array([1.0, 2.0, np.nan]), np.array([2.0, 4.0, 0.0])) == pytest.approx(np.sqrt(2.5))


def test_sync_closed_form():
    rng = np.random.default_rng(3)
    t = np.arange(0, 120, 0.005)  # glove, 200 Hz
    sig = np.cumsum(rng.normal(size=(t.size, 2)), axis=0) * 0.01
    from scipy.ndimage import gaussian_filter1d

    sig = gaussian_filter1d(sig, 20, axis=0)
    offset, drift = 0.437, 80e-6
    tv = np.arange(0, 110, 0.01)
    tg = offset + tv / (1 + drift)
    opt = np.column_stack([np.interp(tg, t, sig[:, j]) for j in range(2)])
    off0, c = estimate_offset(sig, t, opt, 100.0)
    assert abs(off0 - (offset - drift * 55)) < 0.002 and c > 0.9  # mean lag over the recording
    off, d = estimate_clock(sig, t, opt, 100.0)
    assert abs(off - offset) < 0.002 and abs(d - drift) < 20e-6


def test_paper_roll_difference_equals_flexion_for_aligned_segments():
    from handbench.kinematics.joints import JOINT_CHAIN

    # the hand flat, palm down, fingers pointing 40° east of north: segment z (flexion axis) horizontal
    f = np.array([np.cos(0.7), -np.sin(0.7), 0.0])
    from scipy.spatial.transform import Rotation

    q_hand = Rotation.from_matrix(np.column_stack([[0, 0, 1.0], f, np.cross([0, 0, 1.0], f)])).as_quat(scalar_first=True)
    n = 5
    flex = np.linspace(0.1, 1.2, n)
    q_prx = quat_mul(q_hand, quat_from_axis_angle([0, 0, 1], flex))
    q_int = quat_mul(q_prx, quat_from_axis_angle([0, 0, 1], 0.5 * flex))
    q = np.stack([np.broadcast_to(q_hand, (n, 4)), q_prx, q_int])
    names = ("I_MCP_flex", "I_MCP_abd", "I_PIP")
    assert JOINT_CHAIN["I_PIP"] == ("I_PRX", "I_INT")
    for method in ("anatomical", "relative", "paper"):
        a = imu_joint_angles(q, ["H_IM", "I_PRX", "I_INT"], names, method)
        np.testing.assert_allclose(a[:, 0], flex, atol=1e-12)
        np.testing.assert_allclose(a[:, 2], 0.5 * flex, atol=1e-12)
    assert np.all(np.isnan(imu_joint_angles(q, ["H_IM", "I_PRX", "I_INT"], names, "paper")[:, 1]))


def test_flexion_abduction_recovers_known_angles_through_a_rest_rotation():
    from handbench.kinematics.joints import flexion_abduction

    rng = np.random.default_rng(3)
    n = 200
    flex = rng.uniform(-1.5, 1.5, n)
    abd = rng.uniform(-0.6, 0.6, n)
    q_prox = quat_normalize(rng.normal(size=(n, 4)))
    rest = quat_from_axis_angle([0.3, -0.5, 0.8], 0.9)
    # q_dist = q_prox ⊗ rest ⊗ R_x(abd) ⊗ R_z(flex): the decomposition's own convention
    q_rel = quat_mul(quat_from_axis_angle([1, 0, 0], abd), quat_from_axis_angle([0, 0, 1], flex))
    q_dist = quat_mul(quat_mul(q_prox, rest), q_rel)
    f, a = flexion_abduction(q_prox, q_dist, rest)
    np.testing.assert_allclose(f, flex, atol=1e-12)
    np.testing.assert_allclose(a, abd, atol=1e-12)
    f2, _ = flexion_abduction(quat_mul(q_prox, rest)[:5].reshape(5, 1, 4), q_dist[:5].reshape(5, 1, 4))
    assert f2.shape == (5, 1)
    np.testing.assert_allclose(f2[:, 0], flex[:5], atol=1e-12)


def test_gap_filling_and_lowpass():
    t = np.arange(300) / 100.0
    p = np.zeros((300, 1, 3))
    p[:, 0, 0] = np.sin(2 * np.pi * 0.5 * t)
    gappy = p.copy()
    gappy[50:60] = np.nan  # 10 frames: filled
    gappy[150:180] = np.nan  # 30 frames: stays a gap
    f = fill_gaps(gappy)
    np.testing.assert_allclose(f[50:60, 0, 0], p[50:60, 0, 0], atol=1e-3)
    assert np.all(np.isnan(f[150:180]))
    noisy = p + np.random.default_rng(0).normal(0, 0.05, p.shape)
    smooth = lowpass(noisy, 100.0, 3.0)
    assert np.std(smooth[20:-20] - p[20:-20]) < 0.3 * np.std(noisy - p)


def test_real_finger_marker_recording():
    """The dfki hand-embodiment recording (Qualisys TSV, BSD-3): 21 markers, 100 Hz, lost markers
    as zeros.  Finger flexion from each finger's middle→tip vector in the hand-marker frame."""
    m = read_qualisys_tsv(ROOT / "tests" / "data" / "hand_markers" / "dfki_hand_embodiment_recording.tsv")
    assert (m.rate_hz, m.points_m.shape) == (100.0, (6000, 21, 3))
    assert np.isnan(m.points_m[:, m.labels.index("thumb_tip"), 0]).mean() == pytest.approx(0.082, abs=0.005)
    p = prepare_markers(m.points_m, m.rate_hz, 3.0)
    lab = {n: i for i, n in enumerate(m.labels)}
    frame = hand_frame(p[:, lab["hand_top"]], p[:, lab["hand_left"]], p[:, lab["hand_right"]])
    for f in ("index", "middle", "ring", "little"):
        flex, _ = vector_angles(frame, p[:, lab[f"{f}_tip"]] - p[:, lab[f"{f}_middle"]])
        ok = np.isfinite(flex)
        assert ok.mean() > 0.95
        lo, hi = np.degrees(np.percentile(flex[ok], [5, 95]))
        assert hi - lo > 20.0  # the fingers flex during the recording
        # frame to frame (both frames seen) the angle moves less than 10° — 1000 °/s, about the
        # fastest a finger flexes: no marker swap or wrap survives the preprocessing
        step = np.abs(np.diff(flex))[ok[1:] & ok[:-1]]
        assert np.degrees(step.max()) < 10.0


def test_evaluate_cli(tmp_path, capsys):
    root = tmp_path / "S01"
    shutil.copytree(ROOT / "sample_data" / "simulated" / "S01", root)
    out = tmp_path / "result.json"
    assert main(["evaluate", str(root), "--filters", "madgwick", "ekf", "--set", "madgwick.beta=0.05",
                 "--method", "paper", "--json", str(out)]) == 0
    text = capsys.readouterr().out
    assert "static DoF error" in text and "pointing RMSE" in text and "joint angles: paper" in text
    raw = out.read_text()
    # strict JSON (#33): the optical reference's gaps are null, not NaN tokens that JSON.parse and jq refuse
    doc = json.loads(raw, parse_constant=lambda c: pytest.fail(f"a {c} token in the JSON"))
    assert doc["algorithms"]["madgwick"]["params"]["beta"] == 0.05
    tr = doc["traces"]["ekf"]["circular_pointing"]
    assert len(tr["t_s"]) == len(tr["imu_deg"]) and "optical_deg" in tr
    gaps = sum(v is None for row in tr["optical_deg"] for v in row)
    assert gaps > 0  # the sample's occluded markers: there are gaps, written as null
    assert main(["evaluate", str(root), "--set", "kalman.gain=1"]) == 2
    assert "unknown filter 'kalman'" in capsys.readouterr().err
    assert main(["evaluate", str(root), "--filters", "ekf", "--set", "madgwick.beta=1"]) == 2


def test_tune_keeps_memory_bounded(evaluated):
    from handbench.pipeline import _TUNE_KEEP

    ev, _ = evaluated
    before = len(ev._orient)
    for i in range(_TUNE_KEEP + 5):
        out = ev.retune("madgwick", {"beta": 0.01 + 0.01 * i}, "circular_pointing")
        assert out["params"]["beta"] == pytest.approx(0.01 + 0.01 * i)
    assert len(ev._orient) <= before + _TUNE_KEEP
    assert ("madgwick", make_params("madgwick"), "circular_pointing") in ev._orient  # the paper's gains stay


def test_traces_are_the_linear_interpolation_of_the_angles(evaluated):
    """The cached grid gives ``np.interp`` of every DoF, and tune gives the metrics evaluate gives."""
    ev, before = evaluated
    rec = "circular_pointing"
    p = make_params("madgwick")
    doc = ev.traces("madgwick", p, rec)
    t_g = ev.glove(rec).t_s
    imu = ev.imu_angles("madgwick", p, rec)
    ref = np.degrees(np.column_stack([np.interp(doc["t_s"], t_g, imu[:, j]) for j in range(imu.shape[1])]))
    np.testing.assert_allclose(doc["imu_deg"], ref, rtol=0, atol=1e-12)
    t_o, opt, _ = ev.optical_on_glove_time(rec)
    j = OPTICAL_DOFS.index("I_MCP_flex")
    np.testing.assert_allclose(doc["optical_deg"][:, j], np.degrees(np.interp(doc["t_s"], t_o, opt[:, j], left=np.nan,
                                                                              right=np.nan)), atol=1e-12)
    tuned = ev.retune("madgwick", {}, rec)
    assert tuned["metrics"]["pointing_rmse_deg"] == before["algorithms"]["madgwick"]["metrics"]["pointing_rmse_deg"]


@pytest.mark.parametrize("name", ["madgwick", "gncf", "ekf"])
def test_a_tune_call_reads_only_the_samples_its_numbers_need(evaluated, name):
    """A tune call decomposes the joint angles only at the samples its metrics and traces read
    (Evaluator._tune_samples): for every kind of recording, the same metrics and traces, to the
    bit, as from the angles at every sample — with far fewer samples decomposed."""
    ev, _ = evaluated
    gains = {"madgwick": {"beta": 0.07}, "gncf": {"alpha": 0.6}, "ekf": {"acc_noise": 0.02}}[name]
    params = make_params(name, gains)
    for rec in ("repeatability_flat", "repeatability_clenched", "static_grasps", "circular_pointing",
                "anatomical_calibration"):
        ev.forget(name, params, rec)
        tuned = ev.retune(name, gains, rec)
        assert (name, params, rec) not in ev._angles  # the call kept no angles of its own
        at, _ = ev._tune_samples(rec)
        n = ev.glove(rec).t_s.shape[0]
        assert at.size < 0.75 * n, (rec, at.size, n)
        full = ev.traces(name, params, rec)  # from the angles at every sample
        assert tuned["metrics"] == ev.recording_metrics(name, params, rec), rec
        np.testing.assert_array_equal(tuned["traces"]["imu_deg"], full["imu_deg"])
        assert tuned["traces"].keys() == full.keys()
        ev.forget(name, params, rec)


def test_concurrent_tune_calls_give_the_sequential_answers(evaluated):
    """Requests tune one evaluator from many threads while the bounded cache evicts: every call
    returns, and with the numbers a call made alone gives."""
    from concurrent.futures import ThreadPoolExecutor

    from handbench.pipeline import _TUNE_KEEP

    ev, _ = evaluated
    rec = "circular_pointing"
    gains = [0.02 + 0.003 * i for i in range(3 * _TUNE_KEEP)]
    with ThreadPoolExecutor(max_workers=6) as ex:
        got = list(ex.map(lambda b: ev.retune("madgwick", {"beta": b}, rec)["metrics"]["pointing_rmse_per_trial_deg"],
                          gains))
    for b, per_trial in zip(gains[::5], got[::5]):
        ev.forget("madgwick", make_params("madgwick", {"beta": b}), rec)
        assert ev.retune("madgwick", {"beta": b}, rec)["metrics"]["pointing_rmse_per_trial_deg"] == per_trial


def test_the_input_hash_covers_every_input():
    """#19.5: the provenance's input hash changes with any input — magnetometer, VICON markers,
    events, the manifest — and only with them."""
    from handbench.io.session import load_session
    from handbench.provenance import input_hash as _input_hash

    sess = load_session(ROOT / "sample_data" / "simulated" / "S01")
    base = _input_hash(sess).hexdigest()
    assert _input_hash(load_session(ROOT / "sample_data" / "simulated" / "S01")).hexdigest() == base
    rec = next(r for r in sess.recordings if r.vicon is not None)
    i = sess.recordings.index(rec)

    def with_recording(r):
        recs = list(sess.recordings)
        recs[i] = r
        return dataclasses.replace(sess, recordings=tuple(recs))

    mag = rec.glove.mag_uT.copy()
    k = np.argwhere(np.isfinite(mag))[0]
    mag[tuple(k)] += 1e-9
    pts = rec.vicon.points_m.copy()
    k = np.argwhere(np.isfinite(pts))[0]
    pts[tuple(k)] += 1e-9
    moved = json.loads(json.dumps(sess.manifest))  # an event 1 ms later
    ev = next(r for r in moved["recordings"] if r.get("events"))["events"][0]
    ev["start_s"] += 1e-3
    changed = [
        with_recording(dataclasses.replace(rec, glove=dataclasses.replace(rec.glove, mag_uT=mag))),
        with_recording(dataclasses.replace(rec, vicon=dataclasses.replace(rec.vicon, points_m=pts))),
        dataclasses.replace(sess, manifest=moved),
    ]
    hashes = {_input_hash(s).hexdigest() for s in changed}
    assert base not in hashes and len(hashes) == len(changed)
