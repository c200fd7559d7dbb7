"""What a session must hold before it can be processed — checked once, here, so the service can
refuse at once (409, with the reason) instead of failing deep in a filter, and the pipeline says
the same thing from the command line.

A valid session (``handbench check``) may still be unusable for evaluation: the format allows a
glove of any subset of the model's sensors and any subset of the paper's recordings.  Processing
needs the three calibration recordings (Tedaldi, ellipsoid fit, anatomical eqs. 4–6), a hand unit
with a magnetometer (the initial heading of every sensor without one), and at least one joint
with both of its sensors; a full run (Table II) also needs the four recordings its metrics come
from, the static grasps and the pointing with VICON data.
"""

from __future__ import annotations

from collections.abc import Iterable

__all__ = ["CALIBRATION_KINDS", "TABLE_II_KINDS", "processing_problems", "run_problems"]

CALIBRATION_KINDS = ("sensor_calibration", "magnetometer_calibration", "anatomical_calibration")
#: the recordings Table II's metrics come from, and whether each needs the optical reference
TABLE_II_KINDS = {"repeatability_flat": False, "repeatability_clenched": False, "static_grasps": True,
                  "circular_pointing": True}


def processing_problems(kinds: Iterable[str], sensors: Iterable[str], magnetometers: Iterable[str]) -> list[str]:
    """Why no recording of the session can be processed (empty when it can)."""
    from handbench.kinematics.joints import JOINT_CHAIN

    kinds, sensors, mags = set(kinds), list(sensors), set(magnetometers)
    out = []
    missing = [k for k in CALIBRATION_KINDS if k not in kinds]
    if missing:
        out.append(f"the session has no {', '.join(missing)} recording, so its sensors cannot be calibrated")
    if not any(s.startswith("H_") and s in mags for s in sensors):
        out.append("no hand unit (H_IM, H_RL or H_T) has a magnetometer, so the sensors' initial heading "
                   "cannot be set")
    have = set(sensors)
    if not any(p in have and d in have for p, d in JOINT_CHAIN.values()):
        out.append("no joint has both of its sensors, so no joint angle can be measured")
    return out


def run_problems(recordings: Iterable[tuple[str, bool]]) -> list[str]:
    """Why a full run (every Table II metric) cannot be made from these ``(kind, has_vicon)``
    recordings (empty when it can)."""
    recordings = list(recordings)
    out = []
    for kind, optical in TABLE_II_KINDS.items():
        have = [v for k, v in recordings if k == kind]
        if not have:
            out.append(f"the session has no {kind} recording")
        elif optical and not any(have):
            out.append(f"its {kind} recording has no VICON data")
    return out
