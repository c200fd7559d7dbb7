"""A filter plug-in end to end (#19.2): ``examples/plugin-filter`` (Mahony's filter) is pip-installed
into a folder of its own and handbench, run with that folder on its path, finds it through the
``handbench.filters`` entry point — in the CLI, the registry, the service (``/api/filters``, a run,
live tuning), the reports, the 3D view's hands and the optimiser's grids — with no change to
handbench.  This process never imports the plug-in (the schema tests see the built-ins only)."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest
from conftest import ROOT

PLUGIN = ROOT / "examples" / "plugin-filter"

SCRIPT = r"""
import json, sys, time
from fastapi.testclient import TestClient

from handbench.cli import main

from handbench.filters.registry import registry, spec
from handbench.optimise import GRIDS
from handbench.viewer.scene import HAND_NAMES
from handbench.api.app import create_app
from handbench.api.settings import Settings
from handbench.pipeline import Evaluator

out = {"registry": list(registry()), "cli": main(["broad", sys.argv[2], "--filter", "mahony", "--set", "kp=2", "--json"]),
       "grid": GRIDS["mahony"], "hands": list(HAND_NAMES)}
app = create_app(Settings(data_dir=sys.argv[3], import_sample=False))
with TestClient(app, base_url="http://localhost") as c:
    out["filters"] = c.get("/api/filters").json()
    with open(sys.argv[4], "rb") as f:
        sid = c.post("/api/sessions?allow_duplicate=true", files={"file": ("S01.zip", f.read(), "application/zip")}).json()["id"]
    run = c.post(f"/api/sessions/{sid}/runs", json={"filters": ["madgwick", "mahony"]}).json()
    t0 = time.time()
    while c.get(f"/api/runs/{run['id']}").json()["status"] not in ("done", "failed") and time.time() - t0 < 300:
        time.sleep(0.2)
    res = c.get(f"/api/runs/{run['id']}/result").json()
    out["run"] = {a: v["table_ii"] for a, v in res["algorithms"].items()}
    t = c.post(f"/api/sessions/{sid}/retune", json={"filter": "mahony", "params": {"kp": 3.0},
                                                "recording": "circular_pointing"})
    out["tune"] = [t.status_code, t.json()["params"], t.json()["metrics"]]
    bad = c.post(f"/api/sessions/{sid}/retune", json={"filter": "mahony", "params": {"kp": 11.0e3},
                                                  "recording": "circular_pointing"})
    out["tune_bad"] = [bad.status_code, bad.json()["message"]]
    out["report"] = "Mahony (plug-in)" in c.get(f"/api/runs/{run['id']}/report").text
# a study's report with all five filters (the paper's three, VQF, the plug-in), its PDF too
from handbench.simulate.session import simulate_study
simulate_study(sys.argv[5], 3, 11, "short", workers=2)
out["study"] = main(["report", sys.argv[5], "--out", sys.argv[5] + "/r.html", "--pdf", sys.argv[5] + "/r.pdf",
                     "--filters", "ekf", "gncf", "madgwick", "vqf", "mahony"])
