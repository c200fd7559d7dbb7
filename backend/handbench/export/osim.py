"""An OpenSim model (``.osim``, OpenSim 4 XML) of a subject's hand, generated from handbench's hand
model (``shared/hand_model.json`` through :func:`handbench.model.load_hand_model`).

Written as XML here — writing needs no OpenSim; the tests read it back with ``opensim.Model`` and
check that it puts every fingertip and marker where :meth:`HandModel.forward_kinematics` does.

The model: the 16 segments as bodies (the root ``hand`` welded to ground, ground = the hand frame:
x dorsal, y distal, z radial); one joint per finger segment, in the segment's parent at the
model's ``offset`` and ``rest_xyz_deg`` (OpenSim's offset-frame ``orientation`` is a body-fixed
x-y-z sequence, as the model's rest rotation); the 20 DoFs as coordinates named as the model's
joints (= the ``.mot`` columns), rotations about the segment's x (abduction) and then its z
(flexion) — a ``CustomJoint`` whose ``SpatialTransform`` applies ``rotation1, rotation2,
rotation3`` each about the frame the previous ones left (body-fixed), the order of the model's
forward kinematics; the range of each coordinate the model's limits (radians, as OpenSim stores
them), not clamped (an estimate outside the physiological range is shown as it is).  Markers: the
40 handbench markers at their nominal places and a ``<digit>_tip`` marker at each distal segment's
end; one ``<sensor>_imu`` frame per glove sensor (OpenSense's naming) at the sensor's place, with
the segment's axes — the exported ``.sto`` orientations are those of the calibrated sensors,
which carry their segment's axes.  Mass and inertia are nominal (uniform rods of water
density: the model is for kinematics, where they do not enter).

OpenSim's file format: https://opensimconfluence.atlassian.net/wiki/spaces/OpenSim/pages/53089972
("OpenSim Models"), and the XML OpenSim 4 writes (``Version="40000"``).
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from handbench.kinematics.quaternion import quat_rotate
from handbench.model.hand import HandModel

__all__ = ["osim_xml", "write_osim", "ROOT_COORDINATES", "fingertip_names", "marker_locations", "tip_locations"]

_RADIUS_M = {"hand": 0.025}  # nominal rod radius per segment (fingers 8 mm)
_DENSITY = 1000.0  # kg/m³: water, nominal


def _vec(v) -> str:
    return " ".join(repr(float(x)) for x in v)


def _sub(parent: ET.Element, tag: str, text: str | None = None, **attrs) -> ET.Element:
    e = ET.SubElement(parent, tag, {k: str(v) for k, v in attrs.items()})
    if text is not None:
        e.text = text
    return e


def _distal_segments(model: HandModel) -> list[int]:
    """Segments that are nobody's parent (the five distal phalanges), in model order."""
    parents = set(model.segment_parent)
    return [i for i in range(len(model.segment_names)) if i not in parents]


def fingertip_names(model: HandModel) -> list[str]:
    """``I_tip``, ``M_tip``, … (the digit letter of each distal segment)."""
    return [f"{model.segment_names[i].split('_')[0]}_tip" for i in _distal_segments(model)]


def tip_locations(model: HandModel) -> dict[str, tuple[str, np.ndarray]]:
    """Each fingertip marker's segment and place in it (m): the distal segment's end, ``(0, L, 0)``."""
    return {name: (model.segment_names[i], np.array([0.0, model.segment_length_m[i], 0.0]))
            for name, i in zip(fingertip_names(model), _distal_segments(model))}


def marker_locations(model: HandModel) -> dict[str, tuple[str, np.ndarray]]:
    """Each handbench marker's segment and place in the segment frame (m), with the sensors at
    their nominal mounting (as :meth:`HandModel.marker_positions` with ``mount=None``)."""
    out = {}
    for k, name in enumerate(model.marker_names):
        s = model.marker_sensor[k]
        if s >= 0:
            p = model.sensor_position_m[s] + quat_rotate(model.sensor_rotation[s], model.marker_position_m[k])
        else:
            p = model.marker_position_m[k]
        out[name] = (model.segment_names[model.marker_segment[k]], np.asarray(p, dtype=np.float64))
    return out


def _euler_xyz(q_wxyz: np.ndarray) -> np.ndarray:
    """Body-fixed x-y-z angles (rad) of a rotation: OpenSim's offset-frame ``orientation``."""
    return Rotation.from_quat(q_wxyz, scalar_first=True).as_euler("XYZ")


