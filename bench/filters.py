"""Filter speed: 18 sensors × 120 s (8 with magnetometers), gyro 200 Hz, acc/mag 100 Hz.

Runs handbench's three filters and, on the same data, the peers a user would pick instead:
``ahrs`` Madgwick (pure Python), ``imufusion`` (x-io Fusion, C, one Python call per sample) and
``vqf`` (C++ batch).  Prints seconds (median of ``--repeat`` runs after a warm-up), the same in CPU
seconds of this process, and ratios; then the live path — each filter's joint angles at new gains
on a simulated 126 s, 18-sensor recording, as a tuning call computes them (``--no-live`` skips it).

    .venv/bin/python bench/filters.py [--repeat 5] [--quick] [--no-live]

``--quick`` times ``ahrs`` on one sensor and scales by 18 (it takes ~30 s for all).
The peers get acc/mag held to 200 Hz: their batch APIs need one rate.  Targets (issue #21, the
same run as the peers): Madgwick ≥ 8× vqf's speed, GN+CF ≥ 2×, EKF ≥ 1×; live path ≤ 10 ms per
filter.

Measured on this 2-core machine, shared and loaded (load average 6–7) — two runs each, the code
before the SIMD lanes for GN+CF and the EKF (commit 8e98dda) and after, CPU ms of the process,
vqf ÷ handbench in the same run in brackets:

=========  ===========================  ===========================
filter     before                       after
=========  ===========================  ===========================
Madgwick   23.7, 34.7 (7.4×, 7.3×)      22.1, 28.3 (8.3×, 7.5×)
GN+CF      110.1, 123.2 (1.6×, 2.05×)   37.1, 46.5 (4.9×, 4.6×)
EKF        147.7, 209.2 (1.19×, 1.21×)  47.6, 47.3 (3.9×, 4.5×)
vqf        175.7, 252.9                 183.5, 212.4
=========  ===========================  ===========================

Live path, CPU ms per call (wall ms): before Madgwick 13.3, 18.9 (25.9, 30.3), GN+CF 113, 134
(224, 190), EKF 157, 252 (313, 492); after Madgwick 14.3, 19.8 (22.3, 39.9), GN+CF 31.2, 41.7
(49.2, 85.8), EKF 68.5, 66.4 (140, 166).  The ≤ 10 ms target is not met on this machine.  Under
this load vqf ran 2–3× slower than in quiet sittings (0.13 s), more than handbench's kernels did,
so every ratio to it here is larger than a quiet sitting would give (issue #21 measured Madgwick
3.9×, GN+CF 1.5×, EKF 0.47× before); the before/after factors of one sitting — GN+CF 2.6–3.0×,
EKF 3.1–4.4×, Madgwick 1.1–1.2× (1.2–1.4× CPU in three interleaved pairs of
the call alone) — are the figures to carry over.

Session 11, a quiet sitting (load 0.5–1.4), ``--quick``: Madgwick 9.06×, GN+CF 7.01× (its
Gauss–Newton systems in closed form; 5.10× just before that change), EKF 3.78× vqf; the live path
as a tune call runs it with the pool idle (both threads) 5.7 / 9.5 / 19.4 ms, in one thread 10.9 /
16.2 / 35.5 ms (session 10: one thread only, 12.4 / 27.2 / 38.6 ms).
"""
from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from handbench.filters import run_filter
from handbench.simulate import MPU9150, simulate_imu, smooth_orientations

RATE, T, S = 200.0, 120.0, 18
MARG = [0, 1, 2, 5, 8, 11, 14, 17]


def make_data():
    rng = np.random.default_rng(1)
    n = int(RATE * T)
    q = np.stack([smooth_orientations(n, RATE, rng=rng) for _ in range(S)])
    d = simulate_imu(q, RATE, acc_decimation=2, noise=MPU9150, rng=rng)
    mask = np.ones(S, bool)
    mask[MARG] = False
    d["mag"][mask] = np.nan
    return d


CPU: dict[str, float] = {}  # the same timings in CPU seconds of this process (steadier on a loaded machine)


def timed(fn, repeat, key=None):
    """Median wall-clock seconds of ``repeat`` runs after a warm-up; the median CPU seconds go to
    ``CPU[key]``."""
    fn()  # warm-up (numba compile / cache load)
    times, cpu = [], []
    for _ in range(repeat):
        t0, c0 = time.perf_counter(), time.process_time()
        fn()
        times.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    if key is not None:
        CPU[key] = statistics.median(cpu)
    return statistics.median(times)


def held(a):
    return np.ascontiguousarray(np.repeat(a, 2, axis=-2))


