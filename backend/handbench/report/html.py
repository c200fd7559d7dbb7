"""A self-contained HTML report: Table II with the tests beside each row, the figures (plotly.js
inlined, so it opens offline), the gains used, the data's provenance and the software version."""

from __future__ import annotations

import html
import json
import os
from pathlib import Path

from handbench.jsonio import dumps
from handbench.report.export import ALGO_LABELS, icc_summary_rows, reference_note, synergy_rows, table_ii_rows, two_way_rows
from handbench.viz.report import report_figures

__all__ = ["write_html", "render_html"]

_CSS = """body{font-family:system-ui,sans-serif;margin:2rem auto;max-width:1200px;color:#222}
table{border-collapse:collapse;margin:1rem 0}td,th{border:1px solid #bbb;padding:.35rem .6rem;vertical-align:top}
th{background:#f0f0f0}td.num{text-align:right;white-space:nowrap}td.test{font-size:.85em;max-width:28rem}
.fig{width:100%;height:420px;margin:1rem 0}code{font-size:.9em}h2{margin-top:2rem}"""


def script_json(obj) -> str:
    """``obj`` as JSON that is safe inside an HTML ``<script>`` block: ``<``, ``>`` and ``&`` as
    ``\\u`` escapes (a ``</script>`` or ``<!--`` in a subject id would otherwise end the block
    or change how the page parses it), and U+2028/U+2029, which end a line in older JavaScript.
    Non-finite numbers are ``null`` (plotly's gap)."""
    text = dumps(obj, ensure_ascii=False)  # strict: gaps null
    for ch, esc in (("<", "\\u003c"), (">", "\\u003e"), ("&", "\\u0026"), ("\u2028", "\\u2028"), ("\u2029", "\\u2029")):
        text = text.replace(ch, esc)
    return text


def figure_html(figs: dict[str, dict]) -> tuple[str, str]:
    """The figures' ``<div>``s and the script that draws them (plotly.js inlined by the page)."""
    ids = {k: f"fig-{k}" for k in figs}
    divs = "".join(f'<div class="fig" id="{html.escape(i)}"></div>' for i in ids.values())
    plots = "".join(f"Plotly.newPlot({script_json(ids[k])}, {script_json(f['data'])}, {script_json(f['layout'])}, "
                    f"{{responsive: true}});" for k, f in figs.items())
    return divs, plots


def params_html(params: dict[str, dict]) -> str:
    """The gains per algorithm as list items."""
    return "".join(f"<li><b>{html.escape(ALGO_LABELS.get(a, a))}</b>: <code>{html.escape(json.dumps(p))}</code></li>"
                   for a, p in params.items())