def _body(bodies: ET.Element, name: str, length: float) -> ET.Element:
    r = _RADIUS_M.get(name, 0.008)
    m = _DENSITY * math.pi * r * r * length
    ixx = m * (3 * r * r + length * length) / 12.0
    b = _sub(bodies, "Body", name=name)
    _sub(b, "mass", repr(m))
    _sub(b, "mass_center", _vec([0.0, length / 2.0, 0.0]))
    _sub(b, "inertia", _vec([ixx, m * r * r / 2.0, ixx, 0.0, 0.0, 0.0]))
    return b


def _offset_frame(parent: ET.Element, name: str, socket_parent: str, translation, orientation) -> ET.Element:
    f = _sub(parent, "PhysicalOffsetFrame", name=name)
    _sub(f, "socket_parent", socket_parent)
    _sub(f, "translation", _vec(translation))
    _sub(f, "orientation", _vec(orientation))
    return f


def _transform_axis(st: ET.Element, name: str, axis, coordinate: str | None) -> None:
    ta = _sub(st, "TransformAxis", name=name)
    _sub(ta, "coordinates", coordinate or "")
    _sub(ta, "axis", _vec(axis))
    fn = _sub(ta, "function")
    if coordinate:
        _sub(_sub(fn, "LinearFunction", name="function"), "coefficients", "1 0")
    else:
        _sub(_sub(fn, "Constant", name="function"), "value", "0")


#: the free root's coordinates (:func:`osim_xml` with ``free_root``): the hand's orientation in
#: ground, body-fixed rotations about its x (dorsal), then z (radial), then y (distal)
ROOT_COORDINATES = (("hand_rot_x", (1, 0, 0)), ("hand_rot_z", (0, 0, 1)), ("hand_rot_y", (0, 1, 0)))


