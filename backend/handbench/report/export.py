"""Table II rows (text shared by the HTML and PDF reports) and the CSV/JSON exports."""

from __future__ import annotations

import csv
import os
from pathlib import Path

import numpy as np

from handbench.filters.registry import labels
from handbench.jsonio import dumps
from handbench.metrics.table_ii import TABLE_II

__all__ = ["LABELS", "icc_summary_rows", "synergy_rows", "reference_note", "table_ii_rows", "test_text", "write_csv", "write_json"]

LABELS = {m.field: m.title for m in TABLE_II}  # the metric table's
ALGO_LABELS = labels(optical=False)  # the filter registry's


def reference_note(sources) -> str:
    """What the errors are measured against, and — when the data are simulated — that they are,
    with the simulator's settings.  ``sources``: each evaluated session's ``provenance["data"]``."""
    text = ("Every error is against the optical reference (VICON markers through handbench's marker model), "
            "not against the true joint angles.")
    sims = [d for d in sources if isinstance(d, dict) and d.get("simulated")]
    if sims:
        how = "; ".join(sorted({f"{d.get('generator', 'handbench simulate')}, {d.get('protocol', '?')} protocol"
                                for d in sims}))
        seeds = sorted({d.get("seed") for d in sims if d.get("seed") is not None})
        text += (f" {'All' if len(sims) == len(list(sources)) else len(sims)} of the data are simulated ({how}"
                 f"{', seed ' + ', '.join(map(str, seeds)) if seeds else ''}): the optical reference is simulated "
                 f"too, with its own noise, so these are not errors against the simulator's truth.")
    return text


def _p(p: float) -> str:
    return "p < 0.0001" if p < 1e-4 else f"p = {p:.4f}"


def test_text(st: dict) -> str:
    t = st["test"]
    if t["name"] == "Friedman":
        main = f"χ²({t['df']}) = {t['chi2']:.2f}, {_p(t['p'])}" + (
            f" (exact; asymptotic {_p(t['p_asymptotic'])})" if t.get("exact") else "")
    elif t["name"] == "Wilcoxon":
        main = f"Wilcoxon W = {t['W']:.0f}, {_p(t['p'])}"
    else:
        if t["corrected"]:
            main = (f"F({t['df1'] * t['eps_gg']:.2f}, {t['df2'] * t['eps_gg']:.2f}) = {t['F']:.3f}, "
                    f"{_p(t['p_gg'])} (Greenhouse–Geisser ε = {t['eps_gg']:.3f})")
        else:
            main = f"F({t['df1']}, {t['df2']}) = {t['F']:.3f}, {_p(t['p'])}"
    return f"{main}, BF₁₀ = {st['bf_anova']:.3g}"


def posthoc_text(st: dict) -> str:
    parts = []
    for d in st["posthoc"]:
        a, b = ALGO_LABELS.get(d["a"], d["a"]), ALGO_LABELS.get(d["b"], d["b"])
        mark = "*" if d["significant"] else ""
        stat = f"t = {d['t']:.2f}" if "t" in d else f"W = {d['W']:.0f}"
        # the raw p, against the Bonferroni α = 0.05 / pairs that the star compares it with (the
        # adjusted p, pairs × p, is in statistics.csv): one scale in one column
        parts.append(f"{a}–{b}: {stat}, p = {d['p']:.4f}{mark}, BF₁₀ = {d['bf10']:.3g}")
    return "; ".join(parts)


TWO_WAY_TITLES = {"static_dof": "Static DoF error: DoF × algorithm", "static_pose": "Static pose error: pose × algorithm"}


def _effect_text(e: dict) -> str:
    if e["corrected"]:
        main = (f"F({e['df1_reported']:.2f}, {e['df2_reported']:.2f}) = {e['F']:.3f}, {_p(e['p_reported'])} "
                f"(Greenhouse–Geisser ε = {e['eps_gg']:.3f})")
    else:
        main = f"F({e['df1']:.0f}, {e['df2']:.0f}) = {e['F']:.3f}, {_p(e['p_reported'])}"
    return main + (f", BF₁₀ = {e['bf']:.3g}" if e.get("bf") is not None else "")


