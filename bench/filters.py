"""Filter speed: 18 sensors × 120 s (8 with magnetometers), gyro 200 Hz, acc/mag 100 Hz.

Runs handbench's three filters and, on the same data, the peers a user would pick instead:
``ahrs`` Madgwick (pure Python), ``imufusion`` (x-io Fusion, C, one Python call per sample) and
``vqf`` (C++ batch).  Prints seconds (median of ``--repeat`` runs after a warm-up) and ratios.

    .venv/bin/python bench/filters.py [--repeat 5] [--quick]

``--quick`` times ``ahrs`` on one sensor and scales by 18 (it takes ~30 s for all).
The peers get acc/mag held to 200 Hz: their batch APIs need one rate.  Targets on a 2-core machine
(issue #2): Madgwick ≤ 0.04 s, GN+CF ≤ 0.15 s, EKF ≤ 0.25 s.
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


def live_path(repeat: int) -> dict[str, tuple[float, float]]:
    """What a live-tuning call computes first, for each filter: its joint angles at new gains on
    a simulated full-protocol recording (repeatability_flat: 18 sensors, ≈ 126 s) — through the
    filter's streamed form where it has one (the service's path, ``Evaluator.imu_angles``).
    Median wall-clock and CPU seconds of ``repeat`` calls, each at gains of its own (none is cached)."""
    import tempfile
    from pathlib import Path

    from handbench.filters import make_params
    from handbench.pipeline import Evaluator
    from handbench.simulate.session import write_subject

    gain = {"madgwick": "beta", "gncf": "alpha", "ekf": "acc_noise"}
    base = {"madgwick": 0.01, "gncf": 0.5, "ekf": 0.002}
    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        ev = Evaluator(write_subject(Path(tmp) / "sim", 0, 7, "full"))
        rec = "repeatability_flat"
        for name in ("madgwick", "gncf", "ekf"):
            ev.imu_angles(name, make_params(name, {gain[name]: base[name] * 0.9}), rec)  # compile, calibrate, lay out
            times, cpu = [], []
            for i in range(repeat):
                params = make_params(name, {gain[name]: base[name] * (1.0 + 0.01 * i)})
                t0, c0 = time.perf_counter(), time.process_time()
                ev.imu_angles(name, params, rec)
                times.append(time.perf_counter() - t0)
                cpu.append(time.process_time() - c0)
                ev.forget(name, params, rec)
            out[name] = statistics.median(times), statistics.median(cpu)
        n = ev.glove(rec).t_s.shape[0]
        print(f"live path: {rec}, {len(ev.glove(rec).sensors)} sensors × {n / 200.0:.0f} s")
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
        for name, (t, c) in live_path(max(args.repeat, 7)).items():
            print(f"live path {name}: {1000 * t:.1f} ms, CPU {1000 * c:.1f} ms (target ≤ 10 ms: "
                  f"{'met' if t <= 0.010 else 'NOT met'})")


if __name__ == "__main__":
    main()
