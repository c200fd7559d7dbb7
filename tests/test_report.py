"""The study report on a simulated 8-subject study (short protocol): its numbers equal the
evaluation's, its statistics the direct calls', and its HTML opens in a real Chromium with no
network and shows Table II and every figure."""

import csv
import html
import json
import shutil

import numpy as np
import pytest

from handbench.cli import main
from handbench.pipeline import TABLE_II_FIELDS, Evaluator
from handbench.report import table_ii_rows, write_csv, write_html, write_pdf
from handbench.simulate.session import simulate_study
from handbench.stats import bf_anova_rm, rm_anova
from handbench.study import run_study
from handbench.viz.report import report_figures

CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    root = tmp_path_factory.mktemp("study")
    simulate_study(root, 8, 21, "short", workers=2)
    return root, run_study([root])


def test_numbers_equal_the_evaluation(study):
    root, st = study
    assert st["subjects"] == [f"S{i:02d}" for i in range(1, 9)]
    again = Evaluator(root / "S03").evaluate(traces=False)
    for j, a in enumerate(st["algorithms"]):
        for f in TABLE_II_FIELDS:
            if f == "cpu_time_s":
                continue  # a measured time, not a result
            assert st["tables"][f][2][j] == again["algorithms"][a]["table_ii"][f]
    x = np.array(st["tables"]["static_dof_error_deg"])
    s = st["statistics"]["static_dof_error_deg"]
    assert s["test"]["F"] == rm_anova(x).F and s["bf_anova"] == bf_anova_rm(x)
    np.testing.assert_allclose(s["mean"], x.mean(axis=0))
    assert st["statistics"]["cpu_time_s"]["test"]["name"] == "Friedman"
    assert st["provenance"]["params"]["madgwick"]["beta"] == 0.041


def test_exports(study, tmp_path):
    _, st = study
    paths = write_csv(st, tmp_path)
    with open(tmp_path / "table_ii_per_subject.csv") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 8 * 3 * len(TABLE_II_FIELDS)
    r = next(r for r in rows if r["subject"] == "S05" and r["algorithm"] == "ekf" and r["metric"] == "pointing_rmse_deg")
    assert float(r["value"]) == st["tables"]["pointing_rmse_deg"][4][0]
    assert {p.name for p in paths} == {"table_ii_per_subject.csv", "table_ii.csv", "statistics.csv", "icc.csv", "synergies.csv"}
    pdf = write_pdf(st, tmp_path / "r.pdf").read_bytes()
    assert pdf.startswith(b"%PDF") and pdf.count(b"/Type /Page\n") + pdf.count(b"/Type /Page ") >= 1 + len(report_figures(st))
    html = write_html(st, tmp_path / "r.html").read_text()
    for row in table_ii_rows(st):
        assert all(c in html for c in row["cells"])
    assert "<script src" not in html and 'src="http' not in html  # plotly.js is inlined, nothing is fetched


def test_report_opens_offline_in_chromium(study, tmp_path):
    from playwright.sync_api import sync_playwright

    _, st = study
    page_file = write_html(st, tmp_path / "report.html")
    figs = report_figures(st)
    requests = []
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=[
            "--no-sandbox", "--disable-gpu", "--no-first-run", "--disable-background-networking",
            "--disable-component-update", "--disable-sync"])
        ctx = browser.new_context(offline=True, viewport={"width": 1280, "height": 720})
        page = ctx.new_page()
        page.on("request", lambda r: requests.append(r.url))
        page.goto(page_file.as_uri())
        page.wait_for_function(f"document.querySelectorAll('.js-plotly-plot .main-svg').length >= {len(figs)}",
                               timeout=30000)
        rows = page.locator("#table-ii tbody tr")
        assert rows.count() == len(TABLE_II_FIELDS)
        header = page.locator("#table-ii thead").inner_text()
        assert "EKF" in header and "GN+CF" in header and "Madgwick" in header
        cell = page.locator("#table-ii tr[data-field=static_dof_error_deg] td.num").first.inner_text()
        m, s = st["statistics"]["static_dof_error_deg"]["mean"][0], st["statistics"]["static_dof_error_deg"]["sd"][0]
        assert cell == f"{m:.2f} ± {s:.2f}"
        for key, fig in figs.items():  # every figure drew its traces
            n_traces = page.evaluate(f"document.getElementById('fig-{key}').data.length")
            assert n_traces == len(fig["data"]) > 0, key
        browser.close()
    assert all(u.startswith(("file://", "data:", "about:")) for u in requests), requests


def test_report_cli(study, tmp_path, capsys):
    root, _ = study
    sub = tmp_path / "three"
    for s in ("S01", "S02", "S03"):
        shutil.copytree(root / s, sub / s)
    out, pdf, csv_dir = tmp_path / "r.html", tmp_path / "r.pdf", tmp_path / "csv"
    assert main(["report", str(sub), "--out", str(out), "--pdf", str(pdf), "--csv", str(csv_dir),
                 "--filters", "madgwick", "ekf"]) == 0
    text = capsys.readouterr().out
    assert "Table II — 3 subjects" in text and out.is_file() and pdf.is_file()
    # beyond the paper, in the command's own output too
    assert "Internal consistency (ICC(2,1) / ICC(3,1)" in text and "  repeatability_flat      madgwick" in text
    assert "Kinematic synergies" in text and "  optical   " in text
    doc = json.loads((csv_dir / "study.json").read_text())
    assert doc["algorithms"] == ["madgwick", "ekf"] and len(doc["subjects"]) == 3
    assert main(["report", str(tmp_path / "empty")]) == 2
    assert "not a session folder" in capsys.readouterr().err