def two_way_rows(study: dict) -> list[dict]:
    """One row per effect of each two-way ANOVA: ``analysis``, ``title``, ``effect``, ``text``
    (a skipped analysis: one row whose text says why)."""
    rows = []
    for key, tw in (study.get("two_way") or {}).items():
        title = TWO_WAY_TITLES.get(key, key)
        if tw.get("skipped"):
            rows.append({"analysis": key, "title": title, "effect": "—", "text": f"not tested: {tw['skipped']}"})
            continue
        f = tw["factor"]
        for part, name in (("a", f), ("b", "algorithm"), ("interaction", f"{f} × algorithm")):
            rows.append({"analysis": key, "title": title, "effect": name, "text": _effect_text(tw[part])})
        if tw.get("levels_dropped"):
            rows.append({"analysis": key, "title": title, "effect": "left out",
                         "text": f"{', '.join(tw['levels_dropped'])} (not measured in every subject)"})
    return rows


def table_ii_rows(study: dict) -> list[dict]:
    """One row per Table II metric: label, ``mean ± sd`` per algorithm, the test and the post-hoc."""
    rows = []
    for field, st in study["statistics"].items():
        rows.append({"field": field, "label": LABELS[field],
                     "cells": [f"{m:.2f} ± {s:.2f}" if field != "cpu_time_s" else f"{m:.3f} ± {s:.3f}"
                               for m, s in zip(st["mean"], st["sd"])],
                     "test": test_text(st), "posthoc": posthoc_text(st)})
    return rows


def _atomic(path: Path, text: str) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text, encoding="utf-8")
    os.replace(tmp, path)


def write_json(study: dict, path: str | Path) -> Path:
    path = Path(path)
    _atomic(path, dumps(study, default=str))  # strict: a gap is null
    return path