def peer_ahrs(d, sensors):
    from ahrs.filters import Madgwick

    for s in sensors:
        f = Madgwick(frequency=RATE, gain=0.041)
        q = np.array([1.0, 0, 0, 0])
        gyr, acc, mag = d["gyr"][s], held(d["acc"][s]), held(d["mag"][s])
        for i in range(gyr.shape[0]):
            q = f.updateMARG(q, gyr[i], acc[i], mag[i]) if s in MARG else f.updateIMU(q, gyr[i], acc[i])


def peer_imufusion(d):
    import imufusion

    dt = 1.0 / RATE
    for s in range(S):
        ahrs = imufusion.Ahrs()
        ahrs.set_sample_period(dt)
        gyr = np.degrees(d["gyr"][s])
        acc = held(d["acc"][s]) / 9.80665
        mag = held(d["mag"][s])
        if s in MARG:
            for i in range(gyr.shape[0]):
                ahrs.update(gyr[i], acc[i], mag[i])
        else:
            for i in range(gyr.shape[0]):
                ahrs.update_no_magnetometer(gyr[i], acc[i])


def peer_vqf(d):
    from vqf import VQF

    for s in range(S):
        f = VQF(1.0 / RATE)
        gyr = np.ascontiguousarray(d["gyr"][s])
        if s in MARG:
            f.updateBatch(gyr, held(d["acc"][s]), held(d["mag"][s]))
        else:
            f.updateBatch(gyr, held(d["acc"][s]))


def live_path(repeat: int) -> dict[str, dict[str, tuple[float, float]]]:
    """What a live-tuning call computes first, for each filter: its joint angles at new gains on
    a simulated full-protocol recording (repeatability_flat: 18 sensors, ≈ 126 s) — through the
    filter's streamed form, as a tune call computes them (``"tune call"``: at the samples its
    metrics and traces read, ``Evaluator._streamed_angles``, the pool idle: both threads, the lanes
    and then the joint pairs in halves), at every sample on both threads (``"all samples"``) and in
    one thread (``"one thread"``: the fused kernel, what an evaluation or a call under load gets).
    Median wall-clock and CPU seconds of ``repeat`` calls each, at gains of their own (none is
    cached)."""
    import tempfile
    from pathlib import Path

    from handbench.filters import make_params
    from handbench.pipeline import Evaluator
    from handbench.simulate.session import write_subject

    gain = {"madgwick": "beta", "gncf": "alpha", "ekf": "acc_noise"}
    base = {"madgwick": 0.01, "gncf": 0.5, "ekf": 0.002}
    out: dict[str, dict[str, tuple[float, float]]] = {}
    with tempfile.TemporaryDirectory() as tmp:
        ev = Evaluator(write_subject(Path(tmp) / "sim", 0, 7, "full"))
        rec = "repeatability_flat"
        for name in ("madgwick", "gncf", "ekf"):
            out[name] = {}
            at, _ = ev._tune_samples(rec)  # the samples a tune call's metrics and traces read

            def angles(params, how, name=name, at=at):
                if how == "tune call":  # what Evaluator.retune computes: at those samples, the pool idle
                    return ev._streamed_angles(name, params, rec, at, pooled=True, cancelled=None)
                ev.imu_angles(name, params, rec, pooled=how == "all samples")
                ev.forget(name, params, rec)

            for how in ("tune call", "all samples", "one thread"):
                angles(make_params(name, {gain[name]: base[name] * 0.9}), how)  # compile, lay out
                times, cpu = [], []
                for i in range(repeat):
                    params = make_params(name, {gain[name]: base[name] * (1.0 + 0.01 * i)})
                    t0, c0 = time.perf_counter(), time.process_time()
                    angles(params, how)
                    times.append(time.perf_counter() - t0)
                    cpu.append(time.process_time() - c0)
                out[name][how] = statistics.median(times), statistics.median(cpu)
        print(f"a tune call reads {at.size} of the recording's {ev.glove(rec).t_s.shape[0]} samples")
        n = ev.glove(rec).t_s.shape[0]
        print(f"live path: {rec}, {len(ev.glove(rec).sensors)} sensors × {n / 200.0:.0f} s")
    return out


