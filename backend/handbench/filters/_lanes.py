"""The SIMD-lane layout the compiled filters share: every sensor of a recording at once, one lane
per sensor.

One sensor's filter step is a latency chain (an update, its norm, a square root, a division) that
leaves most of the core idle; across sensors the steps are independent, and the same arithmetic
on W lanes at a time is one vector instruction.  The inputs are laid out lane-major — ``(N, 3, L)``:
step i of every sensor side by side — block by block as a batch filter goes, or once for a
recording that is run many times (:func:`lanes`, the live-tuning path); acc and mag are
normalised in that layout step, as they do not depend on the state.  Each lane's arithmetic is
its sensor's step alone, so a sensor gives the same bits among others as by itself
(tests/test_filter_lanes.py; tests/test_fast_kernels.py and tests/test_filter_lanes.py check the
steps against plain-Python steps — the same bits for Madgwick and the EKF, GN+CF to rounding, as
it solves its systems in closed form); where a sensor's step branches on its data (no
accelerometer or magnetometer sample, a singular system), the lanes compute both sides and
select.

The lanes come in two groups: first the sensors with a magnetometer (any finite mag sample), then
those without (the glove: 8 and 10 of 18).  A filter loops over each group with its own step, so
a sensor without a magnetometer never pays for the magnetic half of a correction; the first
group still selects per sample, for gaps.  Each group is padded to a multiple of W with copies of
its first sensor (their results are dropped) — except a recording of one sensor (BROAD, any
one-IMU recording), which runs on one lane: there is nothing to put beside it, and three copies of
it would be three times the work for nothing (a lane's arithmetic does not depend on its
neighbours, so the bits are the same: tests/test_filter_lanes.py).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from handbench.filters._common import Prepared

__all__ = ["W", "BLOCK", "CAP", "MAX_SENSORS", "Lanes", "Part", "lane_sources", "lanes", "lane_parts", "lay_out",
           "runs", "sample_blocks", "store_block"]

W = 4  # lanes per vector (AVX2: four float64)
BLOCK = 32  # gyro steps per block: a block's lane-major quaternions stay in the L1 cache
#: lanes of a state array.  GN+CF's and the EKF's states are flat, row r of lane l at ``r·CAP + l``:
#: with the row stride a compile-time constant the compiler sees that rows do not overlap and
#: vectorises the loops over lanes; with a row stride known only at run time it would have to check
#: every pair of the EKF's 35 rows and gives up (measured: no vector instruction at all)
CAP = 64
#: sensors of one kernel run (two groups padded to W stay within CAP lanes); more run in turns
MAX_SENSORS = CAP - 2 * W


def runs(n_sensors: int) -> list[slice]:
    """The sensor ranges run one after the other when a recording has more than :data:`MAX_SENSORS`."""
    return [slice(i, min(i + MAX_SENSORS, n_sensors)) for i in range(0, n_sensors, MAX_SENSORS)]


@dataclass(frozen=True)
class Lanes:
    """A recording's filter inputs lane-major: ``gyr`` (N, 3, L); ``acc`` and ``mag`` (M, 3, L)
    already normalised — they do not depend on the state, so their norms and divisions are done
    once per recording — with NaN where a sample gives no direction (missing or zero); ``q0``
    (4, L).  ``src[l]`` is lane l's sensor, ``pos[s]`` sensor s's lane; lanes ``[0, n_mag)`` hold
    the sensors with a magnetometer."""
    gyr: np.ndarray
    acc: np.ndarray
    mag: np.ndarray
    q0: np.ndarray
    src: np.ndarray
    pos: np.ndarray
    n_mag: int

    @property
    def n_sensors(self) -> int:
        return self.pos.shape[0]


def lane_sources(p: Prepared) -> tuple[np.ndarray, np.ndarray, int]:
    """``(src, pos, n_mag)`` for prepared inputs: the sensors with a magnetometer, then those
    without, each group padded to a multiple of W with its first sensor; one sensor: one lane."""
    has_mag = _has_mag(p.mag)
    if has_mag.shape[0] == 1:
        return np.zeros(1, np.int64), np.zeros(1, np.int64), int(has_mag[0])
    groups = [np.flatnonzero(has_mag), np.flatnonzero(~has_mag)]
    padded = [np.concatenate([g, np.full(-g.size % W, g[0] if g.size else 0, dtype=np.int64)]) for g in groups]
    src = np.concatenate(padded).astype(np.int64)
    pos = np.empty(p.gyr.shape[0], dtype=np.int64)
    for lane in range(src.size - 1, -1, -1):  # each sensor's first lane (not a padding copy)
        pos[src[lane]] = lane
    return src, pos, int(padded[0].size)


@njit(cache=True, nogil=True)
def _has_mag(mag):  # pragma: no cover - compiled
    """Per sensor: whether any mag sample is finite (prepare_inputs has rejected inf)."""
    out = np.zeros(mag.shape[0], np.bool_)
    for s in range(mag.shape[0]):
        for j in range(mag.shape[1]):
            if mag[s, j, 0] == mag[s, j, 0] and mag[s, j, 1] == mag[s, j, 1] and mag[s, j, 2] == mag[s, j, 2]:
                out[s] = True
                break
    return out


def lanes(p: Prepared) -> Lanes:
    """The lane-major layout of prepared inputs, made once per :class:`Prepared` and kept in it —
    for inputs run many times (live tuning); the batch filters lay out each block as they go."""
    def make() -> Lanes:
        src, pos, n_mag = lane_sources(p)
        return _laid_out(p, src, pos, n_mag)
    return p.derived("lanes", make)


def _laid_out(p: Prepared, src: np.ndarray, pos: np.ndarray, n_mag: int) -> Lanes:
    n, m = p.gyr.shape[1], p.acc.shape[1]
    out = Lanes(gyr=np.empty((n, 3, src.size)), acc=np.empty((m, 3, src.size)), mag=np.empty((m, 3, src.size)),
                q0=np.ascontiguousarray(p.q0[src].T), src=src, pos=pos, n_mag=n_mag)
    lay_out(p.gyr, src, 0, n, False, out.gyr)
    lay_out(p.acc, src, 0, m, True, out.acc)
    lay_out(p.mag, src, 0, m, True, out.mag)
    return out


@dataclass(frozen=True)
class Part:
    """One of two halves of a recording's lanes, run on a thread of its own (the live-tuning path
    when one call has the machine): its inputs laid out as :class:`Lanes` of their own (``pos``
    −1 for the sensors of the other half), and the sensors it gives, ``sens``, at lanes ``lane``."""
    lanes: Lanes
    sens: np.ndarray
    lane: np.ndarray


def lane_parts(p: Prepared) -> tuple[Part, Part] | None:
    """:func:`lanes` cut in two, made once per :class:`Prepared`: the sensors with a magnetometer
    and those without — the glove's 8 and 10 sensors cost about the same (each filter's
    magnetometer step costs more per lane, measured: Madgwick 2.5 / 2.7 ms, GN+CF 10.9 / 10.7, the
    EKF 14.1 / 14.4 on a 126 s recording) — or, when all are of one kind, two halves of whole
    vectors (the first the larger).  None when there is nothing to cut (one vector of lanes, or more sensors than one
    kernel run takes)."""
    def make():
        src, pos, n_mag = lane_sources(p)
        if src.size > CAP:
            return None
        cut = n_mag if 0 < n_mag < src.size else (src.size // W + 1) // 2 * W
        if cut == 0 or cut >= src.size:
            return None
        parts = []
        for lo, hi in ((0, cut), (cut, src.size)):
            mine = (pos >= lo) & (pos < hi)
            ln = _laid_out(p, np.ascontiguousarray(src[lo:hi]), np.where(mine, pos - lo, -1),
                           min(max(n_mag - lo, 0), hi - lo))
            sens = np.flatnonzero(mine).astype(np.int64)
            parts.append(Part(lanes=ln, sens=sens, lane=np.ascontiguousarray(pos[sens] - lo)))
        return tuple(parts)
    return p.derived("lane_parts", make)


def sample_blocks(n: int, at: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
    """``(at, starts)`` for a kernel that keeps only some of its ``n`` steps' results: ``at`` the
    steps kept (sorted, each once; default all), ``starts[b] … starts[b + 1] - 1`` the entries of
    ``at`` in block ``b`` (of :data:`BLOCK` steps).  ``ValueError`` for steps out of order or range."""
    if at is None:
        return _every_sample(n)
    else:
        at = np.ascontiguousarray(at, dtype=np.int64)
        if at.ndim != 1 or (at.size and (at[0] < 0 or at[-1] >= n)) or np.any(at[1:] <= at[:-1]):
            raise ValueError(f"the samples to keep must be increasing indices below {n}")
    bounds = np.minimum(np.arange(-(-n // BLOCK) + 1, dtype=np.int64) * BLOCK, n)  # each block's first step, and n
    return at, np.searchsorted(at, bounds).astype(np.int64)


@functools.lru_cache(maxsize=16)
def _every_sample(n: int) -> tuple[np.ndarray, np.ndarray]:
    return sample_blocks(n, np.arange(n, dtype=np.int64))  # shared by every call (not written to: numba
    # compiles a read-only array as a type of its own)


@njit(cache=True, nogil=True, inline="always")
def store_block(qb, i0, at, k0, k1, off, sens, lane, q):  # pragma: no cover - compiled
    """Of a block of lane-major quaternions ``qb`` (steps from ``i0``, (B, 4, L)), the steps
    ``at[k0:k1]`` into the component-major columns ``q[sens[s], :, k0 - off:k1 - off]`` of the
    sensors at lanes ``lane[s]``."""
    for s in range(sens.shape[0]):
        r, ln = sens[s], lane[s]
        for j in range(4):
            for k in range(k0, k1):
                q[r, j, k - off] = qb[at[k] - i0, j, ln]


@njit(cache=True, nogil=True, error_model="numpy")
def lay_out(v, src, lo, hi, unit, out):  # pragma: no cover - compiled
    """``out[i - lo, :, l] = v[src[l], i]`` for ``lo ≤ i < hi``: (S, N, 3) → lane-major; with
    ``unit``, divided by its norm (the filters take unit vectors) and NaN where the norm is zero or
    NaN — the scalar steps' operations, in their order, so the same bits."""
    for i in range(lo, hi):
        for lane in range(src.shape[0]):
            x, y, z = v[src[lane], i, 0], v[src[lane], i, 1], v[src[lane], i, 2]
            if unit:
                nv = math.sqrt(x * x + y * y + z * z)
                if nv > 0.0 and nv == nv:
                    x, y, z = x / nv, y / nv, z / nv
                else:
                    x = y = z = np.nan
            out[i - lo, 0, lane] = x
            out[i - lo, 1, lane] = y
            out[i - lo, 2, lane] = z
