"""Compile (or load from numba's cache) the live path's kernels before the first slider move.

A filter's streamed joint-angle kernel (handbench.fused) compiles on its first call: tens of
seconds on a cold cache, which the first gain change after the service starts would wait for.
:func:`compile_live_kernels` calls every registered filter's streamed form once on a few synthetic
samples of the hand model's sensors (both decompositions), so that the service can do it at
start-up, before it reports itself ready (``/api/health``'s ``ready``), and its two-thread form."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

__all__ = ["compile_live_kernels"]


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