def test_report_embeds_a_self_contained_3d_replay(study, tmp_path):
    from playwright.sync_api import sync_playwright

    from handbench.report.replay import study_replay

    _, st = study
    replay = study_replay(st, seconds=6.0, fps=5)
    page_file = write_html(st, tmp_path / "report.html", replay)
    text = page_file.read_text()
    assert text.count("__VISER_EMBED_DATA__") == 1 and 'id="replay"' in text
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=[
            "--no-sandbox", "--use-gl=angle", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
            "--no-first-run", "--disable-background-networking", "--disable-component-update"])
        ctx = browser.new_context(offline=True, viewport={"width": 1280, "height": 900})
        page = ctx.new_page()
        page.goto(page_file.as_uri())
        frame = page.frame_locator("#replay")
        frame.locator("canvas").first.wait_for(timeout=60000)  # viser's player drew its scene offline
        page.locator("#replay").scroll_into_view_if_needed()
        page.screenshot(path=str(tmp_path / "report-replay.png"))
        browser.close()
    with pytest.raises(ValueError, match="example traces"):
        study_replay({**st, "example_traces": {}})


def test_labels_say_what_the_numbers_are(study):
    """#16.7: the report names its reference and says the data are simulated; the post-hoc column
    shows the raw p that its star compares with α = 0.05 / 3; CPU time is per recording."""
    from handbench.report.export import reference_note
    from handbench.report.html import render_html

    _, st = study
    page = render_html(st)
    assert "against the optical reference (VICON markers" in page
    assert ("All of the data are simulated (handbench 0.1.0 simulate, short protocol, seed 21): the optical "
            "reference is simulated too") in page
    assert "CPU time per repeatability recording (s)" in page
    for row in table_ii_rows(st):
        field = row["field"]
        for d in st["statistics"][field]["posthoc"]:
            shown = f"p = {d['p']:.4f}{'*' if d['p'] < 0.05 / 3 else ''},"
            assert shown in row["posthoc"], (field, shown, row["posthoc"])
    # a recorded (not simulated) session's report says only what the reference is
    assert reference_note([{"simulated": False}]) == ("Every error is against the optical reference (VICON markers "
                                                      "through handbench's marker model), not against the true "
                                                      "joint angles.")


def test_two_way_anovas_against_an_independent_assembly_and_pingouin(study):
    """#16.6: DoF × algorithm and pose × algorithm, as the paper's Figs. 6–7.  The cells are built
    here again from each subject's per-grasp errors (independently of run_study's assembly) and
    tested with pingouin 0.7.0 (GPL-3, a test oracle only); the Bayes factors are those of
    bf_anova_rm2 on the same cells (its own tests check it against Monte Carlo)."""
    import pandas as pd
    import pingouin

    from handbench.report.export import two_way_rows
    from handbench.report.html import render_html
    from handbench.stats.twoway import bf_anova_rm2

    _, st = study
    algos = st["algorithms"]
    for key, factor in (("static_dof", "DoF"), ("static_pose", "pose")):
        tw = st["two_way"][key]
        assert tw["factor"] == factor and tw["levels_dropped"] == [] and tw["n_subjects"] == 8
        rows = []
        for r in st["per_subject"]:
            for a in algos:
                m = r["algorithms"][a]["metrics"]
                grasps = m["static_per_grasp"]
                if key == "static_dof":
                    err = np.nanmean(np.array([g["dof_error_deg"] for g in grasps], dtype=float), axis=0)
                    rows += [(r["session"], d, a, e) for d, e in zip(m["static_per_dof"]["dofs"], err)]
                else:
                    for label in tw["levels"]:
                        v = [g["pose_error_deg"] for g in grasps if g["label"] == label]
                        rows.append((r["session"], label, a, float(np.nanmean(np.array(v, dtype=float)))))
        df = pd.DataFrame(rows, columns=["subject", "level", "algorithm", "error"])
        ref = pingouin.rm_anova(data=df, dv="error", within=["level", "algorithm"], subject="subject",
                                correction=True, detailed=True).set_index("Source")
        for part, source in (("a", "level"), ("b", "algorithm"), ("interaction", "level * algorithm")):
            e = tw[part]
            assert e["F"] == pytest.approx(ref.loc[source, "F"], rel=1e-9)
            assert e["p"] == pytest.approx(ref.loc[source, "p_unc"], rel=1e-7)
            assert e["df1"] == ref.loc[source, "ddof1"] and e["df2"] == ref.loc[source, "ddof2"]
            eps = ref.loc[source, "eps"]
            assert e["eps_gg"] == pytest.approx(eps if np.isfinite(eps) else 1.0, rel=1e-9)
        cells = df.pivot_table(index="subject", columns=["level", "algorithm"], values="error")
        x = np.array([[[cells.loc[s, (lv, a)] for a in algos] for lv in tw["levels"]] for s in st["subjects"]])
        bf = bf_anova_rm2(x)
        assert tw["a"]["bf"] == pytest.approx(bf["a"], rel=1e-9)
        assert tw["interaction"]["bf"] == pytest.approx(bf["interaction"], rel=1e-9)
    page = render_html(st)
    for row in two_way_rows(st):
        assert html.escape(row["text"]) in page
    assert 'id="two-way"' in page and "Static DoF error: DoF × algorithm" in page
