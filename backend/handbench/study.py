"""A study: many subjects' sessions, each evaluated (:class:`handbench.pipeline.Evaluator`) apart
from the others — one that fails is left out with its reason — then Table II's metrics with the
study statistics (one-way and two-way, :mod:`handbench.stats.study`)."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from handbench.filters import PAPER_FILTERS, make_params
from handbench.metrics.table_ii import TABLE_II_FIELDS

__all__ = ["find_sessions", "run_study"]

ALGORITHMS = PAPER_FILTERS  # evaluated by default: the paper's three


def find_sessions(paths) -> list[Path]:
    """Session folders in ``paths`` (each a session, or a folder of sessions — those sorted by
    name), in the order given, each once."""
    found: list[Path] = []
    for p in map(Path, paths):
        if (p / "session.json").is_file():
            found.append(p)
        elif p.is_dir():
            found += sorted(q.parent for q in p.glob("*/session.json"))
        else:
            raise ValueError(f"{p}: not a session folder or a folder of sessions")
    out = list(dict.fromkeys(found))
    if not out:
        raise ValueError(f"no session (a folder with session.json) in {', '.join(map(str, paths))}")
    return out


def _evaluate_session(item) -> dict:
    """One session's evaluation (a worker's task: module level, picklable arguments), or
    ``{"excluded": reason}`` when it cannot be evaluated: a study goes on without it."""
    import logging

    from handbench.io.session import SessionError

    root, filters, overrides, method, traces = item
    try:
        from handbench.pipeline import Evaluator

        res = Evaluator(root, method=method).evaluate(filters, overrides, traces=traces)
    except SessionError as e:
        more = f" (and {len(e.issues) - 3} more problems)" if len(e.issues) > 3 else ""
        return {"excluded": "invalid session: " + "; ".join(str(i) for i in e.issues[:3]) + more}
    except ValueError as e:  # what the data cannot give (calibration, synchronisation, a missing recording)
        return {"excluded": str(e)}
    except Exception as e:  # a bug: logged with its traceback; the study says the session was left out
        logging.getLogger("handbench.study").error("evaluating %s failed", root, exc_info=e)
        return {"excluded": f"unexpected error while evaluating it ({type(e).__name__}); the log has the details"}
    if not traces:
        res.pop("traces", None)
    return res


def run_study(paths, filters=ALGORITHMS, overrides: dict[str, dict] | None = None, *,
              method: str = "anatomical", progress: Callable[[str], None] | None = None,
              executor=None) -> dict:
    """Evaluate every session and compute the study statistics of every Table II metric.

    A session that cannot be evaluated is left out, listed in ``excluded`` with its reason (its
    ``index`` in the sessions found); fewer than three evaluated is a ``ValueError`` naming them.
    The sessions are evaluated through ``executor`` (:mod:`handbench.executor`; default: local
    processes, up to two); ``progress`` gets ``"k/n"`` as each one finishes."""
    import numpy as np

    from handbench import __version__
    from handbench.executor import LocalExecutor
    from handbench.stats.study import study_icc, study_statistics, study_synergies, study_two_way

    sessions = find_sessions(paths)
    if len(sessions) < 3:
        raise ValueError(f"a study needs at least 3 subjects for its statistics, found {len(sessions)}")
    for name in (overrides or {}):
        if name not in filters:
            raise ValueError(f"gains are given for filter {name}, which is not evaluated")
    for name in filters:
        make_params(name, (overrides or {}).get(name))  # bad gains fail here, not in a worker
    items = [(str(root), list(filters), overrides or {}, method, i == 0) for i, root in enumerate(sessions)]
    own = executor is None
    executor = executor or LocalExecutor(min(2, len(items)))
    try:
        results = executor.map(_evaluate_session, items,
                               progress=(lambda k: progress(f"{k}/{len(items)}")) if progress else None)
    finally:
        if own:
            executor.close()
    # a session that cannot be evaluated is left out with its reason (the paper excluded trials too)
    excluded = [{"index": i, "session": str(sessions[i]), "reason": r["excluded"]}
                for i, r in enumerate(results) if "excluded" in r]
    per_subject = [r for r in results if "excluded" not in r]
    if len(per_subject) < 3:
        why = "; ".join(f"{Path(e['session']).name}: {e['reason']}" for e in excluded)
        raise ValueError(f"a study needs at least 3 evaluated subjects, {len(per_subject)} of {len(results)} "
                         f"could be evaluated — excluded: {why}")
    example_trace = {name: results[0]["traces"][name] for name in filters} if "traces" in results[0] else {}
    results[0].pop("traces", None)
    subjects = [r["session"] for r in per_subject]
    if len(set(subjects)) != len(subjects):
        raise ValueError(f"two sessions have the same subject id: {subjects}")
    tables = {f: np.array([[r["algorithms"][a]["table_ii"][f] for a in filters] for r in per_subject])
              for f in TABLE_II_FIELDS}
    return {
        "algorithms": list(filters), "subjects": subjects, "method": method,
        "tables": {f: t.tolist() for f, t in tables.items()},
        "statistics": study_statistics(tables, list(filters)),
        "two_way": study_two_way(per_subject, list(filters)),
        "icc": study_icc(per_subject, list(filters)),  # internal consistency (beyond the paper)
        "synergies": study_synergies(per_subject, list(filters)),  # kinematic synergies (beyond the paper)
        "per_subject": per_subject, "example_traces": example_trace, "excluded": excluded,
        "provenance": {"software": f"handbench {__version__}", "data": [r["provenance"].get("data") for r in per_subject],
                       "sessions": [str(s) for i, s in enumerate(sessions) if i not in {e["index"] for e in excluded}],
                       "inputs_sha256": [r["provenance"]["input_sha256"] for r in per_subject],
                       "params": {a: per_subject[0]["algorithms"][a]["params"] for a in filters}},
    }
