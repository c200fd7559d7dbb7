"""Figure data (plotly dicts) of a gain optimisation: the error surface over two gains (or the
curve over one), with the paper's gains, the in-sample optimum, each fold's choice and each
subject's own optimum marked."""

from __future__ import annotations

import numpy as np

from handbench.filters.registry import spec
from handbench.optimise import edge_warnings, log_gains
from handbench.viz.report import COLORS, LABELS
from handbench.viz.text import plotly_text

__all__ = ["tuning_figures"]


def _coarse(r: dict):
    n = r["n_grid_points"]
    return r["points"][:n], np.asarray(r["errors_deg"], dtype=float)[:, :n]


def _marker(name, xs, ys, symbol, color, size=11):
    return {"type": "scatter", "mode": "markers", "name": name, "x": xs, "y": ys,
            "marker": {"symbol": symbol, "size": size, "color": color, "line": {"width": 1, "color": "#fff"}}}


def _axis(filter_name: str, gain: str) -> str:
    """A gain's axis title: its label and unit (from the filter registry)."""
    found = {n: (g.label, g.unit) for n, g, _ in spec(filter_name).gains()}.get(gain)
    if found is None:
        return gain
    label, unit = found
    return f"{label} ({unit})" if unit else label


def tuning_figures(result: dict) -> dict[str, dict]:
    """One figure per filter of an :func:`~handbench.optimise.optimise_study` result."""
    figs = {}
    for name, r in result["filters"].items():
        pts, E = _coarse(r)
        log = log_gains(name)
        mean = np.nanmean(E, axis=0)
        gains = r["gains"]
        label = LABELS.get(name, name)
        title = f"{label}: mean {r['objective'].replace('_', ' ')} error (°) over the grid"
        if len(gains) == 2:
            gx, gy = gains
            xs, ys = r["grid"][gx], r["grid"][gy]
            z = np.full((len(ys), len(xs)), np.nan)
            for p, v in zip(pts, mean):
                z[ys.index(p[gy]), xs.index(p[gx])] = v
            data = [{"type": "heatmap", "x": xs, "y": ys, "z": [[None if not np.isfinite(v) else float(v) for v in row]
                                                                for row in z],
                     "colorscale": "Viridis", "reversescale": True, "colorbar": {"title": {"text": "°"}}, "name": "mean"}]
            data.append(_marker("each subject's optimum", [o["params"][gx] for o in r["per_subject_optimum"]],
                                [o["params"][gy] for o in r["per_subject_optimum"]], "circle-open", "#fff", 9))
            data.append(_marker("folds' choices (CV)", [f["params"][gx] for f in r["cv"]["folds"]],
                                [f["params"][gy] for f in r["cv"]["folds"]], "x", "#ff7f0e", 10))
            data.append(_marker("paper", [r["paper"]["params"][gx]], [r["paper"]["params"][gy]], "diamond", "#000"))
            data.append(_marker("tuned (all subjects)", [r["in_sample"]["params"][gx]], [r["in_sample"]["params"][gy]],
                                "star", COLORS.get(name, "#e00"), 15))
            layout = {"title": {"text": title},
                      "xaxis": {"title": {"text": _axis(name, gx)}, "type": "log" if gx in log else "linear",
                                "automargin": True},
                      "yaxis": {"title": {"text": _axis(name, gy)}, "type": "log" if gy in log and min(ys) > 0 else "linear"},
                      # below the axis title (a log axis labels its minor ticks too)
                      "legend": {"orientation": "h", "y": -0.32, "yanchor": "top"}}
        else:
            g = gains[0]
            order = np.argsort([p[g] for p in pts])
            x = [pts[i][g] for i in order]
            data = [{"type": "scatter", "mode": "lines", "name": s, "x": x, "y": [float(E[k, i]) for i in order],
                     "line": {"width": 1, "color": "#bbb"}, "showlegend": k == 0, "legendgroup": "subjects"}
                    for k, s in enumerate(r["subjects"])]
            data[0]["name"] = "each subject"
            data.append({"type": "scatter", "mode": "lines+markers", "name": "mean", "x": x,
                         "y": [float(mean[i]) for i in order], "line": {"color": COLORS.get(name, "#e00"), "width": 3}})
            data.append(_marker("paper", [r["paper"]["params"][g]], [r["paper"]["error_deg"]], "diamond", "#000"))
            data.append(_marker("tuned (all subjects)", [r["in_sample"]["params"][g]], [r["in_sample"]["error_deg"]],
                                "star", COLORS.get(name, "#e00"), 15))
            layout = {"title": {"text": title}, "xaxis": {"title": {"text": _axis(name, g)}, "automargin": True,
                                                          "type": "log" if g in log and min(x) > 0 else "linear"},
                      "yaxis": {"title": {"text": "error (°)"}}, "legend": {"orientation": "h", "y": -0.32, "yanchor": "top"}}
        warn = edge_warnings(r)
        if warn:  # said on the figure too (the report has no table beside it)
            layout["annotations"] = [{"text": "⚠ " + "\n⚠ ".join(warn), "xref": "paper", "yref": "paper", "x": 0,
                                      "y": 1.0, "xanchor": "left", "yanchor": "bottom", "showarrow": False,
                                      "align": "left", "font": {"size": 10, "color": "#b45309"}}]
            layout["margin"] = {"t": 60 + 14 * len(warn)}
        figs[f"surface-{name}"] = {"data": data, "layout": layout}
    return plotly_text(figs)  # subject ids are the user's text
