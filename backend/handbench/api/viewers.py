"""One :class:`~handbench.viewer.HandScene` (a viser server on 127.0.0.1, ephemeral port) per
session the dashboard has open: created on demand, fed from the session's Evaluator, stopped when
the session is closed or deleted and when the service stops."""

from __future__ import annotations

import threading

from handbench.filters import make_params
from handbench.viewer.scene import HAND_NAMES, HandScene

__all__ = ["Viewers"]

ALGORITHMS = tuple(n for n in HAND_NAMES if n != "optical")  # the paper's three and VQF


MAX_OPEN = 4  # viser servers kept at once; opening another closes the least recently opened


class Viewers:
    def __init__(self, jobs):
        self.jobs = jobs
        self._scenes: dict[str, HandScene] = {}
        self._params: dict[str, dict[str, dict]] = {}  # per session: the gains each hand shows
        self._method: dict[str, str] = {}  # per session: the joint-angle method of its hands
        self._guard = threading.RLock()

    def get(self, sid: str) -> HandScene | None:
        return self._scenes.get(sid)

    def open(self, sid: str, recording: str, *, t_s: float = 0.0, layout: str = "side_by_side",
             overrides: dict[str, dict] | None = None, filters=ALGORITHMS, method: str = "anatomical") -> HandScene:
        """Open (or re-point) the session's viewer at one recording: one hand per filter."""
        ev = self.jobs.evaluator(sid, method)
        with self._guard:
            scene = self._scenes.get(sid)
            if scene is None:
                while len(self._scenes) >= MAX_OPEN:
                    self.close(next(iter(self._scenes)))
                scene = self._scenes[sid] = HandScene(ev.model)
            self._params[sid] = {a: dict((overrides or {}).get(a, {})) for a in filters}
            self._method[sid] = method
        tracks = {a: self._track(sid, a, recording) for a in ALGORITHMS if a in filters}
        if ev.session.recording(recording).vicon is not None:
            tracks["optical"] = self._optical_track(ev, recording)
        scene.set_layout(layout)
        scene.t_s = float(t_s)
        scene.set_recording(recording, tracks)
        return scene

    def _track(self, sid: str, algorithm: str, recording: str, overrides: dict | None = None):
        ev = self.jobs.evaluator(sid, self._method.get(sid, "anatomical"))
        params = make_params(algorithm, self._params[sid][algorithm] if overrides is None else overrides)
        return ev.glove(recording).t_s, ev.imu_angles(algorithm, params, recording)

    @staticmethod
    def _optical_track(ev, recording: str):
        from handbench.optical.angles import OPTICAL_DOFS, on_model_dofs

        t_o, opt, _ = ev.optical_on_glove_time(recording)
        return t_o, on_model_dofs(opt, OPTICAL_DOFS, ev.model.joint_names)

    def retune(self, sid: str, algorithm: str, overrides: dict, recording: str) -> bool:
        """After a gain change on ``recording``: re-pose that algorithm's hand if the viewer shows
        it there (a viewer closed or re-pointed meanwhile is left alone)."""
        with self._guard:
            scene = self._scenes.get(sid)
            if scene is None or scene.recording != recording or algorithm not in self._params.get(sid, {}):
                return False
            self._params[sid][algorithm] = dict(overrides)
        track = self._track(sid, algorithm, recording, overrides)
        try:
            scene.set_track(algorithm, *track)
        except (ValueError, RuntimeError):  # the scene was rebuilt or stopped in between
            return False
        return True

    def close(self, sid: str) -> bool:
        with self._guard:
            scene = self._scenes.pop(sid, None)
            self._params.pop(sid, None)
            self._method.pop(sid, None)
        if scene is not None:
            scene.stop()
        return scene is not None

    def close_all(self) -> None:
        for sid in list(self._scenes):
            self.close(sid)