print("RESULT " + json.dumps(out))
"""


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    target = tmp_path_factory.mktemp("plugin")
    r = subprocess.run([sys.executable, "-m", "pip", "install", "--quiet", "--no-deps",
                        "--target", str(target), str(PLUGIN)], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    return target


def test_the_example_plugin_is_everywhere(installed, tmp_path):
    import zipfile

    sample = ROOT / "sample_data" / "simulated" / "S01"
    z = tmp_path / "S01.zip"
    with zipfile.ZipFile(z, "w") as f:
        for p in sorted(sample.rglob("*")):
            if p.is_file() and p.name != "calibration.json":
                f.write(p, "S01/" + p.relative_to(sample).as_posix())
    broad = sorted((ROOT / "sample_data" / "broad").glob("*.hdf5"))[0]
    env = {**os.environ, "PYTHONPATH": str(installed)}
    r = subprocess.run([sys.executable, "-c", SCRIPT, "x", str(broad), str(tmp_path / "data"), str(z),
                        str(tmp_path / "study")],
                       capture_output=True, text=True, timeout=900, env=env, cwd=tmp_path)
    assert r.returncode == 0, r.stderr[-3000:]
    line = next(ln for ln in r.stdout.splitlines() if ln.startswith("RESULT "))
    out = json.loads(line[len("RESULT "):])
    assert out["registry"] == ["ekf", "gncf", "madgwick", "vqf", "chain", "mahony"]  # built-ins, then the plug-in
    assert out["cli"] == 0 and '"mean_total_rmse_deg"' in r.stdout
    assert out["grid"] == {"kp": [0.1, 0.3, 1.0, 3.0], "ki": [0.0, 0.01, 0.05]}
    assert "mahony" in out["hands"]
    info = next(f for f in out["filters"] if f["name"] == "mahony")
    assert info["label"] == "Mahony (plug-in)" and info["color"] == "#9467bd" and info["beyond_paper"]
    assert [(g["name"], g["default"], g["min"], g["max"]) for g in info["gains"]] == [("kp", 1.0, 0.0, 10.0),
                                                                                    ("ki", 0.0, 0.0, 1.0)]
    assert set(out["run"]) == {"madgwick", "mahony"}
    assert all(np.isfinite(v) for v in out["run"]["mahony"].values())
    code, params, metrics = out["tune"]
    assert code == 200 and params == {"kp": 3.0, "ki": 0.0} and np.isfinite(metrics["pointing_rmse_deg"])
    assert out["tune_bad"][0] == 422 and "kp" in out["tune_bad"][1]
    assert out["report"]
    assert out["study"] == 0
    page = (tmp_path / "study" / "r.html").read_text()
    assert all(f"<th>{label}</th>" in page for label in ("EKF", "GN+CF", "Madgwick", "VQF (beyond the paper)", "Mahony (plug-in)"))
    assert "α = 0.05 / 10 = 0.005" in page  # Bonferroni over the 10 pairs of 5 filters
    pdf = (tmp_path / "study" / "r.pdf").read_bytes()
    assert pdf.startswith(b"%PDF") and pdf.count(b"/Type /Page") >= 3  # a 500 before (widths for three)


def test_mahony_closed_form_cases(installed):
    """The example filter itself: with k_P = k_I = 0 it integrates the gyro (a constant rate about
    z for 2 s turns the heading by exactly ω t, to first-order integration's error); at rest with
    k_P > 0 it converges to the accelerometer's and magnetometer's orientation."""
    code = r"""
import json, math, numpy as np
from handbench_mahony import MahonyParams, mahony
from handbench.kinematics.quaternion import quat_from_acc_mag, quat_angle_between
n = 400; w = 0.8
gyr = np.tile([0.0, 0.0, w], (n, 1)); acc = np.tile([0.0, 0.0, 9.81], (n // 2, 1)); mag = np.tile([20.0, 0.0, -40.0], (n // 2, 1))
q = mahony(gyr, acc, mag, rate_hz=200.0, acc_rate_hz=100.0, params=MahonyParams(kp=0.0), q0=np.array([1.0, 0, 0, 0])).quat_wxyz
heading = 2 * math.atan2(q[-1, 3], q[-1, 0])
rest = np.zeros((8000, 3)); a = np.tile([1.0, 2.0, 9.5], (4000, 1)); m = np.tile([15.0, 10.0, -40.0], (4000, 1))
q2 = mahony(rest, a, m, rate_hz=200.0, acc_rate_hz=100.0, params=MahonyParams(kp=5.0), q0=np.array([1.0, 0, 0, 0])).quat_wxyz
want = quat_from_acc_mag(a[0], m[0])
print("RESULT " + json.dumps([heading, float(np.degrees(quat_angle_between(q2[-1], want)))]))
"""
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300,
                       env={**os.environ, "PYTHONPATH": str(installed)})
    assert r.returncode == 0, r.stderr[-3000:]
    heading, err_deg = json.loads(next(ln for ln in r.stdout.splitlines() if ln.startswith("RESULT "))[7:])
    # first-order integration of a constant rate about one axis, normalised each step, is exact up
    # to the normalisation's atan(ω dt / 2) per step: n · 2 atan(ω dt / 2)
    assert heading == pytest.approx(400 * 2 * np.arctan(0.8 / 200 / 2), rel=1e-12)
    # exponential convergence from 42° off: the heading's rate is k_P times the field's horizontal
    # share (here ≈ 0.35), so after 40 s at k_P = 5 the error is e^(−70)-small; measured 2e-7°
    assert err_deg < 1e-5
