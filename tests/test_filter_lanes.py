"""GN+CF and the EKF on SIMD lanes give, lane by lane, the bits of a plain scalar step run one
sensor at a time (IEEE doubles in Python, no fused multiply-add), and their streamed joint angles
the bits of filter-then-decompose (as tests/test_fast_kernels.py does for Madgwick)."""

import math
from functools import reduce

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from handbench.filters import EKFParams, GNCFParams, ekf, gncf, madgwick
from handbench.filters._common import prepare_inputs
from handbench.filters._lanes import BLOCK, MAX_SENSORS
from handbench.kinematics import quat_normalize
from handbench.kinematics.joints import JointPairs, imu_joint_angles


def _sum(terms):
    """Left to right, from the first term (no 0.0 in front)."""
    return reduce(lambda a, b: a + b, terms)


def _unit(v):
    if v is None:
        return None
    n = math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
    return (v[0] / n, v[1] / n, v[2] / n) if n > 0.0 and n == n else None


def _rot(w, x, y, z, vx, vy, vz):
    return ((1.0 - 2.0 * (y * y + z * z)) * vx + 2.0 * (x * y - w * z) * vy + 2.0 * (x * z + w * y) * vz,
            2.0 * (x * y + w * z) * vx + (1.0 - 2.0 * (x * x + z * z)) * vy + 2.0 * (y * z - w * x) * vz,
            2.0 * (x * z - w * y) * vx + 2.0 * (y * z + w * x) * vy + (1.0 - 2.0 * (x * x + y * y)) * vz)


def _d_rot(w, x, y, z, vx, vy, vz):
    """∂(R(q) v)/∂q, 3 × 4."""
    return [[2.0 * (w * vx - z * vy + y * vz), 2.0 * (x * vx + y * vy + z * vz), 2.0 * (-y * vx + x * vy + w * vz),
             2.0 * (-z * vx - w * vy + x * vz)],
            [2.0 * (z * vx + w * vy - x * vz), 2.0 * (y * vx - x * vy - w * vz), 2.0 * (x * vx + y * vy + z * vz),
             2.0 * (w * vx - z * vy + y * vz)],
            [2.0 * (-y * vx + x * vy + w * vz), 2.0 * (z * vx + w * vy - x * vz), 2.0 * (-w * vx + z * vy - y * vz),
             2.0 * (x * vx + y * vy + z * vz)]]


def _normalise(q):
    n = math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    return [v / n for v in q]


def _integrate(q, g, hdt):
    w, x, y, z = q
    gx, gy, gz = g
    return _normalise([w + hdt * (-x * gx - y * gy - z * gz), x + hdt * (w * gx + y * gz - z * gy),
                       y + hdt * (w * gy - x * gz + z * gx), z + hdt * (w * gz + x * gy - y * gx)])


def _cholesky(a):
    """Lower factor of the SPD ``a``, or None."""
    n = len(a)
    l = [[0.0] * n for _ in range(n)]
    for j in range(n):
        d = a[j][j]
        for k in range(j):
            d -= l[j][k] * l[j][k]
        if not d > 0.0:
            return None
        l[j][j] = math.sqrt(d)
        for i in range(j + 1, n):
            s = a[i][j]
            for k in range(j):
                s -= l[i][k] * l[j][k]
            l[i][j] = s / l[j][j]
    return l


def _forward(l, b):
    y = []
    for i in range(len(b)):
        s = b[i]
        for k in range(i):
            s -= l[i][k] * y[k]
        y.append(s / l[i][i])
    return y


def _chol_solve(a, b):
    l = _cholesky(a)
    if l is None:
        return None
    y = _forward(l, b)
    n = len(b)
    x = [0.0] * n
    for i in range(n - 1, -1, -1):
        s = y[i]
        for k in range(i + 1, n):
            s -= l[k][i] * x[k]
        x[i] = s / l[i][i]
    return x


