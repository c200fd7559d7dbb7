"""The import page end to end in Debian's Chromium: a folder of per-sensor CSV files (written by
pandas from the sample session, see test_import.write_per_sensor) chosen in the page, the proposed
mapping shown and edited, a wrong unit refused with check's reason, the right one imported into the
service's storage with check's report shown, the mapping downloaded and accepted by
``handbench import --mapping``.  A screenshot goes to test-artifacts/import.png."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import httpx
import numpy as np
import pytest
from test_api_crash import free_port
from test_dashboard_e2e import ARTIFACTS, CHROMIUM, WEBGL_ARGS
from test_import import originals, write_per_sensor

from handbench.api.app import FRONTEND_DIST
from handbench.io.importer import Mapping
from handbench.io.session import load_session


@pytest.fixture(scope="module")
def service(tmp_path_factory):
    assert (FRONTEND_DIST / "index.html").is_file(), "the dashboard is not built: run scripts/setup"
    data = tmp_path_factory.mktemp("data")
    port = free_port()
    env = {**os.environ, "HANDBENCH_IMPORT_SAMPLE": "0"}
    proc = subprocess.Popen([sys.executable, "-m", "handbench.cli", "serve", "--port", str(port), "--data-dir",
                             str(data)], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env)
    base = f"http://127.0.0.1:{port}"
    t0 = time.time()
    while True:
        try:
            if httpx.get(f"{base}/api/health", timeout=1).status_code == 200:
                break
        except httpx.HTTPError:
            assert time.time() - t0 < 60 and proc.poll() is None, "the service did not start"
            time.sleep(0.2)
    yield base, data
    proc.terminate()
    proc.communicate(timeout=20)


def test_import_page(service, tmp_path):
    from playwright.sync_api import sync_playwright

    base, data = service
    original = originals(2.0)
    src = write_per_sensor(original, tmp_path / "S09")
    ARTIFACTS.mkdir(exist_ok=True)
    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=CHROMIUM, args=WEBGL_ARGS)
        page = browser.new_page(viewport={"width": 1280, "height": 900}, accept_downloads=True)
        errors = []
        page.on("pageerror", lambda e: errors.append(str(e)))
        page.on("console", lambda m: errors.append(m.text) if "Content Security Policy" in m.text else None)
        page.goto(base + "/")
        page.get_by_test_id("import-link").click()
        page.get_by_role("heading", name="Import a glove's recordings").wait_for()

        page.get_by_test_id("import-folder").set_input_files(str(src))
        page.get_by_test_id("import-upload").click()
        page.get_by_test_id("import-columns").wait_for(timeout=60000)
        rows = page.locator("[data-testid=import-columns] tbody tr")
        assert rows.count() == 9  # gyro, acc, mag × 3 axes, for every sensor's file
        assert page.get_by_label("time column").input_value() == "Time (ms)"
        assert page.get_by_label("time unit").input_value() == "ms"
        assert page.get_by_label("kind of anatomical_calibration").input_value() == "anatomical_calibration"
        assert page.get_by_label("sensor of file I_PRX").input_value() == "I_PRX"
        assert page.get_by_label("unit of AccX (g)").input_value() == "g"
        assert page.get_by_label("subject id").input_value() == "S09"
        # nothing is imported before the hand length is given
        assert page.get_by_test_id("import-confirm").is_disabled()
        assert "give the hand length" in page.get_by_test_id("import-todo").inner_text()
        page.get_by_label("hand length").fill("0.1954")
        page.screenshot(path=str(ARTIFACTS / "import-mapping.png"), full_page=True)

        # a wrong unit: the session would not pass check, and the page says why
        page.get_by_label("unit of AccX (g)").select_option("m/s^2")
        page.get_by_test_id("import-confirm").click()
        page.get_by_test_id("import-error").wait_for(timeout=120000)
        assert "unit mismatch: median accelerometer norm" in page.get_by_test_id("import-error").inner_text()
        page.get_by_label("unit of AccX (g)").select_option("g")

        with page.expect_download() as dl:
            page.get_by_test_id("import-download-mapping").click()
        saved = Mapping.loads(Path(dl.value.path()).read_bytes())
        assert saved.time.column == "Time (ms)" and len(saved.columns) == 9
        assert saved.kinds == {rid: o["kind"] for rid, o in original.items()}

        page.get_by_test_id("import-confirm").click()
        page.get_by_test_id("import-write-progress").wait_for()  # the service's steps while it writes
        page.get_by_test_id("import-result").wait_for(timeout=120000)
        assert page.get_by_test_id("import-write-progress").count() == 0
        text = page.get_by_test_id("check-result").inner_text()
        assert text.splitlines()[-1] == "valid" and "session S09: hand length 0.195 m" in text
        page.screenshot(path=str(ARTIFACTS / "import.png"), full_page=True)
        assert errors == []
        page.get_by_role("link", name="Open session S09's dashboard").wait_for()

        # the next recording of the same glove: the folder with the saved mapping, one step to the table
        mapping_file = tmp_path / "S09-mapping.json"
        mapping_file.write_bytes(Path(dl.value.path()).read_bytes())
        page.reload()  # (answered 304: the page's policy must survive it)
        page.get_by_role("heading", name="Import a glove's recordings").wait_for()
        page.get_by_test_id("import-folder").set_input_files(str(src))
        page.get_by_test_id("import-saved-mapping").set_input_files(str(mapping_file))
        page.get_by_test_id("import-upload").click()
        page.get_by_test_id("import-columns").wait_for(timeout=60000)
        assert page.locator("[data-testid=import-columns] tbody tr").count() == 9
        assert page.get_by_test_id("import-open").count() == 0
        assert page.get_by_label("kind of sensor_calibration").input_value() == "sensor_calibration"
        browser.close()
    sessions = httpx.get(f"{base}/api/sessions").json()
    assert [s["subject"] for s in sessions] == ["S09"]
    stored = load_session(data / "sessions" / sessions[0]["id"])
    for rec in stored.recordings:
        np.testing.assert_allclose(rec.glove.gyr_rad_s, original[rec.id]["gyr"], atol=1e-12)
        np.testing.assert_allclose(rec.glove.acc_m_s2, original[rec.id]["acc"], atol=1e-12)
    # the downloaded mapping imports the same folder from the command line in one step
    (tmp_path / "m.json").write_text(json.dumps(saved.to_json()))
    r = subprocess.run([sys.executable, "-m", "handbench.cli", "import", str(src), "--mapping", str(tmp_path / "m.json"),
                        "--out", str(tmp_path / "cli"), "--hand-length", "0.1954"], capture_output=True, text=True,
                       timeout=300)
    assert r.returncode == 0, r.stderr
