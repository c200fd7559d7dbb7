"""What the filters share: input checking, the multi-rate layout, the result type.

Rates.  The gyroscope drives every filter: sample ``i`` of ``gyr`` lies at ``t = i / rate_hz``.
Accelerometer and magnetometer samples may come slower (the glove: 200 Hz gyro, 100 Hz acc/mag);
``rate_hz / acc_rate_hz`` must then be an integer ``k`` and acc/mag sample ``j`` lies at gyro index
``j·k``.  A correction is applied only on the gyro step where a *new* acc/mag sample arrives —
never from a held sample, which would count one measurement ``k`` times.  Filters whose gains are
rates (Madgwick's β, ζ) weight that correction by the acc/mag period ``k / rate_hz``, so a gain
means the same thing at every rate.

Missing data.  A row of NaN in ``acc`` skips that correction (gyro integration only); a row of NaN
in ``mag`` falls back to the gravity-only (IMU) correction for that sample; a sensor whose whole
``mag`` is NaN is treated as a sensor without a magnetometer.  Gyroscope samples must be finite.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from handbench.kinematics.quaternion import quat_from_acc_mag

__all__ = ["FilterResult", "Prepared", "prepare_inputs", "check_gain"]


@dataclass(frozen=True)
class FilterResult:
    """Output of a batch filter call.

    Attributes
    ----------
    quat_wxyz:
        Sensor→earth orientation in the NWU earth frame, ``(N, 4)`` or ``(S, N, 4)``, unit norm,
        one row per gyroscope sample (the state *after* that sample).  It may be a strided view
        of a component-major ``(S, 4, N)`` buffer (Madgwick's is: its consumers read one
        component at a time).
    gyr_bias_rad_s:
        Estimated gyroscope bias in rad/s, same leading shape, 3 columns.  All zeros for a filter
        that estimates no bias (see ``estimates_bias``).
    residual:
        Norm of the measurement residual used at each correction (dimensionless, normalised
        vectors), NaN on steps without a correction.  Madgwick: ``‖f(q)‖`` of the objective
        function; GN+CF: ``‖ε‖`` after the last Gauss–Newton iteration; EKF: the innovation norm.
    algorithm:
        The filter's registered name (:mod:`handbench.filters.registry`).
    params:
        The params dataclass the filter ran with.
    estimates_bias:
        Whether ``gyr_bias_rad_s`` is an estimate.
    """

    quat_wxyz: np.ndarray
    gyr_bias_rad_s: np.ndarray
    residual: np.ndarray
    algorithm: str
    params: object
    estimates_bias: bool


@dataclass(frozen=True)
class Prepared:
    gyr: np.ndarray  # (S, N, 3) rad/s, C-contiguous float64
    acc: np.ndarray  # (S, M, 3)
    mag: np.ndarray  # (S, M, 3), NaN where absent
    q0: np.ndarray  # (S, 4)
    k: int  # gyro samples per acc/mag sample
    dt: float  # gyro period, s
    squeeze: bool  # input was (N, 3)
    _derived: dict = dataclasses.field(default_factory=dict, compare=False, repr=False)

    def finish(self, *arrays: np.ndarray) -> tuple[np.ndarray, ...]:
        return tuple(a[0] if self.squeeze else a for a in arrays)

    def sensors(self, sel: slice) -> Prepared:
        """The same inputs for a range of sensors (views: nothing is copied or checked again); the
        same range gives the same object, with what was derived from it."""
        return self.derived(("sensors", sel.start, sel.stop, sel.step), lambda: dataclasses.replace(
            self, gyr=self.gyr[sel], acc=self.acc[sel], mag=self.mag[sel], q0=self.q0[sel], _derived={}))

    def derived(self, key, make):
        """``make()``, computed once for these inputs and kept with them (a filter's own layout of
        them, say).  Two threads asking at once may both compute it; one result is kept."""
        found = self._derived.get(key)
        if found is None:
            found = self._derived.setdefault(key, make())
        return found


def check_gain(name: str, value: float, *, low: float = 0.0, high: float = math.inf,
               low_open: bool = False, high_open: bool = False) -> None:
    """Raise ``ValueError`` naming the parameter if ``value`` is not a finite number in range."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
        raise ValueError(f"{name} must be a number, got {value!r}")
    v = float(value)
    if not math.isfinite(v) and not (v == math.inf and high == math.inf and not high_open):
        raise ValueError(f"{name} must be finite, got {value!r}")
    if v < low or (low_open and v == low):
        raise ValueError(f"{name} must be {'>' if low_open else '>='} {low}, got {value!r}")
    if v > high or (high_open and v == high):
        raise ValueError(f"{name} must be {'<' if high_open else '<='} {high}, got {value!r}")


