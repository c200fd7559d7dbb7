"""The report as a PDF (matplotlib, no browser needed): Table II with its tests, then the figures
drawn from the same figure data as the HTML report."""

from __future__ import annotations

import os
import textwrap
from pathlib import Path

__all__ = ["write_pdf"]


def _mpl(text) -> str:
    """Text as matplotlib draws it literally: a ``$`` would start mathtext (and an odd one fails
    the whole page), so it is escaped; figure text is plotly's (:func:`handbench.viz.text.plain_text`)."""
    from handbench.viz.text import plain_text

    return plain_text(str(text)).replace("$", r"\$")


def _widths(n_algos: int, label: float, test: float) -> list[float]:
    """Column widths of a table with a label column, one per algorithm and a test column: the
    algorithms share what the other two leave (any number of filters, plug-ins included)."""
    each = (1.0 - label - test) / max(n_algos, 1)
    return [label] + [each] * n_algos + [test]


def write_pdf(study: dict, path: str | Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.backends.backend_pdf import PdfPages

    from handbench.report.export import ALGO_LABELS, reference_note, table_ii_rows, two_way_rows
    from handbench.viz.report import report_figures

    path = Path(path)
    tmp = path.with_name(path.stem + ".partial.pdf")
    rows = table_ii_rows(study)
    algos = [ALGO_LABELS.get(a, a) for a in study["algorithms"]]
    with PdfPages(tmp) as pdf:
        fig = plt.figure(figsize=(11.7, 8.3))
        fig.suptitle(_mpl(f"Table II — {len(study['subjects'])} subjects ({study['method']} joint angles)"), fontsize=13)
        fig.text(0.02, 0.015, _mpl("\n".join(textwrap.wrap(reference_note(study["provenance"].get("data", [])), 190))),
                 fontsize=7)
        # the test column narrows (and wraps tighter) as filters are added; the cells stay readable to ≈ 8
        test_w = max(0.22, 0.40 - 0.03 * max(len(algos) - 3, 0))
        cells = [[_mpl(r["label"])] + [_mpl(c) for c in r["cells"]]
                 + [_mpl("\n".join(textwrap.wrap(r["test"], int(150 * test_w))))] for r in rows]
        ax = fig.add_axes([0.02, 0.05, 0.96, 0.85])
        ax.axis("off")
        t = ax.table(cellText=cells, colLabels=["Characteristic"] + [_mpl(a) for a in algos] + ["Test"],
                     loc="upper center", colWidths=_widths(len(algos), 0.27 if len(algos) <= 4 else 0.22, test_w),
                     cellLoc="left")
        t.auto_set_font_size(False)
        t.set_fontsize(7.5)
        t.scale(1, 2.6)
        pdf.savefig(fig)
        plt.close(fig)
        two = two_way_rows(study)
        if two:
            fig = plt.figure(figsize=(11.7, 8.3))
            fig.suptitle("Two-way repeated-measures ANOVAs (as Kieliba et al. Figs. 6–7)", fontsize=13)
            ax = fig.add_axes([0.02, 0.05, 0.96, 0.85])
            ax.axis("off")
            t = ax.table(cellText=[[_mpl(r["title"]), _mpl(r["effect"]), _mpl("\n".join(textwrap.wrap(r["text"], 90)))]
                                   for r in two],
                         colLabels=["Analysis", "Effect", "Test"], loc="upper center", colWidths=[0.3, 0.15, 0.55],
                         cellLoc="left")
            t.auto_set_font_size(False)
            t.set_fontsize(8)
            t.scale(1, 2.2)
            pdf.savefig(fig)
            plt.close(fig)
        for f in report_figures(study).values():
            fig, ax = plt.subplots(figsize=(11.7, 5.5))
            bars = [d for d in f["data"] if d["type"] == "bar"]
            if bars:
                cats = bars[0]["x"]
                width = 0.8 / len(bars)
                for k, d in enumerate(bars):
                    xs = [i + (k - (len(bars) - 1) / 2) * width for i in range(len(cats))]
                    ax.bar(xs, [float("nan") if v is None else v for v in d["y"]], width,
                           yerr=d.get("error_y", {}).get("array"), label=_mpl(d["name"]), color=d["marker"]["color"],
                           capsize=2)
                tilt = len(cats) > 4
                ax.set_xticks(range(len(cats)), [_mpl(c) for c in cats], rotation=30 if tilt else 0,
                              ha="right" if tilt else "center")
            for d in f["data"]:
                if d["type"] == "scatter":
                    line = d.get("line", {})
                    ax.plot(d["x"], [float("nan") if v is None else v for v in d["y"]], label=_mpl(d["name"]),
                            color=line.get("color"), linestyle="--" if line.get("dash") else "-",
                            marker="o" if "markers" in d.get("mode", "") else None)
            if f["layout"].get("yaxis", {}).get("type") == "log":
                ax.set_yscale("log")
            ax.set_title(_mpl(f["layout"]["title"]["text"]))
            ax.set_ylabel(_mpl(f["layout"].get("yaxis", {}).get("title", {}).get("text", "")))
            if ax.get_legend_handles_labels()[0]:
                ax.legend()
            else:  # as the HTML report's empty figure: nothing to draw, and said so
                ax.text(0.5, 0.5, "no data", transform=ax.transAxes, ha="center", va="center", color="#888")
            fig.tight_layout()
            pdf.savefig(fig)
            plt.close(fig)
        d = pdf.infodict()
        d["Title"] = "handbench comparison report"
        d["Creator"] = study["provenance"]["software"]
    os.replace(tmp, path)
    return path
