"""The statistics of a study (a set of subjects) for every Table II metric, as the paper ran them
(§II.E.3): Shapiro–Wilk per algorithm; a repeated-measures ANOVA with Mauchly's test, reporting the
Greenhouse–Geisser-corrected p when sphericity is rejected; for the CPU times (not normal in the
paper) Friedman's test with Wilcoxon signed-rank post-hoc tests; Bonferroni-corrected post-hoc
paired tests (α = 0.05 / 3 = 0.017); the Bayesian RM-ANOVA and the JZS paired Bayes factors
(Cauchy 0.707), and their robustness over prior widths 0–1.5.  Beside them, the two-way
repeated-measures ANOVAs of Figs. 6–7 (:func:`two_way_statistics`): pose × algorithm for the pose
errors, DoF × algorithm for the DoF errors."""

from __future__ import annotations

import itertools

import numpy as np
from scipy import stats as sps

from handbench.metrics.table_ii import NONPARAMETRIC_FIELDS
from handbench.stats.bayes import bf_anova_rm, bf_paired_t, bf_robustness
from handbench.stats.frequentist import friedman, friedman_exact, paired_posthoc, rm_anova, shapiro
from handbench.stats.twoway import two_way

__all__ = ["ICC_ANALYSES", "study_icc", "study_synergies", "study_statistics", "two_way_statistics", "study_two_way", "NONPARAMETRIC_FIELDS"]



def study_statistics(tables: dict[str, np.ndarray], algorithms: list[str]) -> dict:
    """``tables[field]``: subjects × algorithms.  Returns, per field, the descriptives and tests."""
    if len(algorithms) < 2:
        raise ValueError("a comparison needs at least two filters")
    out = {}
    pairs = list(itertools.combinations(range(len(algorithms)), 2))
    alpha = 0.05 / len(pairs)
    for field, table in tables.items():
        x = np.asarray(table, dtype=np.float64)
        d = {"n_subjects": int(x.shape[0]), "mean": x.mean(axis=0).tolist(), "sd": x.std(axis=0, ddof=1).tolist(),
             "shapiro": [dict(zip(("W", "p"), shapiro(x[:, j]))) for j in range(x.shape[1])],
             "alpha_posthoc": alpha}
        if field in NONPARAMETRIC_FIELDS and x.shape[1] == 2:  # Friedman needs three conditions
            r = sps.wilcoxon(x[:, 0], x[:, 1])
            d["test"] = {"name": "Wilcoxon", "W": float(r.statistic), "p": float(r.pvalue)}
        if field in NONPARAMETRIC_FIELDS:
            if x.shape[1] > 2:
                chi2, p = friedman(x)
                exact = friedman_exact(x)  # small studies: the χ² approximation is poor (n = 3: 0.0498 vs 0.028)
                d["test"] = {"name": "Friedman", "chi2": chi2, "df": x.shape[1] - 1,
                             "p": exact if exact is not None else p, "p_asymptotic": p, "exact": exact is not None}
            post = []
            for i, j in pairs:
                r = sps.wilcoxon(x[:, i], x[:, j])
                post.append({"a": algorithms[i], "b": algorithms[j], "W": float(r.statistic), "p": float(r.pvalue),
                             "p_bonferroni": float(min(1.0, r.pvalue * len(pairs)))})
        else:
            a = rm_anova(x)
            d["test"] = {"name": "RM-ANOVA", "F": a.F, "df1": a.df1, "df2": a.df2, "p": a.p,
                         "mauchly_W": a.mauchly_w, "mauchly_p": a.mauchly_p, "eps_gg": a.eps_gg, "p_gg": a.p_gg,
                         "corrected": not a.sphericity, "p_reported": a.p if a.sphericity else a.p_gg}
            post = paired_posthoc(x, algorithms)
        d["bf_anova"] = bf_anova_rm(x)
        for item, (i, j) in zip(post, pairs):
            item["bf10"] = bf_paired_t(x[:, i], x[:, j])
            item["significant"] = item["p"] < alpha
            item["robustness"] = bf_robustness(x[:, i], x[:, j])
        d["posthoc"] = post
        out[field] = d
    return out


