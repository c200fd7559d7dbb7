"""Compile (or load from numba's cache) the live path's kernels before the first slider move.

A filter's streamed joint-angle kernel (handbench.fused) compiles on its first call: tens of
seconds on a cold cache, which the first gain change after the service starts would wait for.
:func:`compile_live_kernels` calls every registered filter's streamed form once on a few synthetic
samples of the hand model's sensors (both decompositions), so that the service can do it at
start-up, before it reports itself ready (``/api/health``'s ``ready``), and its two-thread form."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np

__all__ = ["compile_live_kernels", "is_warm", "warm_cache"]


def compile_live_kernels(progress: Callable[[str], None] | None = None) -> list[str]:
    """Every streamed kernel compiled once in this process; the filters' names, in order."""
    from handbench.filters import SYNC_REFERENCE, make_params, registry
    from handbench.filters._common import prepare_inputs
    from handbench.fused import in_turn, two_threads
    from handbench.kinematics.joints import DECOMPOSITIONS, JointPairs
    from handbench.model.hand import load_hand_model
    from handbench.runner import compiled_once

    model = load_hand_model()
    sensors = model.sensor_names
    rng = np.random.default_rng(0)
    n, k = 16, 2  # 16 gyro samples at 200 Hz, acc/mag at 100 Hz (the glove's rates)
    s = len(sensors)  # the filters' layout: (sensors, samples, 3)
    gyr = 0.01 * rng.standard_normal((s, n, 3))
    acc = np.array([0.0, 0.0, 9.81]) + 0.05 * rng.standard_normal((s, n // k, 3))
    mag = np.array([20.0, 0.0, -40.0]) + 0.5 * rng.standard_normal((s, n // k, 3))
    mag[~model.sensor_has_mag] = np.nan  # as the glove records: magnetometers on some units only
    inputs = prepare_inputs(gyr, acc, mag, rate_hz=200.0, acc_rate_hz=100.0, q0=None)
    pairs = [JointPairs.of(sensors, model.joint_names, method=m) for m in DECOMPOSITIONS]
    done = []
    specs = registry()  # the sync reference first: every recording's first evaluation needs it
    for name, spec in sorted(specs.items(), key=lambda kv: kv[0] != SYNC_REFERENCE):
        kernel = spec.streamed_kernel()
        if kernel is None:
            continue
        if progress:
            progress(name)
        params = make_params(name)

        def compile_it(kernel=kernel, params=params):
            for p in pairs:
                kernel(inputs, params, p)

        compiled_once(f"{name}:streamed", compile_it)  # the Evaluator's own key: it will not compile again
        part = spec.streamed_part_kernel()
        if part is not None:  # its two-thread form (a tune call that finds the machine idle)
            compiled_once(f"{name}:streamed_part", lambda part=part, params=params: [
                in_turn(two_threads(part, inputs, params, p)) for p in pairs])
        done.append(name)
    return done


# ---- set-up: the numba cache filled before the first `scripts/run` -------------------------

#: the mark, in numba's cache folder, that :func:`warm_cache` finished there (the folder is named
#: after the numerical core's source, so an edit of the core starts unmarked)
STAMP = "handbench-warm"


def cache_dir() -> Path | None:
    """numba's cache folder for this source (``handbench._numba_cache``), or None when numba
    caches elsewhere (the user's ``NUMBA_CACHE_DIR``, an unwritable package)."""
    import os

    text = os.environ.get("NUMBA_CACHE_DIR")
    return Path(text) if text else None


def is_warm() -> bool:
    """Whether this source's kernels were compiled into the cache by :func:`warm_cache`."""
    d = cache_dir()
    return d is not None and (d / STAMP).is_file()


def _evaluate_sample(progress: Callable[[str], None]) -> None:
    """Process (a copy of) the bundled sample as the service does on first start: calibration,
    every registered filter, the joint angles of every decomposition the run and the sync use, the
    metrics and the traces — compiling each kernel on the way."""
    import shutil
    import tempfile

    from handbench.filters import registry
    from handbench.pipeline import Evaluator
    from handbench.resources import SAMPLE_SESSION

    with tempfile.TemporaryDirectory(prefix="handbench-warm-") as tmp:
        copy = Path(tmp) / "S01"
        shutil.copytree(SAMPLE_SESSION, copy, ignore=shutil.ignore_patterns("calibration.json"))
        progress("calibration")
        Evaluator(copy).evaluate(list(registry()), traces=True, progress=progress)


def _part(name: str) -> None:
    """One process's share of :func:`warm_cache`; prints ``step <name>`` as each finishes."""
    def say(step: str) -> None:
        print(f"step {step}", flush=True)

    if name == "live":
        compile_live_kernels(progress=lambda f: say(f"live:{f}"))
    else:
        _evaluate_sample(lambda f: say(f"sample:{f}"))


def warm_cache(*, force: bool = False, stream=None) -> bool:
    """Compile every kernel the dashboard's first minutes need into numba's cache, in two
    processes at once (numba's compiler holds its process's interpreter; the two halves share few
    kernels): the sample session's processing in one, the live path's streamed kernels in the other.
    A progress bar on ``stream`` (stderr).  False when there is nothing to do (already warm, or
    numba caches outside handbench's folder)."""
    import subprocess
    import sys

    from tqdm import tqdm

    d = cache_dir()
    if d is None or (is_warm() and not force):
        return False
    from handbench.filters import registry

    n_filters = len(registry())
    total = (1 + n_filters) + sum(1 for s in registry().values() if s.streamed_kernel() is not None)
    procs = [subprocess.Popen([sys.executable, "-m", "handbench.warmup", "--part", part], stdout=subprocess.PIPE,
                              text=True) for part in ("sample", "live")]
    import threading

    bar = tqdm(total=total, desc="compiling the kernels (first set-up only)", unit="step",
               file=stream or sys.stderr, disable=None)
    lock = threading.Lock()

    def read(p: subprocess.Popen) -> None:
        for line in p.stdout:
            if line.startswith("step "):
                with lock:
                    bar.set_postfix_str(line[5:].strip(), refresh=False)
                    bar.update(1)

    readers = [threading.Thread(target=read, args=(p,), daemon=True) for p in procs]
    for t in readers:
        t.start()
    codes = [p.wait() for p in procs]
    for t in readers:
        t.join()
    bar.close()
    if any(codes):
        raise RuntimeError(f"compiling the kernels failed (exit codes {codes}); the first run will compile them")
    (d / STAMP).write_text("compiled by scripts/setup (python -m handbench.warmup)\n")
    return True


def main(argv: list[str] | None = None) -> int:
    """``python -m handbench.warmup``: :func:`warm_cache` (``--force`` again; ``--part`` is one
    process's share)."""
    import argparse

    ap = argparse.ArgumentParser(prog="python -m handbench.warmup", description=warm_cache.__doc__)
    ap.add_argument("--force", action="store_true", help="compile again even if the cache is marked warm")
    ap.add_argument("--part", choices=("sample", "live"), help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.part:
        _part(args.part)
        return 0
    try:
        done = warm_cache(force=args.force)
    except RuntimeError as e:
        print(f"handbench: {e}", file=__import__("sys").stderr)
        return 1
    if not done and cache_dir() is None:
        print("handbench: numba caches outside handbench's folder (NUMBA_CACHE_DIR or an unwritable package): "
              "the first run compiles the kernels", file=__import__("sys").stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
