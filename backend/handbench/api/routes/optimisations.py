"""Gain optimisation of a study: start (in the background, with progress), list, state, result
(the table per filter, Table II at the paper's and the tuned gains, the error-surface figures),
report (HTML)."""

from __future__ import annotations

from fastapi import APIRouter, Request
from fastapi.responses import HTMLResponse

from handbench.api.errors import ApiError, error_responses
from handbench.api.models import OptimisationInfo, OptimisationRequest, OptimisationResult
from handbench.api.routes import attachment, finished, found

router = APIRouter(tags=["optimisations"])
ERRORS = error_responses(400, 404, 409, 422)


def _opt_or_404(request: Request, oid: str) -> dict:
    return found(request.app.state.store.optimisation(oid), "optimisation", oid, "optimisation_id")


def _result(request: Request, oid: str) -> dict:
    finished(_opt_or_404(request, oid), "optimisation", oid, "optimisation_id")
    return request.app.state.store.result(f"optimisation-{oid}")


@router.post("/api/studies/{study_id}/optimisations", response_model=OptimisationInfo, status_code=202,
             responses=ERRORS)
def start_optimisation(request: Request, study_id: str, body: OptimisationRequest) -> OptimisationInfo:
    """Optimise each filter's gains for the study's sessions (grid, refinement, leave-one-subject-out
    cross-validation), then Table II at the tuned gains beside the paper's."""
    from dataclasses import fields

    from handbench.filters import make_params

    finished(found(request.app.state.store.study(study_id), "study", study_id, "study_id"), "study", study_id,
             "study_id")
    for name, grid in body.grids.items():
        if name not in body.filters:
            raise ApiError(422, "invalid_request", f"a grid is given for {name}, which is not optimised", "grids")
        known = {f.name for f in fields(make_params(name))}
        for gain, values in grid.items():
            if gain not in known:
                raise ApiError(422, "invalid_request", f"{name} has no gain {gain!r}", f"grids.{name}")
            if not values or len(values) > 50:
                raise ApiError(422, "invalid_request", f"{name}.{gain}: give 1 to 50 values", f"grids.{name}.{gain}")
            for v in values:
                try:
                    make_params(name, {gain: v})
                except ValueError as e:
                    raise ApiError(422, "invalid_gain", str(e), f"grids.{name}.{gain}") from None
        total = 1
        for values in grid.values():
            total *= len(values)
        if total > 2000:
            raise ApiError(422, "invalid_request", f"{name}: {total} grid points; at most 2000", f"grids.{name}")
    store = request.app.state.store
    busy = [o for o in store.optimisations(study_id) if o["status"] in ("queued", "running")]
    if busy:
        raise ApiError(409, "busy", f"study {study_id} is being optimised already ({busy[0]['id']})", "study_id")
    oid = store.add_optimisation(study_id, body.model_dump())
    request.app.state.jobs.start_optimisation(oid, study_id, body.model_dump())
    return OptimisationInfo(**store.optimisation(oid))


@router.get("/api/studies/{study_id}/optimisations", response_model=list[OptimisationInfo], responses=ERRORS)
def list_optimisations(request: Request, study_id: str) -> list[OptimisationInfo]:
    found(request.app.state.store.study(study_id), "study", study_id, "study_id")
    return [OptimisationInfo(**o) for o in request.app.state.store.optimisations(study_id)]


@router.get("/api/optimisations/{optimisation_id}", response_model=OptimisationInfo, responses=ERRORS)
def get_optimisation(request: Request, optimisation_id: str) -> OptimisationInfo:
    return OptimisationInfo(**_opt_or_404(request, optimisation_id))


@router.get("/api/optimisations/{optimisation_id}/result", response_model=OptimisationResult, responses=ERRORS)
def optimisation_result(request: Request, optimisation_id: str) -> OptimisationResult:
    from handbench.optimise import edge_warnings
    from handbench.report.export import table_ii_rows
    from handbench.viz.tuning import tuning_figures

    res = _result(request, optimisation_id)
    filters = {f: {"filter": f, "gains": r["gains"], "paper": r["paper"], "in_sample": r["in_sample"], "cv": r["cv"],
                   "per_subject_optimum": r["per_subject_optimum"], "n_points": len(r["points"]),
                   "warnings": edge_warnings(r)}
               for f, r in res["filters"].items()}
    return OptimisationResult(objective=res["objective"], weight=res["weight"], subjects=res["subjects"],
                              executor=res["executor"], filters=filters,
                              table_ii_paper=table_ii_rows(res["paper"]) if "paper" in res else [],
                              table_ii_tuned=table_ii_rows(res["tuned"]) if "tuned" in res else [],
                              figures=tuning_figures(res))


@router.get("/api/optimisations/{optimisation_id}/report", responses={**ERRORS, 200: {"content": {"text/html": {}}}})
def optimisation_report(request: Request, optimisation_id: str):
    from handbench.report.tuning_html import render_tuning_html

    res = _result(request, optimisation_id)
    return HTMLResponse(render_tuning_html(res), headers=attachment(f"handbench-tuning-{optimisation_id}.html"))
