"""Gain optimisation: which gains of each filter minimise a chosen error for a study, and how
good they are on a subject they were not chosen on.

Kieliba et al. compare the filters at one set of gains each and warn that the comparison
"depends on the choice of the tuning parameters".  Here, per filter:

1. a grid over its gains (defaults: :data:`GRIDS`, with the paper's gains added), evaluated on
   every subject — the objective is the static DoF error (paper eq. 7), the circular-pointing
   RMSE, or ``w · static + (1 − w) · pointing``;
2. a local refinement: around each grid optimum a fold chooses (and the all-subject one), the
   3^d points half a grid step away in every gain (log steps for gains spanning decades);
3. leave-one-subject-out cross-validation: fold ``s`` makes every choice — its grid optimum, the
   refinement around it, the final point — on the other subjects only, and is scored on subject
   ``s``.  The CV error (mean over folds) is the honest estimate; the in-sample error (all
   subjects choose and are scored) the optimistic one.

Every (session, chunk of points) is one task of :mod:`handbench.executor`, so a sweep runs on
local processes or on a Dask cluster with identical numbers.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Sequence
from dataclasses import asdict

import numpy as np

from handbench.filters import make_params
from handbench.filters.registry import registry, spec

__all__ = ["OBJECTIVES", "GRIDS", "log_gains", "objective_names", "sweep", "select_gains", "optimise_filter", "edge_warnings",
           "optimise_study"]

OBJECTIVES = ("static_dof", "pointing_rmse", "mix")
#: coarse grids (the paper's gains are added to each): every registered filter's gain grids
GRIDS: dict[str, dict[str, list[float]]] = {n: s.grid() for n, s in registry().items()}


def log_gains(filter_name: str) -> set[str]:
    """The filter's gains refined in log steps (they span decades)."""
    return {name for name, g, _ in spec(filter_name).gains() if g.refine == "log"}


def objective_names(objective: str, weight: float) -> tuple[str, ...]:
    if objective not in OBJECTIVES:
        raise ValueError(f"objective must be one of {', '.join(OBJECTIVES)}, got {objective!r}")
    if objective == "mix" and not 0.0 <= weight <= 1.0:
        raise ValueError(f"the weight must be from 0 to 1, got {weight}")
    return {"static_dof": ("static_grasps",), "pointing_rmse": ("circular_pointing",),
            "mix": ("static_grasps", "circular_pointing")}[objective]


def _objective_task(item) -> list[float]:
    """A worker's task: the objective (deg) of one session at each of ``points``."""
    from handbench.pipeline import Evaluator

    root, filter_name, points, objective, weight, method = item
    ev = Evaluator(root, method=method)
    kinds = objective_names(objective, weight)
    recs = {k: ev.session.by_kind(k)[0].id for k in kinds}
    out = []
    for point in points:
        params = make_params(filter_name, point)
        m = {}
        for rid in recs.values():
            m.update(ev.recording_metrics(filter_name, params, rid))
            ev.forget(filter_name, params, rid)  # a sweep makes many gains: keep memory flat
        s, p = m.get("static_dof_error_deg", math.nan), m.get("pointing_rmse_deg", math.nan)
        out.append(float(s if objective == "static_dof" else p if objective == "pointing_rmse"
                         else weight * s + (1.0 - weight) * p))
    return out


def sweep(sessions, filter_name: str, points: list[dict], *, objective: str = "static_dof", weight: float = 0.5,
          method: str = "anatomical", executor=None, progress: Callable[[int, int], None] | None = None) -> np.ndarray:
    """The objective (deg) of every session at every point: ``(sessions, points)``."""
    from handbench.executor import LocalExecutor

    objective_names(objective, weight)
    for p in points:
        make_params(filter_name, p)  # a bad point fails here, not in a worker
    own = executor is None
    executor = executor or LocalExecutor(2)
    workers = getattr(executor, "workers", 2)
    n_chunks = max(1, min(len(points), math.ceil(2 * workers / max(1, len(sessions)))))
    chunks = [list(range(len(points)))[i::n_chunks] for i in range(n_chunks)]
    items = [(str(s), filter_name, [points[j] for j in c], objective, weight, method) for s in sessions for c in chunks]
    try:
        res = executor.map(_objective_task, items,
                           progress=(lambda k: progress(k, len(items))) if progress else None)
    finally:
        if own:
            executor.close()
    out = np.full((len(sessions), len(points)), np.nan)
    for k, vals in enumerate(res):
        si, ci = divmod(k, n_chunks)
        out[si, chunks[ci]] = vals
    return out


