"""The one seam every batch computation goes through (evaluating many sessions, gain sweeps).

``make_executor()`` gives local worker processes (the default; ``workers`` of them, spawned so a
threaded service can use it safely); ``make_executor("tcp://host:8786")`` a Dask distributed
cluster's client (``pip install -e backend[cluster]``).  Both run a module-level function over a
list of picklable items and return the results in the items' order, calling ``progress`` once per
finished item — so the two give identical numbers for the same work.
"""

from __future__ import annotations

import multiprocessing
import os
from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from typing import Protocol, TypeVar

__all__ = ["Executor", "LocalExecutor", "DaskExecutor", "make_executor"]

T = TypeVar("T")
R = TypeVar("R")


class Executor(Protocol):
    name: str

    def map(self, fn: Callable[[T], R], items: Sequence[T], *,
            progress: Callable[[int], None] | None = None) -> list[R]: ...

    def close(self) -> None: ...


class LocalExecutor:
    """Worker processes on this machine (``workers=1``: in this process, no pool)."""

    def __init__(self, workers: int | None = None):
        self.workers = max(1, workers or (os.cpu_count() or 1))
        self.name = f"local ({self.workers} process{'es' if self.workers > 1 else ''})"
        self._pool: ProcessPoolExecutor | None = None

    def map(self, fn, items, *, progress=None):
        items = list(items)
        if self.workers == 1 or len(items) <= 1:
            out = []
            for i, it in enumerate(items):
                out.append(fn(it))
                if progress:
                    progress(i + 1)
            return out
        if self._pool is None:
            self._pool = ProcessPoolExecutor(max_workers=self.workers, mp_context=multiprocessing.get_context("spawn"),
                                             initializer=_die_with, initargs=(os.getpid(),))
        futures = {self._pool.submit(fn, it): i for i, it in enumerate(items)}
        return _gather(futures, as_completed(futures), len(items), progress)

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(cancel_futures=True)
            self._pool = None


class DaskExecutor:
    """A Dask distributed cluster, by its scheduler's address (or a ``distributed.Client``)."""

    def __init__(self, scheduler):
        try:
            from distributed import Client
        except ImportError:  # pragma: no cover - depends on the install
            raise ValueError("a scheduler address needs Dask distributed: pip install -e 'backend[cluster]'") from None
        if isinstance(scheduler, Client):
            self.client, self._own = scheduler, False
        else:
            if not isinstance(scheduler, str) or not scheduler.strip():
                raise ValueError(f"the scheduler address must be like tcp://host:8786, got {scheduler!r}")
            try:
                self.client, self._own = Client(scheduler, timeout="5s"), True
            except (OSError, TimeoutError) as e:
                raise ValueError(f"cannot reach the Dask scheduler at {scheduler}: {e}") from None
        self.name = f"dask ({self.client.scheduler.address})"

    def map(self, fn, items, *, progress=None):
        from distributed import as_completed as dask_completed

        items = list(items)
        futs = self.client.map(fn, items, pure=False)
        index = {f.key: i for i, f in enumerate(futs)}
        out: list = [None] * len(items)
        try:
            for n, f in enumerate(dask_completed(futs), start=1):
                out[index[f.key]] = f.result()
                if progress:
                    progress(n)
        except BaseException:
            self.client.cancel(futs)
            raise
        return out

    def close(self) -> None:
        if self._own:
            self.client.close()


def _keep_freed_memory() -> bool:
    """glibc's malloc told to keep what a worker frees for its next arrays: blocks up to 32 MiB
    from the heap rather than fresh mappings, and freed heap kept up to 1 GiB rather than handed
    back.  A worker allocates and frees arrays of 10–100 MB over and over; by default each new
    mapping's pages are faulted in and zeroed again: 0.7–0.9 CPU s (sys time) of a simulated
    full-protocol subject's 5.9, 0.7 of an evaluated one's 8 — 0.35–0.55 and 0.35–0.45 with this
    (measured here, best of three).  A worker lives for one batch.  False where the C library is
    not glibc (nothing changed)."""
    import ctypes
    import ctypes.util

    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
        mallopt = libc.mallopt
    except (OSError, AttributeError):
        return False
    m_trim_threshold, m_mmap_threshold = -1, -3
    return bool(mallopt(m_mmap_threshold, 32 << 20)) and bool(mallopt(m_trim_threshold, 1 << 30))


def _die_with(parent_pid: int) -> None:
    """A worker's first act: exit as soon as the process that made it is gone (a service killed
    with SIGKILL cannot shut its pool down; its workers, 300–450 MB each, would live on); then
    :func:`_keep_freed_memory`."""
    import threading
    import time

    def watch():
        while os.getppid() == parent_pid:
            time.sleep(0.5)
        os._exit(1)

    if os.getppid() != parent_pid:
        os._exit(1)
    threading.Thread(target=watch, daemon=True, name="handbench-parent-watch").start()
    _keep_freed_memory()


def _gather(futures: dict, done: Iterable, n: int, progress) -> list:
    out: list = [None] * n
    try:
        for k, f in enumerate(done, start=1):
            out[futures[f]] = f.result()
            if progress:
                progress(k)
    except BaseException:
        for f in futures:  # one task failed: the others are not worth waiting for
            f.cancel()
        raise
    return out


def make_executor(scheduler: str | None = None, workers: int | None = None) -> Executor:
    """Local processes, or the Dask cluster at ``scheduler`` (``HANDBENCH_SCHEDULER`` when unset)."""
    scheduler = scheduler or os.environ.get("HANDBENCH_SCHEDULER") or None
    return DaskExecutor(scheduler) if scheduler else LocalExecutor(workers)
