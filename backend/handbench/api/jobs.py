"""Processing runs in background threads, with progress and cancellation, and one cached
:class:`~handbench.pipeline.Evaluator` per session for the live-tuning path."""

from __future__ import annotations

import errno
import logging
import threading
import time
import uuid

from handbench.pipeline import Cancelled, Evaluator

__all__ = ["Jobs", "Cancelled"]

log = logging.getLogger("handbench.api")


def scrubbed(text: str, root) -> str:
    """``text`` with the data folder's paths turned into what the user knows: ``…/sessions/<id>``
    becomes ``session <id>``, anything else under the data folder ``<data>``."""
    return text.replace(f"{root}/sessions/", "session ").replace(str(root), "<data>")


def _failed(update, e: Exception, root=None, **extra) -> None:
    """Record a background job's failure: a ValueError says what was wrong with the input (its
    message is the user's, without the server's paths: :func:`scrubbed`), anything else is a bug —
    logged with its traceback under a reference that the job's ``error`` gives, so no internal
    text reaches the client."""
    if isinstance(e, ValueError):
        message = str(e) if root is None else scrubbed(str(e), root)
    else:
        ref = uuid.uuid4().hex[:10]
        log.error("unexpected error %s in a background job", ref, exc_info=e)
        message = f"unexpected error (reference {ref}); the server's log has the details"
    update(status="failed", error=message, finished=time.time(), **extra)


