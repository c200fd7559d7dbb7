"""The compiled fast paths give the answers of the plain formulas they replace: the vectorising
``atan2``, the fused joint-angle pass, the interleaved Madgwick kernel, slice-based phase means
and the cached trace grid."""

import math

import numpy as np
import pytest
from numba import njit
from scipy.spatial.transform import Rotation

from handbench.filters import madgwick
from handbench.kinematics import quat_mul, quat_normalize, quat_to_matrix
from handbench.kinematics._atan2 import atan2
from handbench.kinematics.joints import JOINT_CHAIN, imu_joint_angles
from handbench.metrics.paper import phase_means


@njit(error_model="numpy")
def _atan2_loop(y, x, out):
    for i in range(y.shape[0]):
        out[i] = atan2(y[i], x[i])


def test_atan2_is_within_two_ulp_of_libm():
    rng = np.random.default_rng(0)
    n = 200_000
    ang = rng.uniform(-np.pi, np.pi, n)
    r = rng.lognormal(0.0, 4.0, n)  # radii over many decades
    y, x = r * np.sin(ang), r * np.cos(ang)
    # the octant boundaries and the 0.66 switch of the reduction, approached from both sides
    t = np.array([0.66, 1.0, 1.0 / 0.66])
    edge = np.concatenate([np.nextafter(t, 0), t, np.nextafter(t, 3)])
    y = np.concatenate([y, edge, -edge, edge, -edge])
    x = np.concatenate([x, np.ones(9), np.ones(9), -np.ones(9), -np.ones(9)])
    got = np.empty_like(y)
    _atan2_loop(y, x, got)
    ref = np.array([math.atan2(a, b) for a, b in zip(y, x)])
    ulp = np.abs(got - ref) / np.spacing(np.abs(ref))
    assert ulp.max() <= 2.0


def test_atan2_special_values_match_libm():
    z = 0.0
    cases = [(z, z), (z, -z), (-z, z), (-z, -z), (z, 1.0), (z, -1.0), (-z, 1.0), (-z, -1.0), (1.0, z), (-1.0, -z),
             (1e-300, 1e-300), (1e-300, -1e-300), (1e-20, 1.0), (1e-20, -1.0), (-1e-20, -1.0), (3.0, 3.0)]
    y = np.array([c[0] for c in cases])
    x = np.array([c[1] for c in cases])
    got = np.empty_like(y)
    _atan2_loop(y, x, got)
    for a, b, g in zip(y, x, got):
        assert g == math.atan2(a, b) and math.copysign(1.0, g) == math.copysign(1.0, math.atan2(a, b)), (a, b, g)
    nan = np.empty(2)
    _atan2_loop(np.array([np.nan, 1.0]), np.array([1.0, np.nan]), nan)
    assert np.all(np.isnan(nan))


def _reference_angles(q_prox, q_dist, rest):
    """flex = atan2(−R₀₁, R₀₀), abd = atan2(−R₁₂, R₂₂) of (q_prox ⊗ rest)* ⊗ q_dist, in numpy."""
    p = quat_mul(q_prox, rest)
    rel = quat_mul(p * [1, -1, -1, -1], q_dist)
    m = quat_to_matrix(rel)
    return np.arctan2(-m[..., 0, 1], m[..., 0, 0]), np.arctan2(-m[..., 1, 2], m[..., 2, 2])


@pytest.mark.parametrize("layout", ["rows", "component_major_view"])
def test_fused_joint_angles_equal_the_per_pair_formula(layout):
    rng = np.random.default_rng(5)
    sensors = ["H_IM", "I_PRX", "I_INT", "I_DST", "H_T", "T_MCP", "T_PRX"]
    n = 1001  # not a multiple of any vector width
    q = quat_normalize(rng.normal(size=(len(sensors), n, 4)))
    if layout == "component_major_view":
        q = np.ascontiguousarray(q.transpose(0, 2, 1)).transpose(0, 2, 1)  # how Madgwick's result is laid out
    rest = {"T_MCP": Rotation.from_rotvec([0.2, -0.4, 0.7]).as_quat(scalar_first=True)}
    # T_CMC_abd without T_CMC_flex: a pair asked only for its abduction
    names = ("I_MCP_flex", "I_MCP_abd", "I_PIP", "I_DIP", "T_CMC_abd", "T_MCP", "M_PIP")
    got = imu_joint_angles(q, sensors, names, "anatomical", rest)
    idx = {s: i for i, s in enumerate(sensors)}
    for j, name in enumerate(names):
        if name == "M_PIP":  # its sensors are absent
            assert np.all(np.isnan(got[:, j]))
            continue
        prox, dist = JOINT_CHAIN[name]
        f, a = _reference_angles(q[idx[prox]], q[idx[dist]], rest.get(dist, np.array([1.0, 0, 0, 0])))
        np.testing.assert_allclose(got[:, j], a if name.endswith("_abd") else f, rtol=0, atol=2e-15)