def _grid_points(grid: dict[str, list[float]], paper: dict) -> list[dict]:
    names = list(grid)
    vals = [sorted(set(float(v) for v in grid[n]) | {float(paper[n])}) for n in names]
    return [dict(zip(names, combo)) for combo in itertools.product(*vals)]


def _around(center: dict, grid: dict[str, list[float]], paper: dict, log: set[str]) -> list[dict]:
    """The 3^d points half a grid step from ``center`` in every gain (within the grid's range)."""
    axes = []
    for name, c in center.items():
        vals = sorted(set(float(v) for v in grid[name]) | {float(paper[name])})
        i = vals.index(c)
        opts = [c]
        for j in (i - 1, i + 1):
            if 0 <= j < len(vals):
                n = vals[j]
                mid = math.sqrt(c * n) if name in log and c > 0 and n > 0 else 0.5 * (c + n)
                opts.append(float(f"{mid:.6g}"))
        axes.append(sorted(set(opts)))
    return [dict(zip(center, combo)) for combo in itertools.product(*axes)]


def _key(p: dict) -> tuple:
    return tuple(sorted(p.items()))


def optimise_filter(sessions, filter_name: str, *, objective: str = "static_dof", weight: float = 0.5,
                    grid: dict[str, list[float]] | None = None, refine: bool = True, method: str = "anatomical",
                    executor=None, progress: Callable[[str, int, int], None] | None = None,
                    subjects: list[str] | None = None) -> dict:
    """Grid, refinement and leave-one-subject-out CV for one filter (see the module docstring)."""
    if len(sessions) < 2:
        raise ValueError(f"cross-validation needs at least 2 subjects, got {len(sessions)}")
    grid = grid or spec(filter_name).grid()
    if not grid:
        raise ValueError(f"filter {filter_name} has no gain with an optimisation grid: give one")
    paper = asdict(make_params(filter_name))
    unknown = set(grid) - set(paper)
    if unknown:
        raise ValueError(f"{filter_name} has no gain(s) {sorted(unknown)}")
    points = _grid_points(grid, paper)

    def evaluate(pts, label):
        return sweep(sessions, filter_name, pts, objective=objective, weight=weight, method=method, executor=executor,
                     progress=(lambda k, n: progress(f"{filter_name}: {label}", k, n)) if progress else None)

    sel = select_gains(points, evaluate, grid, paper, refine=refine, log=log_gains(filter_name))
    E, points = sel["errors"], sel["points"]
    n = E.shape[0]
    names = subjects or [str(s) for s in sessions]
    paper_i = next(i for i, p in enumerate(points) if all(p[k] == float(paper[k]) for k in grid))
    folds, best = sel["folds"], sel["best"]
    cv = [{"held_out": names[s], "params": points[folds[s]], "error_deg": float(E[s, folds[s]]),
           "candidates": len(sel["candidates"][s])} for s in range(n)]
    own = [int(np.argmin(np.where(sel["usable"], np.nan_to_num(E[s], nan=np.inf), np.inf))) for s in range(n)]
    return {
        "filter": filter_name, "objective": objective, "weight": weight, "gains": list(grid),
        "grid": {k: sorted(set(float(v) for v in grid[k]) | {float(paper[k])}) for k in grid},
        "subjects": names, "points": points, "n_grid_points": sel["n_grid"], "errors_deg": E.tolist(),
        "paper": {"params": {k: float(paper[k]) for k in grid}, "error_deg": float(np.mean(E[:, paper_i]))},
        "in_sample": {"params": points[best], "error_deg": float(np.mean(E[:, best]))},
        "cv": {"folds": cv, "error_deg": float(np.mean([f["error_deg"] for f in cv]))},
        "per_subject_optimum": [{"subject": names[s], "params": points[own[s]], "error_deg": float(E[s, own[s]])}
                                for s in range(n)],
    }


def edge_warnings(result: dict) -> list[str]:
    """Where the in-sample optimum of an :func:`optimise_filter` result lies on the edge of the
    searched grid (its lowest or highest value of a gain): the true optimum may lie beyond it, so
    the grid should be widened there.  One sentence per such gain; none when it lies inside."""
    out = []
    best = result["in_sample"]["params"]
    for k, values in result["grid"].items():
        lo, hi = min(values), max(values)
        v = float(best[k])
        if len(values) > 1 and (v <= lo or v >= hi):
            side, bound = ("lowest", lo) if v <= lo else ("highest", hi)
            out.append(f"The optimum of {k} is the {side} value searched ({bound:g}): the best gain may lie "
                       f"beyond the grid; widen it there.")
    return out


