"""The report's figures (plotly figure dicts), like the paper's Figs. 4–8, from a finished study."""

from __future__ import annotations

import numpy as np

from handbench.filters.registry import colors, labels
from handbench.metrics.paper import PAPER_EXCLUDED_GRASPS
from handbench.viz.text import plotly_text

__all__ = ["report_figures", "COLORS"]

#: one colour and label per algorithm, everywhere (plots, 3D view, the frontend): the filter registry
COLORS = colors()
LABELS = labels(optical=False)


def _bars(study, fields, names, title, ytitle):
    data = []
    for j, a in enumerate(study["algorithms"]):
        st = [study["statistics"][f] for f in fields]
        data.append({"type": "bar", "name": LABELS.get(a, a), "x": names, "y": [s["mean"][j] for s in st],
                     "error_y": {"type": "data", "array": [s["sd"][j] for s in st]},
                     "marker": {"color": COLORS.get(a)}})
    return {"data": data, "layout": {"title": {"text": title}, "barmode": "group",
                                     "yaxis": {"title": {"text": ytitle}}}}


def _per_subject_mean(study, algo, key, index_names):
    """Mean over subjects (and SD) of a per-subject list of per-item values."""
    vals = np.array([[np.nan if v is None else v for v in key(r["algorithms"][algo]["metrics"])]
                     for r in study["per_subject"]], dtype=float)
    ok = np.isfinite(vals)
    n = ok.sum(axis=0)
    mean = np.where(n > 0, np.where(ok, vals, 0).sum(axis=0) / np.maximum(n, 1), np.nan)
    sd = np.array([np.std(vals[ok[:, k], k], ddof=1) if n[k] > 1 else np.nan for k in range(vals.shape[1])])
    return mean, sd


def report_figures(study: dict) -> dict[str, dict]:
    algos = study["algorithms"]
    figs = {
        "repeatability_flat": _bars(study, ["repeat_flat_range_deg", "repeat_flat_sd_deg"], ["range", "SD"],
                                    "Repeatability, flat hand (Fig. 4)", "degrees"),
        "repeatability_clenched": _bars(study, ["repeat_clenched_range_deg", "repeat_clenched_sd_deg"],
                                        ["range", "SD"], "Repeatability, clenched hand (Fig. 5)", "degrees"),
        "pointing_rmse": _bars(study, ["pointing_rmse_deg"], ["index MCP flexion"],
                               "Circular pointing: RMSE against VICON (Fig. 8B)", "degrees"),
    }
    first = study["per_subject"][0]["algorithms"][algos[0]]["metrics"]
    grasps = sorted({g["label"] for g in first["static_per_grasp"]} - set(PAPER_EXCLUDED_GRASPS))

    def per_grasp(m):
        return [np.nanmean([g["pose_error_deg"] if g["pose_error_deg"] is not None else np.nan
                            for g in m["static_per_grasp"] if g["label"] == lbl] or [np.nan]) for lbl in grasps]

    dofs = first["static_per_dof"]["dofs"]
    pose, dof = [], []
    for a in algos:
        m, s = _per_subject_mean(study, a, per_grasp, grasps)
        pose.append({"type": "bar", "name": LABELS.get(a, a), "x": grasps, "y": m.tolist(),
                     "error_y": {"type": "data", "array": s.tolist()}, "marker": {"color": COLORS.get(a)}})
        m, s = _per_subject_mean(study, a, lambda mm: mm["static_per_dof"]["error_deg"], dofs)
        dof.append({"type": "bar", "name": LABELS.get(a, a), "x": dofs, "y": m.tolist(),
                    "error_y": {"type": "data", "array": s.tolist()}, "marker": {"color": COLORS.get(a)}})
    figs["pose_errors"] = {"data": pose, "layout": {"title": {"text": "Pose estimation error per grasp (Fig. 6)"},
                                                    "barmode": "group", "yaxis": {"title": {"text": "degrees"}}}}
    figs["dof_errors"] = {"data": dof, "layout": {"title": {"text": "DoF estimation error per joint (Fig. 7)"},
                                                  "barmode": "group", "yaxis": {"title": {"text": "degrees"}}}}
    # Fig. 8A: one trial of one subject
    tr = study.get("example_traces") or {}
    data = []
    window = None
    for a in algos:
        # the first pointing recording (traces are keyed by recording id, which is the user's)
        rec = next((v for v in tr.get(a, {}).values() if v.get("kind") == "circular_pointing"), None)
        if rec is None:
            continue
        t = np.asarray(rec["t_s"])
        if window is None:
            trials = [e for e in study["per_subject"][0]["algorithms"][a]["metrics"].get("pointing_trials", [])]
            window = trials[0] if trials else (t[0], t[-1])
        sel = (t >= window[0]) & (t <= window[1])
        j = rec["dofs"].index("I_MCP_flex")
        data.append({"type": "scatter", "mode": "lines", "name": LABELS.get(a, a), "x": t[sel].tolist(),
                     "y": np.asarray(rec["imu_deg"])[sel, j].tolist(), "line": {"color": COLORS.get(a)}})
        if len(data) == 1 and "optical_deg" in rec:
            k = rec["optical_dofs"].index("I_MCP_flex")
            opt = np.asarray(rec["optical_deg"], dtype=float)[sel, k]
            data.insert(0, {"type": "scatter", "mode": "lines", "name": "VICON", "x": t[sel].tolist(),
                            "y": [None if not np.isfinite(v) else float(v) for v in opt],
                            "line": {"color": COLORS["optical"], "dash": "dash"}})
    # the paper's robustness check: the post-hoc Bayes factors over Cauchy prior widths 0–1.5
    rob = []
    for d in study["statistics"]["static_dof_error_deg"]["posthoc"]:
        w, bf = zip(*d["robustness"])
        rob.append({"type": "scatter", "mode": "lines+markers", "x": list(w), "y": list(bf),
                    "name": f"{LABELS.get(d['a'], d['a'])} vs {LABELS.get(d['b'], d['b'])}"})
    figs["bf_robustness"] = {"data": rob, "layout": {
        "title": {"text": "Static DoF error: BF₁₀ of the post-hoc tests over the prior width (0.707 used)"},
        "xaxis": {"title": {"text": "Cauchy prior width r"}}, "yaxis": {"title": {"text": "BF₁₀"}, "type": "log"}}}
    figs["pointing_trace"] = {"data": data, "layout": {
        "title": {"text": f"Index MCP flexion in one pointing trial, subject {study['subjects'][0]} (Fig. 8A)"},
        "xaxis": {"title": {"text": "time (s)"}}, "yaxis": {"title": {"text": "degrees"}}}}
    return plotly_text(figs)  # subject ids and grasp labels are the user's text
