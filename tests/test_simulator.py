"""The glove + VICON simulator: round trips through the session format, determinism and physics."""

import numpy as np
import pytest

from handbench.filters import MadgwickParams, madgwick
from handbench.io.session import GRASPS, load_session
from handbench.kinematics import quat_angle_between, quat_from_axis_angle, quat_mul
from handbench.simulate.session import simulate_subject_recordings, write_subject
from handbench.simulate.truth import load_truth

SEED = 11


@pytest.fixture(scope="module")
def sim():
    subject, model, recs = simulate_subject_recordings(0, SEED, "short")
    return subject, model, {r.motion.id: r for r in recs}


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    out = {}
    for fmt in ("parquet", "csv"):
        root = write_subject(tmp_path_factory.mktemp(fmt), 0, SEED, "short", fmt)
        out[fmt] = root
    return out


@pytest.mark.parametrize("fmt", ["parquet", "csv"])
def test_round_trip_simulate_load(sim, written, fmt):
    subject, model, recs = sim
    s = load_session(written[fmt])
    assert s.subject_id == subject.id and s.hand_length_m == pytest.approx(subject.hand_length_m, abs=1e-4)
    kinds = {r.kind for r in s.recordings}
    assert kinds == {"sensor_calibration", "magnetometer_calibration", "anatomical_calibration",
                     "repeatability_flat", "repeatability_clenched", "static_grasps", "circular_pointing"}
    lsb = {"gyr": np.radians(2000.0) / 32768, "acc": 8 * 9.80665 / 32768, "mag": 0.3}
    for r in s.recordings:
        meas = recs[r.id].measured
        g = r.glove
        # what was loaded is what the sensors measured, to within half a count
        assert np.max(np.abs(g.gyr_rad_s - meas["gyr"])) <= 0.5 * lsb["gyr"] + 1e-12
        assert np.max(np.abs(g.acc_m_s2 - meas["acc"])) <= 0.5 * lsb["acc"] + 1e-12
        has = model.sensor_has_mag
        assert np.max(np.abs(g.mag_uT[has] - meas["mag"][has])) <= 0.5 * lsb["mag"] + 1e-9
        assert np.all(np.isnan(g.mag_uT[~has]))
        assert (r.vicon is not None) == (r.kind in ("static_grasps", "circular_pointing"))
    grasps = [e.label for e in s.recording("static_grasps").events if e.name == "grasp"]
    assert sorted(grasps) == sorted(GRASPS)


def test_determinism_for_a_seed(sim, written):
    _, _, again = simulate_subject_recordings(0, SEED, "short")
    again = {r.motion.id: r for r in again}
    _, _, recs = sim
    for rid, r in recs.items():
        np.testing.assert_array_equal(r.measured["gyr"], again[rid].measured["gyr"])
        np.testing.assert_array_equal(r.motion.q_world_body, again[rid].motion.q_world_body)
    _, _, other = simulate_subject_recordings(1, SEED, "short")
    other = {r.motion.id: r for r in other}
    assert not np.array_equal(other["static_grasps"].measured["acc"][:, :100], recs["static_grasps"].measured["acc"][:, :100])


def test_at_rest_the_accelerometer_reads_g(sim):
    subject, _, recs = sim
    rec = recs["sensor_calibration"]
    t = rec.motion.t_s[::2]
    statics = [e for e in rec.motion.events if e["name"] == "static"]
    err = subject.errors
    sigma = err.acc_density_m_s2 * np.sqrt(100.0 / 2)
    for e in statics:
        sel = (t > e["start_s"] + 0.1) & (t < e["end_s"] - 0.1)
        ideal = np.linalg.norm(rec.ideal["acc"][:, sel], axis=-1)
        np.testing.assert_allclose(ideal, 9.80665, atol=1e-9)  # the frame does not move
        # undo the sensor errors the simulator drew: what is left is g plus white noise
        raw = rec.measured["acc"][:, sel] - err.acc_bias_m_s2[:, None]
        corrected = np.einsum("sij,snj->sni", np.linalg.inv(err.acc_T), raw) / err.acc_K[:, None]
        dev = np.linalg.norm(corrected, axis=-1) - 9.80665
        assert abs(dev.mean()) < 5 * sigma / np.sqrt(dev.size)
        assert dev.std() == pytest.approx(sigma, rel=0.15)


