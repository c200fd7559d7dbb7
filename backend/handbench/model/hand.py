"""The 20-DoF right-hand model of Kieliba et al. (§II.A, Table I) as data, and its forward
kinematics (vectorised numpy; time or any batch shape leading).

The model lives in ``shared/hand_model.json`` (read by backend and frontend).  Its ``frames``
field states the conventions: segment frames x dorsal, y distal, z radial (the frame of the
paper's anatomical calibration, eqs. 4–6), flexion about +z, abduction about +x, lengths in units
of hand length.  :func:`load_hand_model` scales them to a subject's hand length in metres.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from handbench.kinematics.quaternion import quat_from_axis_angle, quat_mul, quat_rotate

__all__ = ["HandModel", "load_hand_model", "default_model_path"]


def default_model_path() -> Path:
    """``$HANDBENCH_HAND_MODEL`` if set, else the package's copy of ``shared/hand_model.json``
    (:mod:`handbench.data`: present in a checkout and in an installed wheel alike)."""
    from importlib.resources import files

    env = os.environ.get("HANDBENCH_HAND_MODEL")
    if env:
        return Path(env)
    return Path(str(files("handbench.data") / "hand_model.json"))


@dataclass(frozen=True)
class Joint:
    name: str
    segment: str
    axis: str  # "x" (abduction) or "z" (flexion)
    min_rad: float
    max_rad: float


@dataclass(frozen=True)
class HandModel:
    """A hand model scaled to ``hand_length_m``.

    Attributes: ``segment_names`` (tree order, parents first), ``joint_names`` (the 20 DoFs, the
    order of every angle vector), ``sensor_names`` (18), ``marker_names`` (40) and the geometry
    arrays in metres / unit quaternions (sensor→segment, ``wxyz``).
    """

    name: str
    hand_length_m: float
    segment_names: tuple[str, ...]
    segment_parent: tuple[int, ...]  # -1 for the root
    segment_offset_m: np.ndarray  # (n_seg, 3) joint position in the parent frame
    segment_rest: np.ndarray  # (n_seg, 4) rest rotation in the parent frame
    segment_length_m: np.ndarray  # (n_seg,)
    joints: tuple[Joint, ...]
    sensor_names: tuple[str, ...]
    sensor_segment: tuple[int, ...]
    sensor_position_m: np.ndarray  # (n_sensors, 3) in the segment frame
    sensor_rotation: np.ndarray  # (n_sensors, 4) nominal sensor→segment rotation
    sensor_has_mag: np.ndarray  # (n_sensors,) bool
    marker_names: tuple[str, ...]
    marker_sensor: tuple[int, ...]  # -1: fixed to a segment directly
    marker_segment: tuple[int, ...]
    marker_position_m: np.ndarray  # (n_markers, 3) in the sensor frame (or the segment frame)

    @property
    def joint_names(self) -> tuple[str, ...]:
        return tuple(j.name for j in self.joints)

    @property
    def joint_limits_rad(self) -> np.ndarray:
        """``(20, 2)`` lower and upper physiological limits."""
        return np.array([[j.min_rad, j.max_rad] for j in self.joints])

    @property
    def magnetometer_sensors(self) -> tuple[str, ...]:
        return tuple(n for n, m in zip(self.sensor_names, self.sensor_has_mag) if m)

    def joint_index(self, name: str) -> int:
        try:
            return self.joint_names.index(name)
        except ValueError:
            raise ValueError(f"unknown joint {name!r}") from None

    def forward_kinematics(self, angles_rad: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Segment poses in the hand frame from joint angles ``(..., 20)`` (rad).

        Returns ``(q_hand_segment (..., n_seg, 4), p_hand_segment_m (..., n_seg, 3))``: each
        segment frame's orientation and origin (its proximal joint) in the hand frame.
        """
        a = np.asarray(angles_rad, dtype=np.float64)
        if a.shape[-1] != len(self.joints):
            raise ValueError(f"angles must have {len(self.joints)} columns (one per DoF), got {a.shape[-1]}")
        batch = a.shape[:-1]
        n_seg = len(self.segment_names)
        q = np.empty(batch + (n_seg, 4))
        p = np.empty(batch + (n_seg, 3))
        ex = np.array([1.0, 0.0, 0.0])
        ez = np.array([0.0, 0.0, 1.0])
        by_segment: dict[int, dict[str, int]] = {}
        for ji, j in enumerate(self.joints):
            by_segment.setdefault(self.segment_names.index(j.segment), {})[j.axis] = ji
        for si in range(n_seg):
            local = np.broadcast_to(self.segment_rest[si], batch + (4,))
            axes = by_segment.get(si, {})
            if "x" in axes:  # abduction first, then flexion
                local = quat_mul(local, quat_from_axis_angle(ex, a[..., axes["x"]]))
            if "z" in axes:
                local = quat_mul(local, quat_from_axis_angle(ez, a[..., axes["z"]]))
            parent = self.segment_parent[si]
            if parent < 0:
                q[..., si, :] = local
                p[..., si, :] = self.segment_offset_m[si]
            else:
                q[..., si, :] = quat_mul(q[..., parent, :], local)
                p[..., si, :] = p[..., parent, :] + quat_rotate(q[..., parent, :], self.segment_offset_m[si])
        return q, p

    def sensor_poses(self, angles_rad: np.ndarray, mount: np.ndarray | None = None
                     ) -> tuple[np.ndarray, np.ndarray]:
        """Sensor orientations (sensor→hand) and positions (m) in the hand frame, ``(..., 18, ·)``.

        ``mount`` ``(18, 4)`` replaces the nominal sensor→segment rotations (e.g. a subject's
        slightly misaligned sensors)."""
        return self._sensor_poses(*self.forward_kinematics(angles_rad), mount)

    def _sensor_poses(self, qs: np.ndarray, ps: np.ndarray, mount: np.ndarray | None):
        """:meth:`sensor_poses` from the segments' poses (:meth:`forward_kinematics`)."""
        seg = np.asarray(self.sensor_segment)
        rot = self.sensor_rotation if mount is None else np.asarray(mount, dtype=np.float64)
        q_seg = qs[..., seg, :]
        q = quat_mul(q_seg, rot)
        pos = ps[..., seg, :] + quat_rotate(q_seg, self.sensor_position_m)
        return q, pos

    def marker_positions(self, angles_rad: np.ndarray, mount: np.ndarray | None = None) -> np.ndarray:
        """Marker positions (m) in the hand frame, ``(..., 40, 3)``; markers sit on their sensor."""
        qs, ps = self.forward_kinematics(angles_rad)
        q_sen, p_sen = self._sensor_poses(qs, ps, mount)  # the segments' poses once, for both
        out = np.empty(q_sen.shape[:-2] + (len(self.marker_names), 3))
        for k, s in enumerate(self.marker_sensor):  # marker by marker: no gathered copies of the poses
            q, p = (q_sen[..., s, :], p_sen[..., s, :]) if s >= 0 else \
                (qs[..., self.marker_segment[k], :], ps[..., self.marker_segment[k], :])
            np.add(p, quat_rotate(q, self.marker_position_m[k]), out=out[..., k, :])
        return out


