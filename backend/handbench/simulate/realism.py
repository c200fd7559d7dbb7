"""A realistic simulator profile (issue #16.4): what a real glove + VICON session has that the
ideal simulation leaves out, each effect with its size, its source or reasoning, and a switch.

:class:`Realism` has one field per size (SI units or degrees as named).  ``Realism()`` /
:meth:`Realism.ideal` is everything off — the simulator's output is then bit for bit what it was
before this module existed; :meth:`Realism.paper` is the profile meant to resemble Kieliba et al.'s
sessions; :meth:`Realism.without` turns named effects (:data:`EFFECTS`) off again.

The effects, and where they act:

* ``skin_motion`` — the sensor (and the markers on it: the paper put them on the housings, so the
  two systems share it) rotates and slides relative to its bone, growing with the flexion of the
  joint proximal to the segment, plus a part that differs at every hold.  Truth keeps the bone.
* ``marker_offset`` — each marker stuck a little off its nominal place on the housing.
* ``calibration_posture`` — the anatomical calibration's "flat" hand is not flat and its
  thumb-on-table posture is not the model's.
* ``palm_arch`` — the ring/little hand unit (and those fingers' metacarpals) cups relative to the
  index/middle one as the ring and little fingers close.
* ``gyro_bias_change`` — the gyro biases move after the bench calibration as the sensors warm on
  the hand.
* ``mag_disturbance`` — a static magnetic disturbance in the lab (the table's steel, the floor),
  with its gradient over the hand.
* ``packet_loss`` — glove rows dropped (in short bursts) and some duplicated, in the written table.
* ``timestamp_jitter`` — the written time column jittered.
* ``occlusion`` — ring/little (and thumb) markers hidden for whole grasp holds.
* ``vicon_noise`` — VICON's slow marker fluctuations and label swaps, on top of the white noise
  the ideal simulation already has; the paper's Butterworth (the pipeline's) is what removes them.

Every random draw of an effect comes from its own generator, ``default_rng([seed, subject, 164,
k])`` (``k`` the effect's place in :data:`EFFECTS`): the subject's own stream is untouched, and
turning one effect off does not change another's draws.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field, fields

import numpy as np
from scipy.spatial.transform import Rotation

from handbench.kinematics.quaternion import quat_mul, quat_rotate
from handbench.model.hand import HandModel
from handbench.simulate.effects import EFFECTS

__all__ = [
    "EFFECTS",
    "Realism",
    "SkinState",
    "bias_change",
    "calibration_offsets",
    "effect_rng",
    "glove_rows",
    "hand_markers",
    "hand_poses",
    "lab_field",
    "parse_without",
    "skin_state",
    "vicon_artifacts",
]

_STREAM = 164  # issue #16 item 4: the realism draws' own stream, beside the subject's


@dataclass(frozen=True)
class Realism:
    """Sizes of the realism effects; zero is off.  ``name`` says which profile this is."""

    name: str = "ideal"

    # --- skin_motion ----------------------------------------------------------------------------
    #: the sensor turns less than its bone about the flexion axis by this fraction of the flexion
    #: of the joint proximal to it (rad/rad).  Metcalf et al. 2020 (Ann. Biomed. Eng. 48:1551,
    #: CT of the fingers with markers in extension, mid- and full flexion): marker-based vs bone
    #: joint-angle changes regress with slopes 0.980 (PIP) and 0.892 (DIP), i.e. 2-11 % less.
    skin_rotation_per_flexion: float = 0.0
    #: SD of the part that differs at every hold (the skin settles differently each time), as a
    #: fraction of the flexion (rad/rad; a slowly varying random factor, correlation time
    #: ``skin_scatter_tau_s``).  Metcalf et al. 2020: marker-vs-bone RMSE below 4° up to full
    #: flexion; 0.03 gives 2.9° SD at a 95° PIP.
    skin_scatter_per_flexion: float = 0.0
    skin_scatter_tau_s: float = 3.0
    #: the housing slides proximally along its segment by this much per radian of that flexion
    #: (m/rad).  Reasoning: the dorsal skin over a finger joint stretches by about the joint's
    #: dorsal radius (≈ 5-8 mm) per radian; a sensor taped a centimetre beyond follows part of it.
    skin_slide_m_per_rad: float = 0.0

    # --- marker_offset --------------------------------------------------------------------------
    #: SD per axis of each marker's placement error in its housing's top plane (sensor y and z,
    #: m).  Reasoning: 4 mm hemispheres stuck by hand on a ≈ 15 × 20 mm housing land within about
    #: a millimetre of the intended spot; two finger markers are only ≈ 10 mm apart, so 1 mm
    #: tilts a segment's marker vector by several degrees (before the flat-hand baseline).
    marker_offset_m: float = 0.0

    # --- calibration_posture --------------------------------------------------------------------
    #: SD of each finger flexion DoF (MCP, PIP, DIP) away from straight in the anatomical
    #: calibration's flat hand (deg; clipped at the joint limits, so PIP/DIP only flex).
    #: Reasoning: fingers lying "flat" on a table rest a few degrees off straight and are placed
    #: differently each time; the glove's zero is this posture, VICON's the grasps' flat phases.
    calib_finger_sd_deg: float = 0.0
    #: SD of each thumb DoF away from the model's postures in the flat hand and in the
    #: thumb-on-table hold (deg).  Reasoning: the thumb's CMC is hard to place (it has no flat
    #: reference); the hold's hand orientation is the one the model's posture would need.
    calib_thumb_sd_deg: float = 0.0

    # --- palm_arch ------------------------------------------------------------------------------
    #: the ring/little hand unit and those fingers' metacarpals cup (turn about the hand's long
    #: axis, palmar) by this much with the ring and little MCPs at 90° (deg, proportional below).
    #: Reasoning/literature: the 4th and 5th carpometacarpal joints flex by roughly 10° and
    #: 20° in a full grip (the paper's reason for two hand frames, §II.E.1); the unit spans both.
    palm_arch_deg: float = 0.0

    # --- gyro_bias_change -----------------------------------------------------------------------
    #: SD per axis of how far each gyro bias moves after the bench calibration once the glove is
    #: on the hand (deg/s), reached with time constant ``gyro_bias_change_tau_s`` from putting it
    #: on.  MPU-9150 product specification: ZRO variation over temperature ±20 °/s from -40 to
    #: +85 °C (≤ 0.16 °/s/°C); typical parts a fraction of that, ≈ 0.02-0.05 °/s/°C; the sensors,
    #: warmed 5 min in the frame (paper §II.E.2), warm a further ≈ 5 °C towards skin temperature.
    gyro_bias_change_deg_s: float = 0.0
    gyro_bias_change_tau_s: float = 180.0

    # --- mag_disturbance ------------------------------------------------------------------------
    #: field of a static dipole ``mag_disturbance_depth_m`` below the hand's rest position (the
    #: table's steel frame, the floor), its size at that position (µT; its direction random).
    #: de Vries et al. 2009 (Gait & Posture 29:535, magnetic distortion in motion labs): field
    #: direction and size vary by several degrees / µT over a lab, most near floor and furniture.
    #: 4 µT is ≈ 5° of the 49 µT earth field; the dipole's gradient (3B/d) varies it by
    #: ≈ 2 µT across the hand and when the hand is lifted.
    mag_disturbance_uT: float = 0.0
    mag_disturbance_depth_m: float = 0.5

    # --- packet_loss ----------------------------------------------------------------------------
    #: fraction of glove rows lost, in bursts of mean length ``packet_burst_rows`` (geometric).
    #: Reasoning: wireless body-worn IMU links commonly lose 0.1-2 % of packets, in bursts.
    packet_loss: float = 0.0
    packet_burst_rows: float = 2.0
    #: fraction of rows written twice (a retransmitted packet).
    duplicate_rows: float = 0.0

    # --- timestamp_jitter -----------------------------------------------------------------------
    #: SD of the written timestamps around the nominal grid (s; clipped at ±3.5 SD).  Reasoning:
    #: host-side time stamping over USB/Bluetooth jitters by up to ≈ 1 ms (USB frames are 1 ms).
    timestamp_jitter_s: float = 0.0

    # --- occlusion ------------------------------------------------------------------------------
    #: probability per grasp trial that the ring's, and independently the little finger's,
    #: intermediate and distal markers are hidden for the whole hold (paper §II.E.3: "in case of
    #: some subjects and grasps, optical data of the ring and/or little finger was also missing").
    occlusion_ring_little: float = 0.0
    #: the same for the bag and hammer grasps, which the paper excluded for marker visibility.
    occlusion_excluded_grasps: float = 0.0
    #: probability per grasp trial that the thumb's proximal and distal markers are hidden
    #: (the paper did not analyse the thumb optically for limited visibility).
    occlusion_thumb: float = 0.0

    # --- vicon_noise ----------------------------------------------------------------------------
    #: SD per axis of a slow marker fluctuation (first-order Gauss-Markov, correlation time
    #: ``vicon_fluctuation_tau_s``; m) beside the ideal simulation's 0.2 mm white noise — what the
    #: paper's low-pass was for ("fluctuations of the markers and high-frequency drift", §II.B.2).
    #: Reasoning: 4 mm markers seen by 6 cameras, each camera's centroid switching in and out.
    vicon_fluctuation_m: float = 0.0
    vicon_fluctuation_tau_s: float = 0.2
    #: label swaps of the two markers of one finger housing (10 mm apart: auto-labelling confuses
    #: them), per housing per minute, each lasting 2-8 frames.
    vicon_label_swaps_per_min: float = 0.0

    # ---------------------------------------------------------------------------------------------
    @classmethod
    def ideal(cls) -> Realism:
        return cls()

    @classmethod
    def paper(cls) -> Realism:
        return cls(name="paper", skin_rotation_per_flexion=0.05, skin_scatter_per_flexion=0.03,
                   skin_slide_m_per_rad=0.002, marker_offset_m=1.0e-3, calib_finger_sd_deg=3.0,
                   calib_thumb_sd_deg=5.0, palm_arch_deg=10.0, gyro_bias_change_deg_s=0.2,
                   mag_disturbance_uT=4.0, packet_loss=0.01, duplicate_rows=0.002, timestamp_jitter_s=0.3e-3,
                   occlusion_ring_little=0.1, occlusion_excluded_grasps=0.6, occlusion_thumb=0.5,
                   vicon_fluctuation_m=0.3e-3, vicon_label_swaps_per_min=0.2)

    @classmethod
    def named(cls, name: str) -> Realism:
        if name not in PROFILES:
            raise ValueError(f"realism profile must be one of {', '.join(PROFILES)}, got {name!r}")
        return getattr(cls, name)()

    def without(self, *effects: str) -> Realism:
        """This profile with the named effects (:data:`EFFECTS`) off."""
        off: dict[str, object] = {}
        for e in effects:
            if e not in EFFECTS:
                raise ValueError(f"unknown realism effect {e!r}; the effects are {', '.join(EFFECTS)}")
            off.update({f: _DEFAULT[f] for f in EFFECTS[e]})
        if not effects:
            return self
        return dataclasses.replace(self, name=f"{self.name} without {','.join(effects)}", **off)

    def only(self, *effects: str) -> Realism:
        """This profile with every effect but the named ones off."""
        return self.without(*[e for e in EFFECTS if e not in effects])

    def on(self, effect: str) -> bool:
        return any(getattr(self, f) != _DEFAULT[f] for f in EFFECTS[effect] if f in _SIZES)

    @property
    def is_ideal(self) -> bool:
        return not any(self.on(e) for e in EFFECTS)

    def provenance(self) -> dict:
        """The profile's name and every field, for a session manifest."""
        return {f.name: getattr(self, f.name) for f in fields(self)}

    @classmethod
    def from_provenance(cls, doc: dict) -> Realism:
        names = {f.name for f in fields(cls)}
        return cls(**{k: v for k, v in doc.items() if k in names})


