"""Service performance on loopback: ``tune`` (Madgwick, a 100 s 18-sensor recording) under 10
concurrent clients — target p95 < 150 ms (issue #21: ≤ 60 ms) — and upload + full processing of
the sample session — target < 15 s.  Starts a real uvicorn server on an ephemeral loopback port, bounded in requests
and time, and stops it.  The server runs in its own process (``handbench serve``), so
the clients here do not share its interpreter.

    .venv/bin/python bench/api.py [--requests 100]
"""

from __future__ import annotations

import argparse
import io
import os
import socket
import statistics
import subprocess
import sys
import tempfile
import time
import zipfile
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import httpx

from handbench.api.app import SAMPLE_SESSION
from handbench.simulate.session import write_subject


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def wait_for(port: int, timeout: float = 60.0) -> None:
    t0 = time.time()
    while time.time() - t0 < timeout:
        try:
            httpx.get(f"http://127.0.0.1:{port}/api/health", timeout=1).raise_for_status()
            return
        except httpx.HTTPError:
            time.sleep(0.2)
    raise SystemExit("the server did not start")


def server_cpu_s(pid: int) -> float:
    """User + system CPU seconds of a process so far (Linux ``/proc``)."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def filter_alone_s(root: Path, rec: str) -> float:
    """Fastest of 7 runs of what a tune call computes first — Madgwick (18 sensors, one thread) and
    the joint angles streamed from it — in this process: this machine's speed today, the yardstick
    for the service's cost per call."""
    from handbench.filters import make_params
    from handbench.pipeline import Evaluator

    ev = Evaluator(root)
    ev.imu_angles("madgwick", make_params("madgwick", {"beta": 0.5}), rec)  # compile, calibrate, check inputs
    best = float("inf")
    for i in range(7):
        t0 = time.perf_counter()
        ev.imu_angles("madgwick", make_params("madgwick", {"beta": 0.01 + 0.01 * i}), rec)
        best = min(best, time.perf_counter() - t0)
    return best


def zip_of(folder: Path) -> bytes:
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_STORED) as z:
        for p in sorted(folder.rglob("*")):
            if p.is_file() and p.name != "calibration.json":
                z.write(p, Path(folder.name) / p.relative_to(folder))
    return buf.getvalue()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--requests", type=int, default=100)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        # a ≈ 100 s recording: the full protocol's repeatability_flat (≈ 125 s)
        root = write_subject(Path(tmp) / "sim", 0, 7, "full")
        filter_s = filter_alone_s(root, "repeatability_flat")
        port = free_port()
        env = {**os.environ, "HANDBENCH_IMPORT_SAMPLE": "0"}
        server = subprocess.Popen([sys.executable, "-m", "handbench.cli", "serve", "--port", str(port),
                                   "--data-dir", str(Path(tmp) / "data")], env=env,
                                  stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        wait_for(port)
        base = f"http://127.0.0.1:{port}"
        with httpx.Client(base_url=base, timeout=120) as c:
            t0 = time.perf_counter()
            sid = c.post("/api/sessions?allow_duplicate=true", files={"file": ("S01.zip", zip_of(SAMPLE_SESSION), "application/zip")}).json()["id"]
            rid = c.post(f"/api/sessions/{sid}/runs", json={}).json()["id"]
            while c.get(f"/api/runs/{rid}").json()["status"] not in ("done", "failed", "cancelled"):
                time.sleep(0.1)
            t_sample = time.perf_counter() - t0
            status = c.get(f"/api/runs/{rid}").json()["status"]
            print(f"upload + full processing of the sample session: {t_sample:.2f} s ({status})   "
                  f"target < 15 s: {'met' if t_sample < 15 and status == 'done' else 'NOT met'}")
            sid_full = c.post("/api/sessions?allow_duplicate=true", files={"file": ("S01.zip", zip_of(root), "application/zip")}).json()["id"]
            rec = "repeatability_flat"
            dur = next(r["duration_s"] for r in c.get(f"/api/sessions/{sid_full}").json()["recordings"] if r["id"] == rec)
            t0 = time.perf_counter()
            c.post(f"/api/sessions/{sid_full}/retune", json={"filter": "madgwick", "params": {"beta": 0.05}, "recording": rec})
            print(f"first tune on {rec} after the upload (the recording read and calibrated, kernels compiled "
                  f"before the server reported ready): {1000 * (time.perf_counter() - t0):.0f} ms")

        def one(cc: httpx.Client, i: int) -> float:  # request i has gains of its own: none is cached
            t = time.perf_counter()
            r = cc.post(f"/api/sessions/{sid_full}/retune",
                        json={"filter": "madgwick", "params": {"beta": 0.02 + 1e-4 * i}, "recording": rec})
            r.raise_for_status()
            return time.perf_counter() - t

        def client(first: int, count: int) -> list[float]:
            """One dashboard: its own keep-alive connection (as a browser keeps), one request after
            the other, requests ``first …``."""
            with httpx.Client(base_url=base, timeout=60) as cc:
                return [one(cc, first + i) for i in range(count)]

        cpu0 = server_cpu_s(server.pid)
        alone = sorted(client(0, 20))
        cpu_per_call = (server_cpu_s(server.pid) - cpu0) / 20
        print(f"tune madgwick on {rec}, one client alone: median {1000 * statistics.median(alone):.0f} ms, "
              f"server CPU {1000 * cpu_per_call:.1f} ms per call (10 clients on {os.cpu_count()} cores wait "
              f"≥ {1000 * 10 * cpu_per_call / os.cpu_count():.0f} ms); Madgwick and its joint angles alone, in this "
              f"process: {1000 * filter_s:.1f} ms, so a call costs {cpu_per_call / filter_s:.2f}× that")
        with ThreadPoolExecutor(max_workers=10) as ex:
            per_client = -(-args.requests // 10)
            lat = sorted(x for xs in ex.map(client, [20 + k * per_client for k in range(10)], [per_client] * 10)
                         for x in xs)
        p95 = lat[int(0.95 * (len(lat) - 1))]
        print(f"tune madgwick on {rec} ({dur:.0f} s, 18 sensors), {len(lat)} requests from 10 concurrent "
              f"clients: median {1000 * statistics.median(lat):.0f} ms, p95 {1000 * p95:.0f} ms   "
              f"target p95 < 150 ms: {'met' if p95 < 0.15 else 'NOT met'}; issue #21's ≤ 60 ms: "
              f"{'met' if p95 <= 0.06 else 'NOT met'}")
        server.terminate()
        server.wait(timeout=20)


if __name__ == "__main__":
    main()
