"""Text a user typed reaches every report escaped for where it lands (issue #34, finding 2: a
subject id ``S9</script><script>…`` ran in Chromium from the study report's Fig. 8A title).

Three short simulated sessions get hostile subject ids, a hostile recording id and (for the
optimisation report, which names subjects by folder) a hostile folder name; the study report (CLI,
four filters, with its PDF and CSVs), the session report and the optimisation report are opened
in a real Chromium: no script of the user's runs, and the text is shown as typed — in the page's
paragraphs and in plotly's titles, legends and tick labels."""

from __future__ import annotations

import json
import shutil

import pytest

from handbench.cli import main
from handbench.simulate.session import simulate_study

CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
HOSTILE = ["S9</script><script>window.__pwned = 1</script>",
           "S$1$ <img src=x onerror=\"window.__pwned = 2\"> & \u2028<!--",
           "S'3\"<b>bold</b>&amp;"]
RECORDING = "pointing</script><script>window.__pwned = 4</script>"
FOLDER = "T<svg onload=window.__pwned=3>&x"


@pytest.fixture(scope="module")
def hostile(tmp_path_factory):
    root = tmp_path_factory.mktemp("hostile")
    made = simulate_study(root / "sim", 3, 5, "short", workers=2)
    out = root / "study"
    out.mkdir()
    for i, (src, sid) in enumerate(zip(made, HOSTILE)):
        dst = out / (FOLDER if i == 0 else src.name)
        shutil.copytree(src, dst)
        (dst / "calibration.json").unlink(missing_ok=True)
        man = json.loads((dst / "session.json").read_text())
        man["subject"]["id"] = sid
        for r in man["recordings"]:
            if r["kind"] == "circular_pointing":
                r["id"] = RECORDING
        (dst / "session.json").write_text(json.dumps(man), encoding="utf-8")
    return out


def _open(path, check):
    """Open ``path`` offline in Chromium, run ``check(page)``; no dialog may open, no user script run."""
    from playwright.sync_api import sync_playwright

    dialogs = []
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=["--no-sandbox", "--disable-gpu", "--no-first-run"])
        page = browser.new_context(offline=True, viewport={"width": 1280, "height": 900}).new_page()
        page.on("dialog", lambda d: (dialogs.append(d.message), d.dismiss()))
        errors = []
        page.on("pageerror", lambda e: errors.append(str(e)))
        page.goto(path.as_uri())
        page.wait_for_function("document.querySelectorAll('.js-plotly-plot .main-svg').length > 0", timeout=30000)
        page.wait_for_timeout(300)  # an onerror of a broken <img> would have fired by now
        assert page.evaluate("window.__pwned") is None
        assert not errors, errors
        check(page)
        browser.close()
    assert not dialogs


def _svg_texts(page) -> str:
    return "\n".join(page.eval_on_selector_all(".js-plotly-plot text", "els => els.map(e => e.textContent)"))


def test_study_report_with_four_filters(hostile, tmp_path):
    out, pdf, csv_dir = tmp_path / "r.html", tmp_path / "r.pdf", tmp_path / "csv"
    assert main(["report", str(hostile), "--out", str(out), "--pdf", str(pdf), "--csv", str(csv_dir),
                 "--filters", "ekf", "gncf", "madgwick", "vqf"]) == 0
    study = json.loads((csv_dir / "study.json").read_text())
    assert sorted(study["subjects"]) == sorted(HOSTILE)
    text = out.read_text()
    assert "</script><script>window.__pwned" not in text and "<img src=x" not in text

    def check(page):
        body = page.locator("body").inner_text()
        for sid in HOSTILE:  # the subjects' paragraph shows each id as typed (U+2028 aside: a line end)
            assert sid.replace("\u2028", "").split("<!--")[0].strip() in body.replace("\u2028", "")
        header = page.locator("#table-ii thead").inner_text()
        assert all(a in header for a in ("EKF", "GN+CF", "Madgwick", "VQF"))
        svg = _svg_texts(page)
        assert f"subject {study['subjects'][0]}" in svg.replace("\n", "") or study["subjects"][0][:10] in svg

    _open(out, check)
    head = pdf.read_bytes()
    assert head.startswith(b"%PDF") and head.count(b"/Type /Page") >= 3


def test_session_report(hostile, tmp_path):
    from handbench.pipeline import Evaluator
    from handbench.report.session_html import render_session_html

    folder = hostile / FOLDER
    result = Evaluator(folder).evaluate(traces=False)
    assert result["session"] == HOSTILE[0] or result["session"] == FOLDER
    page_file = tmp_path / "session.html"
    page_file.write_text(render_session_html(result), encoding="utf-8")

    def check(page):
        assert result["session"] in page.locator("h1").inner_text()
        assert f"{RECORDING}: VICON offset" in page.locator("body").inner_text()

    _open(page_file, check)


def test_optimisation_report(hostile, tmp_path):
    from handbench.optimise import optimise_study
    from handbench.report.tuning_html import render_tuning_html

    res = optimise_study([hostile], ["madgwick"], grids={"madgwick": {"beta": [0.02, 0.041], "zeta": [0.0, 0.02]}},
                         compare=False)
    assert FOLDER in res["subjects"]
    page_file = tmp_path / "tuning.html"
    page_file.write_text(render_tuning_html(res), encoding="utf-8")

    def check(page):
        assert FOLDER in page.locator("#folds").inner_text()

    _open(page_file, check)


def test_script_json_and_plotly_text_closed_form():
    """The two escapes on their own: JSON in a ``<script>`` block has no ``<``, ``>``, ``&`` or
    line separator left and parses back to the same value; plotly's text escapes exactly ``&<>``
    and turns newlines into ``<br>``, and :func:`plain_text` undoes it."""
    from handbench.report.html import script_json
    from handbench.viz.text import plain_text, plotly_text

    value = {"t": "a</script><!--\u2028\u2029&b", "n": [1.5, float("nan"), float("inf")]}
    text = script_json(value)
    assert not any(c in text for c in "<>&\u2028\u2029")
    assert json.loads(text) == {"t": value["t"], "n": [1.5, None, None]}
    assert plotly_text({"x": ["a<b", "c&d"], "title": {"text": "1\n2"}, "y": [1]}) == {
        "x": ["a&lt;b", "c&amp;d"], "title": {"text": "1<br>2"}, "y": [1]}
    assert plain_text(plotly_text("S9 <b>x</b> & \"q'\n2")) == "S9 <b>x</b> & \"q'\n2"
