"""Real data: the BROAD benchmark (Laidig et al. 2021, doi:10.3390/data6070072, CC BY 4.0).

The six trials in ``sample_data/broad`` and the reference figures of ``tests/reference/README.md``
(where they come from; copied below): total RMSE in degrees, Madgwick MARG at β = 0.12, initial state from ``acc[0]``,
``mag[0]``, output turned from NWU into ENU.  "published" was made with x-io's C code (half-size
earth field); "independent" is the algorithm as Madgwick's paper states it.
"""

import json
import subprocess
import sys

import numpy as np
import pytest
import scipy.io
from conftest import BROAD_FILES

from handbench.benchmarks.broad import broad_errors, broad_initial_state
from handbench.cli import main
from handbench.filters import MadgwickParams, madgwick
from handbench.io.broad import read_broad
from handbench.kinematics import EarthFrame, convert_earth_frame, quat_angle_between, quat_from_axis_angle, quat_mul

PUBLISHED = {"02": 1.497, "07": 4.996, "14": 3.095, "25": 3.916, "31": 3.489, "35": 3.267}
INDEPENDENT = {"02": 1.670, "07": 4.507, "14": 3.001, "25": 3.330, "31": 4.496, "35": 3.623}
BROAD_MADGWICK = dict(beta=0.12, zeta=0.0, startup_s=0.0)


def run_like_benchmark(trial, **params):
    q0 = broad_initial_state(trial.acc_m_s2[0], trial.mag_uT[0])
    out = madgwick(trial.gyr_rad_s, trial.acc_m_s2, trial.mag_uT, rate_hz=trial.rate_hz,
                   params=MadgwickParams(**params), q0=q0)
    return out, broad_errors(out.quat_wxyz, trial.opt_quat_enu, trial.movement)


@pytest.mark.parametrize("key", sorted(PUBLISHED))
def test_xio_compat_reproduces_published_figures(broad_trials, key):
    _, err = run_like_benchmark(broad_trials[key], xio_compat=True, **BROAD_MADGWICK)
    assert err.total_rmse_deg == pytest.approx(PUBLISHED[key], abs=0.01)


@pytest.mark.parametrize("key", sorted(INDEPENDENT))
def test_correct_reference_matches_independent_reimplementation(broad_trials, key):
    _, err = run_like_benchmark(broad_trials[key], **BROAD_MADGWICK)
    assert err.total_rmse_deg == pytest.approx(INDEPENDENT[key], abs=0.05)


def test_madgwick_agrees_with_ahrs_on_a_real_trial(broad_trials):
    from ahrs.filters import Madgwick as AhrsMadgwick  # test oracle (MIT)

    t = broad_trials["02"]
    n = 6000  # 21 s of slow rotation
    q0 = broad_initial_state(t.acc_m_s2[0], t.mag_uT[0])
    ours = madgwick(t.gyr_rad_s[:n], t.acc_m_s2[:n], t.mag_uT[:n], rate_hz=t.rate_hz, q0=q0,
                    params=MadgwickParams(**BROAD_MADGWICK)).quat_wxyz
    # ahrs ignores q0 for MARG in batch mode (REFERENCES), so step it sample by sample
    f = AhrsMadgwick(frequency=t.rate_hz, gain=0.12)
    q = q0.copy()
    theirs = np.empty((n, 4))
    for i in range(n):
        q = f.updateMARG(q, t.gyr_rad_s[i], t.acc_m_s2[i], t.mag_uT[i])
        theirs[i] = q
    diff = np.degrees(quat_angle_between(ours, theirs))
    assert diff.max() < 0.05


