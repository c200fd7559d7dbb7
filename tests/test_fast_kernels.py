"""The compiled fast paths give the answers of the plain formulas they replace: the vectorising
``atan2``, the fused joint-angle pass, the Madgwick kernel's SIMD lanes, joint angles streamed
from the filter, slice-based phase means and the cached trace grid."""

import math

import numpy as np
import pytest
from numba import njit
from scipy.spatial.transform import Rotation

from handbench.filters import MadgwickParams, madgwick
from handbench.filters.madgwick import BLOCK
from handbench.kinematics import quat_mul, quat_normalize, quat_to_matrix
from handbench.kinematics._atan2 import atan2
from handbench.kinematics.joints import JOINT_CHAIN, imu_joint_angles
from handbench.metrics.paper import phase_means, repeatability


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
    # the ends of the range: near overflow, tiny, subnormal (every ratio, both signs)
    big, small = np.array([1e308, 1.5e308, 1.7e308, 9e307]), np.array([5e-324, 1e-310, 2.2e-308, 3e-300])
    for v in (big, small):
        a, b = np.meshgrid(v, v)
        y = np.concatenate([y, a.ravel(), -a.ravel()])
        x = np.concatenate([x, b.ravel(), -b.ravel()])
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
    got = imu_joint_angles(q, sensors, names, "relative", rest)
    idx = {s: i for i, s in enumerate(sensors)}
    for j, name in enumerate(names):
        if name == "M_PIP":  # its sensors are absent
            assert np.all(np.isnan(got[:, j]))
            continue
        prox, dist = JOINT_CHAIN[name]
        f, a = _reference_angles(q[idx[prox]], q[idx[dist]], rest.get(dist, np.array([1.0, 0, 0, 0])))
        np.testing.assert_allclose(got[:, j], a if name.endswith("_abd") else f, rtol=0, atol=2e-15)


def _madgwick_step(w, x, y, z, bgx, bgy, bgz, gx, gy, gz, a, m, startup, dta, dt, p):
    """One Madgwick step of one sensor in plain Python floats (IEEE doubles, no fused multiply-add):
    the module docstring's equations, branching on the data where the kernel selects."""
    flux = 0.5 if p.xio_compat else 1.0
    sw = sx = sy = sz = 0.0
    res = math.nan
    gain = 0.0
    if a is not None:
        ax, ay, az = a
        na = math.sqrt(ax * ax + ay * ay + az * az)
        if na > 0.0 and na == na:
            ax, ay, az = ax / na, ay / na, az / na
            f = (2.0 * (x * z - w * y) - ax, 2.0 * (w * x + y * z) - ay, 1.0 - 2.0 * (x * x + y * y) - az)
            sw = -2.0 * y * f[0] + 2.0 * x * f[1]
            sx = 2.0 * z * f[0] + 2.0 * w * f[1] - 4.0 * x * f[2]
            sy = -2.0 * w * f[0] + 2.0 * z * f[1] - 4.0 * y * f[2]
            sz = 2.0 * x * f[0] + 2.0 * y * f[1]
            r2 = f[0] * f[0] + f[1] * f[1] + f[2] * f[2]
            mx, my, mz = m
            nm = math.sqrt(mx * mx + my * my + mz * mz)
            if nm > 0.0 and nm == nm:
                mx, my, mz = mx / nm, my / nm, mz / nm
                hx = (1.0 - 2.0 * (y * y + z * z)) * mx + 2.0 * (x * y - w * z) * my + 2.0 * (x * z + w * y) * mz
                hy = 2.0 * (x * y + w * z) * mx + (1.0 - 2.0 * (x * x + z * z)) * my + 2.0 * (y * z - w * x) * mz
                hz = 2.0 * (x * z - w * y) * mx + 2.0 * (y * z + w * x) * my + (1.0 - 2.0 * (x * x + y * y)) * mz
                bx = math.sqrt(hx * hx + hy * hy) * flux
                bz = hz * flux
                g0 = bx * (1.0 - 2.0 * (y * y + z * z)) + bz * 2.0 * (x * z - w * y) - mx
                g1 = bx * 2.0 * (x * y - w * z) + bz * 2.0 * (w * x + y * z) - my
                g2 = bx * 2.0 * (x * z + w * y) + bz * (1.0 - 2.0 * (x * x + y * y)) - mz
                sw += -2.0 * bz * y * g0 + (-2.0 * bx * z + 2.0 * bz * x) * g1 + 2.0 * bx * y * g2
                sx += 2.0 * bz * z * g0 + (2.0 * bx * y + 2.0 * bz * w) * g1 + (2.0 * bx * z - 4.0 * bz * x) * g2
                sy += (-4.0 * bx * y - 2.0 * bz * w) * g0 + (2.0 * bx * x + 2.0 * bz * z) * g1 + (2.0 * bx * w - 4.0 * bz * y) * g2
                sz += (-4.0 * bx * z + 2.0 * bz * x) * g0 + (-2.0 * bx * w + 2.0 * bz * y) * g1 + 2.0 * bx * x * g2
                r2 += g0 * g0 + g1 * g1 + g2 * g2
            ns = math.sqrt(sw * sw + sx * sx + sy * sy + sz * sz)
            res = math.sqrt(r2)
            if ns > 0.0:
                sw, sx, sy, sz = sw / ns, sx / ns, sy / ns, sz / ns
                gain = p.beta_startup if startup else p.beta
                if not startup and p.zeta > 0.0:
                    bgx += p.zeta * (2.0 * (w * sx - x * sw - y * sz + z * sy)) * dta
                    bgy += p.zeta * (2.0 * (w * sy + x * sz - y * sw - z * sx)) * dta
                    bgz += p.zeta * (2.0 * (w * sz - x * sy + y * sx - z * sw)) * dta
            else:
                sw = sx = sy = sz = 0.0
    gx, gy, gz = gx - bgx, gy - bgy, gz - bgz
    hdt, gdt = 0.5 * dt, gain * dta
    nw = w + hdt * (-x * gx - y * gy - z * gz) - gdt * sw
    nx = x + hdt * (w * gx + y * gz - z * gy) - gdt * sx
    ny = y + hdt * (w * gy - x * gz + z * gx) - gdt * sy
    nz = z + hdt * (w * gz + x * gy - y * gx) - gdt * sz
    nq = math.sqrt(nw * nw + nx * nx + ny * ny + nz * nz)
    return nw / nq, nx / nq, ny / nq, nz / nq, bgx, bgy, bgz, res


