"""Anatomical (sensor-to-segment) calibration, Kieliba et al. §II.E.2 step 3, eqs. 4–6.

Segment frames (``shared/hand_model.json``): x dorsal, y distal, z radial = the flexion axis.

* eq. 4, ``e_x = g / ‖g‖``: the calibrated accelerometer while the hand lies flat (hand units and
  finger segments) and while the thumb lies on the table (thumb segments);
* eq. 5, ``e_z = ω / ‖ω‖``: the principal direction of the calibrated gyroscope during the
  flexions — the thumb's IP flexion for its distal phalanx, the fingers' MCP flexion for all three
  phalanges of each finger (PIP and DIP held straight turn with the MCP) — signed so that the
  first movement, a flexion, is positive;
* eq. 6, ``R^{SegSen} = [e_x, e_z × e_x, e_z]`` after making ``e_z`` orthogonal to ``e_x``
  (gravity is the sharper estimate; Gram–Schmidt keeps it).

The paper leaves open the z axes of the thumb's metacarpal and proximal phalanx and of the hand
units.  For the hand units handbench adds wrist flexions to the protocol (event ``wrist_flexion``:
the hand turns about its own z) and applies eq. 5 to them; without that movement, and for the
thumb, it uses the eight-shaped movement, during which the hand is rigid: the
same angular velocity is seen in every sensor's frame, so ``ω_a = R_ab ω_b`` gives each sensor's
orientation relative to the others (Kabsch/Wahba via SVD).  The thumb's MCP and IP joints are
hinges about z, so the thumb's three z axes coincide: ``z_TPRX = R z_TDST``, ``z_TMCP = R z_TPRX``.
A hand unit's z is the mean of its fingers' MCP axes mapped into its frame (index and middle for
``H_IM`` and ``H_T``, middle and ring for ``H_RL`` — the little finger rests most abducted); it is off by the fingers' resting abduction
(a few degrees), which the result reports.  The same relative orientations express the three
hand units in one frame.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from handbench.calibration.inertial import CalibrationDataError

__all__ = ["AnatomicalCalibration", "kabsch", "calibrate_anatomical"]

_HAND_FINGERS = {"H_IM": ("I", "M"), "H_T": ("I", "M"), "H_RL": ("M", "R")}


@dataclass(frozen=True)
class AnatomicalCalibration:
    sensors: tuple[str, ...]
    R_segment_sensor: np.ndarray  # (S, 3, 3): v_segment = R v_sensor
    z_source: tuple[str, ...]  # how each sensor's z axis was found
    z_orthogonality_deg: np.ndarray  # (S,) angle between the measured z and the x axis, minus 90°
    R_him_unit: dict  # hand unit → (3, 3) rotation taking its sensor frame to H_IM's sensor frame
    eight_residual_rad_s: dict  # hand unit → RMS of ω_HIM − R ω_unit during the eight-shaped movement
    warnings: tuple[str, ...]


def kabsch(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, float]:
    """Rotation ``R`` minimising ``Σ ‖a_i − R b_i‖²`` for ``(N, 3)`` vectors, and the RMS residual."""
    h = b.T @ a
    u, _, vt = np.linalg.svd(h)
    d = np.sign(np.linalg.det(vt.T @ u.T))
    r = vt.T @ np.diag([1.0, 1.0, d]) @ u.T
    res = a - b @ r.T
    return r, float(np.sqrt(np.mean(np.sum(res * res, axis=1))))


def _event(events, name):
    for e in events:
        if e.name == name:
            return e
    return None


def _axis_from_rotation(w: np.ndarray, min_rate: float, who: str, event: str) -> np.ndarray:
    moving = np.linalg.norm(w, axis=1) > min_rate
    if moving.sum() < 20:
        raise CalibrationDataError(f"{who}no flexion movement during '{event}': the gyroscope stays below "
                                   f"{np.degrees(min_rate):.0f} °/s")
    wm = w[moving]
    _, s, vt = np.linalg.svd(wm, full_matrices=False)
    z = vt[0]
    first = wm[: max(5, len(wm) // 20)]  # the first movement is a flexion: positive about z
    if np.sum(first @ z) < 0:
        z = -z
    if s[1] > 0.5 * s[0]:
        raise CalibrationDataError(f"{who}the movement during '{event}' is not a rotation about one axis "
                                   f"(second singular value {s[1] / s[0]:.2f} of the first)")
    return z


def calibrate_anatomical(sensors: list[str], t_s: np.ndarray, acc: np.ndarray, gyr: np.ndarray,
                         k: int, events) -> AnatomicalCalibration:
    """``acc`` (S, M, 3) and ``gyr`` (S, N, 3) already sensor-calibrated; ``t_s`` gyro times;
    ``events`` of the anatomical-calibration recording.  Raises :class:`CalibrationDataError`
    naming the missing movement or posture."""
    need = ("flat_hand", "thumb_on_table", "thumb_ip_flexion", "mcp_flexion", "eight_shape")
    ev = {n: _event(events, n) for n in need}
    missing = [n for n, e in ev.items() if e is None]
    if missing:
        raise CalibrationDataError(f"anatomical calibration: no event(s) {', '.join(missing)} in the recording")
    ta = t_s[::k][: acc.shape[1]]

    def sel(t, e, pad=0.2):
        return (t >= e.start_s + pad) & (t <= e.end_s - pad)

    # gyro bias now: the hand lies still at the start
    still = sel(t_s, ev["flat_hand"])
    gyr = gyr - gyr[:, still].mean(axis=1, keepdims=True)
    index = {s: i for i, s in enumerate(sensors)}
    n = len(sensors)
    x = np.empty((n, 3))
    for i, s in enumerate(sensors):
        e = ev["thumb_on_table"] if s.startswith("T_") else ev["flat_hand"]
        g = acc[i, sel(ta, e)].mean(axis=0)
        x[i] = g / np.linalg.norm(g)
    z = np.full((n, 3), np.nan)
    src = [""] * n
    warnings = []
    min_rate = np.radians(20.0)
    ip = sel(t_s, ev["thumb_ip_flexion"], 0.0)
    mcp = sel(t_s, ev["mcp_flexion"], 0.0)
    for i, s in enumerate(sensors):
        if s == "T_DST":
            z[i] = _axis_from_rotation(gyr[i, ip], min_rate, f"sensor {s}: ", "thumb_ip_flexion")
            src[i] = "eq. 5, thumb IP flexion"
        elif s[0] in "IMRL" and s[1] == "_":
            z[i] = _axis_from_rotation(gyr[i, mcp], min_rate, f"sensor {s}: ", "mcp_flexion")
            src[i] = "eq. 5, MCP flexion"
    eight = sel(t_s, ev["eight_shape"], 0.5)
    w8 = gyr[:, eight]
    if np.median(np.linalg.norm(w8, axis=-1)) < np.radians(20):
        raise CalibrationDataError("anatomical calibration: no eight-shaped movement (the hand units' gyroscopes "
                                   "stay below 20 °/s during 'eight_shape')")

    def rel(a, b):  # R taking sensor b's frame to sensor a's
        return kabsch(w8[index[a]], w8[index[b]])

    for s, frm in (("T_PRX", "T_DST"), ("T_MCP", "T_PRX")):
        if s in index and frm in index and np.all(np.isfinite(z[index[frm]])):
            r, _ = rel(s, frm)
            z[index[s]] = r @ z[index[frm]]
            src[index[s]] = f"z of {frm} through the eight-shaped movement (hinge)"
    wrist = _event(events, "wrist_flexion")
    for unit, fingers in _HAND_FINGERS.items():
        if unit not in index:
            continue
        if wrist is not None:
            z[index[unit]] = _axis_from_rotation(gyr[index[unit], sel(t_s, wrist, 0.0)], min_rate,
                                                 f"sensor {unit}: ", "wrist_flexion")
            src[index[unit]] = "eq. 5, wrist flexion"
            continue
        zs = []
        for f in fingers:
            if f"{f}_PRX" in index and np.all(np.isfinite(z[index[f"{f}_PRX"]])):
                r, _ = rel(unit, f"{f}_PRX")
                zs.append(r @ z[index[f"{f}_PRX"]])
        if zs:
            z[index[unit]] = np.mean(zs, axis=0)
            src[index[unit]] = f"mean MCP axis of {', '.join(fingers)} through the eight-shaped movement"
            warnings.append(f"{unit}: z from the fingers' MCP axes — off by their resting abduction (a few degrees)")
    r_seg = np.empty((n, 3, 3))
    orth = np.empty(n)
    for i, s in enumerate(sensors):
        if not np.all(np.isfinite(z[i])):
            raise CalibrationDataError(f"sensor {s}: no movement in the protocol gives its flexion axis")
        zn = z[i] / np.linalg.norm(z[i])
        orth[i] = abs(90.0 - np.degrees(np.arccos(np.clip(zn @ x[i], -1, 1))))
        zo = zn - (zn @ x[i]) * x[i]
        zo /= np.linalg.norm(zo)
        y = np.cross(zo, x[i])
        r_seg[i] = np.array([x[i], y, zo])  # rows: segment axes in sensor coordinates  (eq. 6, transposed)
    r_units, res_units = {}, {}
    for unit in ("H_RL", "H_T"):
        if unit in index and "H_IM" in index:
            r, res = rel("H_IM", unit)
            r_units[unit], res_units[unit] = r, res
    return AnatomicalCalibration(sensors=tuple(sensors), R_segment_sensor=r_seg, z_source=tuple(src),
                                 z_orthogonality_deg=orth, R_him_unit=r_units, eight_residual_rad_s=res_units,
                                 warnings=tuple(warnings))