def test_metric_closed_form():
    n = 100
    q_opt = np.tile([1.0, 0, 0, 0], (n, 1))
    mv = np.ones(n, bool)
    to_nwu = lambda q_enu: convert_earth_frame(q_enu, EarthFrame.ENU, EarthFrame.NWU)  # noqa: E731
    yaw = to_nwu(quat_mul(quat_from_axis_angle([0, 0, 1], np.radians(10)), q_opt))
    e = broad_errors(yaw, q_opt, mv)
    assert (e.total_rmse_deg, e.heading_rmse_deg) == (pytest.approx(10.0), pytest.approx(10.0))
    assert e.inclination_rmse_deg == pytest.approx(0.0, abs=1e-6)
    tilt = to_nwu(quat_mul(quat_from_axis_angle([1, 0, 0], np.radians(7)), q_opt))
    e = broad_errors(tilt, q_opt, mv)
    assert (e.total_rmse_deg, e.inclination_rmse_deg) == (pytest.approx(7.0), pytest.approx(7.0))
    assert e.heading_rmse_deg == pytest.approx(0.0, abs=1e-6)
    # NaN optical rows and non-movement samples drop out of the RMSE
    q_opt2 = q_opt.copy()
    q_opt2[:10] = np.nan
    mv2 = mv.copy()
    mv2[-10:] = False
    err = np.radians(np.r_[np.full(50, 3.0), np.full(50, 4.0)])
    q = to_nwu(quat_from_axis_angle([0, 0, 1], err))
    expected = np.sqrt(np.mean(np.r_[np.full(40, 9.0), np.full(40, 16.0)]))
    assert broad_errors(q, q_opt2, mv2).total_rmse_deg == pytest.approx(expected)


def test_initial_state_is_the_benchmarks(broad_trials):
    # the benchmark's construction is the inverse orientation times a half turn about z
    t = broad_trials["02"]
    from handbench.kinematics import quat_from_acc_mag

    qb = broad_initial_state(t.acc_m_s2[0], t.mag_uT[0])
    qm = quat_from_acc_mag(t.acc_m_s2[0], t.mag_uT[0])
    np.testing.assert_allclose(np.abs(quat_mul(qm, qb)), [0, 0, 0, 1], atol=1e-12)


def test_mat_reader_equals_hdf5(tmp_path, broad_trials):
    t = broad_trials["25"]
    path = tmp_path / "25_disturbed_tapping_B.mat"
    scipy.io.savemat(path, {"imu_gyr": t.gyr_rad_s, "imu_acc": t.acc_m_s2, "imu_mag": t.mag_uT,
                            "opt_quat": t.opt_quat_enu, "movement": t.movement[:, None],
                            "sampling_rate": t.rate_hz}, oned_as="column")
    m = read_broad(path)
    np.testing.assert_array_equal(m.gyr_rad_s, t.gyr_rad_s)
    np.testing.assert_array_equal(m.movement, t.movement)
    assert m.rate_hz == t.rate_hz


def test_reader_errors(tmp_path):
    with pytest.raises(ValueError, match="no such file"):
        read_broad(tmp_path / "missing.hdf5")
    bad = tmp_path / "broken.hdf5"
    bad.write_bytes(b"not an hdf5 file")
    with pytest.raises(ValueError, match="broken.hdf5: not a readable HDF5"):
        read_broad(bad)
    part = tmp_path / "part.mat"
    scipy.io.savemat(part, {"imu_gyr": np.zeros((5, 3))})
    with pytest.raises(ValueError, match="missing BROAD field"):
        read_broad(part)
    other = tmp_path / "x.csv"
    other.write_text("1,2,3")
    with pytest.raises(ValueError, match="not a BROAD trial"):
        read_broad(other)


def test_cli_json(capsys):
    files = [str(p) for p in BROAD_FILES]
    rc = main(["broad", *files, "--filter", "madgwick", "--set", "beta=0.12", "--set", "zeta=0",
               "--set", "startup_s=0", "--set", "xio_compat=true", "--json"])
    assert rc == 0
    doc = json.loads(capsys.readouterr().out)
    got = {t["name"][:2]: t["total_rmse_deg"] for t in doc["trials"]}
    for key, value in PUBLISHED.items():
        assert got[key] == pytest.approx(value, abs=0.01)
    assert doc["mean_total_rmse_deg"] == pytest.approx(np.mean(list(got.values())))
    assert set(doc["trials"][0]) == {"name", "total_rmse_deg", "heading_rmse_deg", "inclination_rmse_deg"}


