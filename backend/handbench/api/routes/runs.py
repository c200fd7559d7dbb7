"""Processing runs: start with parameters, progress (polled or streamed as server-sent events),
cancel, result."""

from __future__ import annotations

import asyncio
import json

from fastapi import APIRouter, Request
from fastapi.responses import StreamingResponse

from handbench.api.encoding import encode_traces
from handbench.api.errors import ApiError, error_responses
from handbench.api.models import RunInfo, RunRequest, RunResult, RunTraces
from handbench.api.routes import attachment, check_overrides, evaluator_or_409, finished, found, has_recording, method_available, processable

router = APIRouter(tags=["runs"])
ERRORS = error_responses(400, 404, 409, 422)


def _run_or_404(request: Request, run_id: str) -> dict:
    return found(request.app.state.store.run(run_id), "run", run_id, "run_id")


@router.post("/api/sessions/{session_id}/runs", response_model=RunInfo, status_code=202, responses=ERRORS)
def start_run(request: Request, session_id: str, body: RunRequest) -> RunInfo:
    store = request.app.state.store
    processable(found(store.session(session_id), "session", session_id, "session_id"), session_id, full=True)
    check_overrides(body.filters, body.overrides)
    method_available(body.method)
    rid = request.app.state.jobs.start(session_id, body.model_dump())
    if rid is None:  # deleted meanwhile
        raise ApiError(404, "not_found", f"no session {session_id!r}", "session_id")
    return RunInfo(**_run_or_404(request, rid))


@router.get("/api/sessions/{session_id}/runs", response_model=list[RunInfo], responses=ERRORS)
def list_runs(request: Request, session_id: str) -> list[RunInfo]:
    store = request.app.state.store
    found(store.session(session_id), "session", session_id, "session_id")
    return [RunInfo(**r) for r in store.runs(session_id)]


@router.get("/api/runs/{run_id}", response_model=RunInfo, responses=ERRORS)
def get_run(request: Request, run_id: str) -> RunInfo:
    return RunInfo(**_run_or_404(request, run_id))


@router.post("/api/runs/{run_id}/cancel", response_model=RunInfo, responses=ERRORS)
def cancel_run(request: Request, run_id: str) -> RunInfo:
    r = _run_or_404(request, run_id)
    if r["status"] in ("queued", "running"):
        request.app.state.jobs.cancel(run_id)
    return RunInfo(**_run_or_404(request, run_id))


@router.get("/api/runs/{run_id}/events", responses={**ERRORS, 200: {"content": {"text/event-stream": {}}}})
async def run_events(request: Request, run_id: str):
    """Server-sent events: one ``progress`` event per change, then ``end`` (bounded: 30 min)."""
    _run_or_404(request, run_id)
    store = request.app.state.store

    async def stream():
        last = None
        for _ in range(30 * 60 * 10):
            r = store.run(run_id)
            if r is None:
                break
            state = (r["status"], r["step"], r["progress"])
            if state != last:
                yield f"event: progress\ndata: {json.dumps(r)}\n\n"
                last = state
            if r["status"] in ("done", "failed", "cancelled"):
                yield f"event: end\ndata: {json.dumps(r)}\n\n"
                break
            await asyncio.sleep(0.1)

    return StreamingResponse(stream(), media_type="text/event-stream")


@router.get("/api/runs/{run_id}/result", response_model=RunResult, responses=ERRORS)
def run_result(request: Request, run_id: str) -> dict:
    """Every metric per algorithm, the synchronisation and the provenance of a finished run."""
    finished(_run_or_404(request, run_id), "run", run_id, "run_id")
    return request.app.state.store.result(run_id)


@router.get("/api/runs/{run_id}/report", responses={**ERRORS, 200: {"content": {"text/html": {}}}})
def run_report(request: Request, run_id: str):
    """The session's comparison report: self-contained HTML (Table II values per algorithm, the
    figures, gains, synchronisation, provenance)."""
    from fastapi.responses import HTMLResponse

    from handbench.report.session_html import render_session_html

    finished(_run_or_404(request, run_id), "run", run_id, "run_id")
    result = request.app.state.store.result(run_id)
    name = f"handbench-{result['session']}-{run_id}.html"
    return HTMLResponse(render_session_html(result), headers=attachment(name))


@router.get("/api/runs/{run_id}/traces", response_model=RunTraces, responses=ERRORS)
def run_traces(request: Request, run_id: str, recording: str) -> RunTraces:
    """Joint angles of one recording for every filter of a finished run, at the run's gains, decimated
    to 20 Hz in the compact encoding (float32, base64)."""
    from handbench.filters import make_params

    r = finished(_run_or_404(request, run_id), "run", run_id, "run_id")
    has_recording(request.app.state.store.session(r["session_id"]), r["session_id"], recording)
    p = r["params"]
    ev = evaluator_or_409(request.app, r["session_id"], p["method"])
    out = {name: encode_traces(ev.traces(name, make_params(name, p["overrides"].get(name)), recording))
           for name in p["filters"]}
    return RunTraces(run_id=run_id, recording=recording, filters=out)