PROFILES = ("ideal", "paper")
_DEFAULT = {f.name: f.default for f in fields(Realism)}
_SIZES = frozenset(f for fs in EFFECTS.values() for f in fs
                   if not f.endswith(("_tau_s", "_depth_m", "_burst_rows")))


def parse_without(text: str | None) -> tuple[str, ...]:
    """``"skin_motion,packet_loss"`` → the effect names (checked)."""
    if not text:
        return ()
    out = tuple(x.strip() for x in text.split(",") if x.strip())
    for e in out:
        if e not in EFFECTS:
            raise ValueError(f"unknown realism effect {e!r}; the effects are {', '.join(EFFECTS)}")
    return out


def effect_rng(seed: int, index: int, effect: str) -> np.random.Generator:
    """The generator of one effect's draws for subject ``index`` of ``seed``."""
    return np.random.default_rng([seed, index, _STREAM, list(EFFECTS).index(effect)])


def _ou(rng: np.random.Generator, n: int, shape: tuple[int, ...], dt: float, tau: float) -> np.ndarray:
    """A stationary unit-variance first-order Gauss-Markov process, ``(n, *shape)``."""
    from scipy.signal import lfilter  # here: scipy.signal takes ~1 s to import, and an ideal profile needs none

    a = math.exp(-dt / tau)
    w = rng.standard_normal((n,) + shape)
    zi = (a * rng.standard_normal(shape))[None]
    y, _ = lfilter([math.sqrt(1.0 - a * a)], [1.0, -a], w, axis=0, zi=zi)
    return y


