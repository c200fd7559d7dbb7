"""Joint angles by OpenSense: OpenSim's IMU placement and inverse kinematics on the subject's
hand model — the joint-angle method ``"opensense"`` (beyond the paper; what an OpenSim user tries
first).  Needs the optional ``opensim`` package (``pip install -e 'backend[opensim]'``);
:func:`handbench.export.require_opensim` says how to get it when it is absent.

Per recording and filter:

1. **Model**: :func:`handbench.export.osim.osim_xml` with ``free_root`` — the 16 segments and 20
   DoFs of the hand model (hinges, two-DoF MCPs and thumb CMC: the model's joint constraints), the
   hand free to turn about ground (:data:`~handbench.export.osim.ROOT_COORDINATES`).
2. **Ground**: every orientation is re-expressed in the hand's frame at the calibration pose
   (the first hand unit's mean orientation over the first :data:`CALIBRATION_S`), one fixed
   rotation of the earth frame, as OpenSense's ``sensor_to_opensim_rotations`` and heading
   correction are for a body model: the model's root is then at its default (0) at the start, and
   its Euler singularity (the middle rotation, about z, at ±90°) far from where the hand goes — in
   the simulated protocol the hand turns at most 85° from its start, the middle angle within
   −50…0°.
3. **Placement** (``IMUPlacer``, on one row: each sensor's mean orientation over the first
   :data:`CALIBRATION_S` — every handbench recording starts with the hand flat and still, and the
   placer reads the first row only; the mean keeps one sample's noise out).  The placer takes the
   model's default pose as the pose the subject holds in that row and sets each ``<sensor>_imu``
   frame's rotation so that the model, in that pose, reproduces the data.  Two choices of that
   pose (``placement``):

   * ``"anatomical"`` (the default): the pose handbench's anatomical calibration sees at the start
     — the relative decomposition (:func:`~handbench.kinematics.joints.imu_joint_angles`,
     ``"relative"``) of the calibrated orientations in the calibration window.  The orientations
     are those of the *calibrated* sensors (Kieliba et al. eqs. 4–6 have turned each sensor's axes
     into its segment's, from the anatomical calibration's own static pose and flexions), so the
     placer's offsets keep that sensor-to-segment alignment: they come out as the identity up to
     what the model's joints cannot represent (a segment's twist, a hinge's abduction) and the
     filter's start — within 1.9° on a simulated short-protocol subject (Madgwick, pointing) —
     and the angles are on the same zero as the other methods'.
   * ``"first_frames"``: OpenSense's own workflow — the default pose is the model's neutral one
     (all coordinates 0, the flat hand), so whatever the subject's "flat" hand really is at the
     start (fingers spread a few degrees, the thumb abducted 20°) becomes the zero of every angle
     (the placer's offsets: up to 27°, the thumb's, on the same subject).
     Measured against the simulator's truth this puts each DoF off by its start angle (docs/science.md),
     so it is not the default; it is what a user of OpenSense's GUI gets.
4. **IK**: OpenSim's ``InverseKinematicsSolver`` with an ``OrientationsReference`` (every sensor
   weighted 1) and no markers — what ``IMUInverseKinematicsTool`` runs, at its accuracy
   (:data:`ACCURACY`), assembled at the first frame and tracked frame by frame, in memory (the
   tool writes and re-reads files; the result is the tool's to the .mot's printed precision, 1e-6 rad:
   tested).  The coordinates
   are read in radians (OpenSim's internal unit); their names are handbench's DoFs, and the
   model's rotations are handbench's (abduction about x, then flexion about z: the exported
   model's fingertips agree with handbench's forward kinematics to 1e-12 m), so no sign changes.

Files: the model and the two ``.sto`` tables go into a private temporary folder (OpenSim's
readers take paths) that is removed afterwards; nothing else is written.

``stride`` > 1 solves every ``stride``-th frame (and the last) and interpolates the angles
linearly between them (docs/science.md: the measured effect).  A DoF whose proximal or distal
sensor is absent from the glove is NaN, as with the other methods.
"""

from __future__ import annotations

import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from handbench.kinematics.quaternion import quat_conj, quat_mul, quat_normalize

__all__ = ["opensense_joint_angles", "ACCURACY", "CALIBRATION_S", "PLACEMENTS", "placement_offsets"]

