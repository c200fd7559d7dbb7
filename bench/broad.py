"""`handbench broad` over 30 BROAD trials: where the time goes, against the filters' own time.

The six trials of ``sample_data/broad`` (BROAD, CC BY 4.0), each given five times: 30 trials,
1.57 million samples at 285.7 Hz, one IMU each.  For each filter, in one sitting:

* **command** — wall seconds of the whole command as a user runs it (``handbench broad FILES
  --filter NAME --json`` in a new process: start-up, reading, filter, metric, output), median of
  ``--repeat`` runs;
* **breakdown** — the same steps timed one by one in a new process: the import of handbench's
  command line, the numba kernels loaded from the cache (the first call), reading the 30 files
  (one after the other, as nothing else runs beside it here), the filter and the metric;
* **filter** — the filters' own time: the 30 filter calls, warm, median of ``--repeat`` passes;
* **ratio** — command ÷ filter (issue #21's target: ≤ 2).

The peer, in the same sitting: ``vqf``'s own C++ batch update (``VQF.updateBatch``, 9D, its
defaults) on the same 30 trials, called directly — what a user would run instead of handbench's
filters; the row ``vqf`` is handbench's adapter around it (held samples, NWU, its 6D heading).

    .venv/bin/python bench/broad.py [--repeat 5] [--filters madgwick gncf ekf vqf]

Run it on a quiet machine or read the load averages it prints: on this 2-core machine other
work shares the cores.
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
TRIALS = sorted((ROOT / "sample_data" / "broad").glob("*.hdf5"))
COPIES = 5  # 6 trials × 5 = 30

#: the breakdown, in a process of its own (so the import is a first import); prints one JSON line
BREAKDOWN = r"""
import gc, json, sys, time
t0 = time.perf_counter()
gc.disable()  # as the command's process does (handbench.__main__)
import handbench.cli  # what `handbench broad` imports before it starts
gc.freeze()
gc.enable()
t1 = time.perf_counter()
import numpy as np
from handbench.benchmarks.broad import broad_errors, broad_initial_state
from handbench.filters import make_params, spec
from handbench.io.broad import read_broad
name, files = sys.argv[1], sys.argv[2:]
fn, params = spec(name).run, make_params(name)
t2 = time.perf_counter()
first = read_broad(files[0])
fn(first.gyr_rad_s[:64], first.acc_m_s2[:64], first.mag_uT[:64], rate_hz=first.rate_hz, params=params)
unit = np.tile([1.0, 0.0, 0.0, 0.0], (64, 1))
broad_errors(unit, unit, np.ones(64, bool))
t3 = time.perf_counter()
trials = [read_broad(p) for p in files]
t4 = time.perf_counter()
filt = metric = 0.0
for t in trials:
    a = time.perf_counter()
    out = fn(t.gyr_rad_s, t.acc_m_s2, t.mag_uT, rate_hz=t.rate_hz, params=params,
             q0=broad_initial_state(t.acc_m_s2[0], t.mag_uT[0]))
    b = time.perf_counter()
    broad_errors(out.quat_wxyz, t.opt_quat_enu, t.movement)
    metric += time.perf_counter() - b
    filt += b - a
print(json.dumps({"import": t1 - t0, "kernels": t3 - t2, "read": t4 - t3, "filter": filt, "metric": metric,
                  "samples": sum(t.gyr_rad_s.shape[0] for t in trials)}))
"""


def load() -> str:
    return "load " + " ".join(f"{x:.2f}" for x in os.getloadavg())


def command_seconds(name: str, files: list[str], repeat: int) -> float:
    exe = Path(sys.executable).with_name("handbench")
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        p = subprocess.run([str(exe), "broad", *files, "--filter", name, "--json"], capture_output=True, text=True)
        times.append(time.perf_counter() - t0)
        if p.returncode != 0:
            raise SystemExit(f"handbench broad --filter {name} failed: {p.stderr}")
        json.loads(p.stdout)
    return statistics.median(times)


def breakdown(name: str, files: list[str]) -> dict:
    p = subprocess.run([sys.executable, "-c", BREAKDOWN, name, *files], capture_output=True, text=True, check=True)
    return json.loads(p.stdout.strip().splitlines()[-1])


def filter_seconds(name: str, trials, repeat: int) -> float:
    """The 30 filter calls, warm: median of ``repeat`` passes."""
    from handbench.benchmarks.broad import broad_initial_state
    from handbench.filters import make_params, spec

    fn, params = spec(name).run, make_params(name)
    q0 = [broad_initial_state(t.acc_m_s2[0], t.mag_uT[0]) for t in trials]
    passes = []
    for r in range(repeat + 1):
        t0 = time.perf_counter()
        for t, q in zip(trials, q0):
            fn(t.gyr_rad_s, t.acc_m_s2, t.mag_uT, rate_hz=t.rate_hz, params=params, q0=q)
        if r:  # the first pass loads the kernels
            passes.append(time.perf_counter() - t0)
    return statistics.median(passes)


def vqf_peer_seconds(trials, repeat: int) -> float:
    """vqf's own batch update (9D, defaults) on the same trials, median of ``repeat`` passes."""
    import numpy as np
    from vqf import VQF

    passes = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        for t in trials:
            f = VQF(1.0 / t.rate_hz)
            f.updateBatch(np.ascontiguousarray(t.gyr_rad_s), np.ascontiguousarray(t.acc_m_s2),
                          np.ascontiguousarray(t.mag_uT))
        passes.append(time.perf_counter() - t0)
    return statistics.median(passes)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--filters", nargs="+", default=["madgwick", "gncf", "ekf", "vqf"])
    args = ap.parse_args()
    from handbench.io.broad import read_broad

    files = [str(p) for p in TRIALS] * COPIES
    trials = [read_broad(p) for p in files]
    n = sum(t.gyr_rad_s.shape[0] for t in trials)
    print(f"{len(files)} BROAD trials ({len(TRIALS)} files × {COPIES}), {n:,} samples; {load()}")
    peer = vqf_peer_seconds(trials, args.repeat)
    print(f"peer: vqf {VQF_VERSION()} C++ updateBatch on the same trials: {peer:.3f} s ({1e6 * peer / n:.3f} µs/sample)")
    head = (f"{'filter':<9} {'command':>8} {'import':>7} {'kernels':>8} {'read':>6} {'filter':>7} {'metric':>7}"
            f" {'µs/smp':>7} {'ratio':>6} {'÷ vqf':>6}   (seconds; ratio = command ÷ filter, target ≤ 2)")
    print(head)
    for name in args.filters:
        cmd = command_seconds(name, files, args.repeat)
        b = breakdown(name, files)
        f = filter_seconds(name, trials, args.repeat)
        print(f"{name:<9} {cmd:8.3f} {b['import']:7.3f} {b['kernels']:8.3f} {b['read']:6.3f} {f:7.3f} "
              f"{b['metric']:7.3f} {1e6 * f / n:7.3f} {cmd / f:6.2f} {f / peer:6.2f}   {load()}")


def VQF_VERSION() -> str:  # noqa: N802 - reads like the package's own
    from importlib.metadata import version

    return version("vqf")


if __name__ == "__main__":
    main()
