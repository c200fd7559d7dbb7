"""Read BROAD trials (HDF5 or MATLAB .mat).

BROAD: Laidig, Caruso, Cereatti, Seel, "BROAD — A Benchmark for Robust Inertial Orientation
Estimation", Data 6(7):72, 2021, doi:10.3390/data6070072 (CC BY 4.0).  Each trial holds
``imu_gyr`` (rad/s), ``imu_acc`` (m/s²), ``imu_mag`` (µT), ``opt_quat`` (sensor→ENU, scalar first,
NaN where markers were lost), ``opt_pos`` (m), ``movement`` (bool) and ``sampling_rate`` (Hz).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

__all__ = ["BroadTrial", "check_broad_path", "read_broad"]

_FIELDS = ("imu_gyr", "imu_acc", "imu_mag", "opt_quat", "movement", "sampling_rate")


@dataclass(frozen=True)
class BroadTrial:
    name: str
    gyr_rad_s: np.ndarray  # (N, 3)
    acc_m_s2: np.ndarray  # (N, 3)
    mag_uT: np.ndarray  # (N, 3)
    opt_quat_enu: np.ndarray  # (N, 4) sensor→ENU, NaN rows where optical data is missing
    movement: np.ndarray  # (N,) bool
    rate_hz: float


def check_broad_path(path: str | Path) -> Path:
    """``path`` if it is a file a BROAD trial can be in (by its name: .hdf5, .h5 or .mat), without
    reading it; ``ValueError`` naming the file otherwise."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"{path}: no such file")
    if path.suffix.lower() not in (".hdf5", ".h5", ".mat"):
        raise ValueError(f"{path}: not a BROAD trial (expected .hdf5, .h5 or .mat)")
    return path


def read_broad(path: str | Path) -> BroadTrial:
    """Read one BROAD trial; raises ``ValueError`` naming the file and the problem."""
    path = check_broad_path(path)
    raw = _read_mat(path) if path.suffix.lower() == ".mat" else _read_hdf5(path)
    missing = [f for f in _FIELDS if f not in raw]
    if missing:
        raise ValueError(f"{path}: missing BROAD field(s) {', '.join(missing)}")
    gyr = np.ascontiguousarray(np.asarray(raw["imu_gyr"], dtype=np.float64))
    n = gyr.shape[0]
    out = {}
    for key, width in (("imu_gyr", 3), ("imu_acc", 3), ("imu_mag", 3), ("opt_quat", 4)):
        a = np.ascontiguousarray(np.asarray(raw[key], dtype=np.float64))
        if a.ndim != 2 or a.shape != (n, width):
            raise ValueError(f"{path}: field {key} has shape {a.shape}, expected ({n}, {width})")
        out[key] = a
    movement = np.asarray(raw["movement"]).reshape(-1).astype(bool)
    if movement.shape != (n,):
        raise ValueError(f"{path}: field movement has {movement.shape[0]} samples, expected {n}")
    rate = float(np.asarray(raw["sampling_rate"]).reshape(-1)[0])
    if not np.isfinite(rate) or rate <= 0:
        raise ValueError(f"{path}: sampling_rate must be a positive number, got {rate}")
    for key in ("imu_gyr", "imu_acc", "imu_mag"):
        if not np.all(np.isfinite(out[key])):
            raise ValueError(f"{path}: field {key} contains NaN or inf")
    return BroadTrial(name=path.stem, gyr_rad_s=out["imu_gyr"], acc_m_s2=out["imu_acc"],
                      mag_uT=out["imu_mag"], opt_quat_enu=out["opt_quat"], movement=movement,
                      rate_hz=rate)


def _read_hdf5(path: Path) -> dict:
    import h5py

    try:
        with h5py.File(path, "r") as f:
            raw = {k: _dataset(f[k]) for k in f.keys() if k in _FIELDS and isinstance(f[k], h5py.Dataset)}
            if "sampling_rate" in f.attrs:
                raw["sampling_rate"] = f.attrs["sampling_rate"]
    except OSError as e:
        raise ValueError(f"{path}: not a readable HDF5 file ({e})") from None
    return raw


_DEFLATE = 1  # HDF5's filter id of zlib's deflate (H5Z_FILTER_DEFLATE)


def _dataset(d) -> np.ndarray:
    """A dataset's values.  BROAD stores each field as one deflated chunk: that chunk is read as
    it is on disk and inflated by zlib, which lets other threads run meanwhile (h5py's own read
    holds the interpreter while it inflates — the filter beside it would wait); anything else
    (other filters, several chunks, no floating-point numbers) is read by h5py."""
    import zlib

    plist = d.id.get_create_plist()
    if (d.chunks is None or d.chunks != d.shape or d.dtype.kind != "f" or plist.get_nfilters() != 1
            or plist.get_filter(0)[0] != _DEFLATE or d.size == 0):
        return d[()]
    mask, chunk = d.id.read_direct_chunk((0,) * d.ndim)
    if mask != 0:  # the filter was skipped for this chunk: stored as it is
        return d[()]
    try:
        data = zlib.decompress(chunk)
    except zlib.error:
        return d[()]  # h5py says what is wrong with it
    if len(data) != d.size * d.dtype.itemsize:
        raise OSError(f"dataset {d.name}: its chunk holds {len(data)} bytes, expected {d.size * d.dtype.itemsize}")
    return np.frombuffer(data, dtype=d.dtype).reshape(d.shape).copy()  # writable, as h5py gives it


def _read_mat(path: Path) -> dict:
    import scipy.io

    try:
        return scipy.io.loadmat(path)
    except NotImplementedError:  # MATLAB v7.3 files are HDF5 inside, stored transposed
        import h5py

        with h5py.File(path, "r") as f:
            return {k: np.asarray(f[k][()]).T for k in f.keys() if k in _FIELDS}
    except (ValueError, OSError) as e:
        raise ValueError(f"{path}: not a readable .mat file ({e})") from None
