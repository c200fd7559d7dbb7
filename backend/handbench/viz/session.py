"""Figure data (plotly dicts) of one session's evaluation: the per-session counterparts of the
study figures (Figs. 4–8 of Kieliba et al.), without across-subject error bars."""

from __future__ import annotations

import numpy as np

from handbench.metrics.paper import PAPER_EXCLUDED_GRASPS
from handbench.viz.report import COLORS, LABELS
from handbench.viz.text import plotly_text

__all__ = ["session_figures"]


def _bar(a: str, x, y) -> dict:
    return {"type": "bar", "name": LABELS.get(a, a), "x": list(x),
            "y": [None if v is None or not np.isfinite(v) else float(v) for v in y], "marker": {"color": COLORS.get(a)}}


def _layout(title: str, ytitle: str = "degrees") -> dict:
    return {"title": {"text": title}, "barmode": "group", "yaxis": {"title": {"text": ytitle}}}


def session_figures(result: dict) -> dict[str, dict]:
    """``{key: {"data", "layout"}}`` from an :meth:`Evaluator.evaluate` result."""
    algos = list(result["algorithms"])
    metrics = {a: result["algorithms"][a]["metrics"] for a in algos}
    figs = {}
    for kind, fig in (("repeat_flat", "4"), ("repeat_clenched", "5")):
        data = []
        for a in algos:
            per = metrics[a][f"{kind}_per_dof"]
            data.append(_bar(a, per["dofs"], per["sd_deg"]))
        hand = "flat" if kind == "repeat_flat" else "clenched"
        figs[kind] = {"data": data, "layout": _layout(f"Repeatability, {hand} hand: SD per DoF (Fig. {fig})")}
    first = metrics[algos[0]]
    grasps = sorted({g["label"] for g in first["static_per_grasp"]} - set(PAPER_EXCLUDED_GRASPS))
    pose, dof = [], []
    for a in algos:
        per_grasp = [np.nanmean([np.nan if g["pose_error_deg"] is None else g["pose_error_deg"]
                                 for g in metrics[a]["static_per_grasp"] if g["label"] == lbl] or [np.nan])
                     for lbl in grasps]
        pose.append(_bar(a, grasps, per_grasp))
        dof.append(_bar(a, metrics[a]["static_per_dof"]["dofs"], metrics[a]["static_per_dof"]["error_deg"]))
    figs["pose_errors"] = {"data": pose, "layout": _layout("Pose estimation error per grasp (Fig. 6)")}
    figs["dof_errors"] = {"data": dof, "layout": _layout("DoF estimation error per joint (Fig. 7)")}
    n_trials = len(first["pointing_rmse_per_trial_deg"])
    figs["pointing_rmse"] = {"data": [_bar(a, [f"trial {i + 1}" for i in range(n_trials)],
                                           metrics[a]["pointing_rmse_per_trial_deg"]) for a in algos],
                             "layout": _layout("Circular pointing: index MCP flexion RMSE per trial (Fig. 8B)")}
    return plotly_text(figs)  # grasp labels are the user's text
