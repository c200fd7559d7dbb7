"""Where the filters run: here, or on one two-thread pool shared by every live-tuning call (the
compiled kernels release the GIL, so two threads use both cores of the machine)."""

from __future__ import annotations

import threading
from collections.abc import Callable, Sequence
from concurrent.futures import wait
from typing import Any

__all__ = ["Cancelled", "run_job", "compiled_once"]


class Cancelled(Exception):
    """Work given up because nobody wants its answer any more: a tune call whose client left
    before its filter ran, a run or study the user cancelled."""


_POOL = None
_POOL_LOCK = threading.Lock()
_COMPILED: set[str] = set()  # kernels this process has compiled or loaded
_COMPILING: dict[str, threading.Lock] = {}  # one lock per kernel: one compilation, whichever thread asks first
_IN_FLIGHT = [0]  # pooled runs in progress
_IN_FLIGHT_LOCK = threading.Lock()


def _pool():
    """Two threads shared by every tune call: started once, not per call, and they bound the
    filters running at once to the machine's two cores."""
    global _POOL
    with _POOL_LOCK:
        if _POOL is None:
            from concurrent.futures import ThreadPoolExecutor

            _POOL = ThreadPoolExecutor(max_workers=2, thread_name_prefix="handbench-filter")
    return _POOL


def compiled_once(what: str, compile_it: Callable[[], Any]) -> None:
    """``compile_it()`` the first time ``what`` is asked for in this process (a kernel compiled or
    loaded on a short input, so that no timing and no waiting request pays for it)."""
    if what in _COMPILED:
        return
    with _IN_FLIGHT_LOCK:
        lock = _COMPILING.setdefault(what, threading.Lock())
    with lock:  # a request arriving while the warm-up compiles this kernel waits for it, not compiles twice
        if what not in _COMPILED:
            compile_it()
            _COMPILED.add(what)


def run_job(work: Callable[[], Any], *, pooled: bool, cancelled: Callable[[], bool] | None, what: str,
            split: tuple[Callable[[int], Any] | Sequence[Callable[[int], Any]], Callable[[list], Any]] | None = None):
    """``work()`` here, or on the shared two-thread pool (the live-tuning path).  ``split``, given,
    is ``(steps, join)``: a function ``(half) → result`` over two halves — or a sequence of such
    steps, each run on both halves after the one before has finished — and a join of the last
    step's two results: a call that finds the pool idle uses both threads (one slider, the
    fastest answer); one that finds other calls running takes one thread, so that under load no
    CPU goes into splitting and joining and the calls wait their turn instead of all slowing down
    together.  Two split calls never overlap (each is the only one in flight when it starts), so
    a split's steps may share a buffer between calls.  ``cancelled()``, checked when the work's
    (or each step's) turn comes, true: raise :class:`Cancelled` instead of doing it."""
    def checked(fn):
        def run(*a):
            if cancelled is not None and cancelled():
                raise Cancelled(f"{what}: given up before it ran")
            return fn(*a)
        return run

    if not pooled:
        return checked(work)()
    with _IN_FLIGHT_LOCK:
        alone = _IN_FLIGHT[0] == 0
        _IN_FLIGHT[0] += 1
    try:
        if alone and split is not None:
            steps, join = split
            results: list = []
            for step in (steps if isinstance(steps, (list, tuple)) else (steps,)):
                halves = [_pool().submit(checked(step), i) for i in (0, 1)]
                # both halves finished before anything is raised: a half still running when the
                # other failed would otherwise outlive this call and overlap the next split
                wait(halves)
                results = [h.result() for h in halves]
            return join(results)
        return _pool().submit(checked(work)).result()
    finally:
        with _IN_FLIGHT_LOCK:
            _IN_FLIGHT[0] -= 1
