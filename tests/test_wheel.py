"""The built wheel works on its own (#19.5): ``pip wheel backend`` installed into a folder, run
from outside the checkout with that folder first on the path, reads its package data (the hand
model), checks and evaluates the sample session from the CLI, and serves the API."""

import json
import os
import shutil
import socket
import subprocess
import sys
import time
import zipfile

import httpx
import pytest
from conftest import ROOT


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("wheel")
    # built from a copy: setuptools writes build/ and *.egg-info beside the sources
    src = shutil.copytree(ROOT / "backend", tmp / "src",
                          ignore=shutil.ignore_patterns("__pycache__", "build", "*.egg-info", "*.nbi", "*.nbc"))
    r = subprocess.run([sys.executable, "-m", "pip", "wheel", "--quiet", "--no-deps", "-w", str(tmp / "dist"),
                        str(src)], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    wheel = next((tmp / "dist").glob("handbench-*.whl"))
    names = zipfile.ZipFile(wheel).namelist()
    assert "handbench/data/hand_model.json" in names and not any(n.startswith(("tests/", "shared/")) for n in names)
    r = subprocess.run([sys.executable, "-m", "pip", "install", "--quiet", "--no-deps", "--target", str(tmp / "site"),
                        str(wheel)], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    return tmp


def _run(installed, *args, **kw):
    env = {**os.environ, "PYTHONPATH": str(installed / "site")}
    env.pop("HANDBENCH_HAND_MODEL", None)
    return subprocess.run([sys.executable, *args], capture_output=True, text=True, cwd=installed, env=env, **kw)


def test_the_wheel_runs_the_cli_from_its_own_files(installed):
    r = _run(installed, "-c", "import handbench, handbench.model.hand as h; print(handbench.__file__); "
                              "print(h.default_model_path()); print(len(h.load_hand_model().joint_names))", timeout=120)
    assert r.returncode == 0, r.stderr
    where, model, joints = r.stdout.split()
    assert where.startswith(str(installed / "site")) and model.startswith(str(installed / "site")) and joints == "20"
    sample = ROOT / "sample_data" / "simulated" / "S01"
    r = _run(installed, "-m", "handbench.cli", "check", str(sample), timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    out = installed / "result.json"
    r = _run(installed, "-m", "handbench.cli", "evaluate", str(sample), "--filters", "madgwick", "--json", str(out),
             timeout=900)
    assert r.returncode == 0, r.stdout + r.stderr
    res = json.loads(out.read_text())
    assert res["provenance"]["software"].startswith("handbench") and res["algorithms"]["madgwick"]["table_ii"]


def test_the_wheel_serves_the_api(installed):
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    # as the Docker image runs it: the sample session copied beside the installed package
    sample = shutil.copytree(ROOT / "sample_data" / "simulated" / "S01", installed / "sample" / "S01")
    env = {**os.environ, "PYTHONPATH": str(installed / "site"), "HANDBENCH_SAMPLE_DIR": str(sample)}
    log = open(installed / "serve.log", "w")
    proc = subprocess.Popen([sys.executable, "-m", "handbench.cli", "serve", "--port", str(port), "--data-dir",
                             str(installed / "data")], cwd=installed, env=env, stdout=log, stderr=subprocess.STDOUT)
    try:
        t0 = time.time()
        while True:
            try:
                if httpx.get(f"http://127.0.0.1:{port}/api/health", timeout=2).status_code == 200:
                    break
            except httpx.TransportError:
                pass
            assert proc.poll() is None and time.time() - t0 < 120, (installed / "serve.log").read_text()
            time.sleep(0.3)
        filters = httpx.get(f"http://127.0.0.1:{port}/api/filters").json()
        assert [f["name"] for f in filters] == ["ekf", "gncf", "madgwick", "vqf", "chain"]
        metrics = httpx.get(f"http://127.0.0.1:{port}/api/metrics").json()
        assert metrics[4]["field"] == "static_dof_error_deg" and metrics[4]["paper"]["madgwick"] == [9.7, 1.28]
        listed = httpx.get(f"http://127.0.0.1:{port}/api/sessions").json()
        assert [s["subject"] for s in listed] == ["S01"]  # imported from HANDBENCH_SAMPLE_DIR
    finally:
        proc.terminate()
        proc.wait(timeout=30)
        log.close()
