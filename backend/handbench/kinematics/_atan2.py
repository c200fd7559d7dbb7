"""A two-argument arctangent that compiles to branch-free code, so loops over it vectorise.

``math.atan2`` is a call into libm: a loop with it runs one sample at a time (≈ 25 ns each here).
This one is selects and a rational function — numba turns a loop over it into SIMD code (≈ 3 ns).

Method: the ratio ``t = min(|x|, |y|) / max(|x|, |y|)`` lies in [0, 1]; above 0.66 it is moved to
``(t − 1)/(t + 1)`` with an offset of π/4 (computed as ``(min − max)/(min + max)``: two divisions in
all, not three — divisions are most of a vector loop's time here), then ``atan(u) = u + u·z·P(z)/Q(z)`` with ``z = u²`` —
the degree-4/5 rational approximation of the Cephes library (S. L. Moshier, *Methods and Programs
for Mathematical Functions*, 1989, ``atan.c``), whose coefficients and the π/2, π/4 low-order
words (``MOREBITS``) are the figures below.  The octant and the quadrant are then restored.

Accuracy (``tests/test_kinematics.py``): within 2 ulp of ``math.atan2`` over random inputs; the
signed zeros, ±π and NaN cases match it.  Callers must compile with ``error_model="numpy"``
(a division by zero then gives inf/NaN instead of raising, which is what lets the loop vectorise).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["atan2"]

_P0, _P1, _P2, _P3, _P4 = (-8.750608600031904122785e-1, -1.615753718733365076637e1, -7.500855792314704667340e1,
                           -1.228866684490136173410e2, -6.485021904942025371773e1)
_Q0, _Q1, _Q2, _Q3, _Q4 = (2.485846490142306297962e1, 1.650270098316988542046e2, 4.328810604912902668951e2,
                           4.853903996359136964868e2, 1.945506571482613964425e2)
_MOREBITS = 6.123233995736765886130e-17  # π/2 − fl(π/2)
_UP = 2.0 ** 600  # lifts subnormal and tiny arguments into the normal range, exactly


@njit(cache=True, inline="always", error_model="numpy")
def atan2(y, x):  # pragma: no cover - compiled
    """``atan2(y, x)`` in (−π, π] (rad), as ``math.atan2`` to 2 ulp."""
    ax = abs(x)
    ay = abs(y)
    swap = ay > ax
    hi = ay if swap else ax
    lo = ax if swap else ay
    # t = lo / hi in [0, 1]; above 0.66, u = (t − 1)/(t + 1) = (lo − hi)/(lo + hi): one division
    # either way (lo − hi is exact there: Sterbenz), |u| ≤ 0.66.  Both scaled by a power of two
    # (exactly) where lo + hi could overflow or 0.66·hi be subnormal
    sc = 0.25 if hi > 1e300 else (_UP if hi < 1e-290 else 1.0)
    lo = lo * sc
    hi = hi * sc
    big = lo > 0.66 * hi
    num = lo - hi if big else lo
    den = lo + hi if big else hi
    u = num / den if hi > 0.0 else 0.0
    z = u * u
    p = (((_P0 * z + _P1) * z + _P2) * z + _P3) * z + _P4
    q = ((((z + _Q0) * z + _Q1) * z + _Q2) * z + _Q3) * z + _Q4
    r = u + u * (z * p / q)
    r = (0.7853981633974483 + (r + 0.5 * _MOREBITS)) if big else r  # + π/4
    r = (1.5707963267948966 - r + _MOREBITS) if swap else r  # π/2 − r
    r = (3.141592653589793 - r + 2.0 * _MOREBITS) if math.copysign(1.0, x) < 0.0 else r  # π − r
    r = 1.5707963267948966 if (ax == 0.0 and ay > 0.0) else r  # on the y axis: π/2 exactly, either sign of x
    r = math.copysign(r, y)
    return r if (x == x and y == y) else np.nan
