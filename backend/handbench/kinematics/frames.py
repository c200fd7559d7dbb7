"""Earth frames.

**handbench's one earth frame is NWU**: x magnetic north, y west, z up; an accelerometer at rest
reads +g along +z.  Every filter in :mod:`handbench.filters` returns sensor→earth quaternions in
NWU (the frame of Madgwick 2011 and Comotti 2011).  Other frames exist only at the I/O edge —
BROAD's optical reference is ENU (x east, y north, z up) — and are converted with
:func:`convert_earth_frame`.
"""

from __future__ import annotations

import enum

import numpy as np

from handbench.kinematics.quaternion import quat_mul

__all__ = ["EarthFrame", "convert_earth_frame"]


class EarthFrame(enum.Enum):
    """Named earth frames (axes x, y, z)."""

    NWU = "NWU"  # north, west, up — handbench's internal frame
    ENU = "ENU"  # east, north, up — BROAD, VQF
    NED = "NED"  # north, east, down


_S = np.sqrt(0.5)
# q_target_NWU: rotates NWU coordinates into the target frame's coordinates.
_FROM_NWU = {
    EarthFrame.NWU: np.array([1.0, 0.0, 0.0, 0.0]),
    # ENU = NWU turned +90° about z: north (x_NWU) becomes y_ENU.
    EarthFrame.ENU: np.array([_S, 0.0, 0.0, _S]),
    # NED = NWU turned 180° about north.
    EarthFrame.NED: np.array([0.0, 1.0, 0.0, 0.0]),
}


def convert_earth_frame(q_earth_sensor: np.ndarray, source: EarthFrame, target: EarthFrame) -> np.ndarray:
    """Re-express sensor→earth quaternions ``(..., 4)`` from one earth frame in another.

    ``q_target_sensor = q_target_source ⊗ q_source_sensor``.  E.g. NWU→ENU is a +90° turn about z,
    the ``[cos 45°, 0, 0, sin 45°] ⊗ q`` of BROAD's example code.
    """
    q_t_nwu = _FROM_NWU[target]
    q_s_nwu = _FROM_NWU[source]
    q_nwu_s = q_s_nwu * np.array([1.0, -1.0, -1.0, -1.0])
    q_t_s = quat_mul(q_t_nwu, q_nwu_s)
    return quat_mul(q_t_s, q_earth_sensor)