def two_way_statistics(x, levels: list[str], algorithms: list[str], factor: str) -> dict:
    """The two-way RM-ANOVA (``factor`` × algorithm) of ``x[subject, level, algorithm]``.

    The test needs every subject in every cell, so a level missing for any subject or algorithm
    (a DoF whose markers were hidden in every trial of some subject, say) is left out of it and
    listed in ``levels_dropped``; the result names the levels it used.  With fewer than two levels
    left the answer is ``{"factor", "levels_dropped", "skipped": reason}``."""
    x = np.asarray(x, dtype=np.float64)
    if x.ndim != 3 or x.shape[1] != len(levels) or x.shape[2] != len(algorithms):
        raise ValueError(f"need subjects × {len(levels)} {factor}s × {len(algorithms)} algorithms, got {x.shape}")
    keep = np.all(np.isfinite(x), axis=(0, 2))
    dropped = [lv for lv, k in zip(levels, keep) if not k]
    used = [lv for lv, k in zip(levels, keep) if k]
    out = {"factor": factor, "levels": used, "levels_dropped": dropped}
    if len(used) < 2 or len(algorithms) < 2 or x.shape[0] < 3:
        out["skipped"] = (f"{len(used)} {factor}(s) measured in every subject and algorithm" if len(used) < 2
                          else "fewer than 2 algorithms" if len(algorithms) < 2 else "fewer than 3 subjects")
        return out
    try:
        out.update(two_way(x[:, keep], used, algorithms))
    except ValueError as e:  # e.g. an error term without variance (identical filters)
        out["skipped"] = str(e)
    return out


def study_two_way(per_subject: list[dict], filters: list[str]) -> dict:
    """The paper's two-way RM-ANOVAs (Figs. 6–7): ``static_dof`` — DoF × algorithm on each DoF's
    static error (its mean over the grasps), ``static_pose`` — pose × algorithm on each grasp
    label's pose error (its mean over the label's trials with every DoF measured).  ``per_subject``:
    each subject's evaluation (:meth:`handbench.pipeline.Evaluator.evaluate`)."""
    def metrics(r, a):
        return r["algorithms"][a]["metrics"]

    first = metrics(per_subject[0], filters[0])
    if "static_per_dof" not in first:
        return {}
    dofs = first["static_per_dof"]["dofs"]
    dof = np.array([[metrics(r, a)["static_per_dof"]["error_deg"] for a in filters] for r in per_subject],
                   dtype=np.float64).transpose(0, 2, 1)  # subjects × DoFs × algorithms
    labels = list(dict.fromkeys(g["label"] for g in first["static_per_grasp"]))

    def pose_means(r, a):
        by = {}
        for g in metrics(r, a)["static_per_grasp"]:
            by.setdefault(g["label"], []).append(np.nan if g["pose_error_deg"] is None else g["pose_error_deg"])
        return [float(np.nanmean(by[lb])) if lb in by and np.isfinite(by[lb]).any() else np.nan for lb in labels]

    pose = np.array([[pose_means(r, a) for a in filters] for r in per_subject]).transpose(0, 2, 1)
    return {"static_dof": two_way_statistics(dof, dofs, filters, "DoF"),
            "static_pose": two_way_statistics(pose, labels, filters, "pose")}


#: what each internal-consistency analysis compares (:func:`study_icc`)
ICC_ANALYSES = {
    "repeatability_flat": "the flat hand's repeated trials (raters: trials; targets: subjects)",
    "repeatability_clenched": "the clenched hand's repeated trials (raters: trials; targets: subjects)",
    "against_optical": "the filter against the optical reference in the static grasps (raters: the two; "
                       "targets: each subject's grasps)",
}


def study_icc(per_subject: list[dict], filters: list[str]) -> list[dict]:
    """Internal consistency (the paper's future work): ICC(2,1) and ICC(3,1) with 95 % CIs
    (:func:`handbench.stats.icc.icc`) per analysis of :data:`ICC_ANALYSES`, filter and DoF.  For
    the repeatability a DoF's table is subjects × the first ``k`` trials every subject has; against
    the optical reference it is every (subject, grasp) with both values × (filter, optical).  A table
    of fewer than 2 × 2 finite values gives no row."""
    from handbench.stats.icc import icc

    rows = []

    def add(analysis, algo, dof, table):
        table = np.asarray(table, dtype=np.float64)
        table = table[np.all(np.isfinite(table), axis=1)] if table.ndim == 2 else table
        if table.ndim != 2 or table.shape[0] < 2 or table.shape[1] < 2:
            return
        try:
            r = icc(table)
        except ValueError:
            return
        rows.append({"analysis": analysis, "algorithm": algo, "dof": dof, "icc2": r.icc2, "icc2_ci": list(r.icc2_ci),
                     "icc3": r.icc3, "icc3_ci": list(r.icc3_ci), "n": r.n, "k": r.k, "F": r.F, "p": r.p})

    for algo in filters:
        for kind in ("flat", "clenched"):
            per = [r["algorithms"][algo]["metrics"].get(f"repeat_{kind}_per_dof", {}) for r in per_subject]
            if not per or not all("phase_means_deg" in p for p in per):
                continue
            k = min(len(p["phase_means_deg"]) for p in per)
            dofs = per[0]["dofs"]
            for j, dof in enumerate(dofs):
                add(f"repeatability_{kind}", algo, dof,
                    [[np.nan if p["phase_means_deg"][t][j] is None else p["phase_means_deg"][t][j] for t in range(k)]
                     for p in per])
        trials = [r["algorithms"][algo]["metrics"].get("static_trials") for r in per_subject]
        if trials and all(trials):
            for j, dof in enumerate(trials[0]["dofs"]):
                add("against_optical", algo, dof,
                    [[np.nan if a[j] is None else a[j], np.nan if o[j] is None else o[j]]
                     for tr in trials for a, o in zip(tr["imu_deg"], tr["optical_deg"])])
    return rows