#: IMUInverseKinematicsTool's accuracy (OpenSim 4.6: fixed at 1e-4 in the tool)
ACCURACY = 1e-4
#: the calibration pose's length at the start of a recording (s): the flat hand
CALIBRATION_S = 0.25
#: the placer's calibration pose (module docstring); the first is the default
PLACEMENTS = ("anatomical", "first_frames")
#: the frames solved between two progress calls
_CHUNK = 500


def _mean_orientation(q: np.ndarray) -> np.ndarray:
    """The normalised sign-aligned mean of ``(S, n, 4)`` quaternions → ``(S, 4)`` (the chordal
    mean; exact to second order for orientations a few degrees apart)."""
    ref = q[:, :1]
    sign = np.where(np.sum(q * ref, axis=-1, keepdims=True) < 0.0, -1.0, 1.0)
    return quat_normalize(np.sum(q * sign, axis=1))


def _hand_unit(sensors, model) -> int:
    hand = model.segment_names.index("hand") if "hand" in model.segment_names else 0
    seg_of = dict(zip(model.sensor_names, model.sensor_segment))
    for i, s in enumerate(sensors):
        if seg_of.get(s) == hand:
            return i
    raise ValueError("OpenSense needs a sensor on the hand (H_IM, H_RL or H_T)")


def _write_quaternions(path: Path, t_s: np.ndarray, sensors, q: np.ndarray, rate_hz: float) -> None:
    from handbench.export.sto import write_sto

    write_sto(path, t_s, [f"{s}_imu" for s in sensors], q, rate_hz)


def placement_offsets(calibrated_model, sensors) -> dict[str, np.ndarray]:
    """Each ``<sensor>_imu`` frame's rotation in its parent after ``IMUPlacer`` (wxyz), for
    reporting how far the placer moved the anatomical calibration's alignment."""
    out = {}
    for s in sensors:
        f = calibrated_model.getComponent(f"/bodyset/{_body_path(calibrated_model, s)}/{s}_imu")
        qq = f.getOffsetTransform().R().convertRotationToQuaternion()
        out[s] = np.array([qq.get(0), qq.get(1), qq.get(2), qq.get(3)])
    return out


def _body_path(model, sensor: str) -> str:
    for i in range(model.getBodySet().getSize()):
        b = model.getBodySet().get(i)
        if b.hasComponent(f"{sensor}_imu"):
            return b.getName()
    raise KeyError(sensor)