def _as_3d(name: str, a: np.ndarray | None, width: int) -> np.ndarray:
    arr = np.asarray(a, dtype=np.float64)
    if arr.ndim == 2:
        arr = arr[None]
    if arr.ndim != 3 or arr.shape[-1] != width:
        raise ValueError(f"{name} must have shape (N, {width}) or (S, N, {width}), got {np.shape(a)}")
    return np.ascontiguousarray(arr)


def prepare_inputs(gyr, acc, mag, *, rate_hz: float, acc_rate_hz: float | None,
                   q0: np.ndarray | None) -> Prepared:
    """Validate and lay out filter inputs (see the module docstring for the rules).

    ``gyr`` may instead be a :class:`Prepared` (``acc`` and ``mag`` then None, same rates): inputs
    checked once and run many times — the live-tuning path runs one recording at many gains."""
    if isinstance(gyr, Prepared):
        if acc is not None or mag is not None or q0 is not None:
            raise ValueError("with prepared inputs, acc, mag and q0 must be None (they are in it)")
        ratio = rate_hz / (acc_rate_hz or rate_hz)
        if abs(gyr.dt * rate_hz - 1.0) > 1e-12 or abs(ratio - gyr.k) > 1e-9 * ratio:
            raise ValueError(f"prepared inputs are at {1.0 / gyr.dt} Hz with {gyr.k} gyro samples per "
                             f"acc/mag sample, not {rate_hz} Hz / {acc_rate_hz} Hz")
        return gyr
    check_gain("rate_hz", rate_hz, low=0.0, low_open=True)
    if acc_rate_hz is None:
        acc_rate_hz = rate_hz
    check_gain("acc_rate_hz", acc_rate_hz, low=0.0, low_open=True)
    ratio = rate_hz / acc_rate_hz
    k = int(round(ratio))
    if k < 1 or abs(ratio - k) > 1e-9 * ratio:
        raise ValueError(
            f"rate_hz / acc_rate_hz must be a whole number (gyro at {rate_hz} Hz, "
            f"acc/mag at {acc_rate_hz} Hz)")
    squeeze = np.ndim(gyr) == 2
    g = _as_3d("gyr", gyr, 3)
    a = _as_3d("acc", acc, 3)
    if (np.ndim(acc) == 2) != squeeze:
        raise ValueError("gyr and acc must both be (N, 3) or both be (S, N, 3)")
    s, n, _ = g.shape
    if a.shape[0] != s:
        raise ValueError(f"gyr has {s} sensors but acc has {a.shape[0]}")
    if n == 0:
        raise ValueError("gyr has no samples")
    m_expected_hi = -(-n // k)
    m_expected_lo = n // k
    if not (m_expected_lo <= a.shape[1] <= m_expected_hi):
        raise ValueError(
            f"acc has {a.shape[1]} samples at {acc_rate_hz} Hz but gyr has {n} at {rate_hz} Hz "
            f"(expected {m_expected_hi})")
    if mag is None:
        mg = np.full(a.shape, np.nan)
    else:
        mg = _as_3d("mag", mag, 3)
        if mg.shape != a.shape:
            raise ValueError(f"mag must have the shape of acc {a.shape}, got {mg.shape}")
    bad_gyr, inf_acc, inf_mag, first_acc, first_mag_ok = _scan(g, a, mg)
    if bad_gyr >= 0:
        raise ValueError(f"gyr must be finite: NaN or inf at sensor {bad_gyr // n}, sample {bad_gyr % n}")
    if inf_acc:
        raise ValueError("acc must not contain inf (use NaN for a missing sample)")
    if inf_mag:
        raise ValueError("mag must not contain inf (use NaN for a missing sample)")
    if q0 is None:
        if np.any(first_acc < 0):
            i = int(np.flatnonzero(first_acc < 0)[0])
            raise ValueError(f"sensor {i}: no finite, non-zero accelerometer sample to initialise from")
        q_init = np.empty((s, 4))
        rows = np.arange(s)
        for with_mag in (True, False):  # one call for all sensors of each kind (per sensor: 0.27 ms a call)
            sel = np.flatnonzero(first_mag_ok == with_mag)
            if sel.size:
                j = first_acc[sel]
                q_init[sel] = quat_from_acc_mag(a[rows[sel], j], mg[rows[sel], j] if with_mag else None)
    else:
        q_init = np.asarray(q0, dtype=np.float64)
        if q_init.shape == (4,):
            q_init = np.broadcast_to(q_init, (s, 4))
        if q_init.shape != (s, 4):
            raise ValueError(f"q0 must have shape (4,) or ({s}, 4), got {np.shape(q0)}")
        nq = np.linalg.norm(q_init, axis=-1, keepdims=True)
        if not np.all(np.isfinite(nq)) or np.any(nq == 0):
            raise ValueError("q0 must be a finite, non-zero quaternion")
        q_init = q_init / nq
    return Prepared(gyr=g, acc=a, mag=mg, q0=np.ascontiguousarray(q_init), k=k, dt=1.0 / rate_hz,
                    squeeze=squeeze)


_EXP = np.uint64(0x7FF0000000000000)  # the exponent bits of a float64: all set for inf and NaN
_ABS = np.uint64(0x7FFFFFFFFFFFFFFF)  # every bit but the sign


@njit(cache=True, nogil=True)
def _count_bits(bits, mask, value):  # pragma: no cover - compiled
    """How many of ``bits`` have ``bits & mask == value`` (integer work only, so it vectorises)."""
    n = 0
    for v in bits:
        n += (v & mask) == value
    return n


@njit(cache=True, nogil=True)
def _scan(g, a, mg):  # pragma: no cover - compiled
    """One pass over the inputs: first non-finite gyro sample (flat index or -1), whether acc or
    mag hold inf, and per sensor the first usable acc sample and whether mag is usable there."""
    n_sensors, n, _ = g.shape
    bad = -1
    if _count_bits(g.reshape(-1).view(np.uint64), _EXP, _EXP) > 0:  # inf or NaN somewhere: find it
        for si in range(n_sensors):
            for i in range(n):
                for c in range(3):
                    v = g[si, i, c]
                    if bad < 0 and not (v - v == 0.0):
                        bad = si * n + i
    inf_acc = _count_bits(a.reshape(-1).view(np.uint64), _ABS, _EXP) > 0
    inf_mag = _count_bits(mg.reshape(-1).view(np.uint64), _ABS, _EXP) > 0
    first = np.full(n_sensors, -1, np.int64)
    mag_ok = np.zeros(n_sensors, np.bool_)
    for si in range(n_sensors):
        for j in range(a.shape[1]):
            nrm = a[si, j, 0] * a[si, j, 0] + a[si, j, 1] * a[si, j, 1] + a[si, j, 2] * a[si, j, 2]
            if nrm > 0.0 and nrm - nrm == 0.0:  # finite and non-zero
                first[si] = j
                m2 = mg[si, j, 0] * mg[si, j, 0] + mg[si, j, 1] * mg[si, j, 1] + mg[si, j, 2] * mg[si, j, 2]
                mag_ok[si] = m2 > 0.0 and m2 == m2
                break
    return bad, inf_acc, inf_mag, first, mag_ok


def params_replace(params, overrides: dict[str, object]):
    """``dataclasses.replace`` with a clear error for unknown field names."""
    names = {f.name for f in dataclasses.fields(params)}
    unknown = sorted(set(overrides) - names)
    if unknown:
        raise ValueError(
            f"unknown parameter(s) {', '.join(unknown)} for {type(params).__name__}; "
            f"valid: {', '.join(sorted(names))}")
    return dataclasses.replace(params, **overrides)