class Jobs:
    def __init__(self, store, scheduler: str | None = None, max_evaluators: int = 6):
        from collections import OrderedDict

        self.store = store
        self.scheduler = scheduler  # a Dask scheduler for batch work (studies, gain sweeps), or local processes
        self._cancel: dict[str, threading.Event] = {}
        # the sessions' evaluators (their caches: a session's calibrated recordings, orientations and
        # angles, tens to hundreds of MB each), the most recently used last: at most ``max_evaluators``
        # are kept, so a long-running service's memory does not grow with every session opened; one
        # dropped while a run or a tune still uses it lives until that call ends
        self._evaluators: OrderedDict[str, Evaluator] = OrderedDict()
        self.max_evaluators = max(1, int(max_evaluators))
        self._locks: dict[str, threading.Lock] = {}
        self._guard = threading.Lock()
        self._gone: set[str] = set()  # sessions deleted (ids are never reused): no evaluator for them again

    def _lock_for(self, sid: str) -> threading.Lock:
        """Guards the creation of a session's evaluator (runs and tune calls then share it: its
        caches take distinct keys, so they need no lock of their own)."""
        with self._guard:
            return self._locks.setdefault(sid, threading.Lock())

    def evaluator(self, sid: str, method: str = "anatomical") -> Evaluator:
        """The session's evaluator (made once); ``FileNotFoundError`` for a session deleted (or
        being deleted) — none is kept for it, whatever the timing (:meth:`forget`)."""
        key = f"{sid}:{method}"
        with self._lock_for(sid):
            if self.gone(sid):
                raise FileNotFoundError(errno.ENOENT, f"session {sid} was deleted")
            with self._guard:
                found = self._evaluators.get(key)
                if found is not None:
                    self._evaluators.move_to_end(key)
                    return found
            made = Evaluator(self.store.session_dir(sid), method=method)  # outside the guard: it reads the session
            with self._guard:
                self._evaluators[key] = made
                while len(self._evaluators) > self.max_evaluators:
                    self._evaluators.popitem(last=False)  # the least recently used
            return made

    def gone(self, sid: str) -> bool:
        """The session was deleted or is being deleted (:meth:`forget` has begun)."""
        with self._guard:
            return sid in self._gone

    def forget(self, sid: str) -> None:
        """Before a session is deleted: marked gone (no evaluator or viewer is made for it again),
        its runs in flight cancelled (they stop at their next step and store nothing), its
        evaluators dropped — after one being made has been stored, so none outlives it."""
        with self._guard:
            self._gone.add(sid)
        for r in self.store.runs(sid):
            if r["status"] in ("queued", "running"):
                self.cancel(r["id"])
        with self._lock_for(sid), self._guard:
            for k in [k for k in self._evaluators if k.startswith(f"{sid}:")]:
                del self._evaluators[k]

    @property
    def running(self) -> bool:
        """A session's run is queued or in progress."""
        return bool(self._cancel)

    def start(self, sid: str, params: dict) -> str | None:
        """A new run of the session, started; None when the session is gone."""
        rid = None if self.gone(sid) else self.store.add_run(sid, params)
        if rid is None:
            return None
        self._cancel[rid] = threading.Event()
        threading.Thread(target=self._work, args=(rid, sid, params), daemon=True, name=f"run-{rid}").start()
        return rid

    def cancel(self, rid: str) -> None:
        ev = self._cancel.get(rid)
        if ev is not None:
            ev.set()

    def start_study(self, stid: str, params: dict) -> None:
        threading.Thread(target=self._study_work, args=(stid, params), daemon=True, name=f"study-{stid}").start()

    def _study_work(self, stid: str, params: dict) -> None:
        from handbench.study import run_study

        sessions = params["session_ids"]
        done = {"n": 0}

        def progress(_subject: str) -> None:
            done["n"] += 1
            self.store.update_study(stid, progress=done["n"] / (len(sessions) + 1))

        try:
            self.store.update_study(stid, status="running")
            from handbench.executor import make_executor

            executor = make_executor(self.scheduler, 2)
            try:
                study = run_study([self.store.session_dir(s) for s in sessions], params["filters"],
                                  params["overrides"], method=params["method"], progress=progress, executor=executor)
            finally:
                executor.close()
            left_out = {e["index"] for e in study["excluded"]}
            study["provenance"]["sessions"] = [s for i, s in enumerate(sessions) if i not in left_out]  # ids, not paths
            for e in study["excluded"]:
                e["session"] = sessions[e["index"]]
                e["reason"] = scrubbed(str(e["reason"]), self.store.root)
            self.store.save_result(f"study-{stid}", study)
            self.store.update_study(stid, status="done", progress=1.0, finished=time.time())
        except Exception as e:  # keep the server alive; the study says what went wrong
            _failed(lambda **f: self.store.update_study(stid, **f), e, self.store.root)

    def start_optimisation(self, oid: str, stid: str, params: dict) -> None:
        threading.Thread(target=self._optimise_work, args=(oid, stid, params), daemon=True,
                         name=f"optimisation-{oid}").start()

    def _optimise_work(self, oid: str, stid: str, params: dict) -> None:
        from handbench.executor import make_executor
        from handbench.optimise import optimise_study

        study = self.store.study(stid)
        filters = params["filters"]
        stages = [f"{f}: grid" for f in filters] + [f"{f}: refinement" for f in filters]

        def progress(stage: str, k: int, n: int) -> None:
            # grid and refinement of each filter, then the comparison: equal shares
            order = [f for f in filters for _ in (0, 1)]
            i = next((j for j, s in enumerate(stages) if s == stage), None)
            share = 1.0 / (len(order) + 1)
            if i is None:  # the comparison
                done = len(order) * share + share * k / max(n, 1)
            else:
                f, part = stage.split(": ")
                j = 2 * filters.index(f) + (part == "refinement")
                done = j * share + share * k / max(n, 1)
            self.store.update_optimisation(oid, progress=min(done, 0.99), step=stage)

        executor = None
        try:
            self.store.update_optimisation(oid, status="running", step="starting")
            executor = make_executor(self.scheduler, 2)
            # the study's sessions still stored (one deleted since is left out, as its export does)
            ids = [s for s in study["params"]["session_ids"] if self.store.session(s) is not None]
            if not ids:
                raise ValueError("every session of the study has been deleted since it ran")
            res = optimise_study([self.store.session_dir(s) for s in ids], filters,
                                 objective=params["objective"], weight=params["weight"], grids=params.get("grids"),
                                 method=study["params"]["method"], executor=executor, progress=progress)
            self.store.save_result(f"optimisation-{oid}", res)
            self.store.update_optimisation(oid, status="done", progress=1.0, step="done", finished=time.time())
        except Exception as e:  # keep the server alive; the optimisation says what went wrong
            _failed(lambda **f: self.store.update_optimisation(oid, **f), e, self.store.root, step="failed")
        finally:
            if executor is not None:
                executor.close()

    def _work(self, rid: str, sid: str, params: dict) -> None:
        from handbench.filters.registry import labels
        from handbench.warmup import is_warm

        filters = params["filters"]
        names = labels(optical=False)
        # what the page shows while it waits: the step in words, and why the first run is slow
        compiling = "" if is_warm() else " (compiling its kernels: first run after an install or an update)"
        steps = [f"calibrating the sensors{compiling}"] + [
            f"filtering with {names.get(f, f)}, {i + 1} of {len(filters)}{compiling}" for i, f in enumerate(filters)]
        done = {"n": 0}
        stop = self._cancel[rid]

        def progress(step: str) -> None:
            if stop.is_set():
                raise Cancelled()
            done["n"] = min(done["n"] + 1, len(steps))
            nxt = steps[done["n"]] if done["n"] < len(steps) else "computing the metrics"
            self.store.update_run(rid, progress=done["n"] / (len(steps) + 1), step=nxt)

        try:
            self.store.update_run(rid, status="running", step=steps[0], progress=0.0)
            ev = self.evaluator(sid, params["method"])
            progress("calibration")
            result = ev.evaluate(filters, params["overrides"], traces=False, progress=progress)
            if stop.is_set():
                raise Cancelled()
            if not self.store.finish_run(rid, result):  # the session was deleted meanwhile
                return
        except Cancelled:
            self.store.update_run(rid, status="cancelled", step="cancelled", finished=time.time())
        except Exception as e:  # keep the server alive; the run says what went wrong
            if self.gone(sid):  # deleted under it: the run's row is gone too, nobody to tell
                return
            _failed(lambda **f: self.store.update_run(rid, **f), e, self.store.root, step="failed")
        finally:
            self._cancel.pop(rid, None)