def _madgwick_reference(gyr, acc, mag, q0, p, k, rate_hz):
    """One sensor, one step after the other: quaternions, bias and ‖f‖ per gyro sample."""
    dt = 1.0 / rate_hz
    n_startup = math.ceil(p.startup_s * rate_hz - 1e-9)
    st = (*q0, 0.0, 0.0, 0.0)
    q, b, r = np.empty((len(gyr), 4)), np.empty((len(gyr), 3)), np.empty(len(gyr))
    for i in range(len(gyr)):
        new_sample = i % k == 0 and i // k < len(acc)
        out = _madgwick_step(*st, *gyr[i], acc[i // k] if new_sample else None, mag[i // k] if new_sample else None,
                             i < n_startup, k * dt, dt, p)
        st = out[:7]
        q[i], b[i], r[i] = out[:4], out[4:7], out[7]
    return q, b, r


@pytest.mark.parametrize("params", [MadgwickParams(), MadgwickParams(beta=0.3, zeta=0.5, startup_s=0.4),
                                    MadgwickParams(beta=0.1, zeta=0.0, startup_s=0.0, xio_compat=True)],
                         ids=["paper", "bias", "xio"])
def test_madgwick_lanes_are_the_bits_of_the_scalar_step(params):
    """Seven sensors (two vectors of four lanes, one of them padded), with sensors without a
    magnetometer in both, gaps, a zero accelerometer sample and a run longer than a block: every
    lane the same bits as the scalar step run one sensor at a time."""
    rng = np.random.default_rng(8)
    s, n = 7, 2 * BLOCK * 3 + 7
    gyr = rng.normal(0, 0.5, (s, n, 3))
    acc = rng.normal(0, 0.3, (s, n // 2, 3)) + [0.0, 0.0, 9.81]
    mag = rng.normal(0, 2.0, (s, n // 2, 3)) + [20.0, 0.0, -40.0]
    mag[[1, 4, 5]] = np.nan  # sensors without a magnetometer
    acc[2, 50:60] = np.nan  # an accelerometer gap
    mag[3, 20:30] = np.nan  # a magnetometer gap
    acc[6, 33] = 0.0  # no direction
    q0 = rng.normal(size=(s, 4))
    batch = madgwick(gyr, acc, mag, rate_hz=200.0, acc_rate_hz=100.0, params=params, q0=q0)
    q0 = q0 / np.linalg.norm(q0, axis=-1, keepdims=True)  # as the filter normalises it
    for i in range(s):
        q, b, r = _madgwick_reference(gyr[i], acc[i], mag[i], q0[i], params, 2, 200.0)
        np.testing.assert_array_equal(batch.quat_wxyz[i], q)
        np.testing.assert_array_equal(batch.gyr_bias_rad_s[i], b)
        np.testing.assert_array_equal(batch.residual[i], r)
    assert np.isnan(batch.residual[2, 100:120:2]).all() and np.isnan(batch.residual[:, 1::2]).all()


@pytest.mark.parametrize("method", ["anatomical", "relative"])
def test_streamed_joint_angles_are_the_bits_of_filter_then_angles(method):
    """Joint angles straight from the filter, block by block, equal the filter's orientations
    decomposed afterwards — with a DoF whose sensors are absent (NaN), a pair asked only for its
    abduction, a rest rotation and a length that is not a whole number of blocks."""
    from handbench.filters._common import prepare_inputs
    from handbench.fused.madgwick_angles import madgwick_joint_angles
    from handbench.kinematics.joints import JointPairs

    rng = np.random.default_rng(3)
    sensors = ["H_IM", "I_PRX", "I_INT", "I_DST", "H_T", "T_MCP", "T_PRX"]
    s, n = len(sensors), 5 * BLOCK + 11
    gyr = rng.normal(0, 0.8, (s, n, 3))
    acc = rng.normal(0, 0.5, (s, (n + 1) // 2, 3)) + [0.0, 0.0, 9.81]
    mag = rng.normal(0, 2.0, (s, (n + 1) // 2, 3)) + [20.0, 0.0, -40.0]
    mag[[1, 2, 5, 6]] = np.nan
    p = prepare_inputs(gyr, acc, mag, rate_hz=200.0, acc_rate_hz=100.0, q0=quat_normalize(rng.normal(size=(s, 4))))
    rest = {"T_MCP": Rotation.from_rotvec([0.2, -0.4, 0.7]).as_quat(scalar_first=True)}
    names = ("I_MCP_flex", "I_MCP_abd", "I_PIP", "I_DIP", "T_CMC_abd", "T_MCP", "M_PIP")
    params = MadgwickParams(beta=0.2)
    q = madgwick(p, None, None, rate_hz=200.0, acc_rate_hz=100.0, params=params).quat_wxyz
    want = imu_joint_angles(q, sensors, names, method, rest)
    got = madgwick_joint_angles(p, params, JointPairs.of(sensors, names, rest, method=method))
    assert got.shape == (n, len(names))
    np.testing.assert_array_equal(got, want)
    assert np.isnan(got[:, names.index("M_PIP")]).all() and np.isfinite(np.delete(got, names.index("M_PIP"), axis=1)).all()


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


def test_repeatability_over_all_dofs_at_once_equals_each_dof_alone():
    rng = np.random.default_rng(4)
    v = rng.normal(size=(9, 12))
    v[rng.random(v.shape) < 0.2] = np.nan
    v[:, 3] = np.nan  # no phase with data
    v[1:, 5] = np.nan  # one phase only
    r, s, r_dof, s_dof = repeatability(v)
    for j in range(v.shape[1]):
        col = v[np.isfinite(v[:, j]), j]
        if col.size < 2:
            assert np.isnan(r_dof[j]) and np.isnan(s_dof[j])
        else:
            assert r_dof[j] == col.max() - col.min()
            assert s_dof[j] == pytest.approx(col.std(ddof=1), rel=1e-14)
    ok = np.isfinite(r_dof)
    assert ok.sum() == 10 and r == pytest.approx(r_dof[ok].mean(), rel=1e-15) and s == pytest.approx(s_dof[ok].mean(), rel=1e-15)
    with pytest.raises(ValueError, match="no DoF has two phases"):
        repeatability(np.array([[1.0, np.nan], [np.nan, 2.0]]))


def test_lerp_columns_equals_np_interp():
    from handbench.kinematics.resample import lerp_columns

    rng = np.random.default_rng(6)
    t = np.cumsum(rng.uniform(0.004, 0.006, 500))
    x = rng.normal(size=(3, 500))
    grid = np.linspace(t[0], t[-1], 77)
    lo = np.clip(np.searchsorted(t, grid, side="right") - 1, 0, t.size - 2)
    w = (grid - t[lo]) / (t[lo + 1] - t[lo])
    got = lerp_columns(x, lo, w, scale=2.0)
    for d in range(3):
        np.testing.assert_allclose(got[d], 2.0 * np.interp(grid, t, x[d]), rtol=0, atol=1e-14)
    with pytest.raises(ValueError, match="positions must lie"):
        lerp_columns(x, np.array([499]), np.array([0.5]))
