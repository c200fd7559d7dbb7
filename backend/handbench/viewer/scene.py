"""One viser scene per open session: a skinned hand per algorithm and one for the optical
reference, posed at one instant of one recording.

The frontend's timeline owns the clock: it calls :meth:`HandScene.seek` and the bones follow, so the
3D view and the plots' cursor show the same instant.  Bone poses are the hand model's forward
kinematics (vectorised over the hands) of the joint angles interpolated at that instant; the hand's
root stays fixed (palm down), so what differs between the hands is their joint angles alone.
"""

from __future__ import annotations

import secrets
import threading

import numpy as np

from handbench.filters.registry import labels, registry
from handbench.viewer.mesh import hand_mesh
from handbench.viz.report import COLORS

__all__ = ["HandScene", "HAND_NAMES", "replay_html"]

HAND_NAMES = (*registry(), "optical")  # every registered filter's hand and the optical reference
_LABELS = labels()
# hand frame (x dorsal, y distal, z radial) → viser's world (z up): palm down, fingers along +x
_HAND_TO_WORLD = np.array([0.5, -0.5, -0.5, -0.5])  # wxyz: x_h → z, y_h → x, z_h → y
_FOV = np.radians(50.0)  # the camera's vertical field of view (viser's default is 75°: more distortion)


def _rgb(hex_colour: str) -> tuple[int, int, int]:
    return tuple(int(hex_colour[i:i + 2], 16) for i in (1, 3, 5))


