"""Simulated subjects and studies: the protocol's motion, the glove's readings and VICON's markers,
written as sessions in handbench's format with a truth file per recording.

Deterministic for a seed: subject ``i`` of seed ``s`` draws everything from
``numpy.random.default_rng([s, i])``, so subjects can be simulated in parallel and alone.  A
realism profile (:mod:`handbench.simulate.realism`) draws from its own generators beside that one:
``Realism.ideal()`` (the default) gives exactly the output of the simulator without it.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from handbench import __version__
from handbench.io.c3d import write_c3d
from handbench.io.session import FORMAT, VERSION
from handbench.io.session_write import write_glove_table, write_manifest
from handbench.kinematics.quaternion import quat_mul, quat_rotate
from handbench.model.hand import HandModel, load_hand_model
from handbench.simulate.glove import (
    EARTH_FIELD_UT,
    FULL_SCALE,
    SensorErrors,
    draw_sensor_errors,
    ideal_readings,
    measure,
    to_counts,
)
from handbench.simulate.motion import min_jerk
from handbench.simulate.protocol import RecordingMotion, build_protocol
from handbench.simulate.realism import (
    EFFECTS,
    Realism,
    SkinState,
    bias_change,
    calibration_offsets,
    draw_bias_change,
    draw_lab_dipole,
    draw_marker_offsets,
    effect_rng,
    glove_rows,
    hand_markers,
    hand_poses,
    lab_field,
    skin_state,
    vicon_artifacts,
)
from handbench.simulate.truth import save_truth
from handbench.simulate.vicon import ViconSetup, draw_vicon_setup, simulate_markers

__all__ = ["SimulatedRecording", "Subject", "draw_subject", "simulate_subject_recordings",
           "write_subject", "simulate_study"]

GYR_RATE_HZ = 200.0
ACC_RATE_HZ = 100.0
DECIMATION = 2
#: set-up time between two recordings of a session (s): the session's clock, for the gyro biases
#: that change after the bench calibration (realism)
BETWEEN_RECORDINGS_S = 60.0


@dataclass(frozen=True)
class Subject:
    id: str
    hand_length_m: float
    style_deg: np.ndarray  # (20,) pose style added to every posture
    heading_rad: float
    mount: np.ndarray  # (18, 4) sensor→segment rotations as mounted (nominal ⊗ a few degrees)
    frame_mount: np.ndarray  # (18, 4) sensor→calibration-frame rotations
    frame_position_m: np.ndarray  # (18, 3) sensor positions in the calibration frame
    errors: SensorErrors
    vicon: ViconSetup


@dataclass
class SimulatedRecording:
    motion: RecordingMotion
    q_world_sensor: np.ndarray  # (S, N, 4)
    ideal: dict[str, np.ndarray]
    measured: dict[str, np.ndarray]
    field_uT: np.ndarray  # (S, N, 3) in the earth frame
    markers_m: np.ndarray | None = None
    markers_truth_m: np.ndarray | None = None
    vicon_t_s: np.ndarray | None = None
    #: realism: the sensors' motion relative to the bones, the gyro-bias change added (S, N, 3),
    #: what was done to the markers (occlusions, label swaps) and the session time of sample 0
    skin: SkinState | None = None
    p_world_sensor: np.ndarray | None = None  # (S, N, 3) m
    gyr_bias_change: np.ndarray | None = None
    vicon_info: dict | None = None
    session_start_s: float = 0.0


def draw_subject(index: int, seed: int, model: HandModel | None = None, *,
                 gyro_bias_rw_deg: float = 0.005, first_subject: int = 1) -> tuple[Subject, np.random.Generator]:
    """Subject ``index`` of ``seed`` (its draws depend on those two only) and its generator; its id
    is ``S<first_subject + index>`` (so that a second study's subjects need not clash with a first's)."""
    rng = np.random.default_rng([seed, index])
    hl = float(np.clip(rng.normal(0.194, 0.011), 0.165, 0.225))  # paper: 19.4 ± 1.1 cm
    model = model or load_hand_model(hl)
    n = len(model.sensor_names)
    misalign = Rotation.from_rotvec(np.radians(rng.normal(0.0, 3.0, size=(n, 3)))).as_quat(scalar_first=True)
    mount = quat_mul(model.sensor_rotation, misalign)
    frame_mount = Rotation.from_rotvec(np.radians(rng.normal(0.0, 0.5, size=(n, 3)))).as_quat(scalar_first=True)
    grid = np.stack(np.meshgrid(np.arange(6), np.arange(3), indexing="ij"), -1).reshape(-1, 2)[:n]
    frame_pos = np.column_stack([grid[:, 0] * 0.03 - 0.075, grid[:, 1] * 0.03 - 0.03, np.zeros(n)])
    subject = Subject(id=f"S{index + first_subject:02d}", hand_length_m=hl, style_deg=rng.normal(0.0, 3.0, size=20),
                      heading_rad=float(rng.uniform(-np.pi, np.pi)), mount=mount, frame_mount=frame_mount,
                      frame_position_m=frame_pos, errors=draw_sensor_errors(n, rng, gyro_bias_rw_deg=gyro_bias_rw_deg), vicon=draw_vicon_setup(rng))
    return subject, rng


def _hammer_field(model: HandModel, motion: RecordingMotion, p_ws: np.ndarray) -> np.ndarray:
    """Field (µT, earth frame) of the hammer head held in the hand: a dipole 10 cm palmar of the
    hand units, faded in and out over one second around each power grasp."""
    s, n, _ = p_ws.shape
    out = np.zeros((s, n, 3))
    if not motion.disturbance:
        return out
    strength = np.zeros(n)
    t = motion.t_s
    for t0, t1 in motion.disturbance:
        strength = np.maximum(strength, min_jerk((t - (t0 - 1.0)) / 1.0) * min_jerk(((t1 + 1.0) - t) / 1.0))
    sel = strength > 0
    hl = model.hand_length_m
    pos = motion.p_world_body_m[sel] + quat_rotate(motion.q_world_body[sel], [-0.5 * hl, 0.3 * hl, 0.0])
    moment = quat_rotate(motion.q_world_body[sel], [0.0, 0.0, 0.02])  # A·m², along the handle
    r = p_ws[:, sel] - pos[None]
    d = np.linalg.norm(r, axis=-1, keepdims=True)
    rh = r / d
    b_tesla = 1e-7 * (3 * np.sum(moment * rh, axis=-1, keepdims=True) * rh - moment) / d ** 3
    out[:, sel] = b_tesla * 1e6 * strength[sel][None, :, None]
    return out


def simulate_subject_recordings(index: int, seed: int, protocol: str = "full", *, gyro_bias_rw_deg: float = 0.005,
                                realism: Realism | None = None, first_subject: int = 1
                                ) -> tuple[Subject, HandModel, list[SimulatedRecording]]:
    """Everything about one simulated subject, in memory.  ``realism``: the profile (default ideal)."""
    real = realism or Realism()
    subject, rng = draw_subject(index, seed, gyro_bias_rw_deg=gyro_bias_rw_deg, first_subject=first_subject)
    model = load_hand_model(subject.hand_length_m)
    rr = None if real.is_ideal else {e: effect_rng(seed, index, e) for e in EFFECTS}
    calib = calibration_offsets(model, real, rr["calibration_posture"]) if rr else None
    motions = build_protocol(model, rng=rng, protocol=protocol, rate_hz=GYR_RATE_HZ,
                             style_deg=subject.style_deg, heading_rad=subject.heading_rad, calib_offsets_rad=calib)
    marker_offset = draw_marker_offsets(model, real, rr["marker_offset"]) if rr else None
    rest = next(m for m in motions if m.joint_angles_rad is not None).p_world_body_m[0]
    dipole = draw_lab_dipole(real, rr["mag_disturbance"], rest) if rr else None
    change = draw_bias_change(len(model.sensor_names), real, rr["gyro_bias_change"]) if rr else None
    starts = np.cumsum([0.0] + [m.t_s[-1] + 1.0 / GYR_RATE_HZ + BETWEEN_RECORDINGS_S for m in motions[:-1]])
    glove_on = next(s for s, m in zip(starts, motions) if m.joint_angles_rad is not None)
    out = []
    bias = None
    for m, start in zip(motions, starts):
        skin = None
        if m.joint_angles_rad is None:  # sensors in the calibration frame
            q_ws = quat_mul(m.q_world_body[None], subject.frame_mount[:, None])
            p_ws = m.p_world_body_m[None] + quat_rotate(m.q_world_body[None], subject.frame_position_m[:, None])
        else:
            if rr:
                skin = skin_state(model, m.joint_angles_rad, m.t_s, real, rr["skin_motion"], marker_offset_m=marker_offset)
            if skin is None:
                q_hs, p_hs = model.sensor_poses(m.joint_angles_rad, subject.mount)  # (N, S, ·)
            else:
                q_hs, p_hs = hand_poses(model, m.joint_angles_rad, subject.mount, skin)
            q_hs = np.swapaxes(q_hs, 0, 1)
            p_hs = np.swapaxes(p_hs, 0, 1)
            q_ws = quat_mul(m.q_world_body[None], q_hs)
            p_ws = m.p_world_body_m[None] + quat_rotate(m.q_world_body[None], p_hs)
        field = EARTH_FIELD_UT + _hammer_field(model, m, p_ws)
        if dipole is not None:
            field = field + lab_field(p_ws, dipole)
        ideal = ideal_readings(q_ws, p_ws, GYR_RATE_HZ, DECIMATION, field)
        meas = measure(ideal, subject.errors, GYR_RATE_HZ, DECIMATION, rng, bias_start=bias)
        bias = meas["gyr_bias"][:, -1]  # the random walk goes on; the warming is added on top
        rec = SimulatedRecording(motion=m, q_world_sensor=q_ws, ideal=ideal, measured=meas, field_uT=field, skin=skin,
                                 p_world_sensor=p_ws, session_start_s=float(start))
        if change is not None and m.joint_angles_rad is not None:
            add = bias_change(change, start - glove_on + m.t_s, real.gyro_bias_change_tau_s)
            meas["gyr"] = meas["gyr"] + add
            meas["gyr_bias"] = meas["gyr_bias"] + add
            rec.gyr_bias_change = add
        if m.has_vicon:
            in_hand = None
            if skin is not None:
                def in_hand(tg, a, skin=skin):
                    return hand_markers(model, a, subject.mount, skin.at(tg))
            rec.markers_m, rec.markers_truth_m, rec.vicon_t_s = simulate_markers(
                model, subject.mount, m.t_s, m.joint_angles_rad, m.q_world_body, m.p_world_body_m,
                subject.vicon, rng, markers_in_hand=in_hand)
            if rr:
                rec.markers_m, rec.vicon_info = vicon_artifacts(model, rec.markers_m, rec.vicon_t_s, subject.vicon.rate_hz,
                                                                m.events, real, rr["occlusion"], rr["vicon_noise"])
        out.append(rec)
    return subject, model, out


def write_subject(out_dir: str | Path, index: int, seed: int, protocol: str = "full",
                  fmt: str = "parquet", gyro_bias_rw_deg: float = 0.005, realism: Realism | None = None,
                  first_subject: int = 1) -> Path:
    """Simulate subject ``index`` and write ``out_dir/<id>/`` (session) with ``truth/`` inside.
    ``gyro_bias_rw_deg``: the gyro-bias random walk (°/s/√s; MPU-9150-like by default);
    ``realism``: the profile (default ideal; a non-ideal one is recorded in the provenance)."""
    real = realism or Realism()
    subject, model, recs = simulate_subject_recordings(index, seed, protocol, gyro_bias_rw_deg=gyro_bias_rw_deg,
                                                       realism=real, first_subject=first_subject)
    rng_loss, rng_jitter = effect_rng(seed, index, "packet_loss"), effect_rng(seed, index, "timestamp_jitter")
    root = Path(out_dir) / subject.id
    for sub in ("glove", "vicon", "truth"):
        (root / sub).mkdir(parents=True, exist_ok=True)
    sensors = list(model.sensor_names)
    mags = list(model.magnetometer_sensors)
    has = model.sensor_has_mag
    entries = []
    for rec in recs:
        m = rec.motion
        gfile = f"glove/{m.id}.{fmt}"
        counts = {q: to_counts(rec.measured[q], q) for q in ("gyr", "acc", "mag")}
        rows, jitter = glove_rows(m.t_s.shape[0], real, rng_loss, rng_jitter, 1.0 / GYR_RATE_HZ)
        write_glove_table(root / gfile, m.t_s, sensors, mags, counts["gyr"], counts["acc"], counts["mag"], DECIMATION,
                          written_rows=rows, t_jitter_s=jitter)
        vfile = None
        if rec.markers_m is not None:
            vfile = f"vicon/{m.id}.c3d"
            write_c3d(root / vfile, list(model.marker_names), rec.markers_m, subject.vicon.rate_hz)
        entries.append({"id": m.id, "kind": m.kind, "glove": gfile, "vicon": vfile, "events": m.events})
        truth = {
            "t_s": m.t_s,
            "q_world_body": m.q_world_body,
            "p_world_body_m": m.p_world_body_m,
            "sensor_in_frame": np.array(m.joint_angles_rad is None),
            "gyr_bias_rad_s_10hz": rec.measured["gyr_bias"][:, ::20].astype(np.float32),
            "mount_wxyz": subject.mount, "frame_mount_wxyz": subject.frame_mount,
            "frame_position_m": subject.frame_position_m,
            "earth_field_uT": EARTH_FIELD_UT, "hand_length_m": np.array(subject.hand_length_m),
            "vicon_clock_offset_s": np.array(subject.vicon.clock_offset_s),
            "vicon_clock_drift": np.array(subject.vicon.clock_drift),
            "vicon_lab_yaw_rad": np.array(subject.vicon.lab_yaw_rad),
            "vicon_lab_origin_m": subject.vicon.lab_origin_m,
            "sensor_has_mag": has,
            **subject.errors.as_arrays(),
        }
        if m.joint_angles_rad is not None:
            truth["joint_angles_rad"] = m.joint_angles_rad
        if m.disturbance:
            truth["mag_disturbance_s"] = np.array(m.disturbance)
        if not real.is_ideal:
            truth.update(_realism_truth(rec, rows, jitter))
        save_truth(root / "truth" / f"{m.id}.npz", truth,
                   packed=("q_world_body", "p_world_body_m", "joint_angles_rad"))
    manifest = {
        "format": FORMAT, "version": VERSION,
        "subject": {"id": subject.id, "hand_length_m": round(subject.hand_length_m, 4), "handedness": "right"},
        "glove": {"sensors": sensors, "magnetometers": mags, "gyr_rate_hz": GYR_RATE_HZ,
                  "acc_rate_hz": ACC_RATE_HZ, "units": FULL_SCALE},
        "vicon": {"rate_hz": subject.vicon.rate_hz},
        "recordings": entries,
        "provenance": {"generator": f"handbench {__version__} simulate", "seed": seed, "subject_index": index,
                       "protocol": protocol},
    }
    if not real.is_ideal:  # an ideal session's manifest stays as it was (no key: ideal)
        manifest["provenance"]["realism"] = real.provenance()
    write_manifest(root / "session.json", manifest)
    return root


def _realism_truth(rec: SimulatedRecording, rows, jitter) -> dict:
    """What the realism did to one recording, for its truth file (10 Hz where it is a series)."""
    out: dict = {"realism_session_start_s": np.array(rec.session_start_s)}
    if rec.skin is not None:
        out["realism_skin_rotvec_rad_10hz"] = rec.skin.rotvec[::20].astype(np.float32)
        out["realism_skin_slide_m_10hz"] = rec.skin.slide_m[::20].astype(np.float32)
        out["realism_palm_arch_rad_10hz"] = rec.skin.arch_rad[::20].astype(np.float32)
        out["realism_marker_offset_m"] = rec.skin.marker_offset_m
    if rec.gyr_bias_change is not None:
        out["realism_gyr_bias_change_rad_s_10hz"] = rec.gyr_bias_change[:, ::20].astype(np.float32)
    if rows is not None:
        out["realism_glove_rows"] = rows.astype(np.int32)
    if jitter is not None:
        out["realism_timestamp_jitter_s"] = jitter.astype(np.float32)
    for k, v in (rec.vicon_info or {}).items():
        out["realism_" + k] = np.argwhere(v).astype(np.int32) if k == "vicon_label_swapped" else v
    return out


def _write_one(args):
    return str(write_subject(*args))


def simulate_study(out_dir: str | Path, n_subjects: int, seed: int, protocol: str = "full",
                   fmt: str = "parquet", workers: int | None = None,
                   progress: Callable[[str], None] | None = None, *, gyro_bias_rw_deg: float = 0.005,
                   realism: Realism | None = None, first_subject: int = 1) -> list[Path]:
    """Write ``n_subjects`` sessions, in parallel processes; identical output for any ``workers``.
    ``realism``: the simulator's profile (:mod:`handbench.simulate.realism`; default ideal);
    ``first_subject``: the first subject's number (ids ``S<first>``, ``S<first + 1>`` …; the data
    are the seed's whatever it is)."""
    if not (isinstance(first_subject, int) and 1 <= first_subject <= 9999 - n_subjects):
        raise ValueError(f"--first-subject must be a whole number from 1 to {9999 - n_subjects}, got {first_subject!r}")
    if not 1 <= n_subjects <= 200:
        raise ValueError(f"--subjects must be from 1 to 200, got {n_subjects}")
    if protocol not in ("full", "short"):
        raise ValueError(f"--protocol must be full or short, got {protocol!r}")
    if fmt not in ("parquet", "csv"):
        raise ValueError(f"--format must be parquet or csv, got {fmt!r}")
    Path(out_dir).mkdir(parents=True, exist_ok=True)
    if not 0.0 <= gyro_bias_rw_deg <= 1.0:
        raise ValueError(f"the gyro-bias random walk must be 0 to 1 °/s/√s, got {gyro_bias_rw_deg}")
    jobs = [(str(out_dir), i, seed, protocol, fmt, gyro_bias_rw_deg, realism, first_subject) for i in range(n_subjects)]
    from handbench.executor import LocalExecutor

    workers = workers or min(n_subjects, max(1, math.floor(__import__("os").cpu_count() or 1)))
    ex = LocalExecutor(workers)  # the batch seam (handbench.executor); one process: in this one
    try:
        done = ex.map(_write_one, jobs, progress=(lambda k: progress(f"S{first_subject + k - 1:02d}")) if progress else None)
    finally:
        ex.close()
    paths = [Path(p) for p in done]
    return paths
