"""The hand-chain fusion (``chain``, issue #30) against known answers and an independent
implementation: qmt's ``headingCorrection`` (Laidig, Seel et al.'s toolbox, PyPI ``qmt`` 0.2.4, MIT;
a test oracle only), the windowed 1-DoF heading estimate that ``chain``'s hinge update is the
recursive form of.

Synthetic, exact IMU data (gyro = the body rate between samples, accelerometer = gravity in the
body frame): a hinge about the segments' common z with smooth random motion of the proximal
segment (tilts of tens of degrees) and of the flexion; the distal (or every phalanx) starts with a
40° heading error.  After 20 s both estimates hold the relative orientation to the truth within a
degree on average; the tolerances below are what was measured (chain 0.56° mean, 1.98° max on the
single hinge; qmt 0.61° / 2.12°) with a margin of ≈ ×1.5, and the two agree within the same.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation as R

from handbench.filters import make_params, registry, spec
from handbench.filters.chain import chain

RATE = 100.0


def _smooth(rng, k, n, scale, f_max=0.5):
    f = np.fft.rfftfreq(n, 1 / RATE)
    out = np.zeros((k, n))
    for i in range(k):
        sp = rng.normal(size=f.size) + 1j * rng.normal(size=f.size)
        sp[f > f_max] = 0
        out[i] = np.fft.irfft(sp, n)
        out[i] *= scale / out[i].std()
    return out


def _imu(r: R):
    w = (r[:-1].inv() * r[1:]).as_rotvec() * RATE  # exact: the constant body rate between samples
    return np.vstack([w, w[-1:]]), r.inv().apply([0.0, 0.0, 9.81])


def _finger(seed: int, n_segments: int, seconds: float = 120.0):
    """``n_segments`` segments joined by hinges about z; the first moves freely."""
    rng = np.random.default_rng(seed)
    n = int(seconds * RATE)
    a = _smooth(rng, 3, n, 1.0)
    rs = [R.from_rotvec(np.stack([0.5 * a[0], 0.5 * a[1], 1.5 * a[2]], axis=1))]
    for _ in range(n_segments - 1):
        theta = 0.6 + 0.6 * _smooth(rng, 1, n, 1.0)[0]
        rs.append(rs[-1] * R.from_rotvec(np.c_[np.zeros(n), np.zeros(n), theta]))
    gyr, acc = zip(*(_imu(r) for r in rs))
    return rs, np.stack(gyr), np.stack(acc)


def _rel(qa, qb) -> R:
    return R.from_quat(qa, scalar_first=True).inv() * R.from_quat(qb, scalar_first=True)


def _err_deg(est: R, true: R) -> np.ndarray:
    return np.degrees((est.inv() * true).magnitude())


def test_single_hinge_heading_against_truth_and_qmt():
    import qmt

    rs, gyr, acc = _finger(3, 2)
    n = gyr.shape[1]
    turned = R.from_euler("z", 40, degrees=True) * rs[1][0]  # the distal starts 40° off in heading
    q0 = np.stack([rs[0][0].as_quat(scalar_first=True), turned.as_quat(scalar_first=True)])
    q = chain(gyr, acc, None, rate_hz=RATE, acc_rate_hz=RATE, q0=q0, sensors=("I_PRX", "I_INT")).quat_wxyz
    true = rs[0].inv() * rs[1]
    late = slice(int(20 * RATE), n)
    err = _err_deg(_rel(q[0], q[1]), true)
    assert err[0] == pytest.approx(40.0, abs=0.5)  # it starts where q0 says
    assert err[late].mean() < 0.85 and err[late].max() < 3.0
    # qmt on the same tilt cores (chain without sensor names: no constraint, each sensor its VQF 6D)
    q6 = chain(gyr, acc, None, rate_hz=RATE, acc_rate_hz=RATE, q0=q0).quat_wxyz
    t = np.arange(n) / RATE
    q2c = qmt.headingCorrection(gyr[0], gyr[1], q6[0], q6[1], t, np.array([0.0, 0.0, 1.0]), None)[0]
    ref = _rel(q6[0], q2c)
    assert _err_deg(ref, true)[late].mean() < 0.95
    between = _err_deg(_rel(q[0], q[1]), ref)
    assert between[late].mean() < 0.9, between[late].mean()


def test_finger_pip_and_dip_take_the_fingertips_magnetic_heading():
    """A finger of three phalanges, a magnetometer on the distal one only (as on the glove): the
    proximal and intermediate phalanges start 40° and −30° off; through the DIP and PIP hinges they
    converge on the fingertip's heading, and so on its earth-frame accuracy — not only relative to
    each other.  qmt's pairwise estimate gives the same relative orientations (measured: PIP 0.76°,
    DIP 0.91° mean error for chain)."""
    import qmt

    rs, gyr, acc = _finger(7, 3)
    n = gyr.shape[1]
    field = np.array([20.0, 0.0, -40.0])  # NWU: x north, dipping down
    mag = np.full((3, n, 3), np.nan)
    mag[2] = rs[2].inv().apply(field)
    q0 = np.stack([(R.from_euler("z", off, degrees=True) * r[0]).as_quat(scalar_first=True)
                   for off, r in zip((40.0, -30.0, 0.0), rs)])
    q = chain(gyr, acc, mag, rate_hz=RATE, acc_rate_hz=RATE, q0=q0, sensors=("I_PRX", "I_INT", "I_DST")).quat_wxyz
    late = slice(int(20 * RATE), n)
    q6 = chain(gyr, acc, mag, rate_hz=RATE, acc_rate_hz=RATE, q0=q0).quat_wxyz
    own = [_err_deg(R.from_quat(q6[i], scalar_first=True), rs[i])[late].mean() for i in range(3)]
    fused = [_err_deg(R.from_quat(q[i], scalar_first=True), rs[i])[late].mean() for i in range(3)]
    # each phalanx's earth-frame orientation: alone, the two without a magnetometer keep their start's
    # error (measured 32° and 34°); fused, they come within a degree of the fingertip's own (2.2°;
    # measured 2.9° and 2.7°), whose error is its tilt core's and magnetometer's (1.9° without the chain)
    assert own[0] > 25 and own[1] > 25 and own[2] < 3.0, own
    assert fused[2] < 3.0 and fused[0] < fused[2] + 1.0 and fused[1] < fused[2] + 1.0, fused
    t = np.arange(n) / RATE
    for a, b in ((0, 1), (1, 2)):  # PIP, DIP
        true = rs[a].inv() * rs[b]
        q2c = qmt.headingCorrection(gyr[a], gyr[b], q6[a], q6[b], t, np.array([0.0, 0.0, 1.0]), None)[0]
        ours, theirs = _err_deg(_rel(q[a], q[b]), true), _err_deg(_rel(q6[a], q2c), true)
        assert ours[late].mean() < 1.5 and theirs[late].mean() < 1.5, (a, b, ours[late].mean(), theirs[late].mean())
        assert abs(ours[late].mean() - theirs[late].mean()) < 1.0


def test_registered_with_gains_and_refused_on_single_sensors(tmp_path):
    s = spec("chain")
    assert "chain" in registry() and s.beyond_paper and s.whole_hand
    assert [n for n, _, _ in s.gains()] == ["tau_acc", "tau_mag", "tau_joint", "mag_norm_tol", "mag_dip_tol_deg"]
    assert make_params("chain", {"tau_joint": 2.0}).tau_joint == 2.0
    with pytest.raises(ValueError, match="tau_joint"):
        make_params("chain", {"tau_joint": -1.0})
    from handbench.benchmarks.broad import run_broad

    with pytest.raises(ValueError, match="a BROAD trial is one sensor"):
        run_broad([tmp_path / "x.hdf5"], "chain")


def test_a_tune_of_the_heading_gains_reuses_the_tilt_cores_with_the_same_bits():
    """The tilt cores depend on τ_acc alone: kept with the inputs (one entry), a run at new heading
    gains reuses them — and gives exactly the bits a run from fresh inputs gives."""
    from handbench.filters._common import prepare_inputs
    from handbench.filters.chain import ChainParams

    rs, gyr, acc = _finger(11, 3, seconds=20.0)
    names = ("I_PRX", "I_INT", "I_DST")
    kept = prepare_inputs(gyr, acc, None, rate_hz=RATE, acc_rate_hz=RATE, q0=None)
    for params in (ChainParams(), ChainParams(tau_joint=0.3), ChainParams(tau_acc=1.0, tau_joint=0.3)):
        reused = chain(kept, None, None, rate_hz=RATE, acc_rate_hz=RATE, params=params, sensors=names).quat_wxyz
        fresh = chain(gyr, acc, None, rate_hz=RATE, acc_rate_hz=RATE, params=params, sensors=names).quat_wxyz
        assert np.array_equal(reused, fresh)
        assert kept._derived["chain_core"][0] == (params.tau_acc, names)