def chain_live_path(repeat: int) -> dict[str, tuple[float, float]]:
    """The hand-chain filter's live tune on the sample's pointing recording (issue #30: ≤ 30 ms of
    server time): its joint angles at a new τ_joint (the tilt cores reused, ``handbench.filters.chain``)
    and at a new τ_acc (everything again), on the shared pool as a tune call runs them.  Median
    wall-clock and CPU seconds."""
    import shutil
    import tempfile
    from pathlib import Path

    from handbench.filters import make_params
    from handbench.pipeline import Evaluator
    from handbench.resources import SAMPLE_SESSION

    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        ev = Evaluator(shutil.copytree(SAMPLE_SESSION, Path(tmp) / "S01", ignore=shutil.ignore_patterns("calibration.json")))
        rec = "circular_pointing"
        ev.imu_angles("chain", make_params("chain"), rec)  # compile, lay out, the cores at the paper's τ_acc
        for gain, base in (("tau_joint", 1.0), ("tau_acc", 3.0)):
            times, cpu = [], []
            for i in range(repeat):
                params = make_params("chain", {gain: base * (1.0 + 0.01 * (i + 1))})
                t0, c0 = time.perf_counter(), time.process_time()
                ev.imu_angles("chain", params, rec, pooled=True)
                times.append(time.perf_counter() - t0)
                cpu.append(time.process_time() - c0)
                ev.forget("chain", params, rec)
            out[gain] = statistics.median(times), statistics.median(cpu)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--quick", action="store_true", help="time ahrs on one sensor and scale by 18")
    ap.add_argument("--no-live", action="store_true", help="skip the live-path timing (it simulates a subject first)")
    args = ap.parse_args()
    d = make_data()
    print(f"{S} sensors × {T:.0f} s, gyro {RATE:.0f} Hz ({S * int(RATE * T):,} updates), acc/mag 100 Hz")
    rows = {}
    for name in ("madgwick", "gncf", "ekf"):
        rows[f"handbench {name}"] = timed(
            lambda name=name: run_filter(name, d["gyr"], d["acc"], d["mag"], rate_hz=RATE,
                                         acc_rate_hz=RATE / 2), args.repeat, f"handbench {name}")
    rows["vqf (C++ batch)"] = timed(lambda: peer_vqf(d), args.repeat, "vqf (C++ batch)")
    rows["imufusion (C, per-sample call)"] = timed(lambda: peer_imufusion(d), max(1, args.repeat // 2))
    if args.quick:
        t0 = time.perf_counter()
        peer_ahrs(d, [0])
        rows["ahrs Madgwick (pure Python, 1 sensor × 18)"] = (time.perf_counter() - t0) * S
    else:
        t0 = time.perf_counter()
        peer_ahrs(d, range(S))
        rows["ahrs Madgwick (pure Python)"] = time.perf_counter() - t0
    ours = rows["handbench madgwick"]
    vqf_s = rows["vqf (C++ batch)"]
    width = max(len(k) for k in rows)
    print(f"{'implementation':<{width}}  {'seconds':>9}  {'× handbench madgwick':>21}  {'vqf ÷ this':>10}")
    for k, v in rows.items():
        print(f"{k:<{width}}  {v:9.4f}  {v / ours:21.1f}  {vqf_s / v:10.2f}")
    targets = {"handbench madgwick": 8.0, "handbench gncf": 2.0, "handbench ekf": 1.0}  # issue #21: × vqf's speed
    for k, lim in targets.items():
        ratio, ratio_cpu = vqf_s / rows[k], CPU["vqf (C++ batch)"] / CPU[k]
        print(f"target {k} ≥ {lim:g}× vqf's speed: {'met' if ratio >= lim else 'NOT met'} ({ratio:.2f}×; "
              f"in CPU time {1000 * CPU[k]:.1f} ms vs vqf {1000 * CPU['vqf (C++ batch)']:.1f} ms, {ratio_cpu:.2f}×)")
    ahrs_key = next(k for k in rows if k.startswith("ahrs"))
    fusion_key = next(k for k in rows if k.startswith("imufusion"))
    print(f"madgwick vs ahrs: {rows[ahrs_key] / ours:.0f}× (target ≥ 500×); "
          f"vs imufusion: {rows[fusion_key] / ours:.1f}× (target ≥ 10×)")
    if not args.no_live:
        for name, ways in live_path(max(args.repeat, 7)).items():
            (t, c), (ta, ca), (t1, c1) = ways["tune call"], ways["all samples"], ways["one thread"]
            print(f"live path {name}: tune call (the samples it reads, pool idle: two threads) {1000 * t:.1f} ms, "
                  f"CPU {1000 * c:.1f} ms (target ≤ 10 ms: {'met' if t <= 0.010 else 'NOT met'}); every sample, "
                  f"two threads {1000 * ta:.1f} ms (CPU {1000 * ca:.1f}), one thread {1000 * t1:.1f} ms (CPU {1000 * c1:.1f})")
        for gain, (t, c) in chain_live_path(max(args.repeat, 7)).items():
            print(f"live path chain, a new {gain} on the sample's circular pointing: {1000 * t:.1f} ms, CPU {1000 * c:.1f} ms "
                  f"(target ≤ 30 ms: {'met' if t <= 0.030 else 'NOT met'})")


if __name__ == "__main__":
    main()