def opensense_joint_angles(q: np.ndarray, sensors, model, t_s: np.ndarray, *, rate_hz: float | None = None,
                           stride: int = 1, accuracy: float = ACCURACY, calibration_s: float = CALIBRATION_S,
                           placement: str = "anatomical",
                           progress: Callable[[int, int], None] | None = None,
                           cancelled: Callable[[], bool] | None = None, keep: dict | None = None,
                           workdir: str | Path | None = None) -> np.ndarray:
    """Joint angles ``(N, 20)`` (rad, the model's DoF order) from segment→earth orientations
    ``q`` ``(S, N, 4)`` of ``sensors`` at times ``t_s`` (N,), by OpenSense (module docstring).

    ``progress(done, total)`` after each chunk of frames; ``cancelled()`` is asked between chunks
    (True: :class:`handbench.runner.Cancelled`).  ``keep``, a dict, receives ``"model"`` (the
    calibrated OpenSim model) and ``"ik_cpu_s"``.  ``workdir``: a folder to write the files into and
    leave there (``hand.osim``, ``calibration.sto``, ``orientations.sto`` — the IK's input, in the
    ground frame — and ``hand_placed.osim``, the placed model), e.g. to run OpenSim's own tools on
    them; by default a private temporary folder, removed."""
    from handbench.export.osim import write_osim
    from handbench.kinematics.joints import JOINT_CHAIN, imu_joint_angles
    from handbench.optional import require_opensim

    osim = require_opensim()
    q = np.asarray(q, dtype=np.float64)
    t_s = np.asarray(t_s, dtype=np.float64)
    sensors = list(sensors)
    n = t_s.shape[0]
    if q.shape != (len(sensors), n, 4):
        raise ValueError(f"orientations must be ({len(sensors)}, {n}, 4), got {q.shape}")
    if n < 2:
        raise ValueError("OpenSense needs at least two samples")
    if not np.all(np.diff(t_s) > 0):
        raise ValueError("the times must increase")
    if not np.all(np.isfinite(q)):
        raise ValueError("an orientation is not finite")
    stride = int(stride)
    if stride < 1:
        raise ValueError(f"stride must be ≥ 1, got {stride}")
    rate = float(rate_hz) if rate_hz else float((n - 1) / (t_s[-1] - t_s[0]))
    if placement not in PLACEMENTS:
        raise ValueError(f"placement must be one of {', '.join(PLACEMENTS)}, got {placement!r}")
    known = set(model.sensor_names)
    unknown = [s for s in sensors if s not in known]
    if unknown:
        raise ValueError(f"sensor(s) {', '.join(unknown)} are not on the hand model")

    # 2. the ground: the hand's frame at the calibration pose
    n_cal = max(1, min(n, int(round(calibration_s * rate))))
    cal = _mean_orientation(q[:, :n_cal])
    to_ground = quat_conj(cal[_hand_unit(sensors, model)])
    qg = quat_mul(to_ground, q)
    cal = quat_mul(to_ground, cal)

    pose = None
    if placement == "anatomical":  # the calibration pose as the anatomical calibration's frames see it
        rest = {s: model.segment_rest[model.sensor_segment[model.sensor_names.index(s)]] for s in sensors}
        rest = {s: r for s, r in rest.items() if abs(r[0]) < 1.0 - 1e-12}
        start = imu_joint_angles(cal[:, None], sensors, model.joint_names, "relative", rest)[0]
        pose = {name: float(v) for name, v in zip(model.joint_names, start) if np.isfinite(v)}

    frames = np.unique(np.r_[np.arange(0, n, stride), n - 1])
    joint_names = model.joint_names
    out = np.full((frames.shape[0], len(joint_names)), np.nan)
    t0 = time.thread_time()
    with tempfile.TemporaryDirectory(prefix="handbench-opensense-") as private:
        tmp = Path(workdir) if workdir is not None else Path(private)
        osim_path = write_osim(model, tmp / "hand.osim", name="handbench_hand_opensense", free_root=True,
                               default_pose=pose)
        _write_quaternions(tmp / "calibration.sto", t_s[:1], sensors, cal[:, None], rate)
        _write_quaternions(tmp / "orientations.sto", t_s[frames], sensors, qg[:, frames], rate / stride)

        # 3. placement
        osim.Logger.setLevelString("warn")
        placer = osim.IMUPlacer()
        placer.set_model_file(str(osim_path))
        placer.set_orientation_file_for_calibration(str(tmp / "calibration.sto"))
        placer.set_sensor_to_opensim_rotations(osim.Vec3(0.0, 0.0, 0.0))
        placer.run(False)
        calibrated = osim.Model(placer.getCalibratedModel())
        if workdir is not None:
            calibrated.printToXML(str(tmp / "hand_placed.osim"))

        # 4. inverse kinematics
        table = osim.TimeSeriesTableQuaternion(str(tmp / "orientations.sto"))
    rotations = osim.OpenSenseUtilities.convertQuaternionsToRotations(table)
    o_refs = osim.OrientationsReference(rotations)
    state = calibrated.initSystem()
    solver = osim.InverseKinematicsSolver(calibrated, osim.MarkersReference(), o_refs,
                                          osim.SimTKArrayCoordinateReference())
    solver.setAccuracy(float(accuracy))
    coords = calibrated.getCoordinateSet()
    present = [j for j, name in enumerate(joint_names)
               if all(s in sensors for s in JOINT_CHAIN[name])]
    handles = [coords.get(joint_names[j]) for j in present]
    times = list(o_refs.getTimes())
    state.setTime(times[0])
    solver.assemble(state)
    for first in range(0, len(times), _CHUNK):
        if cancelled is not None and cancelled():
            from handbench.runner import Cancelled

            raise Cancelled()
        for k in range(first, min(first + _CHUNK, len(times))):
            state.setTime(times[k])
            solver.track(state)
            out[k, present] = [c.getValue(state) for c in handles]
        if progress is not None:
            progress(min(first + _CHUNK, len(times)), len(times))
    if keep is not None:
        keep["model"] = calibrated
        keep["ik_cpu_s"] = time.thread_time() - t0
    if stride == 1:
        return out
    full = np.empty((n, len(joint_names)))
    idx = np.arange(n)
    for j in range(len(joint_names)):
        full[:, j] = np.interp(idx, frames, out[:, j])
    return full