# ------------------------------------------------------------------------------------------------
# calibration posture
# ------------------------------------------------------------------------------------------------

def calibration_offsets(model: HandModel, real: Realism, rng: np.random.Generator) -> np.ndarray | None:
    """``(2, 20)`` rad: offsets of the anatomical calibration's flat hand (row 0) and
    thumb-on-table posture (row 1), or None when the effect is off."""
    if not real.on("calibration_posture"):
        return None
    names = model.joint_names
    finger_flex = np.array([n[0] in "IMRL" and not n.endswith("_abd") for n in names])
    thumb = np.array([n.startswith("T_") for n in names])
    out = np.zeros((2, len(names)))
    draw = rng.standard_normal((2, len(names)))
    out[0, finger_flex] = math.radians(real.calib_finger_sd_deg) * draw[0, finger_flex]
    out[0, thumb] = math.radians(real.calib_thumb_sd_deg) * draw[0, thumb]
    out[1, thumb] = math.radians(real.calib_thumb_sd_deg) * draw[1, thumb]
    return out


# ------------------------------------------------------------------------------------------------
# skin motion and palm arch: where the sensors are on the moving hand
# ------------------------------------------------------------------------------------------------

@dataclass
class SkinState:
    """Sensor motion relative to the bone, per glove sample: ``rotvec`` (N, S, 3) the sensor's
    extra rotation in its segment frame, ``slide_m`` (N, S) along the segment's y, ``arch_rad``
    (N,) the ring/little unit's cupping, and the per-marker placement errors ``marker_offset_m``
    (M, 3) in the sensor frame."""

    rotvec: np.ndarray
    slide_m: np.ndarray
    arch_rad: np.ndarray
    marker_offset_m: np.ndarray
    t_s: np.ndarray = field(repr=False, default_factory=lambda: np.zeros(0))

    def at(self, t: np.ndarray) -> SkinState:
        """The state at other instants (linear interpolation: it changes smoothly)."""
        def lerp(x):
            flat = x.reshape(x.shape[0], -1)
            return np.column_stack([np.interp(t, self.t_s, flat[:, j]) for j in range(flat.shape[1])]
                                   ).reshape((t.shape[0],) + x.shape[1:])
        return SkinState(lerp(self.rotvec), lerp(self.slide_m), np.interp(t, self.t_s, self.arch_rad),
                         self.marker_offset_m, t)


