"""A self-contained HTML report of one session's comparison: the Table II characteristics per
algorithm (one subject: values, no statistics), the per-session figures, the gains and the
provenance (plotly.js inlined, so it opens offline)."""

from __future__ import annotations

import html

from handbench.pipeline import TABLE_II_FIELDS
from handbench.report.export import ALGO_LABELS, LABELS, reference_note
from handbench.report.html import _CSS, figure_html, params_html
from handbench.viz.session import session_figures

__all__ = ["render_session_html"]


def _cell(field: str, v) -> str:
    if v is None or v != v:
        return "–"
    return f"{v:.3f}" if field == "cpu_time_s" else f"{v:.2f}"


def render_session_html(result: dict) -> str:
    import plotly.offline

    algos = list(result["algorithms"])
    head = "".join(f"<th>{html.escape(ALGO_LABELS.get(a, a))}</th>" for a in algos)
    body = "".join(
        f"<tr data-field=\"{html.escape(f)}\"><td>{html.escape(LABELS[f])}</td>"
        + "".join(f"<td class=num>{_cell(f, result['algorithms'][a]['table_ii'][f])}</td>" for a in algos) + "</tr>"
        for f in TABLE_II_FIELDS)
    divs, plots = figure_html(session_figures(result))
    params = params_html({a: result["algorithms"][a]["params"] for a in algos})
    prov = result["provenance"]
    def evidence(s):
        if s.get("source") == "manifest":
            return " (given in the manifest)"
        if s.get("correlation") is None:
            return ""
        note = f"; {html.escape(s['note'])}" if s.get("note") else ""
        sharp = "no other lag close" if s.get("sharpness") is None else f"peak {s['sharpness']:.2f}× the next lag"
        return f" (confidence {html.escape(str(s['confidence']))}: correlation {s['correlation']:.2f}, {sharp}{note})"

    sync = "".join(f"<li>{html.escape(r)}: VICON offset {s['offset_s']:.4f} s, drift {s['drift'] * 1e6:.1f} ppm"
                   f"{evidence(s)}</li>" for r, s in result.get("sync", {}).items())
    return f"""<!doctype html><html lang=en><head><meta charset=utf-8>
<title>handbench — session {html.escape(result['session'])}</title><style>{_CSS}</style>
<script>{plotly.offline.get_plotlyjs()}</script></head><body>
<h1>Session {html.escape(result['session'])}: {html.escape(', '.join(ALGO_LABELS.get(a, a) for a in algos))} compared</h1>
<p>Joint angles: {html.escape(result['method'])}.  One subject: each value is this session's (the
study report adds the statistics across subjects).</p>
<p id="reference">{html.escape(reference_note([result['provenance'].get('data')]))}</p>
<h2>Table II (this session)</h2>
<table id="table-ii"><thead><tr><th>Characteristic</th>{head}</tr></thead><tbody>{body}</tbody></table>
<h2>Figures</h2>{divs}
<h2>Parameters</h2><ul id="params">{params}</ul>
<h2>Synchronisation</h2><ul>{sync}</ul>
<h2>Provenance</h2><p>{html.escape(prov['software'])}; input sha256 <code>{html.escape(str(prov['input_sha256']))}</code>;
calibration input sha256 <code>{html.escape(str(prov['calibration_sha256']))}</code>; sync reference {html.escape(prov['sync_reference'])}.</p>
<script>{plots}</script></body></html>"""
