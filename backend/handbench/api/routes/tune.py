"""Live re-tuning: one filter with new gains on one recording (the dashboard's slider path)."""

from __future__ import annotations

from fastapi import APIRouter, Request

from handbench.api.encoding import encode_traces
from handbench.api.errors import ApiError, error_responses
from handbench.api.models import TuneRequest, TuneResult
from handbench.api.routes import found, has_recording

router = APIRouter(tags=["tune"])


@router.post("/api/sessions/{session_id}/tune", response_model=TuneResult,
             responses=error_responses(400, 404, 422))
def tune(request: Request, session_id: str, body: TuneRequest) -> TuneResult:
    store, jobs = request.app.state.store, request.app.state.jobs
    has_recording(found(store.session(session_id), "session", session_id, "session_id"), session_id, body.recording)
    ev = jobs.evaluator(session_id)
    try:
        out = ev.tune(body.filter, body.params, body.recording)
    except ValueError as e:
        raise ApiError(422, "invalid_gain", str(e), "params") from None
    request.app.state.viewers.retune(session_id, body.filter, body.params, body.recording)  # the tuned hand re-poses
    return TuneResult(params=out["params"], metrics=out["metrics"], traces=encode_traces(out["traces"]))