def test_cli_errors_are_clear():
    f = str(BROAD_FILES[0])
    for args, msg in [
        (["broad", f, "--filter", "madgwick", "--set", "bta=1"], "not a parameter of madgwick"),
        (["broad", f, "--filter", "ekf", "--set", "acc_noise=-1"], "acc_noise must be"),
        (["broad", f, "--filter", "gncf", "--set", "alpha"], "NAME=VALUE"),
        (["broad", f, "--filter", "gncf", "--set", "alpha=abc"], "expected a number"),
        (["broad", "/nonexistent.hdf5", "--filter", "gncf"], "no such file"),
    ]:
        p = subprocess.run([sys.executable, "-m", "handbench.cli", *args], capture_output=True, text=True)
        assert p.returncode == 2, args
        assert msg in p.stderr and "Traceback" not in p.stderr, p.stderr


@pytest.mark.parametrize("layout", [dict(compression="gzip", chunks=True),
                                    dict(compression="gzip", shuffle=True), dict(compression="gzip", chunks=1000),
                                    dict(), dict(compression="lzf")],
                         ids=["one-deflated-chunk", "shuffled", "many-chunks", "contiguous", "lzf"])
def test_hdf5_layouts_read_the_same(tmp_path, broad_trials, layout):
    """BROAD's own layout (each field one deflated chunk) is inflated without h5py's read; any other
    layout is read by h5py: every one gives the trial's values."""
    import h5py

    t = broad_trials["14"]
    path = tmp_path / "14_copy.hdf5"
    with h5py.File(path, "w") as f:
        for key, values in (("imu_gyr", t.gyr_rad_s), ("imu_acc", t.acc_m_s2), ("imu_mag", t.mag_uT),
                            ("opt_quat", t.opt_quat_enu), ("movement", t.movement)):
            opts = dict(layout)
            if opts.get("chunks") is True:
                opts["chunks"] = values.shape
            elif isinstance(opts.get("chunks"), int):
                opts["chunks"] = (opts["chunks"],) + values.shape[1:]
            f.create_dataset(key, data=values, **opts)
        f.attrs["sampling_rate"] = t.rate_hz
    got = read_broad(path)
    for field in ("gyr_rad_s", "acc_m_s2", "mag_uT", "opt_quat_enu", "movement"):
        np.testing.assert_array_equal(getattr(got, field), getattr(t, field))
    assert got.rate_hz == t.rate_hz


def test_a_corrupt_deflated_chunk_is_a_clear_error(tmp_path, broad_trials):
    import h5py

    t = broad_trials["14"]
    path = tmp_path / "14_broken.hdf5"
    with h5py.File(path, "w") as f:
        for key, values in (("imu_gyr", t.gyr_rad_s), ("imu_acc", t.acc_m_s2), ("imu_mag", t.mag_uT),
                            ("opt_quat", t.opt_quat_enu), ("movement", t.movement)):
            f.create_dataset(key, data=values, compression="gzip", chunks=values.shape)
        f.attrs["sampling_rate"] = t.rate_hz
        offset = f["imu_acc"].id.get_offset() if f["imu_acc"].chunks is None else \
            f["imu_acc"].id.get_chunk_info(0).byte_offset
    raw = bytearray(path.read_bytes())
    raw[offset + 100:offset + 400] = bytes(300)  # zeros in the middle of the deflate stream
    path.write_bytes(bytes(raw))
    with pytest.raises(ValueError, match="14_broken.hdf5: not a readable HDF5 file"):
        read_broad(path)


def test_the_command_line_does_not_import_the_simulator():
    """`handbench broad`'s start-up: the command line imports neither the simulator nor scipy's
    signal and statistics packages (1 s of its 1.6 s import before; the effects' names it lists
    come from handbench.simulate.effects)."""
    code = ("import sys, handbench.cli; print(sorted(m for m in ('handbench.simulate.realism', 'handbench.simulate.imu', "
            "'scipy.signal', 'scipy.stats') if m in sys.modules))")
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert p.stdout.strip() == "[]", p.stdout
    from handbench.simulate import MPU9150, simulate_imu  # still there, imported at first use
    from handbench.simulate.effects import EFFECTS
    from handbench.simulate.realism import EFFECTS as REALISM_EFFECTS

    assert EFFECTS is REALISM_EFFECTS and callable(simulate_imu) and MPU9150 is not None