def write_csv(study: dict, folder: str | Path) -> list[Path]:
    """``table_ii_per_subject.csv`` (subject, algorithm, metric, value), ``table_ii.csv`` (mean, sd),
    ``statistics.csv`` (every test, every post-hoc comparison) and ``icc.csv`` (the internal
    consistency, beyond the paper: analysis, algorithm, DoF, ICC(2,1) and ICC(3,1) with their 95 % CIs)."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    algos = study["algorithms"]
    paths = []

    def write(name, header, rows):
        path = folder / name
        tmp = path.with_name(name + ".tmp")
        with open(tmp, "w", newline="", encoding="utf-8") as f:
            w = csv.writer(f)
            w.writerow(header)
            w.writerows(rows)
        os.replace(tmp, path)
        paths.append(path)

    write("table_ii_per_subject.csv", ["subject", "algorithm", "metric", "value"],
          [(s, a, f, repr(float(study["tables"][f][i][j]))) for f in study["tables"]
           for i, s in enumerate(study["subjects"]) for j, a in enumerate(algos)])
    write("table_ii.csv", ["metric", "algorithm", "mean", "sd"],
          [(f, a, repr(st["mean"][j]), repr(st["sd"][j])) for f, st in study["statistics"].items()
           for j, a in enumerate(algos)])
    rows = []
    for f, st in study["statistics"].items():
        t = st["test"]
        if t["name"] == "Friedman":
            rows.append((f, "Friedman" + (" (exact p)" if t.get("exact") else ""), "chi2", t["chi2"], t["df"], "",
                         t["p"], "", ""))
        elif t["name"] == "Wilcoxon":
            rows.append((f, "Wilcoxon", "W", t["W"], "", "", t["p"], "", ""))
        else:
            rows.append((f, "RM-ANOVA", "F", t["F"], t["df1"], t["df2"], t["p"], t["eps_gg"], t["p_gg"]))
            rows.append((f, "Mauchly", "W", t["mauchly_W"], "", "", t["mauchly_p"], "", ""))
        rows.append((f, "Bayesian RM-ANOVA", "BF10", st["bf_anova"], "", "", "", "", ""))
        for d in st["posthoc"]:
            name = "paired t" if "t" in d else "Wilcoxon"
            rows.append((f, f"{name} {d['a']}-{d['b']}", "t" if "t" in d else "W", d.get("t", d.get("W")),
                         d.get("df", ""), "", d["p"], "", d["p_bonferroni"]))
            rows.append((f, f"JZS paired {d['a']}-{d['b']}", "BF10", d["bf10"], "", "", "", "", ""))
    for key, tw in (study.get("two_way") or {}).items():
        if tw.get("skipped"):
            continue
        for part, name in (("a", tw["factor"]), ("b", "algorithm"), ("interaction", f"{tw['factor']} x algorithm")):
            e = tw[part]
            rows.append((key, f"two-way RM-ANOVA: {name}", "F", e["F"], e["df1"], e["df2"], e["p"], e["eps_gg"],
                         e["p_gg"]))
            rows.append((key, f"two-way Bayesian RM-ANOVA: {name}", "BF10", "" if e["bf"] is None else e["bf"],
                         "", "", "", "", ""))
    write("statistics.csv", ["metric", "test", "statistic", "value", "df1", "df2", "p", "eps_gg", "p_corrected"], rows)
    if study.get("icc") is not None:
        write("icc.csv", ["analysis", "algorithm", "dof", "icc2_1", "icc2_1_ci_low", "icc2_1_ci_high", "icc3_1",
                          "icc3_1_ci_low", "icc3_1_ci_high", "targets", "raters", "F", "p"],
              [(r["analysis"], r["algorithm"], r["dof"], repr(r["icc2"]), repr(r["icc2_ci"][0]), repr(r["icc2_ci"][1]),
                repr(r["icc3"]), repr(r["icc3_ci"][0]), repr(r["icc3_ci"][1]), r["n"], r["k"], repr(r["F"]), repr(r["p"]))
               for r in study["icc"]])
    syn = study.get("synergies")
    if syn and syn.get("subjects"):
        rows = []
        for a, per_k in syn["variance_explained"].items():
            for k, vals in per_k.items():
                ang = syn["principal_angle_deg"].get(a, {}).get(k)
                rows.append((a, k, repr(float(np.mean(vals))), repr(float(np.std(vals, ddof=1))) if len(vals) > 1 else "",
                             repr(float(np.mean(ang))) if ang else "", len(vals)))
        write("synergies.csv", ["algorithm", "k", "variance_explained_mean", "variance_explained_sd",
                                "principal_angle_to_optical_deg_mean", "subjects"], rows)
    return paths


def synergy_rows(study: dict) -> list[dict]:
    """Per algorithm (and the optical reference): the variance the first k synergies explain and
    the largest principal angle to the optical reference's, means over subjects (the report's table)."""
    syn = study.get("synergies") or {}
    if not syn.get("subjects"):
        return []
    out = []
    for a, per_k in syn["variance_explained"].items():
        row = {"algorithm": a, "cells": []}
        for k in syn["ks"]:
            ve = per_k[str(k)]
            ang = syn["principal_angle_deg"].get(a, {}).get(str(k))
            row["cells"].append(f"{100 * np.mean(ve):.1f} %" + (f", {np.mean(ang):.1f}°" if ang else ""))
        out.append(row)
    return out


def icc_summary_rows(study: dict) -> list[dict]:
    """Per analysis and algorithm: the median ICC(2,1) and ICC(3,1) over the DoFs and their range
    (the report's table; every DoF's value with its CI is in ``icc.csv``)."""
    from handbench.stats.study import ICC_ANALYSES

    out = []
    rows = study.get("icc") or []
    for analysis, what in ICC_ANALYSES.items():
        for a in study["algorithms"]:
            mine = [r for r in rows if r["analysis"] == analysis and r["algorithm"] == a]
            if not mine:
                continue
            i2, i3 = np.array([r["icc2"] for r in mine]), np.array([r["icc3"] for r in mine])
            out.append({"analysis": analysis, "what": what, "algorithm": a, "dofs": len(mine),
                        "icc2": f"{np.median(i2):.2f} [{i2.min():.2f}, {i2.max():.2f}]",
                        "icc3": f"{np.median(i3):.2f} [{i3.min():.2f}, {i3.max():.2f}]",
                        "n": mine[0]["n"], "k": mine[0]["k"]})
    return out
