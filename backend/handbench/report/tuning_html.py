"""The gain-optimisation report: per filter the paper's, the tuned (in-sample) and the
cross-validated error with the chosen gains, the error surfaces, and Table II at the paper's gains
beside Table II at the tuned gains (self-contained HTML, plotly.js inlined)."""

from __future__ import annotations

import html
import os
from pathlib import Path

from handbench.jsonio import dumps
from handbench.report.export import ALGO_LABELS, table_ii_rows
from handbench.report.html import _CSS, figure_html
from handbench.viz.tuning import tuning_figures

__all__ = ["render_tuning_html", "write_tuning_html", "write_tuning_json"]


def _gains(p: dict) -> str:
    return ", ".join(f"{k} = {v:.4g}" for k, v in p.items())


def render_tuning_html(result: dict) -> str:
    import plotly.offline

    rows = "".join(
        f"<tr data-filter=\"{html.escape(f)}\"><td>{html.escape(ALGO_LABELS.get(f, f))}</td>"
        f"<td class=num>{r['paper']['error_deg']:.2f}</td><td>{html.escape(_gains(r['paper']['params']))}</td>"
        f"<td class=num>{r['in_sample']['error_deg']:.2f}</td><td>{html.escape(_gains(r['in_sample']['params']))}</td>"
        f"<td class=num>{r['cv']['error_deg']:.2f}</td><td class=num>{len(r['points'])}</td></tr>"
        for f, r in result["filters"].items())
    folds = "".join(
        f"<tr><td>{html.escape(ALGO_LABELS.get(f, f))}</td><td>{html.escape(fo['held_out'])}</td>"
        f"<td>{html.escape(_gains(fo['params']))}</td><td class=num>{fo['error_deg']:.2f}</td></tr>"
        for f, r in result["filters"].items() for fo in r["cv"]["folds"])
    compare = ""
    if "paper" in result and "tuned" in result:
        algos = result["paper"]["algorithms"]
        head = "".join(f"<th>{html.escape(ALGO_LABELS.get(a, a))} (paper)</th><th>{html.escape(ALGO_LABELS.get(a, a))} (tuned)</th>"
                       for a in algos)
        body = ""
        for rp, rt in zip(table_ii_rows(result["paper"]), table_ii_rows(result["tuned"])):
            cells = "".join(f"<td class=num>{html.escape(a)}</td><td class=num>{html.escape(b)}</td>"
                            for a, b in zip(rp["cells"], rt["cells"]))
            body += (f"<tr data-field=\"{html.escape(rp['field'])}\"><td>{html.escape(rp['label'])}</td>{cells}"
                     f"<td class=test>paper: {html.escape(rp['test'])}<br>tuned: {html.escape(rt['test'])}</td></tr>")
        compare = (f"<h2>Table II at the paper's and at the tuned gains</h2><table id=\"compare\"><thead><tr>"
                   f"<th>Characteristic</th>{head}<th>Test</th></tr></thead><tbody>{body}</tbody></table>")
    divs, plots = figure_html(tuning_figures(result))
    w = f" (weight {result['weight']:.2f} on the static error)" if result["objective"] == "mix" else ""
    return f"""<!doctype html><html lang=en><head><meta charset=utf-8>
<title>handbench — gain optimisation</title><style>{_CSS}</style>
<script>{plotly.offline.get_plotlyjs()}</script></head><body>
<h1>Gain optimisation: {len(result['subjects'])} subjects</h1>
<p>Objective: {html.escape(result['objective'].replace('_', ' '))}{w}.  A grid over each filter's gains, a local
refinement, and leave-one-subject-out cross-validation: each fold chooses the gains on the other subjects and is
scored on the one left out, so the CV error is what to expect on a new subject; the in-sample error is the
optimistic one.  Computed on {html.escape(result['executor'])}.</p>
<table id="tuning"><thead><tr><th>Filter</th><th>paper error (°)</th><th>paper gains</th><th>tuned, in-sample (°)</th>
<th>tuned gains</th><th>cross-validated (°)</th><th>points</th></tr></thead><tbody>{rows}</tbody></table>
{divs}
{compare}
<h2>Cross-validation folds</h2><table id="folds"><thead><tr><th>Filter</th><th>held out</th><th>gains chosen on the
others</th><th>error on the held-out subject (°)</th></tr></thead><tbody>{folds}</tbody></table>
<script>{plots}</script></body></html>"""


def write_tuning_html(result: dict, path: str | Path) -> Path:
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(render_tuning_html(result), encoding="utf-8")
    os.replace(tmp, path)
    return path


def write_tuning_json(result: dict, path: str | Path) -> Path:
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(dumps(result), encoding="utf-8")  # strict: a gap is null
    os.replace(tmp, path)
    return path