def test_interleaved_madgwick_equals_one_sensor_at_a_time():
    """Seven sensors run as lanes of 4, 2 and 1: each must be the same bits as alone."""
    rng = np.random.default_rng(8)
    s, n = 7, 600
    gyr = rng.normal(0, 0.5, (s, n, 3))
    acc = rng.normal(0, 0.3, (s, n // 2, 3)) + [0.0, 0.0, 9.81]
    mag = rng.normal(0, 2.0, (s, n // 2, 3)) + [20.0, 0.0, -40.0]
    mag[[1, 4, 5]] = np.nan  # sensors without a magnetometer, in different lanes
    acc[2, 50:60] = np.nan  # and a gap
    batch = madgwick(gyr, acc, mag, rate_hz=200.0, acc_rate_hz=100.0)
    for i in range(s):
        one = madgwick(gyr[i], acc[i], mag[i], rate_hz=200.0, acc_rate_hz=100.0)
        np.testing.assert_array_equal(one.quat_wxyz, batch.quat_wxyz[i])
        np.testing.assert_array_equal(one.gyr_bias_rad_s, batch.gyr_bias_rad_s[i])
        np.testing.assert_array_equal(one.residual, batch.residual[i])


def test_phase_means_on_slices_equal_the_masked_mean():
    rng = np.random.default_rng(2)
    t = np.arange(2000) / 200.0
    x = rng.normal(size=(2000, 3))
    x[100:130, 1] = np.nan
    phases = [(0.0, 2.0), (1.9, 4.0), (7.0, 9.99), (3.0, 3.5)]  # the last is empty after trimming
    got = phase_means(t, x, phases)
    for i, (a, b) in enumerate(phases):
        sel = (t >= a + 0.5) & (t <= b - 0.5)
        for d in range(3):
            v = x[sel, d]
            v = v[np.isfinite(v)]
            if v.size:
                assert got[i, d] == pytest.approx(v.mean(), rel=1e-14)
            else:
                assert np.isnan(got[i, d])
    perm = rng.permutation(2000)  # unordered times take the masked path: same answer
    np.testing.assert_allclose(phase_means(t[perm], x[perm], phases), got, rtol=1e-13, equal_nan=True)


@pytest.mark.parametrize("name", ["madgwick", "gncf", "ekf", "vqf"])
def test_prepared_inputs_run_as_the_arrays_do(name):
    from handbench.filters import run_filter
    from handbench.filters._common import prepare_inputs

    rng = np.random.default_rng(1)
    gyr = rng.normal(0, 0.2, (3, 400, 3))
    acc = rng.normal(0, 0.2, (3, 200, 3)) + [0.0, 0.0, 9.81]
    mag = rng.normal(0, 1.0, (3, 200, 3)) + [20.0, 0.0, -40.0]
    q0 = quat_normalize(rng.normal(size=(3, 4)))
    direct = run_filter(name, gyr, acc, mag, rate_hz=200.0, acc_rate_hz=100.0, q0=q0)
    prepared = prepare_inputs(gyr, acc, mag, rate_hz=200.0, acc_rate_hz=100.0, q0=q0)
    again = run_filter(name, prepared, None, None, rate_hz=200.0, acc_rate_hz=100.0)
    np.testing.assert_array_equal(again.quat_wxyz, direct.quat_wxyz)
    part = run_filter(name, prepared.sensors(slice(1, 3)), None, None, rate_hz=200.0, acc_rate_hz=100.0)
    np.testing.assert_array_equal(part.quat_wxyz, direct.quat_wxyz[1:3])
    with pytest.raises(ValueError, match="prepared inputs are at 200.0 Hz"):
        run_filter(name, prepared, None, None, rate_hz=100.0, acc_rate_hz=100.0)
    with pytest.raises(ValueError, match="must be None"):
        run_filter(name, prepared, acc, None, rate_hz=200.0, acc_rate_hz=100.0)
