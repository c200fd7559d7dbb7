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
    steps, each run on both halves after the one before has finished on both (:func:`_two_halves`)
    — and a join of the last step's two results.  A call that finds the pool idle uses both
    threads (one slider, the fastest answer); one that finds other calls running takes one
    thread, so that under load no CPU goes into splitting and joining and the calls wait their
    turn instead of all slowing down together.  Two split calls never overlap (each is the only one in flight when it starts), so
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
            return _two_halves(split, checked)
        return _pool().submit(checked(work)).result()
    finally:
        with _IN_FLIGHT_LOCK:
            _IN_FLIGHT[0] -= 1


def _two_halves(split, checked):
    """A split call on both pool threads: each thread runs every step on its half, the two
    meeting at a barrier between steps — so a step never waits in the pool's queue behind calls
    that arrived during the one before (queued again per step, a split call's later step waited
    for all of them: the tail of bench/api.py's 10 clients).  Both halves are finished before
    anything is raised (a half still running would outlive the call and overlap the next split's
    buffers); a half that fails breaks the barrier, and its own error is raised, not the other's
    broken wait."""
    steps, join = split
    steps = tuple(steps) if isinstance(steps, (list, tuple)) else (steps,)
    barrier = threading.Barrier(2, timeout=_BARRIER_S)

    def half(i):
        out = None
        try:
            for k, step in enumerate(steps):
                if k:
                    barrier.wait()  # the other half has finished the step before
                out = checked(step)(i)
        except BaseException:
            barrier.abort()
            raise
        return out

    halves = [_pool().submit(half, i) for i in (0, 1)]
    wait(halves)
    errors = [h.exception() for h in halves if h.exception() is not None]
    if errors:
        raise next((e for e in errors if not isinstance(e, threading.BrokenBarrierError)), errors[0])
    return join([h.result() for h in halves])


#: a split's halves wait this long for each other at most (they start together on an idle pool;
#: one waits only while a call that slipped in between them finishes)
_BARRIER_S = 120.0
