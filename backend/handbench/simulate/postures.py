"""Hand postures of the protocol as joint-angle vectors (degrees, the hand model's DoF order).

DoF order (``shared/hand_model.json``): for I, M, R, L: MCP flexion, MCP abduction, PIP, DIP;
then thumb CMC flexion, CMC abduction, MCP, IP.  Values are plausible adult postures chosen for
the simulator (the paper gives none); DIP follows PIP by the classic ≈ 2/3 coupling.
"""

from __future__ import annotations

import numpy as np

__all__ = ["POSTURES", "posture", "GRASP_HAND_ROTATION_DEG"]


def _fingers(mcp, pip, dip=None, abd=(5.0, 0.0, -3.0, -8.0)):
    """Same flexion for the four fingers unless tuples are given; ``dip`` defaults to 2/3 PIP."""
    def per(v):
        return v if isinstance(v, tuple) else (v, v, v, v)
    mcp, pip = per(mcp), per(pip)
    dip = per(dip) if dip is not None else tuple(2.0 / 3.0 * p for p in pip)
    out = []
    for i in range(4):
        out += [mcp[i], abd[i], pip[i], dip[i]]
    return out


def _p(fingers, thumb):
    return np.array(fingers + list(thumb), dtype=np.float64)


POSTURES: dict[str, np.ndarray] = {
    "flat": _p(_fingers(0.0, 0.0, 0.0), (0.0, 30.0, 5.0, 5.0)),  # thumb in abduction
    "thumb_on_table": _p(_fingers(5.0, 5.0), (0.0, 30.0, 0.0, 0.0)),
    "thumb_ip_flexed": _p(_fingers(0.0, 0.0, 0.0), (0.0, 30.0, 5.0, 60.0)),
    "mcp_flexed": _p(_fingers(60.0, 0.0, 0.0), (0.0, 30.0, 5.0, 5.0)),
    "mold_flexed": _p(_fingers(60.0, 70.0), (20.0, 20.0, 30.0, 30.0)),
    "clenched": _p(_fingers(80.0, 95.0, 60.0, abd=(2.0, 0.0, -2.0, -4.0)), (35.0, 10.0, 45.0, 40.0)),
    "released": _p(_fingers(15.0, 20.0), (10.0, 25.0, 10.0, 10.0)),
    "book": _p(_fingers(30.0, 10.0, 5.0), (15.0, 35.0, 10.0, 10.0)),
    "pencil": _p(_fingers((40.0, 45.0, 60.0, 65.0), (45.0, 50.0, 70.0, 75.0)), (25.0, 30.0, 20.0, 20.0)),
    "open_hand": _p(_fingers(0.0, 0.0, 0.0, abd=(12.0, 0.0, -8.0, -15.0)), (0.0, 45.0, 0.0, 0.0)),
    "hook_bag": _p(_fingers(10.0, 80.0, 50.0), (10.0, 15.0, 10.0, 10.0)),
    "pinch_pin": _p(_fingers((45.0, 50.0, 50.0, 50.0), (50.0, 60.0, 60.0, 60.0)), (30.0, 35.0, 25.0, 25.0)),
    "spherical_ball": _p(_fingers(35.0, 45.0, 30.0, abd=(8.0, 0.0, -6.0, -12.0)), (30.0, 40.0, 20.0, 20.0)),
    "credit_card": _p(_fingers((30.0, 35.0, 45.0, 50.0), (35.0, 40.0, 55.0, 60.0)), (20.0, 25.0, 10.0, 15.0)),
    "power_hammer": _p(_fingers(75.0, 85.0, 50.0, abd=(0.0, 0.0, -2.0, -4.0)), (35.0, 20.0, 40.0, 30.0)),
    "lateral_key": _p(_fingers((50.0, 70.0, 70.0, 70.0), (70.0, 85.0, 85.0, 85.0)), (10.0, 10.0, 20.0, 15.0)),
    "cylindrical_glass": _p(_fingers(35.0, 45.0, 25.0), (30.0, 40.0, 15.0, 15.0)),
    "pointing": _p([20.0, 0.0, 0.0, 0.0] + _fingers(80.0, 95.0, 60.0)[4:], (30.0, 10.0, 40.0, 30.0)),
}

#: Hand orientation while holding each object, as an x-y-z rotation vector (deg) applied to the
#: palm-down hand (x dorsal, y distal, z radial): e.g. the glass is held with the hand on its side.
GRASP_HAND_ROTATION_DEG = {
    "book": (0.0, 60.0, 0.0), "pencil": (0.0, 20.0, 0.0), "open_hand": (0.0, 0.0, 0.0),
    "hook_bag": (0.0, 0.0, -50.0), "pinch_pin": (0.0, 15.0, 0.0), "spherical_ball": (0.0, 10.0, 0.0),
    "credit_card": (0.0, 30.0, 0.0), "power_hammer": (0.0, 75.0, 0.0), "lateral_key": (0.0, 45.0, 0.0),
    "cylindrical_glass": (0.0, 85.0, 0.0),
}


def posture(name: str) -> np.ndarray:
    """Joint angles in radians of a named posture."""
    return np.radians(POSTURES[name])
