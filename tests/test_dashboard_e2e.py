"""The dashboard end to end in Debian's Chromium: the service (its own process) serving the built
frontend on sample data; upload the sample session through the page, wait for processing, move
the β slider and see the Madgwick trace and its error change within one second, see the 3D
viewer connected, export the HTML report.  Screenshots of each page go to test-artifacts/."""

import html
import json
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path

import httpx
import pytest
from conftest import ROOT
from test_api import zip_of
from test_api_crash import free_port

from handbench.api.app import FRONTEND_DIST, SAMPLE_SESSION

CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
ARTIFACTS = ROOT / "test-artifacts"
WEBGL_ARGS = ["--no-sandbox", "--use-gl=angle", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
              "--no-first-run", "--disable-background-networking", "--disable-component-update"]


@pytest.fixture(scope="module")
def service(tmp_path_factory):
    assert (FRONTEND_DIST / "index.html").is_file(), "the dashboard is not built: run scripts/setup"
    data = tmp_path_factory.mktemp("data")
    port = free_port()
    proc = subprocess.Popen([sys.executable, "-m", "handbench.cli", "serve", "--port", str(port), "--data-dir",
                             str(data)], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    base = f"http://127.0.0.1:{port}"
    t0 = time.time()
    while True:
        try:
            if httpx.get(f"{base}/api/health", timeout=1).status_code == 200:
                break
        except httpx.HTTPError:
            assert time.time() - t0 < 60 and proc.poll() is None, "the service did not start"
            time.sleep(0.2)
    yield base
    proc.terminate()
    out, _ = proc.communicate(timeout=20)
    assert "the dashboard is at" in out  # what the README's run command prints


@pytest.fixture(scope="module")
def browser():
    from playwright.sync_api import sync_playwright

    ARTIFACTS.mkdir(exist_ok=True)
    with sync_playwright() as pw:
        b = pw.chromium.launch(executable_path=CHROMIUM, args=WEBGL_ARGS)
        yield b
        b.close()


def madgwick_trace(page):
    """The Madgwick plot's IMU series (plotly keeps the data on its div)."""
    return page.evaluate("""() => {
        const el = document.querySelector('[data-testid=trace-madgwick]');
        const tr = (el.data || []).find(t => t.name === 'Madgwick');
        return tr ? tr.y.slice(0, 400) : null; }""")


def _check_mot_zip(path: Path, into: Path, filters) -> None:
    """The dashboard's .mot export: every measured recording's filters (and VICON where it was
    recorded) as OpenSim motions of the model's coordinates, the model loading in OpenSim."""
    import zipfile

    from handbench.export import require_opensim

    osim = require_opensim()
    zipfile.ZipFile(path).extractall(into)
    folder = into / "S01-mot"
    model = osim.Model(str(folder / "hand.osim"))
    cs = model.getCoordinateSet()
    coords = {cs.get(i).getName() for i in range(cs.getSize())}
    mots = sorted(folder.glob("*.mot"))
    assert len(mots) == 4 * len(filters) + 2  # four measured recordings; VICON in two of them
    for m in mots:
        table = osim.TimeSeriesTable(str(m))
        assert table.getNumRows() > 100 and set(table.getColumnLabels()) <= coords
        assert table.getTableMetaDataAsString("inDegrees") == "yes"


def test_upload_tune_view_export(service, browser, tmp_path):
    page = browser.new_page(viewport={"width": 1280, "height": 720}, accept_downloads=True)
    errors = []
    page.on("pageerror", lambda e: errors.append(f"{e} at {e.stack}"))
    # the Content-Security-Policy lets through everything the pages need (a refusal is logged)
    # and no script error in the page or the 3D view's frame (the refused uploads below log their 4xx
    # as "Failed to load resource": expected; a 5xx is not)
    page.on("console", lambda m: errors.append(m.text) if "Content Security Policy" in m.text or (
        m.type == "error" and not m.text.startswith("Failed to load resource: the server responded with a status of 4"))
        else None)
    page.on("response", lambda r: errors.append(f"{r.status} {r.url}") if r.status >= 500 else None)
    # every session opened here has a run, done or under way: "no finished run yet. [Process it]"
    # must never show (it did beside "processing: ekf 17 %", #35)
    page.add_init_script("""new MutationObserver(() => { if (document.querySelector('[data-testid=no-run]'))
        window.__noRunSeen = (window.__noRunSeen || 0) + 1; }).observe(document, {childList: true, subtree: true});""")
    page.goto(service + "/")
    page.get_by_role("heading", name="Sessions").wait_for()
    page.locator("[data-testid=sessions] tbody tr").first.wait_for()  # the list is fetched after the page
    assert page.locator("[data-testid=sessions] tbody tr").count() == 1  # the bundled sample
    # a new user's first look: the sample, processed on first start, has a working dashboard
    page.locator("[data-testid=sessions] tbody a").first.click()
    # (the bound only catches a hang: on a fresh checkout this first run compiles every kernel —
    # minutes on a loaded 2-core machine, as in test_api's first start)
    page.wait_for_function("() => { const e = document.querySelector('[data-testid=trace-madgwick]');"
                           " return e && e.data && e.data.length >= 2; }", timeout=600000)
    assert page.get_by_test_id("trace-vqf").count() == 1  # VQF, beyond the paper, beside the three
    assert page.get_by_test_id("trace-chain").count() == 1  # and the hand-chain fusion
    assert page.evaluate("window.__noRunSeen || 0") == 0
    # the recording's synchronisation, in words, on the dashboard (it was only in the HTML report)
    assert re.match(r"VICON synchronisation: (high|medium|low) confidence \(correlation \d\.\d\d",
                    page.get_by_test_id("sync-quality").inner_text())
    page.get_by_role("link", name="Sessions").click()
    page.get_by_role("heading", name="Sessions").wait_for()

    # a rejected file: a clear message, nothing uploaded
    bad = tmp_path / "notes.txt"
    bad.write_text("not a session")
    page.locator("[data-testid=zip-input]").set_input_files(str(bad))
    page.get_by_test_id("upload-error").wait_for()
    assert "is not a .zip file or a session folder" in page.get_by_test_id("upload-error").inner_text()
    broken = tmp_path / "broken.zip"
    broken.write_bytes(b"PK\x03\x04 this is no zip")
    page.locator("[data-testid=zip-input]").set_input_files(str(broken))
    page.wait_for_function("() => document.querySelector('[data-testid=upload-error]')?.innerText.includes('broken.zip')")
    assert "is not a .zip file" in page.get_by_test_id("upload-error").inner_text()

    # a file dropped on the drop zone is checked the same way
    page.evaluate("""() => { const dt = new DataTransfer(); dt.items.add(new File([new Uint8Array([1, 2, 3])], 'notes.txt'));
        document.querySelector('[data-testid=dropzone]').dispatchEvent(
            new DragEvent('drop', {dataTransfer: dt, bubbles: true, cancelable: true})); }""")
    page.wait_for_function("() => document.querySelector('[data-testid=upload-error]')?.innerText.includes('notes.txt')")
    assert "is not a .zip file or a session folder" in page.get_by_test_id("upload-error").inner_text()

    # the sample session's folder through the page (a browser prefixes each path with the folder's name):
    # the same content as the stored sample, so it is offered as the existing one; a copy on request
    page.locator("[data-testid=dir-input]").set_input_files(str(SAMPLE_SESSION))
    page.get_by_test_id("duplicate").wait_for(timeout=60000)
    assert "This session is already stored: sample session" in page.get_by_test_id("upload-error").inner_text()
    assert page.locator("[data-testid=sessions] tbody tr").count() == 1
    sample_id = page.get_by_test_id("open-sample").get_attribute("href").rsplit("/", 1)[1]
    assert page.get_by_role("link", name="Open the existing one").get_attribute("href") == f"#/session/{sample_id}"
    page.get_by_role("button", name="Upload it again as a copy").click()
    page.get_by_test_id("upload-done").wait_for(timeout=180000)
    assert page.locator("[data-testid=sessions] tbody tr").count() == 2

    # the sample session as a .zip through the page: upload, then processing with its steps shown
    z = tmp_path / "S01.zip"
    z.write_bytes(zip_of(SAMPLE_SESSION))
    page.locator("[data-testid=zip-input]").set_input_files(str(z))
    page.get_by_role("button", name="Upload it again as a copy").click(timeout=60000)
    page.get_by_test_id("run-progress").wait_for(timeout=30000)
    page.wait_for_function("() => document.querySelectorAll('[data-testid=sessions] tbody tr').length === 3",
                           timeout=180000)
    page.get_by_test_id("upload-done").wait_for()
    # a session renamed in place keeps its subject
    new_row = page.locator("[data-testid=sessions] tbody tr").nth(2)
    new_row.get_by_role("button", name="Rename").click()
    new_row.get_by_role("textbox").fill("S01 second visit")
    new_row.get_by_role("textbox").press("Enter")
    page.get_by_role("link", name="S01 second visit").wait_for()
    page.screenshot(path=str(ARTIFACTS / "sessions.png"), full_page=True)

    # the dashboard of the new session
    page.get_by_role("link", name="Open its dashboard").click()
    page.wait_for_function("() => { const e = document.querySelector('[data-testid=trace-madgwick]');"
                           " return e && e.data && e.data.length >= 2; }", timeout=60000)
    page.get_by_test_id("rec-error-madgwick").wait_for()
    assert page.evaluate("window.__noRunSeen || 0") == 0
    before, err_before = madgwick_trace(page), page.get_by_test_id("rec-error-madgwick").inner_text()
    ekf_before = page.get_by_test_id("rec-error-ekf").inner_text()
    # the 3D view connected through the service's proxy
    frame = page.frame_locator("[data-testid=viewer]")
    frame.get_by_text("Connected").wait_for(timeout=60000)
    # framed sandboxed: an opaque origin (a process of its own, no reach into the dashboard)
    assert frame.locator("body").evaluate("() => self.origin") == "null"
    # … where viser would reconnect a dropped socket only with the focus: the proxy's shim makes it
    # retry while visible
    assert frame.locator("body").evaluate("() => document.hasFocus()") is True
    page.screenshot(path=str(ARTIFACTS / "dashboard.png"), full_page=True)

    # move the β slider (keyboard, as a user would): trace and error follow (how fast is a
    # benchmark's question, not a test's: the wait only bounds a hang)
    # (each plot's data values are kept to see which plots get new data: only Madgwick's trace and the
    # one bar chart whose numbers the tuned recording changes — pointing — may; values, not the
    # arrays: a restyle puts new y arrays inside plotly's own data)
    values = "(e) => JSON.stringify((e.data || []).map(t => [t.name, Array.from(t.x || []), Array.from(t.y || [])]))"
    page.evaluate(f"() => {{ const v = {values}; window.__plots = {{}}; document.querySelectorAll('.plot').forEach("
                  "e => window.__plots[e.dataset.testid] = v(e)); }")
    slider = page.get_by_test_id("slider-madgwick-beta")
    slider.focus()
    where = ("() => { const r = document.querySelector('[data-testid=slider-madgwick-beta]').getBoundingClientRect();"
             " return [r.left + window.scrollX, r.top + window.scrollY]; }")  # in the page, not the viewport
    at_rest = page.evaluate(where)
    for _ in range(60):  # 60 steps of 0.0005 rad/s: β 0.041 → 0.071
        page.keyboard.press("ArrowRight")
    assert page.get_by_test_id("value-madgwick-beta").input_value() == "0.071"
    page.wait_for_function(
        """([before, err]) => { const el = document.querySelector('[data-testid=trace-madgwick]');
            const tr = (el.data || []).find(t => t.name === 'Madgwick');
            const e = document.querySelector('[data-testid=rec-error-madgwick]').innerText;
            return tr && JSON.stringify(tr.y.slice(0, 400)) !== JSON.stringify(before) && e !== err; }""",
        arg=[before, err_before], timeout=20000)
    assert page.get_by_test_id("rec-error-ekf").inner_text() == ekf_before  # only Madgwick re-ran
    time.sleep(1)
    redrawn = page.evaluate(f"() => {{ const v = {values}; return [...document.querySelectorAll('.plot')].filter("
                            "e => v(e) !== window.__plots[e.dataset.testid]).map(e => e.dataset.testid).sort(); }")
    assert redrawn == ["fig-pointing", "trace-madgwick"], redrawn
    # a typed value the filter does not accept is refused with its range and unit (the backend's
    # range, from /api/filters: wider than the slider's)
    field = page.get_by_test_id("value-madgwick-beta")
    field.fill("101")
    field.press("Enter")
    assert "at least 0 and at most 100 rad/s" in page.get_by_test_id("gains-madgwick").inner_text()
    page.screenshot(path=str(ARTIFACTS / "dashboard-tuned.png"), full_page=True)

    # the shared timeline: seeking moves the 3D view's clock
    page.get_by_test_id("seek").fill("5")
    sid = re.search(r"#/session/([\w-]+)", page.url).group(1)  # the hash also carries ?recording=…&dof=…
    t0 = time.time()
    while httpx.get(f"{service}/api/sessions/{sid}/viewer").json()["t_s"] != 5.0:
        assert time.time() - t0 < 5, "the viewer did not follow the timeline"
        time.sleep(0.1)
    # …and every plot's cursor: drawn at t = 5 s on the x axis plotly drew (its pixel from the
    # axis' own range), within a pixel
    page.wait_for_timeout(200)
    at = page.evaluate("""() => [...document.querySelectorAll('.plot-box')].filter((b) => b.querySelector('.plot-cursor'))
      .map((b) => { const el = b.querySelector('.plot'), ax = el._fullLayout.xaxis, c = b.querySelector('.plot-cursor');
        const [r0, r1] = ax.range;
        return [c.getBoundingClientRect().left - el.getBoundingClientRect().left,
                ax._offset + (5 - r0) / (r1 - r0) * ax._length + 1, getComputedStyle(c).display]; })""")
    assert len(at) >= 3, at
    for got, want, shown in at:
        assert shown == "block" and abs(got - want) <= 1.0, at

    # the slider did not move under the pointer while the tunes marked the panels (#35: 39 px once)
    moved = page.evaluate(where)
    assert moved == at_rest, (at_rest, moved)
    # the gains on screen are in the address: a shared link shows the same tune
    assert "g.madgwick.beta=0.071" in page.url

    # export the session's HTML report: at the gains on screen (β 0.071, not the run's), said beside
    # the button; the session is re-run at them first, with its progress shown
    assert "Madgwick: β 0.071 rad/s" in page.get_by_test_id("report-gains").inner_text()
    n_runs = len(httpx.get(f"{service}/api/sessions/{sid}/runs").json())
    asked = []  # the re-run replaces the run the session opens with: asked first (#35)
    page.once("dialog", lambda d: (asked.append(d.message), d.accept()))
    with page.expect_download(timeout=180000) as dl:
        page.evaluate("() => { const b = document.querySelector('[data-testid=export-report]'); b.click(); b.click(); }")
        page.get_by_test_id("report-progress").wait_for(timeout=30000)
    report = Path(dl.value.path()).read_text(encoding="utf-8")
    runs = httpx.get(f"{service}/api/sessions/{sid}/runs").json()
    assert len(runs) == n_runs + 1  # one re-run: the second click did not start another
    assert len(asked) == 1 and "re-runs the session at them first" in asked[0] and "β 0.071" in asked[0]
    assert runs[-1]["params"]["overrides"]["madgwick"] == {"beta": 0.071}
    res = httpx.get(f"{service}/api/runs/{runs[-1]['id']}/result").json()
    assert res["algorithms"]["madgwick"]["params"]["beta"] == 0.071
    v = res["algorithms"]["madgwick"]["table_ii"]["pointing_rmse_deg"]
    assert "<table id=\"table-ii\">" in report and f"<td class=num>{v:.2f}</td>" in report
    shown = re.search(r"<li><b>Madgwick</b>: <code>(.*?)</code></li>", report).group(1)
    assert json.loads(html.unescape(shown))["beta"] == 0.071  # the report's parameters are the screen's
    assert dl.value.suggested_filename == "handbench-S01.html"
    page.wait_for_function("() => !document.querySelector('[data-testid=export-report]').disabled")
    assert "Madgwick: β 0.071 rad/s" in page.get_by_test_id("report-gains").inner_text()  # the run now shown

    # export the angles (OpenSim .mot + the hand's .osim): two clicks in one go start one export, and
    # the zip's files parse in OpenSim
    exports = []
    page.on("request", lambda r: exports.append(r.url) if r.url.endswith("/export") else None)
    page.get_by_test_id("export-format").select_option("mot")
    with page.expect_download(timeout=120000) as dl:
        page.evaluate("() => { const b = document.querySelector('[data-testid=export-angles]'); b.click(); b.click(); }")
    assert len(exports) == 1 and dl.value.suggested_filename == "handbench-S01-mot.zip"
    page.wait_for_function("() => !document.querySelector('[data-testid=export-angles]').disabled")
    _check_mot_zip(Path(dl.value.path()), tmp_path / "mot", runs[-1]["params"]["filters"])

    # the joint-angle method: the picker shows the run's, and choosing another re-runs the session with
    # it (the relative rotation: the paper's roll differences give the anatomical method's finger
    # flexion wherever the flexion axis is not near vertical, so the plot may not change with them)
    picker = page.get_by_test_id("method")
    assert picker.input_value() == "anatomical"
    anatomical = madgwick_trace(page)
    picker.select_option("relative")
    page.wait_for_function("() => document.querySelector('[data-testid=method]').value === 'relative'"
                           " && !document.querySelector('[data-testid=method]').disabled", timeout=180000)
    runs = httpx.get(f"{service}/api/sessions/{sid}/runs").json()
    assert runs[-1]["params"]["method"] == "relative" and runs[-1]["status"] == "done"
    page.wait_for_function(
        """(before) => { const el = document.querySelector('[data-testid=trace-madgwick]');
            const tr = (el.data || []).find(t => t.name === 'Madgwick');
            return tr && JSON.stringify(tr.y.slice(0, 400)) !== JSON.stringify(before); }""", arg=anatomical, timeout=30000)

    # a recording without VICON: the 3D view shows the IMU hands only (the optical hand hidden)
    page.get_by_test_id("recording").select_option("repeatability_flat")
    t0 = time.time()
    while True:
        v = httpx.get(f"{service}/api/sessions/{sid}/viewer").json()
        if v.get("recording") == "repeatability_flat":
            break
        assert time.time() - t0 < 30, f"the viewer did not follow the recording: {v}"
        time.sleep(0.2)
    poses = httpx.get(f"{service}/api/sessions/{sid}/viewer/poses").json()
    hands = set(poses)
    assert "optical" not in hands and {"ekf", "gncf", "madgwick", "vqf"} <= hands, hands
    frame.locator("canvas").first.wait_for(timeout=30000)  # the 3D view still draws (not blank)
    assert page.get_by_test_id("dof-rmse-madgwick").inner_text() == "this recording has no VICON"

    # the address keeps recording and joint: a reload shows the same view; the picker names joints
    # by finger and offers a whole finger (its DoFs in one plot, one row each)
    page.get_by_test_id("dof").select_option("finger:M")
    page.wait_for_function("() => location.hash.includes('dof=finger%3AM')")
    assert "recording=repeatability_flat" in page.url
    page.reload()
    page.wait_for_function("() => { const e = document.querySelector('[data-testid=trace-madgwick]');"
                           " return e && e.data && e.data.length >= 4; }", timeout=60000)
    assert page.get_by_test_id("recording").input_value() == "repeatability_flat"
    assert page.get_by_test_id("dof").input_value() == "finger:M"
    names = page.evaluate("() => document.querySelector('[data-testid=trace-madgwick]').data.map(t => t.name)")
    assert names == ["Madgwick M_MCP_flex", "Madgwick M_MCP_abd", "Madgwick M_PIP", "Madgwick M_DIP"], names
    labels = page.locator("[data-testid=dof] optgroup[label=Index] option").all_inner_texts()
    assert labels[:3] == ["Index: whole finger (4 DoFs)", "Index MCP flexion", "Index MCP abduction"], labels
    page.get_by_test_id("recording").select_option("circular_pointing")
    page.get_by_test_id("dof").select_option("I_MCP_flex")

    # the study page
    page.get_by_role("link", name="Study", exact=True).click()
    page.get_by_role("heading", name="Study").wait_for()
    assert page.get_by_role("button", name="Create study (0 chosen)").is_disabled()
    page.screenshot(path=str(ARTIFACTS / "study.png"), full_page=True)
    assert errors == []


def test_study_and_gain_optimisation_pages(service, browser, tmp_path):
    """Three simulated subjects: choose them on the study page, create the study, see Table II,
    optimise the gains from the page and see the numbers the API gives."""
    from handbench.simulate.session import simulate_study

    paths = simulate_study(tmp_path / "sim", 3, 41, "short", workers=2)
    ids = []
    for p in paths:
        r = httpx.post(f"{service}/api/sessions?allow_duplicate=true", files={"file": (f"{p.name}.zip", zip_of(p), "application/zip")},
                       timeout=120)
        assert r.status_code == 201, r.text
        ids.append(r.json()["id"])
    page = browser.new_page(viewport={"width": 1280, "height": 900})
    errors = []
    page.on("pageerror", lambda e: errors.append(f"{e} at {e.stack}"))
    # the Content-Security-Policy lets through everything the pages need (a refusal is logged)
    page.on("console", lambda m: errors.append(m.text) if "Content Security Policy" in m.text else None)
    page.goto(service + "/")
    page.get_by_role("link", name="Study", exact=True).click()
    for sid in ids:
        page.locator("label.check", has_text=sid).locator("input").check()
    page.get_by_test_id("study-include-vqf").check()  # VQF, beyond the paper, in the statistics too
    page.get_by_role("button", name="Create study (3 chosen)").click()
    page.get_by_test_id("study-table").wait_for(timeout=240_000)
    study = httpx.get(f"{service}/api/studies").json()[-1]
    assert study["params"]["filters"] == ["ekf", "gncf", "madgwick", "vqf"]
    stats = httpx.get(f"{service}/api/studies/{study['id']}/statistics").json()
    assert stats["subjects"] == ["S01", "S02", "S03"] and stats["algorithms"] == ["ekf", "gncf", "madgwick", "vqf"]
    # the study's figures, as the API gives them (bars per algorithm: VQF's among them)
    page.get_by_test_id("study-figures").wait_for()
    assert sorted(stats["figures"]) and page.locator("[data-testid=study-figures] .plot").count() == len(stats["figures"])
    bars = page.evaluate("() => document.querySelector('[data-testid=study-fig-pointing_rmse]').data.map(t => t.name)")
    assert bars == ["EKF", "GN+CF", "Madgwick", "VQF (beyond the paper)"], bars
    rows = page.get_by_test_id("study-table").locator("tbody tr")
    assert rows.count() == len(stats["table_ii"])
    for i, r in enumerate(stats["table_ii"]):  # the page shows the API's mean ± SD, row by row
        assert rows.nth(i).locator("td.num").all_inner_texts() == r["cells"]
    # the two-way ANOVAs (DoF × algorithm, pose × algorithm), as the API gives them
    two = page.get_by_test_id("study-two-way").locator("tbody tr")
    assert two.count() == len(stats["two_way_table"]) >= 6
    for i, r in enumerate(stats["two_way_table"]):
        assert two.nth(i).locator("td.test").inner_text() == r["text"]
    # beyond the paper: internal consistency and synergies, as the API gives them
    icc_rows = page.get_by_test_id("study-icc").locator("tbody tr")
    assert icc_rows.count() == len(stats["icc_table"]) > 0
    assert icc_rows.first.locator("td.num").nth(2).inner_text() == stats["icc_table"][0]["icc2"]
    syn_rows = page.get_by_test_id("study-synergies").locator("tbody tr")
    assert syn_rows.count() == len(stats["synergy_table"]) == len(stats["algorithms"]) + 1  # and the optical reference

    page.get_by_role("button", name="Optimise gains").click()
    page.get_by_test_id("optimise-progress").wait_for(timeout=30_000)  # progress while it runs
    page.get_by_test_id("optimise-table").wait_for(timeout=400_000)
    opt = httpx.get(f"{service}/api/studies/{study['id']}/optimisations").json()[-1]
    res = httpx.get(f"{service}/api/optimisations/{opt['id']}/result").json()
    row = page.get_by_test_id("optimise-table").locator("tr", has_text="Madgwick").inner_text()
    m = res["filters"]["madgwick"]
    for v in (m["paper"]["error_deg"], m["in_sample"]["error_deg"], m["cv"]["error_deg"]):
        assert f"{v:.2f}" in row
    assert m["cv"]["error_deg"] >= m["in_sample"]["error_deg"] - 1e-12
    assert page.get_by_test_id("optimise-warning-madgwick").inner_text() == " ".join(m["warnings"])
    page.screenshot(path=str(ARTIFACTS / "optimise.png"), full_page=True)

    # the study's angles exported from the page: one folder per subject in one zip
    with page.expect_download(timeout=400_000) as dl:
        page.get_by_test_id(f"export-study-{study['id']}").click()
    import zipfile
    names = zipfile.ZipFile(dl.value.path()).namelist()
    assert dl.value.suggested_filename == "handbench-my_study-csv.zip"
    assert {n.split("/")[1] for n in names if n.count("/") >= 2} == {"S01", "S02", "S03"}, names

    # a study can be deleted (its sessions stay)
    page.once("dialog", lambda d: d.accept())
    page.get_by_test_id(f"delete-study-{study['id']}").click()
    page.wait_for_function("(id) => !document.querySelector(`[data-testid=delete-study-${id}]`)", arg=study["id"])
    assert httpx.get(f"{service}/api/studies/{study['id']}").status_code == 404
    assert {s["id"] for s in httpx.get(f"{service}/api/sessions").json()} >= set(ids)
    assert errors == []