def osim_xml(model: HandModel, *, name: str | None = None, free_root: bool = False,
             default_pose: dict[str, float] | None = None) -> str:
    """The model as OpenSim 4 XML text.

    ``free_root``: the variant OpenSense's IK tracks orientations with — the hand turns freely
    about ground (:data:`ROOT_COORDINATES`; its position stays fixed, orientations do not see
    it) instead of being welded to it, and each hand unit's sensor has a frame named as the
    sensor (``H_IM``, …; identity in the hand), which is where ``IMUPlacer`` looks for the body
    of an ``<name>_imu`` column (a body named as the sensor; the finger sensors are named as
    their segments).  The exported model is the welded one: ground = the hand frame.
    ``default_pose``: coordinate → default value (rad; the others 0, the flat hand)."""
    root = ET.Element("OpenSimDocument", Version="40000")
    m = _sub(root, "Model", name=name or f"handbench_hand_{model.hand_length_m:.4f}m")
    _sub(m, "credits", f"generated by handbench from its hand model '{model.name}', scaled to a hand length of "
                       f"{model.hand_length_m:.4f} m")
    _sub(m, "publications", "Kieliba et al., Comparison of three hand pose reconstruction algorithms using inertial and "
                            "magnetic measurement units (Table I); Buchholz, Armstrong & Goldstein 1992 (segment lengths)")
    _sub(m, "length_units", "meters")
    _sub(m, "force_units", "N")
    _sub(m, "gravity", _vec([0.0, -9.80665, 0.0]))
    _sub(m, "Ground", name="ground")
    bodies = _sub(_sub(m, "BodySet", name="bodyset"), "objects")
    joints = _sub(_sub(m, "JointSet", name="jointset"), "objects")
    markers = _sub(_sub(m, "MarkerSet", name="markerset"), "objects")

    by_segment: dict[int, dict[str, object]] = {}
    for j in model.joints:
        by_segment.setdefault(model.segment_names.index(j.segment), {})[j.axis] = j
    sensors_on: dict[int, list[int]] = {}
    for k, s in enumerate(model.sensor_segment):
        sensors_on.setdefault(s, []).append(k)

    for si, seg in enumerate(model.segment_names):
        b = _body(bodies, seg, float(model.segment_length_m[si]))
        if si in sensors_on:  # the glove's sensors: OpenSense finds them as <name>_imu frames
            comps = _sub(b, "components")
            for k in sensors_on[si]:
                _offset_frame(comps, f"{model.sensor_names[k]}_imu", "..", model.sensor_position_m[k], [0.0, 0.0, 0.0])
                if free_root and model.sensor_names[k] != seg:
                    _offset_frame(comps, model.sensor_names[k], "..", model.sensor_position_m[k], [0.0, 0.0, 0.0])
        parent = model.segment_parent[si]
        if parent < 0 and free_root:
            j = _sub(joints, "CustomJoint", name=f"{seg}_to_ground")
            _sub(j, "socket_parent_frame", "ground_offset")
            _sub(j, "socket_child_frame", f"{seg}_offset")
            coords = _sub(j, "coordinates")
            for cname, _ in ROOT_COORDINATES:
                c = _sub(coords, "Coordinate", name=cname)
                _sub(c, "motion_type", "rotational")
                _sub(c, "default_value", "0")
                _sub(c, "range", _vec([-math.pi, math.pi]))
                _sub(c, "clamped", "false")
                _sub(c, "locked", "false")
            frames = _sub(j, "frames")
            _offset_frame(frames, "ground_offset", "/ground", [0, 0, 0], [0, 0, 0])
            _offset_frame(frames, f"{seg}_offset", f"/bodyset/{seg}", [0, 0, 0], [0, 0, 0])
            st = _sub(j, "SpatialTransform")
            for k, (cname, axis) in enumerate(ROOT_COORDINATES):
                _transform_axis(st, f"rotation{k + 1}", axis, cname)
            for n, axis in (("translation1", [1, 0, 0]), ("translation2", [0, 1, 0]), ("translation3", [0, 0, 1])):
                _transform_axis(st, n, axis, None)
            continue
        if parent < 0:
            j = _sub(joints, "WeldJoint", name=f"{seg}_to_ground")
            _sub(j, "socket_parent_frame", "ground_offset")
            _sub(j, "socket_child_frame", f"{seg}_offset")
            frames = _sub(j, "frames")
            _offset_frame(frames, "ground_offset", "/ground", [0, 0, 0], [0, 0, 0])
            _offset_frame(frames, f"{seg}_offset", f"/bodyset/{seg}", [0, 0, 0], [0, 0, 0])
            continue
        pname = model.segment_names[parent]
        dofs = by_segment.get(si, {})
        j = _sub(joints, "CustomJoint", name=f"{seg}_joint")
        _sub(j, "socket_parent_frame", f"{pname}_offset")
        _sub(j, "socket_child_frame", f"{seg}_offset")
        coords = _sub(j, "coordinates")
        for axis in ("x", "z"):  # abduction first, then flexion: the model's order
            if axis in dofs:
                jt = dofs[axis]
                c = _sub(coords, "Coordinate", name=jt.name)
                _sub(c, "motion_type", "rotational")
                _sub(c, "default_value", repr(float((default_pose or {}).get(jt.name, 0.0))))
                _sub(c, "range", _vec([jt.min_rad, jt.max_rad]))
                _sub(c, "clamped", "false")
                _sub(c, "locked", "false")
        frames = _sub(j, "frames")
        _offset_frame(frames, f"{pname}_offset", f"/bodyset/{pname}", model.segment_offset_m[si],
                      _euler_xyz(model.segment_rest[si]))
        _offset_frame(frames, f"{seg}_offset", f"/bodyset/{seg}", [0, 0, 0], [0, 0, 0])
        st = _sub(j, "SpatialTransform")
        ab, fl = dofs.get("x"), dofs.get("z")
        _transform_axis(st, "rotation1", [1, 0, 0], ab.name if ab else None)
        _transform_axis(st, "rotation2", [0, 0, 1], fl.name if fl else None)
        _transform_axis(st, "rotation3", [0, 1, 0], None)
        for n, axis in (("translation1", [1, 0, 0]), ("translation2", [0, 1, 0]), ("translation3", [0, 0, 1])):
            _transform_axis(st, n, axis, None)

    for mname, (seg, loc) in {**marker_locations(model), **tip_locations(model)}.items():
        mk = _sub(markers, "Marker", name=mname)
        _sub(mk, "socket_parent_frame", f"/bodyset/{seg}")
        _sub(mk, "location", _vec(loc))
        _sub(mk, "fixed", "false")
    ET.indent(root, space="  ")
    return '<?xml version="1.0" encoding="UTF-8" ?>\n' + ET.tostring(root, encoding="unicode") + "\n"


def write_osim(model: HandModel, path: str | Path, *, name: str | None = None, free_root: bool = False,
               default_pose: dict[str, float] | None = None) -> Path:
    from handbench.export.files import write_text

    return write_text(path, osim_xml(model, name=name, free_root=free_root, default_pose=default_pose))