@pytest.mark.parametrize("rid", ["anatomical_calibration", "static_grasps", "circular_pointing"])
def test_noiseless_gyro_integrates_to_the_truth(sim, rid):
    _, _, recs = sim
    r = recs[rid]
    q_true = r.q_world_sensor  # (S, N, 4)
    n = q_true.shape[1]
    nan_acc = np.full((q_true.shape[0], n, 3), np.nan)  # no correction: pure integration
    # gyro row 0 is the rate into sample 0 (the simulator repeats row 1): start one step earlier
    w0 = r.ideal["gyr"][:, 0]
    q_before = quat_mul(q_true[:, 0], quat_from_axis_angle(w0, -np.linalg.norm(w0, axis=-1) / 200.0))
    out = madgwick(r.ideal["gyr"], nan_acc, rate_hz=200.0, q0=q_before,
                   params=MadgwickParams(beta=0.0, zeta=0.0, beta_startup=0.0))
    err = quat_angle_between(out.quat_wxyz, q_true)
    # each gyro row is the exact single-axis turn between two truth samples, so the filter's
    # normalised first-order step turns by 2·atan(θ/2) instead of θ = |ω|Δt: the error can grow by
    # at most θ - 2·atan(θ/2) ≈ θ³/12 a step
    theta = np.linalg.norm(r.ideal["gyr"], axis=-1) / 200.0
    bound = np.cumsum(theta - 2 * np.arctan(theta / 2), axis=1)
    assert np.all(err <= bound + 1e-9)
    assert np.degrees(err.max()) < 0.05


def test_markers_move_rigidly_with_their_segment(sim):
    _, model, recs = sim
    m = recs["static_grasps"].markers_truth_m
    for name in ("I_PRX", "M_DST", "T_MCP", "L_INT"):
        a, b = model.marker_names.index(f"{name}_1"), model.marker_names.index(f"{name}_2")
        d = np.linalg.norm(m[:, a] - m[:, b], axis=-1)
        expected = np.linalg.norm(model.marker_position_m[a] - model.marker_position_m[b])
        np.testing.assert_allclose(d, expected, atol=1e-9)
    # and the hand-unit triangles keep their shape
    tri = [model.marker_names.index(f"H_RL_{i}") for i in (1, 2, 3)]
    sides = np.linalg.norm(m[:, tri] - m[:, np.roll(tri, 1)], axis=-1)
    np.testing.assert_allclose(sides, sides[0:1].repeat(len(sides), 0), atol=1e-9)


def test_truth_joint_angles_stay_within_limits(sim, written):
    _, model, recs = sim
    lim = model.joint_limits_rad
    for r in recs.values():
        a = r.motion.joint_angles_rad
        if a is None:
            continue
        assert np.all(a >= lim[:, 0] - 1e-12) and np.all(a <= lim[:, 1] + 1e-12)
    t = load_truth(written["parquet"] / "truth" / "static_grasps.npz")
    np.testing.assert_allclose(t["joint_angles_rad"], recs["static_grasps"].motion.joint_angles_rad, atol=1e-6)
    assert t["err_gyr_bias0_rad_s"].shape == (18, 3)


def test_vicon_gaps_clock_and_hammer(sim):
    subject, model, recs = sim
    r = recs["static_grasps"]
    miss = np.isnan(r.markers_m[..., 0])
    assert not miss[:, model.marker_names.index("SU")].any()  # the base marker is always visible
    # some gaps are longer than 20 frames (the spline fill must not bridge them)
    runs = []
    for col in miss.T:
        d = np.diff(np.r_[0, col.astype(int), 0])
        runs += list(np.flatnonzero(d == -1) - np.flatnonzero(d == 1))
    assert max(runs) > 20 and min(runs) < 20
    # VICON frames sit on its own clock: offset and drift as drawn
    v = subject.vicon
    np.testing.assert_allclose(np.diff(r.vicon_t_s), 1 / (100.0 * (1 + v.clock_drift)))
    assert r.vicon_t_s[0] == pytest.approx(v.clock_offset_s)
    # the hammer's field disturbs the magnetometers only around the power grasp
    dist = np.linalg.norm(r.field_uT - r.field_uT[:, :1], axis=-1).max(axis=0)
    t0, t1 = r.motion.disturbance[0]
    inside = (r.motion.t_s > t0) & (r.motion.t_s < t1)
    assert dist[inside].min() > 0.5 and np.all(dist[r.motion.t_s < t0 - 1.0] == 0)