@lru_cache(maxsize=8)
def _read(path: str) -> dict:
    with open(path, encoding="utf-8") as f:
        return json.load(f)


def _rot_xyz_deg(v) -> np.ndarray:
    return Rotation.from_euler("XYZ", v, degrees=True).as_quat(scalar_first=True)


def load_hand_model(hand_length_m: float = 0.194, path: str | Path | None = None) -> HandModel:
    """Read the model and scale it to ``hand_length_m`` (default: the paper's mean, 19.4 cm)."""
    if not (isinstance(hand_length_m, (int, float)) and 0.10 <= hand_length_m <= 0.30):
        raise ValueError(f"hand_length_m must be between 0.10 and 0.30 m, got {hand_length_m!r}")
    doc = _read(str(path or default_model_path()))
    hl = float(hand_length_m)
    seg_names = tuple(s["name"] for s in doc["segments"])
    parent = tuple(-1 if s["parent"] is None else seg_names.index(s["parent"]) for s in doc["segments"])
    offset = np.array([s.get("offset", [0, 0, 0]) for s in doc["segments"]], dtype=float) * hl
    rest = np.array([_rot_xyz_deg(s.get("rest_xyz_deg", [0, 0, 0])) for s in doc["segments"]])
    length = np.array([s["length"] for s in doc["segments"]], dtype=float) * hl
    joints = tuple(Joint(j["name"], j["segment"], j["axis"], np.radians(j["min_deg"]), np.radians(j["max_deg"]))
                   for j in doc["joints"])
    sen = doc["sensors"]
    sen_names = tuple(s["name"] for s in sen)
    mk = doc["markers"]
    return HandModel(
        name=doc["name"], hand_length_m=hl, segment_names=seg_names, segment_parent=parent,
        segment_offset_m=offset, segment_rest=rest, segment_length_m=length, joints=joints,
        sensor_names=sen_names, sensor_segment=tuple(seg_names.index(s["segment"]) for s in sen),
        sensor_position_m=np.array([s["position"] for s in sen], dtype=float) * hl,
        sensor_rotation=np.array([_rot_xyz_deg(s.get("rotation_xyz_deg", [0, 0, 0])) for s in sen]),
        sensor_has_mag=np.array([bool(s["magnetometer"]) for s in sen]),
        marker_names=tuple(m["name"] for m in mk),
        marker_sensor=tuple(-1 if m.get("sensor") is None else sen_names.index(m["sensor"]) for m in mk),
        marker_segment=tuple(seg_names.index(m["segment"]) if m.get("sensor") is None
                             else seg_names.index(sen[sen_names.index(m["sensor"])]["segment"]) for m in mk),
        marker_position_m=np.array([m["position"] for m in mk], dtype=float) * hl,
    )