def _sensor_flexion_dof(model: HandModel) -> np.ndarray:
    """Per sensor, the flexion DoF of the joint at its segment's proximal end (-1: none)."""
    by_seg = {j.segment: i for i, j in enumerate(model.joints) if j.axis == "z"}
    return np.array([by_seg.get(model.segment_names[si], -1) for si in model.sensor_segment])


def _rl_sensors(model: HandModel) -> np.ndarray:
    return np.array([n == "H_RL" or n[0] in "RL" and n[1] == "_" for n in model.sensor_names])


def skin_state(model: HandModel, angles: np.ndarray, t_s: np.ndarray, real: Realism,
               rng_skin: np.random.Generator, rng_arch: np.random.Generator | None = None,
               marker_offset_m: np.ndarray | None = None) -> SkinState | None:
    """The recording's :class:`SkinState` (None when skin motion, arch and marker offsets are
    all off).  ``marker_offset_m`` (M, 3): the subject's, drawn once (:func:`draw_marker_offsets`)."""
    if not (real.on("skin_motion") or real.on("palm_arch") or real.on("marker_offset")):
        return None
    n, s = angles.shape[0], len(model.sensor_names)
    rotvec = np.zeros((n, s, 3))
    slide = np.zeros((n, s))
    dof = _sensor_flexion_dof(model)
    has = dof >= 0
    theta = np.where(has[None], angles[:, np.maximum(dof, 0)], 0.0)  # (N, S)
    if real.on("skin_motion"):
        dt = float(t_s[1] - t_s[0]) if n > 1 else 0.005
        u = _ou(rng_skin, n, (s,), dt, real.skin_scatter_tau_s)
        rotvec[..., 2] = (-real.skin_rotation_per_flexion + real.skin_scatter_per_flexion * u) * theta
        slide = -real.skin_slide_m_per_rad * theta
    arch = np.zeros(n)
    if real.on("palm_arch"):
        close = np.clip((angles[:, model.joint_index("R_MCP_flex")] + angles[:, model.joint_index("L_MCP_flex")])
                        / 2.0 / (math.pi / 2.0), 0.0, 1.0)
        arch = math.radians(real.palm_arch_deg) * close
    off = np.zeros((len(model.marker_names), 3)) if marker_offset_m is None else marker_offset_m
    return SkinState(rotvec, slide, arch, off, np.asarray(t_s, dtype=np.float64))