def test_linear_acceleration_from_the_motion(sim):
    _, _, recs = sim
    r = recs["anatomical_calibration"]
    ev = {e["name"]: e for e in r.motion.events}
    t = r.motion.t_s[::2]
    sel = (t > ev["eight_shape"]["start_s"] + 1) & (t < ev["eight_shape"]["end_s"] - 1)
    dev = np.abs(np.linalg.norm(r.ideal["acc"][:, sel], axis=-1) - 9.80665)
    assert dev.max() > 0.3  # the eight-shaped movement shakes the accelerometers


def test_rotation_vectors_are_scipys_bits():
    """The gyro's ideal rate comes from rotation vectors computed in one compiled pass
    (simulate.glove._rotvec_rows): the bits of scipy's ``as_rotvec``, near the identity (its
    series), near a half turn, for ``w < 0`` and for quaternions not quite of unit norm."""
    from scipy.spatial.transform import Rotation

    from handbench.simulate.glove import _rotvec_rows

    rng = np.random.default_rng(2)
    q = rng.normal(size=(20000, 4))
    q[:5000] = [1.0, 0.0, 0.0, 0.0] + rng.normal(0.0, 1e-5, (5000, 4))
    q[5000:10000] = [0.0, 1.0, 0.0, 0.0] + rng.normal(0.0, 1e-5, (5000, 4))
    q[10000:15000, 0] = -np.abs(q[10000:15000, 0])
    q[15000] = [0.0, 0.0, -1.0, 0.0]
    out = np.empty((q.shape[0], 3))
    _rotvec_rows(q, out)
    np.testing.assert_array_equal(out, Rotation.from_quat(q, scalar_first=True).as_rotvec())


def test_the_committed_sample_session_is_what_the_simulator_writes(tmp_path):
    """``sample_data/simulated/S01`` (seed 0, subject 0, short protocol; its C3D written by ezc3d,
    its Parquet with other settings) simulated again: every table, every marker and every truth
    array the same — the writers changed (numpy C3D, delta-encoded Parquet), the data did not."""
    from pathlib import Path

    import pandas as pd

    from handbench.io.c3d import read_c3d

    sample = Path(__file__).resolve().parents[1] / "sample_data" / "simulated" / "S01"
    root = write_subject(tmp_path, 0, 0, "short")
    names = sorted(p.relative_to(sample) for p in sample.rglob("*") if p.is_file() and p.name != "calibration.json")
    assert names == sorted(p.relative_to(root) for p in root.rglob("*") if p.is_file())
    for name in names:
        old, new = sample / name, root / name
        if name.suffix == ".parquet":
            pd.testing.assert_frame_equal(pd.read_parquet(new), pd.read_parquet(old), check_exact=True)
        elif name.suffix == ".c3d":
            a, b = read_c3d(new), read_c3d(old)
            assert (a.labels, a.rate_hz, a.first_frame) == (b.labels, b.rate_hz, b.first_frame)
            assert np.array_equal(a.points_m, b.points_m, equal_nan=True) and np.isnan(a.points_m).any()
        else:  # the manifest and the truth files: the same bytes
            assert new.read_bytes() == old.read_bytes(), name


def test_first_subject_numbers_the_ids_and_leaves_the_data(tmp_path, capsys):
    """#35: a second simulated study need not clash with the sample's S01: ``--first-subject 9``
    names the subjects S09, S10 — with exactly the samples the seed gives S01, S02."""
    from handbench.cli import main
    from handbench.io.session import load_session
    from handbench.simulate.session import simulate_study

    a = simulate_study(tmp_path / "a", 2, 4, "short", workers=1)
    b = simulate_study(tmp_path / "b", 2, 4, "short", workers=1, first_subject=9)
    assert [p.name for p in a] == ["S01", "S02"] and [p.name for p in b] == ["S09", "S10"]
    for pa, pb in zip(a, b):
        sa, sb = load_session(pa, read_vicon=False), load_session(pb, read_vicon=False)
        assert sb.subject_id == pb.name
        for ra, rb in zip(sa.recordings, sb.recordings):
            assert np.array_equal(ra.glove.gyr_rad_s, rb.glove.gyr_rad_s)
    assert main(["simulate", "--subjects", "2", "--first-subject", "0", "--out", str(tmp_path / "c")]) == 2
    assert "--first-subject must be a whole number from 1" in capsys.readouterr().err