def _gncf_step(q, g, a, m, p, dt):
    """One GN+CF step of one sensor (gncf's module docstring, steps 1-3): ``(q̂, ‖ε‖)``."""
    pred = _integrate(q, g, 0.5 * dt)
    a, m = _unit(a), _unit(m)
    if a is None:
        return pred, math.nan
    o, res = list(q), math.nan
    for it in range(p.n_iter + 1):
        ex, ey, ez = _rot(*o, *a)
        e = [-ex, -ey, 1.0 - ez]
        r2 = _sum(v * v for v in e)
        if m is not None:
            hx, hy, hz = _rot(*o, *m)
            e_m = [math.sqrt(hx * hx + hy * hy) - hx, -hy]  # and b_z − h_z = 0
            r2 = r2 + _sum(v * v for v in e_m)
        if it == p.n_iter:
            res = math.sqrt(r2)
            break
        jac = _d_rot(*o, *a)
        if m is not None:  # (DᵀD) δ = Dᵀ ε
            d = jac + _d_rot(*o, *m)
            eps = e + e_m
            step = _chol_solve([[_sum(d[r][i] * d[r][j] for r in range(6)) for j in range(4)] for i in range(4)],
                               [_sum(d[r][i] * eps[r] for r in range(5)) for i in range(4)])
        else:  # δ = Dᵀ (D Dᵀ)⁻¹ ε
            u = _chol_solve([[_sum(jac[i][r] * jac[j][r] for r in range(4)) for j in range(3)] for i in range(3)], e)
            step = None if u is None else [_sum(jac[r][c] * u[r] for r in range(3)) for c in range(4)]
        if step is None:
            break
        o = _normalise([o[i] + step[i] for i in range(4)])
    if _sum(o[i] * pred[i] for i in range(4)) < 0.0:
        o = [-v for v in o]
    return _normalise([p.alpha * pred[i] + (1.0 - p.alpha) * o[i] for i in range(4)]), res