def draw_marker_offsets(model: HandModel, real: Realism, rng: np.random.Generator) -> np.ndarray:
    """Each marker's placement error (M, 3) in its sensor frame: in the housing's top plane (y, z)."""
    out = np.zeros((len(model.marker_names), 3))
    if real.on("marker_offset"):
        on_sensor = np.asarray(model.marker_sensor) >= 0
        out[on_sensor, 1:] = rng.normal(0.0, real.marker_offset_m, size=(int(on_sensor.sum()), 2))
    return out


def _arch_pivot(model: HandModel) -> tuple[np.ndarray, np.ndarray]:
    """The axis the ring/little side cups about: the hand's y, between the middle and ring rays."""
    zm = model.segment_offset_m[model.segment_names.index("M_PRX"), 2]
    zr = model.segment_offset_m[model.segment_names.index("R_PRX"), 2]
    return np.array([0.0, 0.0, 0.5 * (zm + zr)]), np.array([0.0, 1.0, 0.0])


def _arch_rotation(arch_rad: np.ndarray) -> np.ndarray:
    """(N, 4) the cupping rotation about +y (the ulnar side turns palmar, -x)."""
    half = 0.5 * np.asarray(arch_rad)
    return np.stack([np.cos(half), np.zeros_like(half), np.sin(half), np.zeros_like(half)], axis=-1)


def hand_poses(model: HandModel, angles: np.ndarray, mount: np.ndarray, state: SkinState
               ) -> tuple[np.ndarray, np.ndarray]:
    """Sensor orientations (sensor→hand) and positions in the hand frame ``(N, S, ·)`` with the
    skin motion and the palm arch of ``state``; the bones follow ``angles`` exactly."""
    qs, ps = model.forward_kinematics(angles)
    seg = np.asarray(model.sensor_segment)
    q_seg, p_seg = qs[:, seg], ps[:, seg]
    delta = Rotation.from_rotvec(state.rotvec.reshape(-1, 3)).as_quat(scalar_first=True).reshape(state.rotvec.shape[:-1] + (4,))
    q = quat_mul(quat_mul(q_seg, delta), np.asarray(mount, dtype=np.float64)[None])
    local = model.sensor_position_m[None] + state.slide_m[..., None] * np.array([0.0, 1.0, 0.0])
    p = p_seg + quat_rotate(q_seg, local)
    if np.any(state.arch_rad != 0.0):
        rl = _rl_sensors(model)
        pivot, _ = _arch_pivot(model)
        a = _arch_rotation(state.arch_rad)[:, None]
        q[:, rl] = quat_mul(a, q[:, rl])
        p[:, rl] = pivot + quat_rotate(a, p[:, rl] - pivot)
    return q, p


def hand_markers(model: HandModel, angles: np.ndarray, mount: np.ndarray, state: SkinState) -> np.ndarray:
    """Marker positions ``(N, 40, 3)`` in the hand frame: on their (moved) sensors, displaced by the
    placement errors; the markers fixed to a segment (SU) on it."""
    q_sen, p_sen = hand_poses(model, angles, mount, state)
    ms = np.asarray(model.marker_sensor)
    on = ms >= 0
    out = np.empty((angles.shape[0], len(model.marker_names), 3))
    local = model.marker_position_m[on] + state.marker_offset_m[on]
    out[:, on] = p_sen[:, ms[on]] + quat_rotate(q_sen[:, ms[on]], local)
    if (~on).any():
        qs, ps = model.forward_kinematics(angles)
        seg = np.asarray(model.marker_segment)[~on]
        out[:, ~on] = ps[:, seg] + quat_rotate(qs[:, seg], model.marker_position_m[~on])
    return out