class HandScene:
    """The hands of one session in a :class:`viser.ViserServer` on ``host`` (an ephemeral port by
    default).  ``model`` is the subject's :class:`~handbench.model.hand.HandModel`."""

    def __init__(self, model, *, host: str = "127.0.0.1", port: int = 0):
        import viser

        from handbench.viewer import guard

        self.model = model
        self.mesh = hand_mesh(model)
        guard.install()  # viser's port answers only requests carrying this scene's key
        self.server = viser.ViserServer(host=host, port=port, verbose=False)
        self.port = self.server.get_port()
        self.key = guard.register(self.port)  # the proxy sends it as guard.HEADER
        # the browser's key to this scene's websocket through the service's proxy: the dashboard
        # frames the viewer sandboxed (an opaque origin, its own process), so the socket carries no
        # cookie and no Origin of ours — this key, given only to the dashboard, is its credential
        self.socket_key = secrets.token_urlsafe(24)
        self.layout = "side_by_side"
        self.recording: str | None = None
        self.t_s = 0.0
        self._tracks: dict[str, tuple[np.ndarray, np.ndarray]] = {}
        self._handles: dict = {}
        self._lock = threading.Lock()
        self.server.scene.set_up_direction("+z")
        # Cheap to draw where WebGL is software (swiftshader on a 2-core machine: one frame with the
        # default environment map and shadow maps took ~1 s and held up the whole page's frames):
        # no image-based lighting, no shadow maps; the default lights alone shade the hands.
        self.server.scene.configure_environment_map(None)
        self.server.scene.configure_default_lights(enabled=True, cast_shadow=False)
        self.server.gui.configure_theme(control_width="small", show_logo=False,
                                        show_share_button=False)
        self.server.gui.main_panel.minimize()  # viser's own panel (connection, scene tree) folded away
        self._frame_camera(1)
        self.server.scene.add_grid("/grid", width=1.4, height=0.8, cell_size=0.02, position=(0.1, 0.0, -0.04),
                                  shadow_opacity=0.0)

    # ---- scene content ----------------------------------------------------------------------
    def _offset(self, i: int) -> np.ndarray:
        if self.layout == "overlay":
            return np.zeros(3)
        spacing = 1.1 * self.model.hand_length_m  # across the palm, with room for spread fingers
        n = max(1, len(self._tracks))
        # the camera looks along +x with z up, so +y is the screen's left: the first hand (the first
        # filter, as the plots run) leftmost, the optical reference last (#35: they ran reversed)
        return np.array([0.0, ((n - 1) / 2 - i) * spacing, 0.0])

    def set_recording(self, recording: str, tracks: dict[str, tuple[np.ndarray, np.ndarray]]) -> None:
        """The hands to show: ``{name: (t_s (T,), joint angles (T, 20) rad)}`` on the glove's clock;
        NaN angles (an optical DoF not seen) pose as 0."""
        unknown = set(tracks) - set(HAND_NAMES)
        if unknown:
            raise ValueError(f"unknown hand(s) {sorted(unknown)}; expected some of {HAND_NAMES}")
        with self._lock:
            self.recording = recording
            self._tracks = {k: (np.asarray(t, dtype=np.float64), np.asarray(a, dtype=np.float64))
                            for k, (t, a) in tracks.items()}
            self._rebuild()
            self._pose()

    def set_track(self, name: str, t_s: np.ndarray, angles_rad: np.ndarray) -> None:
        """Replace one hand's angles (after a gain change) and re-pose it at the current instant."""
        with self._lock:
            if name not in self._tracks:
                raise ValueError(f"no hand {name!r} in the scene")
            self._tracks[name] = (np.asarray(t_s, dtype=np.float64), np.asarray(angles_rad, dtype=np.float64))
            self._pose([name])  # only this hand: the others' bones would be sent again unchanged

    def set_layout(self, layout: str) -> None:
        if layout not in ("side_by_side", "overlay"):
            raise ValueError(f"layout must be 'side_by_side' or 'overlay', got {layout!r}")
        with self._lock:
            self.layout = layout
            self._place()

    def _shown(self) -> list[str]:
        return [n for n in HAND_NAMES if n in self._tracks]

    def _place(self) -> None:
        overlay = self.layout == "overlay"
        for i, name in enumerate(self._shown()):
            mesh, label = self._handles[name]
            mesh.position = self._offset(i)
            label.position = self._offset(i) + np.array([1.2 * self.model.hand_length_m, 0.0, 0.02])  # past the fingertips
            label.visible = not overlay
            # overlaid: the optical reference a faint ghost, the IMU hands see-through enough to
            # show where they part from it and from each other
            mesh.opacity = (0.3 if overlay else 0.45) if name == "optical" else (0.75 if overlay else None)
        self._frame_camera(1 if overlay else len(self._shown()))

    def _frame_camera(self, n: int) -> None:
        """Frame ``n`` hands side by side (one when overlaid): obliquely from the wrist side and
        above, far enough that the row fits the view's width (a 50° vertical field of view at the
        dashboard's ≈ 16:9 view) — for new and for connected clients."""
        hl = self.model.hand_length_m
        spacing = 1.1 * hl
        half_width = 0.5 * (n - 1) * spacing + 0.7 * hl  # across the row, a hand's spread included
        half_fov_h = np.arctan(np.tan(0.5 * _FOV) * 1.7)
        dist = max(1.3 * hl, 1.1 * half_width / np.tan(half_fov_h))
        look = np.array([0.45 * hl, 0.0, 0.0])  # mid palm to fingertips
        direction = np.array([-0.45, 0.0, 0.89]) / np.hypot(0.45, 0.89)
        pos = look + dist * direction
        self.server.initial_camera.fov = _FOV
        self.server.initial_camera.look_at = tuple(look)
        self.server.initial_camera.position = tuple(pos)
        for client in self.server.get_clients().values():
            client.camera.look_at = tuple(look)
            client.camera.position = tuple(pos)

    def _rebuild(self) -> None:
        """Make the scene show the hands of ``_tracks``.  A hand made once is kept and hidden when
        not shown, never removed: viser's client throws on removing a skinned mesh's or a label's
        node while it still draws it (uncaught TypeErrors in the page), and re-adding costs the
        mesh upload again."""
        m = self.mesh
        shown = self._shown()
        for name, (mesh, label) in self._handles.items():
            if name not in shown:
                mesh.visible = False
                label.visible = False
        for name in shown:
            if name in self._handles:
                self._handles[name][0].visible = True
                continue
            mesh = self.server.scene.add_mesh_skinned(
                f"/hands/{name}", m.vertices, m.faces, bone_wxyzs=m.bind_wxyz, bone_positions=m.bind_position,
                skin_weights=m.skin_weights, color=_rgb(COLORS[name]), wxyz=_HAND_TO_WORLD,
                cast_shadow=False, receive_shadow=False)
            label = self.server.scene.add_label(f"/labels/{name}", _LABELS[name], anchor="bottom-center")
            self._handles[name] = (mesh, label)
        self._place()

    # ---- posing -----------------------------------------------------------------------------
    def angles_at(self, t_s: float, only: list[str] | None = None) -> dict[str, np.ndarray]:
        """Each hand's (or those of ``only``) joint angles (rad, (20,)) at glove time ``t_s``
        (linear interpolation, clamped to the recording)."""
        out = {}
        for name, (t, a) in self._tracks.items():
            if only is not None and name not in only:
                continue
            x = np.array([np.interp(t_s, t, a[:, j]) for j in range(a.shape[1])])
            out[name] = np.where(np.isfinite(x), x, 0.0)
        return out

    def bone_poses(self, t_s: float, only: list[str] | None = None) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """``{hand: (wxyz (16, 4), position (16, 3))}`` in the hand frame at ``t_s`` (every hand,
        or those of ``only``): forward kinematics of them all in one vectorised call."""
        ang = self.angles_at(t_s, only)
        names = list(ang)
        if not names:
            return {}
        q, p = self.model.forward_kinematics(np.stack([ang[n] for n in names]))
        return {n: (q[i], p[i]) for i, n in enumerate(names)}

    def seek(self, t_s: float) -> None:
        with self._lock:
            self.t_s = float(t_s)
            self._pose()

    def _pose(self, only: list[str] | None = None) -> None:
        poses = self.bone_poses(self.t_s, only)
        with self.server.atomic():
            for name, (q, p) in poses.items():
                mesh = self._handles[name][0]  # the shown hands (bone_poses covers _tracks)
                for b, bone in enumerate(mesh.bones):
                    bone.wxyz = q[b]
                    bone.position = p[b]

    def sent_poses(self) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """The bone poses last given to viser, per hand (what its clients were sent)."""
        return {name: (np.array([b.wxyz for b in mesh.bones]), np.array([b.position for b in mesh.bones]))
                for name, (mesh, _) in self._handles.items() if name in self._tracks}

    def stop(self) -> None:
        from handbench.viewer import guard

        guard.unregister(self.port)
        self.server.stop()


def replay_html(model, tracks: dict[str, tuple[np.ndarray, np.ndarray]], *, t_start: float, t_end: float,
                fps: float = 10.0, layout: str = "side_by_side") -> str:
    """A self-contained HTML page replaying the hands from ``t_start`` to ``t_end`` (viser's scene
    serialiser: the scene and every frame's bone poses, serialised once, with viser's client)."""
    if not t_end > t_start:
        raise ValueError(f"the replay needs t_end > t_start, got {t_start}..{t_end}")
    scene = HandScene(model)
    try:
        scene.layout = layout
        scene.t_s = t_start
        scene.set_recording("replay", tracks)
        ser = scene.server.get_scene_serializer()
        for t in np.arange(t_start, t_end, 1.0 / fps):
            scene.seek(float(t))
            ser.insert_sleep(1.0 / fps)
        return ser.as_html()
    finally:
        scene.stop()