def _ekf_step(q, b, P, g, a, m, c):
    """One EKF step of one sensor (ekf's module docstring): prediction, then the update with a new
    acc/mag sample (gravity rows, flux rows where there is a magnetometer sample).  P is dense."""
    w, x, y, z = q
    h = 0.5 * c.dt
    ox, oy, oz = g[0] - b[0], g[1] - b[1], g[2] - b[2]
    xi = [[-x, -y, -z], [w, -z, y], [z, w, -x], [-y, x, w]]
    F = [[1.0, -h * ox, -h * oy, -h * oz], [h * ox, 1.0, h * oz, -h * oy], [h * oy, -h * oz, 1.0, h * ox],
         [h * oz, h * oy, -h * ox, 1.0]]
    F = [F[i] + [-h * xi[i][k] for k in range(3)] for i in range(4)]
    M = [[_sum(F[i][r] * P[r][j] for r in range(7)) for j in range(7)] for i in range(4)]  # F P, rows 0-3
    qg, vb = 0.25 * c.var_g * c.dt, c.var_b * c.dt
    Pn = [row[:] for row in P]
    for i in range(4):
        for j in range(i, 4):  # the upper triangle, mirrored (M Fᵀ is symmetric only up to rounding)
            Pn[i][j] = Pn[j][i] = _sum(M[i][r] * F[j][r] for r in range(7)) + qg * _sum(xi[i][k] * xi[j][k] for k in range(3))
        for j in range(4, 7):
            Pn[i][j] = Pn[j][i] = M[i][j]
    for i in range(4, 7):
        Pn[i][i] = P[i][i] + vb
    P = Pn
    w, x, y, z = _normalise([w + h * (-x * ox - y * oy - z * oz), x + h * (w * ox + y * oz - z * oy),
                             y + h * (w * oy - x * oz + z * ox), z + h * (w * oz + x * oy - y * ox)])
    a, m = _unit(a), _unit(m)
    if a is None:
        return [w, x, y, z], b, P, math.nan
    H = _d_rot(w, -x, -y, -z, 0.0, 0.0, 1.0)
    innov = [a[0] - 2.0 * (x * z - w * y), a[1] - 2.0 * (w * x + y * z), a[2] - (1.0 - 2.0 * (x * x + y * y))]
    var = [c.var_a] * 3
    if m is not None:
        hx, hy, hz = _rot(w, x, y, z, *m)
        bx, bz = math.sqrt(hx * hx + hy * hy), hz
        H = H + _d_rot(w, -x, -y, -z, bx, 0.0, bz)
        innov += [m[0] - (bx * (1.0 - 2.0 * (y * y + z * z)) + bz * 2.0 * (x * z - w * y)),
                  m[1] - (bx * 2.0 * (x * y - w * z) + bz * 2.0 * (w * x + y * z)),
                  m[2] - (bx * 2.0 * (x * z + w * y) + bz * (1.0 - 2.0 * (x * x + y * y)))]
        var += [c.var_m] * 3
    H = [[row[0], -row[1], -row[2], -row[3]] for row in H]  # d/dq of R(q*) v
    rows = len(H)
    T = [[_sum(P[i][k] * H[r][k] for k in range(4)) for r in range(rows)] for i in range(7)]  # P Hᵀ
    S = [[0.0] * rows for _ in range(rows)]
    for r in range(rows):
        for k in range(r, rows):  # the upper triangle, mirrored
            S[r][k] = S[k][r] = _sum(H[r][e] * T[e][k] for e in range(4))
        S[r][r] += var[r]
    L = _cholesky(S)
    if L is None:
        return [w, x, y, z], b, P, math.nan
    U = [_forward(L, [T[i][r] for r in range(rows)]) for i in range(7)]  # columns of L⁻¹ Tᵀ
    v = _forward(L, innov)
    dx = [_sum(U[i][r] * v[r] for r in range(rows)) for i in range(7)]
    P = [[P[i][j] - _sum(U[i][r] * U[j][r] for r in range(rows)) for j in range(7)] for i in range(7)]
    q = _normalise([w + dx[0], x + dx[1], y + dx[2], z + dx[3]])
    return q, [b[0] + dx[4], b[1] + dx[5], b[2] + dx[6]], P, math.sqrt(_sum(e * e for e in innov))


