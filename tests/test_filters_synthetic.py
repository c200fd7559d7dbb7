"""Synthetic glove motion with known truth: 18 sensors (8 with magnetometers), MPU-9150 noise,
turn-on bias and bias random walk, linear accelerations, gyro 200 Hz and acc/mag 100 Hz.

Bounds, and why:

* **max tilt error ≤ atan(max‖a_lin‖ / g) + 0.3°** for every filter and sensor: the gravity
  direction a filter can see is disturbed by at most that angle; the 0.3° is for sensor noise and
  bias (0.5 °/s over the filters' few-second memory).  A filter that lets the magnetometer or a
  wrong frame leak into tilt exceeds it.
* **mean tilt error < mean disturbance angle** ``atan(‖a_lin‖/g)``: fusing the gyroscope must beat
  trusting the accelerometer alone.
* **mean total error of the MARG sensors < the acc/mag-only solution's** (per-sample
  ``quat_from_acc_mag``): the same argument with heading.
* The x-io half-field bug and the missing bias term cost accuracy: correct Madgwick must beat
  ``xio_compat`` and ζ = 0 on the MARG sensors (REFERENCES: 0.35° vs 2.9° measured with
  0.5 °/s bias; here 0.98° against 2.14° and 1.64°).  The bug's mechanism itself has a closed
  form, tested in ``test_filters_closed_form``.
"""

import numpy as np
import pytest

from handbench.filters import MadgwickParams, run_filter
from handbench.kinematics import quat_angle_between, quat_conj, quat_from_acc_mag, quat_rotate
from handbench.simulate import MPU9150, simulate_imu, smooth_orientations

RATE, T, S = 200.0, 60.0, 18
MARG = np.zeros(S, bool)
MARG[[0, 1, 2, 5, 8, 11, 14, 17]] = True  # 3 hand units + 5 distal phalanges
SETTLED = slice(int(10 * RATE), None)  # after 10 s


def tilt_deg(q_est, q_true):
    u1 = quat_rotate(quat_conj(q_est), [0, 0, 1])
    u2 = quat_rotate(quat_conj(q_true), [0, 0, 1])
    return np.degrees(np.arccos(np.clip(np.sum(u1 * u2, axis=-1), -1, 1)))


@pytest.fixture(scope="module")
def glove():
    rng = np.random.default_rng(7)
    n = int(RATE * T)
    q = np.stack([smooth_orientations(n, RATE, rng=rng, amplitude_rad=0.8, max_freq_hz=0.5)
                  for _ in range(S)])
    t = np.arange(n) / RATE
    lin = np.stack([0.3 * np.sin(2 * np.pi * rng.uniform(0.2, 1.0, 3) * t[:, None] + rng.uniform(0, 6, 3))
                    for _ in range(S)])
    d = simulate_imu(q, RATE, acc_decimation=2, noise=MPU9150, rng=rng, lin_acc_m_s2=lin)
    d["mag"][~MARG] = np.nan
    d["disturbance_deg"] = np.degrees(np.arctan(np.linalg.norm(lin, axis=-1) / 9.80665))
    return d


def run(glove, name, params=None):
    return run_filter(name, glove["gyr"], glove["acc"], glove["mag"], rate_hz=RATE,
                      acc_rate_hz=RATE / 2, params=params)


@pytest.mark.parametrize("name", ["madgwick", "gncf", "ekf"])
def test_errors_after_convergence(glove, name):
    out = run(glove, name)
    q_true = glove["q_true"]
    tilt = tilt_deg(out.quat_wxyz[:, SETTLED], q_true[:, SETTLED])
    dist = glove["disturbance_deg"][:, SETTLED]
    assert tilt.max() <= dist.max() + 0.3
    assert tilt.mean() < dist.mean()
    total = np.degrees(quat_angle_between(out.quat_wxyz[MARG][:, SETTLED], q_true[MARG][:, SETTLED]))
    q_am = quat_from_acc_mag(glove["acc"][MARG], glove["mag"][MARG])  # at 100 Hz
    am = np.degrees(quat_angle_between(q_am, q_true[MARG][:, ::2]))[:, SETTLED.start // 2:]
    assert total.mean() < am.mean()


def test_correct_madgwick_beats_xio_reference_and_no_bias_term(glove):
    q_true = glove["q_true"][MARG][:, SETTLED]

    def marg_mean(params):
        q = run(glove, "madgwick", params).quat_wxyz[MARG][:, SETTLED]
        return np.degrees(quat_angle_between(q, q_true)).mean()

    correct = marg_mean(MadgwickParams())
    assert correct < marg_mean(MadgwickParams(xio_compat=True))  # measured: 0.98° against 2.14°
    assert correct < marg_mean(MadgwickParams(zeta=0.0))


def test_bias_estimates_follow_the_truth(glove):
    # EKF: all three bias components of the MARG sensors; Madgwick: a real estimate, not noise
    for name in ("ekf", "madgwick"):
        out = run(glove, name)
        est = out.gyr_bias_rad_s[MARG][:, -int(10 * RATE):].mean(axis=1)
        truth = glove["bias"][MARG][:, -int(10 * RATE):].mean(axis=1)
        err = np.degrees(np.abs(est - truth))
        assert np.median(err) < 0.5 * np.degrees(np.abs(truth)).mean()