def _pca(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Principal components of the rows of ``x`` (postures × DoFs), centred: the variance
    explained by each (fractions, decreasing) and the components as columns (DoFs × components)."""
    xc = x - x.mean(axis=0)
    _, s, vt = np.linalg.svd(xc, full_matrices=False)
    var = s * s
    total = var.sum()
    return (var / total if total > 0 else var), vt.T


def study_synergies(per_subject: list[dict], filters: list[str], ks=(1, 2, 3)) -> dict:
    """Kinematic synergies (the paper's future work): per subject, a PCA of the finger-flexion DoFs
    over the static grasps' postures (each grasp trial's mean angles) for every filter and for the
    optical reference; the cumulative variance the first ``k`` components explain, and the largest
    principal angle between a filter's first-``k`` subspace and the optical reference's
    (Björck & Golub 1973; ``scipy.linalg.subspace_angles``).  The study statistics compare the
    filters on both (RM-ANOVA over subjects, as Table II's).  Postures with a DoF missing in any are
    left out; a subject with fewer than ``max(ks) + 2`` postures left is skipped."""
    from scipy.linalg import subspace_angles

    names = [*filters, "optical"]
    explained = {a: {k: [] for k in ks} for a in names}
    angles = {a: {k: [] for k in ks} for a in filters}
    dofs = None
    for r in per_subject:
        trials = {a: r["algorithms"][a]["metrics"].get("static_trials") for a in filters}
        if not all(trials.values()):
            continue
        first = trials[filters[0]]
        dofs = first["dofs"]
        opt = np.asarray(first["optical_deg"], dtype=np.float64)
        imu = {a: np.asarray(t["imu_deg"], dtype=np.float64) for a, t in trials.items()}
        ok = np.all(np.isfinite(opt), axis=1) & np.all([np.all(np.isfinite(v), axis=1) for v in imu.values()], axis=0)
        if ok.sum() < max(ks) + 2:
            continue
        comps = {}
        for a, x in [*imu.items(), ("optical", opt)]:
            ve, vecs = _pca(x[ok])
            comps[a] = vecs
            for k in ks:
                explained[a][k].append(float(ve[:k].sum()))
        for a in filters:
            for k in ks:
                angles[a][k].append(float(np.degrees(subspace_angles(comps[a][:, :k], comps["optical"][:, :k]).max())))
    out = {"dofs": dofs, "ks": list(ks), "subjects": len(next(iter(explained["optical"].values()))),
           "variance_explained": {a: {str(k): v for k, v in d.items()} for a, d in explained.items()},
           "principal_angle_deg": {a: {str(k): v for k, v in d.items()} for a, d in angles.items()}, "tests": {}}
    n = out["subjects"]
    if n >= 3 and len(filters) >= 2:
        for what, table in (("variance_explained", explained), ("principal_angle_deg", angles)):
            for k in ks:
                x = np.array([table[a][k] for a in filters]).T  # subjects × filters
                resid = x - x.mean(axis=0) - x.mean(axis=1, keepdims=True) + x.mean()
                if not np.abs(resid).max() > 1e-12 * max(1.0, float(np.abs(x).max())):
                    continue  # no error variance (the filters alike in every subject): F is undefined
                try:
                    t = rm_anova(x)
                except ValueError:
                    continue
                out["tests"][f"{what}_k{k}"] = {"F": t.F, "df1": t.df1, "df2": t.df2, "p": t.p, "p_gg": t.p_gg,
                                                "eps_gg": t.eps_gg, "corrected": not t.sphericity,
                                                "p_reported": t.p if t.sphericity else t.p_gg}
    return out