def render_html(study: dict, replay: str | None = None) -> str:
    """The report page; ``replay`` (a self-contained viser page, see ``report.replay``) is embedded
    as an iframe when given."""
    import plotly.offline

    algos = study["algorithms"]
    n_pairs = max(len(algos) * (len(algos) - 1) // 2, 1)  # the Bonferroni family: every pair of algorithms
    rows = table_ii_rows(study)
    head = "".join(f"<th>{html.escape(ALGO_LABELS.get(a, a))}</th>" for a in algos)
    body = "".join(
        f"<tr data-field=\"{html.escape(r['field'])}\"><td>{html.escape(r['label'])}</td>"
        + "".join(f"<td class=num>{html.escape(c)}</td>" for c in r["cells"])
        + f"<td class=test>{html.escape(r['test'])}<br><small>{html.escape(r['posthoc'])}</small></td></tr>"
        for r in rows)
    divs, plots = figure_html(report_figures(study))
    params = params_html(study["provenance"]["params"])
    sessions = "".join(f"<li><code>{html.escape(s)}</code> — input sha256 <code>{html.escape(h[:16])}…</code></li>"
                       for s, h in zip(study["provenance"]["sessions"], study["provenance"]["inputs_sha256"]))
    return f"""<!doctype html><html lang=en><head><meta charset=utf-8>
<title>handbench report — {len(study['subjects'])} subjects</title><style>{_CSS}</style>
<script>{plotly.offline.get_plotlyjs()}</script></head><body>
<h1>Comparison of hand pose reconstruction algorithms: {html.escape(', '.join(ALGO_LABELS.get(a, a) for a in algos))}</h1>
<p>{len(study['subjects'])} subjects ({html.escape(', '.join(study['subjects']))}); joint angles:
{html.escape(study['method'])}.  Mean ± SD across subjects; tests as Kieliba et al. §II.E.3 (RM-ANOVA with
Mauchly's test and Greenhouse–Geisser correction, Friedman for CPU time, Bonferroni post-hoc: each pair's
raw p against α = 0.05 / {n_pairs} = {0.05 / n_pairs:.3g}, * below it, Bayesian RM-ANOVA and JZS paired Bayes factors with
Cauchy width 0.707).</p>
<p id="reference">{html.escape(reference_note(study['provenance'].get('data', [])))}</p>
<h2>Table II</h2>
<table id="table-ii"><thead><tr><th>Characteristic</th>{head}<th>Test</th></tr></thead><tbody>{body}</tbody></table>
{_two_way_section(study)}
{_icc_section(study)}
{_synergy_section(study)}
<h2>Figures</h2>{divs}
{_replay_section(replay)}
{_excluded_section(study)}
<h2>Parameters</h2><ul id="params">{params}</ul>
<h2>Provenance</h2><p>{html.escape(study['provenance']['software'])}</p><ul id="provenance">{sessions}</ul>
<script>{plots}</script></body></html>"""


def _two_way_section(study: dict) -> str:
    rows = two_way_rows(study)
    if not rows:
        return ""
    body = "".join(f"<tr data-analysis=\"{html.escape(r['analysis'])}\"><td>{html.escape(r['title'])}</td>"
                   f"<td>{html.escape(r['effect'])}</td><td class=test>{html.escape(r['text'])}</td></tr>" for r in rows)
    return ("<h2>Two-way ANOVAs</h2><p>As Kieliba et al. Figs. 6–7: repeated-measures ANOVAs with the grasp pose "
            "or the DoF and the algorithm as within-subject factors (Greenhouse–Geisser-corrected where Mauchly's "
            "test rejects sphericity or cannot be computed), and the Bayes factor of each effect (JASP's priors: "
            "the effect's model against the same model without it; the interaction against both main effects).</p>"
            f"<table id=\"two-way\"><thead><tr><th>Analysis</th><th>Effect</th><th>Test</th></tr></thead>"
            f"<tbody>{body}</tbody></table>")


def _icc_section(study: dict) -> str:
    rows = icc_summary_rows(study)
    if not rows:
        return ""
    body = "".join(f"<tr data-analysis=\"{html.escape(r['analysis'])}\" data-algorithm=\"{html.escape(r['algorithm'])}\">"
                   f"<td>{html.escape(r['what'])}</td><td>{html.escape(ALGO_LABELS.get(r['algorithm'], r['algorithm']))}</td>"
                   f"<td class=num>{r['dofs']}</td><td class=num>{r['n']} × {r['k']}</td>"
                   f"<td class=num>{html.escape(r['icc2'])}</td><td class=num>{html.escape(r['icc3'])}</td></tr>"
                   for r in rows)
    return ("<h2>Internal consistency (beyond the paper)</h2><p>Intraclass correlations per DoF (Shrout &amp; Fleiss "
            "1979; McGraw &amp; Wong 1996): ICC(2,1), two-way random effects, absolute agreement; ICC(3,1), two-way "
            "mixed, consistency.  The median over the DoFs and [their range]; every DoF's value with its 95 % CI is in "
            "the CSV export's <code>icc.csv</code>.</p>"
            "<table id=\"icc\"><thead><tr><th>Analysis</th><th>Algorithm</th><th>DoFs</th><th>targets × raters</th>"
            f"<th>ICC(2,1)</th><th>ICC(3,1)</th></tr></thead><tbody>{body}</tbody></table>")


def _synergy_section(study: dict) -> str:
    rows = synergy_rows(study)
    if not rows:
        return ""
    syn = study["synergies"]
    head = "".join(f"<th>k = {k}</th>" for k in syn["ks"])
    label = {**ALGO_LABELS, "optical": "optical reference"}
    body = "".join(f"<tr data-algorithm=\"{html.escape(r['algorithm'])}\"><td>{html.escape(label.get(r['algorithm'], r['algorithm']))}"
                   "</td>" + "".join(f"<td class=num>{html.escape(c)}</td>" for c in r["cells"]) + "</tr>" for r in rows)
    tests = "; ".join(f"{html.escape(name.replace('_', ' '))}: F({t['df1']}, {t['df2']}) = {t['F']:.2f}, p = {t['p_reported']:.4f}"
                      for name, t in syn["tests"].items())
    return ("<h2>Kinematic synergies (beyond the paper)</h2><p>Per subject, a PCA of the fingers' flexion over the "
            f"static grasps' postures ({syn['subjects']} subjects): the variance the first k components explain and "
            "the largest principal angle between a filter's first-k subspace and the optical reference's (means over "
            f"subjects; <code>synergies.csv</code>).  RM-ANOVA across the filters: {tests or 'not computed'}.</p>"
            f"<table id=\"synergies\"><thead><tr><th>Algorithm</th>{head}</tr></thead><tbody>{body}</tbody></table>")


def _excluded_section(study: dict) -> str:
    left = study.get("excluded") or []
    if not left:
        return ""
    items = "".join(f"<li><code>{html.escape(Path(str(e['session'])).name)}</code>: {html.escape(e['reason'])}</li>"
                    for e in left)
    return (f"<h2>Excluded</h2><p>{len(left)} session(s) could not be evaluated and are not in Table II or its "
            f"statistics:</p><ul id=\"excluded\">{items}</ul>")


def _replay_section(replay: str | None) -> str:
    if not replay:
        return ""
    return ("<h2>3D replay</h2><p>The first subject's circular pointing, one hand per algorithm beside the "
            "optical reference (drag to orbit; the bar below plays and seeks).</p>"
            f'<iframe id="replay" title="3D replay" style="width:100%;height:560px;border:1px solid #ccc" '
            f'srcdoc="{html.escape(replay, quote=True)}"></iframe>')


def write_html(study: dict, path: str | Path, replay: str | None = None) -> Path:
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(render_html(study, replay), encoding="utf-8")
    os.replace(tmp, path)
    return path
