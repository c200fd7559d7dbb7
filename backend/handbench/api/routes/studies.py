"""Studies: a group of sessions evaluated together, their statistics and the comparison report."""

from __future__ import annotations

import io
import zipfile
from typing import Literal

from fastapi import APIRouter, Request
from fastapi.responses import HTMLResponse, Response

from handbench.api.errors import ApiError, error_responses
from handbench.api.models import StudyInfo, StudyRequest, StudyStatistics
from handbench.api.routes import attachment, check_overrides, finished, found, method_available, processable, short

router = APIRouter(prefix="/api/studies", tags=["studies"])
ERRORS = error_responses(400, 404, 409, 422)


def _study_or_404(request: Request, study_id: str) -> dict:
    return found(request.app.state.store.study(study_id), "study", study_id, "study_id")


def _result(request: Request, study_id: str) -> dict:
    finished(_study_or_404(request, study_id), "study", study_id, "study_id")
    return request.app.state.store.result(f"study-{study_id}")


@router.post("", response_model=StudyInfo, status_code=202, responses=ERRORS)
def create_study(request: Request, body: StudyRequest) -> StudyInfo:
    store = request.app.state.store
    unknown = list(dict.fromkeys(s for s in body.session_ids if store.session(s) is None))
    if unknown:
        more = f" and {len(unknown) - 5} more" if len(unknown) > 5 else ""
        raise ApiError(404, "not_found", f"no session(s) {', '.join(short(u) for u in unknown[:5])}{more}",
                       "session_ids")
    if len(set(body.session_ids)) != len(body.session_ids):
        raise ApiError(422, "invalid_request", "a session is listed twice", "session_ids")
    subjects = [store.session(s)["subject"] for s in body.session_ids]
    if len(set(subjects)) != len(subjects):
        raise ApiError(422, "invalid_request", f"two sessions belong to the same subject ({subjects})", "session_ids")
    for s in body.session_ids:
        processable(store.session(s), s, full=True)
    check_overrides(body.filters, body.overrides)
    method_available(body.method)
    params = body.model_dump()
    stid = store.add_study(body.name, params)
    request.app.state.jobs.start_study(stid, params)
    return StudyInfo(**store.study(stid))


@router.get("", response_model=list[StudyInfo])
def list_studies(request: Request) -> list[StudyInfo]:
    return [StudyInfo(**s) for s in request.app.state.store.studies()]


@router.get("/{study_id}", response_model=StudyInfo, responses=ERRORS)
def get_study(request: Request, study_id: str) -> StudyInfo:
    return StudyInfo(**_study_or_404(request, study_id))


@router.delete("/{study_id}", status_code=204, responses=ERRORS)
def delete_study(request: Request, study_id: str) -> None:
    st = _study_or_404(request, study_id)
    store = request.app.state.store
    if st["status"] in ("queued", "running") or any(o["status"] in ("queued", "running")
                                                    for o in store.optimisations(study_id)):
        raise ApiError(409, "busy", f"study {study_id} is being evaluated or optimised: delete it when that ends",
                       "study_id")
    store.delete_study(study_id)


@router.get("/{study_id}/statistics", response_model=StudyStatistics, responses=ERRORS)
def study_statistics(request: Request, study_id: str) -> dict:
    """Table II per subject, the statistics of every metric, and Table II's rows as the report
    prints them."""
    from handbench.api.encoding import json_safe
    from handbench.report.export import icc_summary_rows, synergy_rows, table_ii_rows, two_way_rows
    from handbench.viz.report import report_figures

    res = _result(request, study_id)
    out = {k: res[k] for k in ("algorithms", "subjects", "method", "tables", "statistics", "provenance")}
    out["excluded"] = [{"session": e["session"], "reason": e["reason"]} for e in res.get("excluded", [])]
    out["two_way"] = res.get("two_way", {})  # studies evaluated before it existed have none
    out["table_ii"] = table_ii_rows(res)
    out["two_way_table"] = two_way_rows(res)
    out["figures"] = json_safe(report_figures(res))
    out["icc_table"] = icc_summary_rows(res)  # beyond the paper (studies evaluated before: none)
    out["synergy_ks"] = (res.get("synergies") or {}).get("ks", [])
    out["synergy_table"] = synergy_rows(res)
    return out


@router.get("/{study_id}/report", responses={**ERRORS, 200: {"content": {"text/html": {}, "application/pdf": {},
                                                                         "application/zip": {}}}})
def study_report(request: Request, study_id: str, format: Literal["html", "pdf", "csv"] = "html",
                 replay: bool = False):
    """The comparison report: a self-contained HTML file (``replay=true``: with a 3D replay of the
    first subject's circular pointing embedded), a PDF, or a zip of CSV files and study.json."""
    import tempfile
    from pathlib import Path

    from handbench.report import write_csv, write_html, write_json, write_pdf

    res = _result(request, study_id)
    with tempfile.TemporaryDirectory() as tmp:
        if format == "html":
            from handbench.report.replay import study_replay

            try:
                rep = study_replay(res) if replay else None
            except ValueError as e:
                raise ApiError(409, "no_replay", str(e), "replay") from None
            return HTMLResponse(write_html(res, Path(tmp) / "r.html", rep).read_text(encoding="utf-8"))
        if format == "pdf":
            return Response(write_pdf(res, Path(tmp) / "r.pdf").read_bytes(), media_type="application/pdf",
                            headers=attachment(f"study-{study_id}.pdf"))
        paths = write_csv(res, Path(tmp)) + [write_json(res, Path(tmp) / "study.json")]
        buf = io.BytesIO()
        with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as z:
            for p in paths:
                z.write(p, p.name)
        return Response(buf.getvalue(), media_type="application/zip",
                        headers=attachment(f"study-{study_id}.zip"))
