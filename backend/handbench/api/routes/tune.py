"""Live re-tuning: one filter with new gains on one recording (the dashboard's slider path)."""

from __future__ import annotations

import asyncio
import threading

import anyio
from fastapi import APIRouter, Request, Response
from starlette.background import BackgroundTask

from handbench.api.encoding import encode_traces
from handbench.api.errors import ApiError, error_responses
from handbench.api.models import TuneRequest, TuneResult
from handbench.api.routes import evaluator_or_409, found, has_recording, processable
from handbench.filters import make_params
from handbench.pipeline import Cancelled

router = APIRouter(tags=["tune"])


@router.post("/api/sessions/{session_id}/retune", response_model=TuneResult,
             responses=error_responses(400, 404, 409, 422))
@router.post("/api/sessions/{session_id}/tune", response_model=TuneResult, include_in_schema=False)  # the old name
async def retune(request: Request, session_id: str, body: TuneRequest) -> Response:
    """One filter with new gains on one recording: its traces and that recording's metrics
    (everything else from the session's caches); a client that hangs up cancels it (499)."""
    store = request.app.state.store
    session = found(store.session(session_id), "session", session_id, "session_id")
    has_recording(session, session_id, body.recording)
    processable(session, session_id, full=False)
    gone = threading.Event()  # the client hung up (a slider's stale request, aborted by the dashboard)
    watcher = asyncio.create_task(_watch(request, gone))
    try:
        out = await anyio.to_thread.run_sync(_tune, request.app, session_id, body, gone.is_set)
    except Cancelled:
        return Response(status_code=499)  # nobody is listening: no work was done for it
    finally:
        watcher.cancel()
    return out


def _tune(app, session_id: str, body: TuneRequest, cancelled) -> Response:
    if cancelled():  # the client hung up while this waited for a worker thread
        raise Cancelled("the client has gone")
    try:
        make_params(body.filter, body.params)
    except ValueError as e:
        raise ApiError(422, "invalid_gain", str(e), "params") from None
    ev = evaluator_or_409(app, session_id, body.method)
    try:
        out = ev.retune(body.filter, body.params, body.recording, cancelled=cancelled)
    except ValueError as e:  # the recording's data cannot give what was asked (the gains were valid)
        raise ApiError(409, "not_processable", str(e), "recording") from None
    result = TuneResult(params=out["params"], metrics=out["metrics"], traces=encode_traces(out["traces"]))
    # encoded here, in the worker thread, once: not validated again and re-encoded on the event loop;
    # the tuned hand in the 3D view re-poses once the answer is sent (the plot is what the user
    # waits for: the viewer's track and its bone messages are not on that path)
    return Response(result.model_dump_json(), media_type="application/json",
                    background=BackgroundTask(app.state.viewers.retune, session_id, body.filter, body.params,
                                              body.recording))


async def _watch(request: Request, gone: threading.Event) -> None:
    """Set ``gone`` when the client disconnects.  A tune call waiting for a filter thread then
    gives its turn up, so the newest gains are not stuck behind ones nobody will read."""
    while not await request.is_disconnected():
        await asyncio.sleep(0.05)
    gone.set()
