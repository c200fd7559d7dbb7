"""One :class:`~handbench.viewer.HandScene` (a viser server on 127.0.0.1, ephemeral port) per
session the dashboard has open: created on demand, fed from the session's Evaluator, stopped when
the session is closed or deleted and when the service stops."""

from __future__ import annotations

import logging
import threading
import time

from handbench.filters import make_params
from handbench.viewer.scene import HAND_NAMES, HandScene

__all__ = ["Viewers"]

ALGORITHMS = tuple(n for n in HAND_NAMES if n != "optical")  # the paper's three and VQF


MAX_OPEN = 4  # viser servers kept at once; opening another closes the least recently opened
REPOSE_EVERY_S = 0.25  # a session's hands re-posed after gain changes at most this often
REPOSE_AFTER_S = 0.15  # … and this long after the tune call's answer (its plot drawn first)


class Viewers:
    def __init__(self, jobs):
        self.jobs = jobs
        self._scenes: dict[str, HandScene] = {}
        self._params: dict[str, dict[str, dict]] = {}  # per session: the gains each hand shows
        self._method: dict[str, str] = {}  # per session: the joint-angle method of its hands
        self._guard = threading.RLock()
        self._repose: dict[str, dict] = {}  # per session: the newest re-pose waiting, and when the last ran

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
        it there (a viewer closed or re-pointed meanwhile is left alone) — :data:`REPOSE_AFTER_S`
        after the answer and at most every :data:`REPOSE_EVERY_S` per session, the newest gains
        last.  Each re-pose makes every open page render its 3D view again (≈ 0.1 s of a
        software-WebGL page's main thread): at once, it held back the plot the user waits for, and a
        dragged slider (an answer every ~0.1 s) re-posed it without a pause."""
        with self._guard:
            scene = self._scenes.get(sid)
            if scene is None or scene.recording != recording or algorithm not in self._params.get(sid, {}):
                return False
            self._params[sid][algorithm] = dict(overrides)
            state = self._repose.setdefault(sid, {"last": 0.0, "waiting": {}, "timer": None})
            state["waiting"][algorithm] = (dict(overrides), recording)
            if state["timer"] is not None:
                return True  # the timer set re-poses it, with these gains
            wait = max(REPOSE_AFTER_S, state["last"] + REPOSE_EVERY_S - time.monotonic())
            state["timer"] = threading.Timer(wait, self._repose_waiting, (sid,))
            state["timer"].daemon = True
            state["timer"].start()
        return True

    def _repose_waiting(self, sid: str) -> bool:
        with self._guard:
            state = self._repose.get(sid)
            if state is None:
                return False
            waiting, state["waiting"], state["timer"] = state["waiting"], {}, None
            state["last"] = time.monotonic()
        ok = True
        for algorithm, (overrides, recording) in waiting.items():
            try:
                ok = self._set_track(sid, algorithm, overrides, recording) and ok
            except Exception:  # on a timer's thread: nobody to answer; the session may be gone
                logging.getLogger("handbench.api").exception("re-posing %s's %s hand failed", sid, algorithm)
                ok = False
        return ok

    def _set_track(self, sid: str, algorithm: str, overrides: dict, recording: str) -> bool:
        with self._guard:
            scene = self._scenes.get(sid)
            if scene is None or scene.recording != recording:
                return False
        track = self._track(sid, algorithm, recording, overrides)
        try:
            scene.set_track(algorithm, *track)
        except (ValueError, RuntimeError):  # the scene was rebuilt or stopped in between
            return False
        return True

    def close(self, sid: str) -> bool:
        with self._guard:
            timer = self._repose.pop(sid, {}).get("timer")
            if timer is not None:
                timer.cancel()
            scene = self._scenes.pop(sid, None)
            self._params.pop(sid, None)
            self._method.pop(sid, None)
        if scene is not None:
            scene.stop()
        return scene is not None

    def close_all(self) -> None:
        for sid in list(self._scenes):
            self.close(sid)
