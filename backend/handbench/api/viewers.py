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
REPOSE_QUIET_S = 0.3  # a session's hands re-posed once its gains have not changed for this long
REPOSE_MAX_WAIT_S = 1.0  # … or this long after the first change not shown yet (a long drag)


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
        ev = self.jobs.evaluator(sid, method)  # FileNotFoundError for a session deleted
        with self._guard:
            scene = self._scenes.get(sid)
            if scene is None:
                while len(self._scenes) >= MAX_OPEN:
                    self.close(next(iter(self._scenes)))
                scene = self._scenes[sid] = HandScene(ev.model)
            self._params[sid] = {a: dict((overrides or {}).get(a, {})) for a in filters}
            self._method[sid] = method
        # a delete marks the session gone before it closes the viewers: either it closes this one
        # or this sees the mark (and closes it), so no viser server outlives its session
        try:
            if self.jobs.gone(sid):
                raise FileNotFoundError(f"session {sid} was deleted")
            tracks = {a: self._track(sid, a, recording) for a in ALGORITHMS if a in filters}
            if ev.session.recording(recording).vicon is not None:
                tracks["optical"] = self._optical_track(ev, recording)
            scene.set_layout(layout)
            scene.t_s = float(t_s)
            scene.set_recording(recording, tracks)
        except Exception:
            if self.jobs.gone(sid):
                self.close(sid)
                raise FileNotFoundError(f"session {sid} was deleted") from None
            raise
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
        it there (a viewer closed or re-pointed meanwhile is left alone) — once the session's gains
        have rested for :data:`REPOSE_QUIET_S`, or :data:`REPOSE_MAX_WAIT_S` after the first change
        not yet shown, the newest gains.  Each re-pose makes every open 3D view render again
        (≈ 0.1 s of software WebGL; the dashboard frames the view sandboxed, in a process of its
        own, but on the same cores): at once, it held back the plot the user waits for; while a
        slider is dragged (an answer every ~0.1 s), renders every 0.25 s still held back the
        drag's last answers by up to 0.75 s (bench/browser.py)."""
        with self._guard:
            scene = self._scenes.get(sid)
            if scene is None or scene.recording != recording or algorithm not in self._params.get(sid, {}):
                return False
            self._params[sid][algorithm] = dict(overrides)
            now = time.monotonic()
            state = self._repose.setdefault(sid, {"first": None, "waiting": {}, "timer": None})
            state["waiting"][algorithm] = (dict(overrides), recording)
            if state["timer"] is not None:
                state["timer"].cancel()  # a newer change: wait for the gains to rest again
            else:
                state["first"] = now
            wait = max(0.0, min(REPOSE_QUIET_S, state["first"] + REPOSE_MAX_WAIT_S - now))
            timer = state["timer"] = threading.Timer(wait, lambda: self._repose_waiting(sid, timer))
            timer.daemon = True
            timer.start()
        return True

    def _repose_waiting(self, sid: str, timer=None) -> bool:
        with self._guard:
            state = self._repose.get(sid)
            if state is None or (timer is not None and state["timer"] is not timer):
                return False  # closed, or a timer cancelled as it fired: the newer one re-poses
            waiting, state["waiting"], state["timer"] = state["waiting"], {}, None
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