def select_gains(points: list[dict], evaluate: Callable[[list[dict], str], np.ndarray], grid: dict, paper: dict, *,
                 refine: bool = True, log: set[str] = frozenset()) -> dict:
    """The selection logic of :func:`optimise_filter`, free of any filter: ``evaluate(points, label)``
    gives the errors ``(subjects, points)``; ``log``: the gains refined in log steps.

    Fold ``s`` sees only the other subjects: its grid choice, the refinement around that choice and
    its final choice among the grid and that refinement are all made on them; the held-out subject
    enters only through its score.  The in-sample optimum has its own refinement, around the
    all-subject grid choice.  A point whose error is not finite for every subject is unusable
    gains (the filter failed on someone) and is never chosen."""
    E = np.asarray(evaluate(points, "grid"), dtype=float)
    n_grid = len(points)
    n = E.shape[0]
    if n < 2:
        raise ValueError(f"cross-validation needs at least 2 subjects, got {n}")

    def best_among(rows, idx):
        ok = [i for i in idx if np.all(np.isfinite(E[:, i]))]
        if not ok:
            raise ValueError("no gains gave a finite error for every subject")
        return ok[int(np.argmin(rows[:, ok].mean(axis=0)))]

    grid_idx = list(range(n_grid))
    fold_centre = [best_among(np.delete(E, s, axis=0), grid_idx) for s in range(n)]
    centre = best_among(E, grid_idx)
    index = {_key(p): i for i, p in enumerate(points)}
    around: dict[int, list[int]] = {}
    if refine:
        extra = []
        for c in sorted(set(fold_centre) | {centre}):
            for p in _around(points[c], grid, paper, log):
                if _key(p) not in index:
                    index[_key(p)] = len(points) + len(extra)
                    extra.append(p)
        if extra:
            E = np.concatenate([E, np.asarray(evaluate(extra, "refinement"), dtype=float)], axis=1)
            points = points + extra
        around = {c: sorted({index[_key(p)] for p in _around(points[c], grid, paper, log)}) for c in set(fold_centre) | {centre}}
    candidates = [sorted(set(grid_idx) | set(around.get(fold_centre[s], []))) for s in range(n)]
    folds = [best_among(np.delete(E, s, axis=0), candidates[s]) for s in range(n)]
    best = best_among(E, sorted(set(grid_idx) | set(around.get(centre, []))))
    usable = np.all(np.isfinite(E), axis=0)
    return {"points": points, "errors": E, "n_grid": n_grid, "folds": folds, "best": best,
            "candidates": candidates, "usable": usable}


def optimise_study(paths, filters: Sequence[str] | None = None, *, objective: str = "static_dof", weight: float = 0.5,
                   grids: dict[str, dict] | None = None, method: str = "anatomical", executor=None,
                   progress: Callable[[str, int, int], None] | None = None, compare: bool = True) -> dict:
    """Optimise every filter, then (``compare``, with two filters or more: the statistics compare
    algorithms) re-run the study at the tuned gains beside the paper's:
    ``{"filters": {name: optimise_filter(...)}, "paper": study, "tuned": study}``; ``filters``
    default: the paper's three."""
    from handbench.executor import LocalExecutor
    from handbench.filters import PAPER_FILTERS
    from handbench.study import find_sessions, run_study

    filters = tuple(PAPER_FILTERS if filters is None else filters)

    sessions = find_sessions(paths)
    if len(sessions) < 3:
        raise ValueError(f"a study needs at least 3 subjects, found {len(sessions)}")
    objective_names(objective, weight)
    subjects = [s.name for s in sessions]
    own = executor is None
    executor = executor or LocalExecutor(2)
    try:
        out = {"objective": objective, "weight": weight, "subjects": subjects, "executor": executor.name,
               "filters": {}}
        for f in filters:
            out["filters"][f] = optimise_filter(sessions, f, objective=objective, weight=weight,
                                                grid=(grids or {}).get(f), method=method, executor=executor,
                                                progress=progress, subjects=subjects)
        if compare and len(filters) >= 2:
            tuned = {f: r["in_sample"]["params"] for f, r in out["filters"].items()}
            if progress:
                progress("comparison at the paper's and the tuned gains", 0, 2)
            out["paper"] = run_study(sessions, list(filters), method=method, executor=executor)
            out["tuned"] = run_study(sessions, list(filters), tuned, method=method, executor=executor)
            if progress:
                progress("comparison at the paper's and the tuned gains", 2, 2)
    finally:
        if own:
            executor.close()
    return out