def _inputs(seed, s=7, n=2 * BLOCK * 3 + 7):
    """Seven sensors (a vector and a half of each group), sensors without a magnetometer, an
    accelerometer gap, a magnetometer gap, a zero accelerometer sample, a run longer than a block."""
    rng = np.random.default_rng(seed)
    gyr = rng.normal(0, 0.5, (s, n, 3))
    acc = rng.normal(0, 0.3, (s, (n + 1) // 2, 3)) + [0.0, 0.0, 9.81]
    mag = rng.normal(0, 2.0, (s, (n + 1) // 2, 3)) + [20.0, 0.0, -40.0]
    mag[[1, 4, 5]] = np.nan
    acc[2, 50:60] = np.nan
    mag[3, 20:30] = np.nan
    acc[6, 33] = 0.0
    return gyr, acc, mag, quat_normalize(rng.normal(size=(s, 4)))


def _sample(arr, i, k):
    return tuple(arr[i // k]) if i % k == 0 and i // k < len(arr) else None


@pytest.mark.parametrize("params", [GNCFParams(), GNCFParams(alpha=0.3, n_iter=1), GNCFParams(alpha=0.97, n_iter=5)],
                         ids=["paper", "one-iteration", "five-iterations"])
def test_gncf_lanes_solve_the_systems_of_the_scalar_step(params):
    """The lanes solve the Gauss–Newton systems in closed form (gncf's module docstring); the
    scalar step here factorises them (Cholesky), as Comotti's code does: the same solutions, to
    rounding — each step's quaternion within 2e-15 of the scalar one fed the same state (≈ 9 ulp
    of 1: two ways of evaluating one 4 × 4 solve; measured ≤ 7.8e-16), and whole runs, which
    contract what one step adds, within 2e-14 (measured ≤ 4.9e-15)."""
    gyr, acc, mag, q0 = _inputs(8)
    batch = gncf(gyr, acc, mag, rate_hz=200.0, acc_rate_hz=100.0, params=params, q0=q0)
    q0 = q0 / np.linalg.norm(q0, axis=-1, keepdims=True)  # as the filter normalises it
    worst_step = worst_run = 0.0
    for s in range(gyr.shape[0]):
        q = list(q0[s])
        for i in range(gyr.shape[1]):
            prev = list(batch.quat_wxyz[s, i - 1]) if i else list(q0[s])
            one, _ = _gncf_step(prev, gyr[s, i], _sample(acc[s], i, 2), _sample(mag[s], i, 2), params, 1.0 / 200.0)
            worst_step = max(worst_step, float(np.abs(batch.quat_wxyz[s, i] - one).max()))
            q, r = _gncf_step(q, gyr[s, i], _sample(acc[s], i, 2), _sample(mag[s], i, 2), params, 1.0 / 200.0)
            worst_run = max(worst_run, float(np.abs(batch.quat_wxyz[s, i] - q).max()))
            assert math.isnan(r) == math.isnan(batch.residual[s, i]), (s, i)
            # ‖ε‖ moves at most ‖D‖ ≤ 4 (two unit vectors, rows of norm 2) times the iterate: ≤ 1e-13
            assert math.isnan(r) or abs(batch.residual[s, i] - r) <= 1e-13, (s, i)
    assert worst_step <= 2e-15 and worst_run <= 2e-14, (worst_step, worst_run)
    assert np.isnan(batch.residual[2, 100:120:2]).all() and np.isnan(batch.residual[:, 1::2]).all()
    assert np.isfinite(batch.residual[3, 40:60:2]).all()  # the magnetometer gap: gravity only


@pytest.mark.parametrize("params", [EKFParams(), EKFParams(gyr_noise=3e-3, acc_noise=0.05, mag_noise=0.02, bias_rw=1e-3)],
                         ids=["paper", "noisy"])
def test_ekf_lanes_are_the_bits_of_the_scalar_step(params):
    from handbench.filters.ekf import gains

    gyr, acc, mag, q0 = _inputs(9)
    batch = ekf(gyr, acc, mag, rate_hz=200.0, acc_rate_hz=100.0, params=params, q0=q0)
    c = gains(params, prepare_inputs(gyr, acc, mag, rate_hz=200.0, acc_rate_hz=100.0, q0=q0))
    q0 = q0 / np.linalg.norm(q0, axis=-1, keepdims=True)  # as the filter normalises it
    for s in range(gyr.shape[0]):
        q, b = list(q0[s]), [0.0, 0.0, 0.0]
        P = [[(c.p0q if i < 4 else c.p0b) if i == j else 0.0 for j in range(7)] for i in range(7)]
        for i in range(gyr.shape[1]):
            q, b, P, r = _ekf_step(q, b, P, gyr[s, i], _sample(acc[s], i, 2), _sample(mag[s], i, 2), c)
            assert list(batch.quat_wxyz[s, i]) == q, (s, i)
            assert list(batch.gyr_bias_rad_s[s, i]) == b, (s, i)
            assert batch.residual[s, i] == r or (math.isnan(r) and math.isnan(batch.residual[s, i])), (s, i)
    assert np.isnan(batch.residual[2, 100:120:2]).all() and np.isnan(batch.residual[:, 1::2]).all()


@pytest.mark.parametrize("run", [madgwick, gncf, ekf], ids=["madgwick", "gncf", "ekf"])
def test_more_sensors_than_a_kernel_run_are_run_in_turns(run):
    """A recording with more sensors than one run's lanes take gives each sensor's own result."""
    s = MAX_SENSORS + 5
    gyr, acc, mag, q0 = _inputs(10, s=s, n=2 * BLOCK + 7)
    mag[::3] = np.nan
    whole = run(gyr, acc, mag, rate_hz=200.0, acc_rate_hz=100.0, q0=q0)
    for i in (0, 1, MAX_SENSORS - 1, MAX_SENSORS, s - 1):
        alone = run(gyr[i], acc[i], mag[i], rate_hz=200.0, acc_rate_hz=100.0, q0=q0[i])
        np.testing.assert_array_equal(whole.quat_wxyz[i], alone.quat_wxyz)
        np.testing.assert_array_equal(whole.residual[i], alone.residual)


@pytest.mark.parametrize("name", ["madgwick", "gncf", "ekf"])
@pytest.mark.parametrize("method", ["anatomical", "relative"])
@pytest.mark.parametrize("n_sensors", [7, MAX_SENSORS + 2], ids=["one-run", "in-turns"])
def test_streamed_joint_angles_are_the_bits_of_filter_then_angles(name, method, n_sensors):
    """Joint angles straight from the filter, block by block, equal its orientations decomposed
    afterwards — with a DoF whose sensors are absent (NaN), a pair asked only for its abduction,
    a rest rotation, a magnetometer gap and a length that is not a whole number of blocks."""
    from handbench.filters import make_params, spec

    rng = np.random.default_rng(3)
    sensors = ["H_IM", "I_PRX", "I_INT", "I_DST", "H_T", "T_MCP", "T_PRX"]
    sensors += [f"X{i}" for i in range(n_sensors - len(sensors))]  # sensors no joint uses
    s, n = len(sensors), 5 * BLOCK + 11
    gyr = rng.normal(0, 0.8, (s, n, 3))
    acc = rng.normal(0, 0.5, (s, (n + 1) // 2, 3)) + [0.0, 0.0, 9.81]
    mag = rng.normal(0, 2.0, (s, (n + 1) // 2, 3)) + [20.0, 0.0, -40.0]
    mag[[1, 2, 5, 6]] = np.nan
    mag[0, 30:40] = np.nan
    p = prepare_inputs(gyr, acc, mag, rate_hz=200.0, acc_rate_hz=100.0, q0=quat_normalize(rng.normal(size=(s, 4))))
    rest = {"T_MCP": Rotation.from_rotvec([0.2, -0.4, 0.7]).as_quat(scalar_first=True)}
    names = ("I_MCP_flex", "I_MCP_abd", "I_PIP", "I_DIP", "T_CMC_abd", "T_MCP", "M_PIP")
    params = make_params(name, {"madgwick": {"beta": 0.2}, "gncf": {"alpha": 0.6}, "ekf": {"acc_noise": 0.02}}[name])
    q = spec(name).run(p, None, None, rate_hz=200.0, acc_rate_hz=100.0, params=params).quat_wxyz
    want = imu_joint_angles(q, sensors, names, method, rest)
    got = spec(name).streamed_kernel()(p, params, JointPairs.of(sensors, names, rest, method=method))
    assert got.shape == (n, len(names))
    np.testing.assert_array_equal(got, want)
    # only at some samples (a tune call's): the same bits there; blocks with none, one, several
    at = np.array([0, 5, 6, 31, 32, 3 * BLOCK + 1, n - 1])
    np.testing.assert_array_equal(spec(name).streamed_kernel()(p, params, JointPairs.of(sensors, names, rest,
                                                                                         method=method), at), want[at])
    for bad in (np.array([3, 3]), np.array([5, 2]), np.array([n]), np.array([-1, 4])):
        with pytest.raises(ValueError, match="increasing indices"):
            spec(name).streamed_kernel()(p, params, JointPairs.of(sensors, names, rest, method=method), bad)
    assert np.isnan(got[:, names.index("M_PIP")]).all() and np.isfinite(np.delete(got, names.index("M_PIP"), axis=1)).all()
    with pytest.raises(ValueError, match="params must be"):
        spec(name).streamed_kernel()(p, make_params("gncf" if name == "madgwick" else "madgwick"),
                                     JointPairs.of(sensors, names, rest, method=method))


@pytest.mark.parametrize("name", ["madgwick", "gncf", "ekf"])
@pytest.mark.parametrize("mags", ["some", "all", "none"])
def test_two_thread_joint_angles_are_the_bits_of_the_fused_kernel(name, mags):
    """The live path's two-thread form (half the lanes each, then half the joint pairs each) gives
    the fused kernel's bits: the glove's mix of sensors with and without a magnetometer (cut
    between the two groups), all with one and none (cut between whole vectors) — run on the
    shared pool as a tune call that finds it idle runs it, and half after half in one thread."""
    from handbench.filters import make_params, spec
    from handbench.filters._lanes import W, lane_parts, lane_sources
    from handbench.fused import two_threads
    from handbench.runner import run_job

    rng = np.random.default_rng(11)
    sensors = ["H_IM", "I_PRX", "I_INT", "I_DST", "H_T", "T_MCP", "T_PRX", "T_DST", "M_PRX", "M_INT", "H_LR"]
    s, n = len(sensors), 4 * BLOCK + 7
    gyr = rng.normal(0, 0.8, (s, n, 3))
    acc = rng.normal(0, 0.5, (s, (n + 1) // 2, 3)) + [0.0, 0.0, 9.81]
    mag = rng.normal(0, 2.0, (s, (n + 1) // 2, 3)) + [20.0, 0.0, -40.0]
    if mags == "some":
        mag[[1, 2, 5, 6, 8, 9]] = np.nan
        mag[0, 20:30] = np.nan  # a gap on a sensor that has one
    elif mags == "none":
        mag[:] = np.nan
    p = prepare_inputs(gyr, acc, mag, rate_hz=200.0, acc_rate_hz=100.0, q0=quat_normalize(rng.normal(size=(s, 4))))
    rest = {"T_MCP": Rotation.from_rotvec([0.2, -0.4, 0.7]).as_quat(scalar_first=True)}
    names = ("I_MCP_flex", "I_MCP_abd", "I_PIP", "I_DIP", "T_CMC_abd", "T_MCP", "T_IP", "M_MCP_flex", "M_PIP", "R_PIP")
    params = make_params(name, {"madgwick": {"beta": 0.2}, "gncf": {"alpha": 0.6}, "ekf": {"acc_noise": 0.02}}[name])
    pairs = JointPairs.of(sensors, names, rest, method="anatomical")
    want = spec(name).streamed_kernel()(p, params, pairs)
    _, _, n_mag = lane_sources(p)
    # 5 sensors with a magnetometer and 6 without: 8 + 8 lanes, cut between; 11 of a kind: 12 lanes, 8 + 4
    assert (n_mag, lane_parts(p)[0].lanes.gyr.shape[2]) == {"some": (8, 8), "all": (12, 2 * W), "none": (0, 2 * W)}[mags]
    part = spec(name).streamed_part_kernel()
    pooled = run_job(lambda: pytest.fail("the pool is idle: the call splits"), pooled=True, cancelled=None,
                     what="test", split=two_threads(part, p, params, pairs))
    np.testing.assert_array_equal(pooled, want)
    steps, join = two_threads(part, p, params, pairs)
    for step in steps:
        step(1)  # the other order
        step(0)
    np.testing.assert_array_equal(join([]), want)
    at = np.array([1, 2, 40, 41, 99, n - 1])  # at some samples only
    np.testing.assert_array_equal(run_job(lambda: None, pooled=True, cancelled=None, what="test",
                                          split=two_threads(part, p, params, pairs, at)), want[at])
    assert np.isnan(want[:, names.index("R_PIP")]).all()
    one = prepare_inputs(gyr[:1], acc[:1], mag[:1], rate_hz=200.0, acc_rate_hz=100.0, q0=p.q0[:1])
    assert two_threads(part, one, params, JointPairs.of(sensors[:1], names, rest)) is None  # nothing to cut


@pytest.mark.parametrize("run", [madgwick, gncf, ekf], ids=["madgwick", "gncf", "ekf"])
def test_one_sensor_runs_on_one_lane_with_the_bits_of_the_padded_lanes(run):
    """A recording of one sensor (BROAD) runs on one lane instead of four: each sensor of
    :func:`_inputs` alone — with a magnetometer, without, an accelerometer gap, a magnetometer gap,
    a zero accelerometer sample — gives the bits it gives among the others, padded to vectors;
    the scalar steps above check the padded lanes."""
    from handbench.filters._lanes import lane_sources

    gyr, acc, mag, q0 = _inputs(11)
    whole = run(gyr, acc, mag, rate_hz=200.0, acc_rate_hz=100.0, q0=q0)
    for i in range(gyr.shape[0]):
        alone_inputs = prepare_inputs(gyr[i], acc[i], mag[i], rate_hz=200.0, acc_rate_hz=100.0, q0=q0[i])
        src, pos, n_mag = lane_sources(alone_inputs)
        assert (src.tolist(), pos.tolist(), n_mag) == ([0], [0], int(i not in (1, 4, 5)))
        alone = run(gyr[i], acc[i], mag[i], rate_hz=200.0, acc_rate_hz=100.0, q0=q0[i])
        assert alone.quat_wxyz.shape == (gyr.shape[1], 4)
        np.testing.assert_array_equal(alone.quat_wxyz, whole.quat_wxyz[i])
        np.testing.assert_array_equal(alone.gyr_bias_rad_s, whole.gyr_bias_rad_s[i])
        np.testing.assert_array_equal(alone.residual, whole.residual[i])


def test_a_split_call_returns_only_when_both_halves_are_done():
    """A half that fails (a client gone, an error) does not leave the other half running past the
    call: the next split call reuses its buffers (handbench.fused.two_threads).  And the steps
    run in order, each on both halves, the join given the last step's results."""
    import threading
    import time

    from handbench.runner import run_job

    done, order = threading.Event(), []

    def slow_or_failing(i):
        if i == 0:
            raise RuntimeError("half 0 failed")
        time.sleep(0.2)
        done.set()

    with pytest.raises(RuntimeError, match="half 0 failed"):
        run_job(lambda: None, pooled=True, cancelled=None, what="test", split=(slow_or_failing, lambda r: r))
    assert done.is_set()

    def step(name):
        def run(i):
            order.append((name, i))
            return f"{name}{i}"
        return run

    out = run_job(lambda: None, pooled=True, cancelled=None, what="test",
                  split=((step("a"), step("b")), lambda results: results))
    assert out == ["b0", "b1"] and sorted(order[:2]) == [("a", 0), ("a", 1)] and sorted(order[2:]) == [("b", 0), ("b", 1)]


def test_a_split_call_keeps_both_threads_through_its_steps():
    """The steps of a split call run on the two pool threads back to back: a job queued while
    its first step runs starts only when a half has done its last step (the second steps used to
    wait in the queue behind such jobs); and a half failing in a later step raises its own error,
    not the other's broken wait."""
    import threading

    from handbench import runner
    from handbench.runner import run_job

    order, lock = [], threading.Lock()
    others = []

    def note(what):
        with lock:
            order.append(what)

    def first(i):
        if i == 0:  # another call's job arrives while the split runs
            others.append(runner._pool().submit(note, "other"))
        note(f"first {i}")

    def second(i):
        note(f"second {i}")

    run_job(lambda: None, pooled=True, cancelled=None, what="test", split=((first, second), lambda r: r))
    others[0].result(timeout=10)
    # the job starts on the first thread a half hands back: after that half's last step (queued
    # again per step, the second steps waited behind it)
    assert order.index("other") > min(order.index("second 0"), order.index("second 1")), order

    def failing(i):
        if i == 1:
            raise KeyError("half 1, second step")

    with pytest.raises(KeyError, match="half 1, second step"):
        run_job(lambda: None, pooled=True, cancelled=None, what="test", split=((lambda i: None, failing), lambda r: r))