# ------------------------------------------------------------------------------------------------
# the lab's magnetic field
# ------------------------------------------------------------------------------------------------

def draw_lab_dipole(real: Realism, rng: np.random.Generator, p_rest: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """``(position m, moment A·m²)`` of the lab's disturbing dipole, or None when off: below the
    hand's rest position ``p_rest`` (a few cm aside), moment in a random direction, sized so that
    its field there is ``mag_disturbance_uT``."""
    if not real.on("mag_disturbance"):
        return None
    pos = np.asarray(p_rest, dtype=np.float64) + np.r_[rng.normal(0.0, 0.05, 2), -real.mag_disturbance_depth_m]
    u = rng.standard_normal(3)
    u /= np.linalg.norm(u)
    unit = _dipole_uT(np.asarray(p_rest, dtype=np.float64)[None], pos, u)[0]
    return pos, u * real.mag_disturbance_uT / np.linalg.norm(unit)


def _dipole_uT(p: np.ndarray, pos: np.ndarray, moment: np.ndarray) -> np.ndarray:
    r = p - pos
    d = np.linalg.norm(r, axis=-1, keepdims=True)
    rh = r / d
    return 1e-7 * (3 * np.sum(moment * rh, axis=-1, keepdims=True) * rh - moment) / d ** 3 * 1e6


def lab_field(p_ws: np.ndarray, dipole: tuple[np.ndarray, np.ndarray] | None) -> np.ndarray:
    """The disturbance (µT, earth frame) at sensor positions ``p_ws`` (S, N, 3)."""
    if dipole is None:
        return np.zeros_like(p_ws)
    return _dipole_uT(p_ws, *dipole)


# ------------------------------------------------------------------------------------------------
# gyro bias after the bench calibration
# ------------------------------------------------------------------------------------------------

def draw_bias_change(n_sensors: int, real: Realism, rng: np.random.Generator) -> np.ndarray | None:
    """Each gyro's final bias change (S, 3) rad/s, or None when off."""
    if not real.on("gyro_bias_change"):
        return None
    return math.radians(real.gyro_bias_change_deg_s) * rng.standard_normal((n_sensors, 3))


def bias_change(change: np.ndarray, t_on_s: np.ndarray, tau_s: float) -> np.ndarray:
    """(S, N, 3): the change reached ``t_on_s`` (N,) after the glove was put on."""
    ramp = 1.0 - np.exp(-np.maximum(t_on_s, 0.0) / tau_s)
    return change[:, None, :] * ramp[None, :, None]


# ------------------------------------------------------------------------------------------------
# the written glove table
# ------------------------------------------------------------------------------------------------

def glove_rows(n: int, real: Realism, rng_loss: np.random.Generator, rng_jitter: np.random.Generator,
               dt_s: float) -> tuple[np.ndarray | None, np.ndarray | None]:
    """``(rows, jitter_s)``: the table rows to write (in order; a duplicated row twice, a lost one
    not at all; the first and last always) and each written row's timestamp error, or None for
    what is off."""
    rows = None
    if real.on("packet_loss"):
        keep = np.ones(n, bool)
        if real.packet_loss > 0:
            mean = max(1.0, real.packet_burst_rows)
            starts = rng_loss.random(n) < real.packet_loss / mean
            lengths = rng_loss.geometric(1.0 / mean, size=n)
            idx = np.flatnonzero(starts)
            if idx.size:
                # a burst hides `length` rows from its start: a cumulative count of open bursts
                delta = np.zeros(n + 1, np.int64)
                np.add.at(delta, idx, 1)
                np.add.at(delta, np.minimum(idx + lengths[idx], n), -1)
                keep &= np.cumsum(delta[:n]) == 0
        keep[0] = keep[-1] = True
        rows = np.flatnonzero(keep)
        dup = rng_loss.random(rows.size) < real.duplicate_rows
        dup[-1] = False
        rows = np.repeat(rows, 1 + dup.astype(np.int64))
    jitter = None
    if real.on("timestamp_jitter"):
        m = n if rows is None else rows.size
        sd = real.timestamp_jitter_s
        jitter = np.clip(rng_jitter.normal(0.0, sd, m), -3.5 * sd, 3.5 * sd)
        jitter = np.clip(jitter, -0.3 * dt_s, 0.3 * dt_s)
    return rows, jitter


# ------------------------------------------------------------------------------------------------
# VICON: occlusions in the grasps, fluctuations, label swaps
# ------------------------------------------------------------------------------------------------

_EXCLUDED = ("hook_bag", "power_hammer")


def occlusion_plan(events: list[dict], real: Realism, rng: np.random.Generator) -> list[tuple[float, float, str]]:
    """``(start_s, end_s, digit)`` glove-time windows where a digit's markers are hidden: per grasp
    trial, ring and little each with their probability (higher in the excluded grasps), the thumb
    with its own."""
    out = []
    if not real.on("occlusion"):
        return out
    grasps = [e for e in events if e.get("name") == "grasp"]
    u = rng.random((len(grasps), 3))
    for e, (ur, ul, ut) in zip(grasps, u):
        p = real.occlusion_excluded_grasps if e.get("label") in _EXCLUDED else real.occlusion_ring_little
        for digit, x, prob in (("R", ur, p), ("L", ul, p), ("T", ut, real.occlusion_thumb)):
            if x < prob:
                out.append((e["start_s"] - 0.3, e["end_s"] + 0.3, digit))
    return out


def occluded_markers(model: HandModel, digit: str) -> list[int]:
    """The markers a hidden digit loses: the fingers' intermediate and distal housings, the thumb's
    proximal and distal ones."""
    segs = ("PRX", "DST") if digit == "T" else ("INT", "DST")
    return [model.marker_names.index(f"{digit}_{s}_{i}") for s in segs for i in (1, 2)]


def vicon_artifacts(model: HandModel, markers: np.ndarray, tg: np.ndarray, rate_hz: float, events: list[dict],
                    real: Realism, rng_occ: np.random.Generator, rng_noise: np.random.Generator
                    ) -> tuple[np.ndarray, dict]:
    """The markers (F, M, 3, lab frame, NaN gaps) with the occlusions and VICON's slow fluctuations
    and label swaps; and what was done (for the truth file)."""
    out = markers.copy()
    info: dict = {}
    f, m, _ = out.shape
    if real.on("vicon_noise"):
        if real.vicon_fluctuation_m > 0:
            out += real.vicon_fluctuation_m * _ou(rng_noise, f, (m, 3), 1.0 / rate_hz, real.vicon_fluctuation_tau_s)
        if real.vicon_label_swaps_per_min > 0:
            pairs = [(model.marker_names.index(f"{s}_1"), model.marker_names.index(f"{s}_2"))
                     for s in model.sensor_names if f"{s}_1" in model.marker_names and f"{s}_3" not in model.marker_names]
            pairs = np.array(pairs)
            lam = real.vicon_label_swaps_per_min * f / rate_hz / 60.0
            counts = rng_noise.poisson(lam, size=len(pairs))
            k = np.repeat(np.arange(len(pairs)), counts)
            starts = rng_noise.integers(0, max(1, f - 8), size=k.size)
            lengths = rng_noise.integers(2, 9, size=k.size)
            swapped = np.zeros((f, len(pairs)), bool)
            if k.size:
                frames = starts[:, None] + np.arange(8)[None]
                ok = np.arange(8)[None] < lengths[:, None]
                swapped[frames[ok], np.broadcast_to(k[:, None], frames.shape)[ok]] = True
            a, b = pairs[:, 0], pairs[:, 1]
            pa, pb = out[:, a].copy(), out[:, b].copy()
            out[:, a] = np.where(swapped[..., None], pb, pa)
            out[:, b] = np.where(swapped[..., None], pa, pb)
            info["vicon_label_swapped"] = swapped
            info["vicon_label_pairs"] = pairs
    plan = occlusion_plan(events, real, rng_occ)
    if plan:
        hidden = np.zeros((f, m), bool)
        for t0, t1, digit in plan:
            sel = (tg >= t0) & (tg <= t1)
            hidden[np.ix_(sel, occluded_markers(model, digit))] = True
        out[hidden] = np.nan
        info["occlusion_windows_s"] = np.array([(a, b) for a, b, _ in plan])
        info["occlusion_digits"] = np.array([d for _, _, d in plan])
    return out, info
