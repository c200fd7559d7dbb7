"""Exports: a stored session's (or a whole study's) joint angles and sensor orientations as a zip of
CSV, OpenSim .mot/.osim, OpenSense .sto or C3D files (:mod:`handbench.export`; docs/formats.md)."""

from __future__ import annotations

import errno
import shutil
import threading
import zipfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from fastapi import APIRouter, Request
from fastapi.responses import FileResponse
from starlette.background import BackgroundTask
from starlette.concurrency import run_in_threadpool

from handbench.api.errors import ApiError, error_responses
from handbench.api.models import ExportRequest, StudyExportRequest
from handbench.api.routes import attachment, check_overrides, evaluator_or_409, found, has_recording, processable

router = APIRouter(tags=["exports"])
_guard = threading.Lock()


@contextmanager
def _one_at_a_time(app, key: str, what: str, field: str) -> Iterator[None]:
    """While an export of ``key`` is being built, a second one is refused (409), not queued."""
    with _guard:
        if not hasattr(app.state, "exports_busy"):
            app.state.exports_busy = set()
        busy = app.state.exports_busy
        if key in busy:
            raise ApiError(409, "busy", f"an export of {what} is being built: wait for it", field)
        busy.add(key)
    try:
        yield
    finally:
        with _guard:
            busy.discard(key)


@contextmanager
def _scratch(store) -> Iterator[Path]:
    """A temporary folder of the store for an export being built: removed if the build fails (the
    response removes it once sent otherwise); a full disk is a 507, not a 500."""
    tmp = store.tmpdir()
    try:
        yield tmp
    except OSError as e:
        shutil.rmtree(tmp, ignore_errors=True)
        if e.errno in (errno.ENOSPC, errno.EFBIG):
            raise ApiError(507, "disk_full", "the server's disk is full: the export could not be written", "format") from None
        raise
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


@router.post("/api/sessions/{session_id}/export",
             responses={**error_responses(400, 404, 409, 422, 507), 200: {"content": {"application/zip": {}},
                                                                          "description": "the files, zipped"}})
async def export_session_files(request: Request, session_id: str, body: ExportRequest):
    """Build the export files of a stored session and return them as one zip (a folder
    ``<subject>-<format>/`` with the files and ``export.json``).  The filters' results the
    session's runs and tune calls computed are reused; what is missing is computed now (seconds to
    a minute).  One export per session at a time: a second while one is being built is a 409."""
    store = request.app.state.store
    session = found(store.session(session_id), "session", session_id, "session_id")
    for rid in body.recordings or []:
        has_recording(session, session_id, rid)
    processable(session, session_id, full=False)
    check_overrides(body.filters, body.overrides)
    with _one_at_a_time(request.app, session_id, f"session {session_id}", "session_id"):
        tmp, path = await run_in_threadpool(_build, request.app, session_id, session["subject"], body)
    return FileResponse(path, media_type="application/zip", headers=attachment(path.name),
                        background=BackgroundTask(shutil.rmtree, tmp, ignore_errors=True))


def _zipped(folder: Path, files, path: Path) -> Path:
    """``files`` (inside ``folder``) zipped into ``path`` under ``<folder name>/``."""
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED, compresslevel=6) as z:
        for f in files:
            z.write(f, f"{folder.name}/{f.relative_to(folder).as_posix()}")
    return path


def _build(app, session_id: str, subject: str, body: ExportRequest):
    from handbench.export.files import safe_name
    from handbench.exporting import export_session

    ev = evaluator_or_409(app, session_id, body.method)
    with _scratch(app.state.store) as tmp:
        folder = tmp / f"{safe_name(subject)}-{body.format}"
        try:
            files = export_session(None, folder, body.format, recordings=body.recordings, filters=body.filters,
                                   overrides=body.overrides, method=body.method, evaluator=ev)
        except ValueError as e:  # what the data cannot give (a recording that cannot be synchronised, …)
            raise ApiError(409, "not_processable", str(e), "session_id") from None
        return tmp, _zipped(folder, files, tmp / f"handbench-{safe_name(subject)}-{body.format}.zip")


@router.post("/api/studies/{study_id}/export",
             responses={**error_responses(404, 409, 422, 507), 200: {"content": {"application/zip": {}},
                                                                     "description": "the files, zipped"}})
async def export_study_files(request: Request, study_id: str, body: StudyExportRequest):
    """Every session of a study exported at the study's gains and joint-angle method, one folder per
    subject (``<study>-<format>/<subject>/``) and ``excluded.json`` naming any session that could
    not be exported and why; minutes for a large study (each session's filters run)."""
    store = request.app.state.store
    study = found(store.study(study_id), "study", study_id, "study_id")
    params = study["params"]
    filters = body.filters or params["filters"]
    unknown = sorted(set(filters) - set(params["filters"]))
    if unknown:
        raise ApiError(422, "invalid_request", f"the study did not evaluate {', '.join(unknown)}: choose among "
                       f"{', '.join(params['filters'])}", "filters")
    with _one_at_a_time(request.app, f"study:{study_id}", f"study {study_id}", "study_id"):
        tmp, path = await run_in_threadpool(_build_study, request.app, study, filters, body.format)
    return FileResponse(path, media_type="application/zip", headers=attachment(path.name),
                        background=BackgroundTask(shutil.rmtree, tmp, ignore_errors=True))


def _build_study(app, study: dict, filters: list[str], fmt: str):
    import json

    from handbench.export.files import safe_name
    from handbench.exporting import export_study

    store = app.state.store
    params = study["params"]
    stored = [sid for sid in params["session_ids"] if store.session(sid) is not None]
    if not stored:
        raise ApiError(409, "not_processable", f"none of study {study['id']}'s sessions is stored any more", "study_id")
    with _scratch(store) as tmp:
        folder = tmp / f"{safe_name(study['name'])}-{fmt}"
        done = export_study([store.session_dir(sid) for sid in stored], folder, fmt, filters=filters,
                            overrides=params.get("overrides") or {}, method=params.get("method", "anatomical"))
        gone = [{"session": sid, "reason": "deleted after the study was made"} for sid in params["session_ids"]
                if sid not in stored]
        # a session's folder is named by its id: the service's ids in the answer, never its paths
        excluded = gone + [{"session": Path(e["session"]).name, "reason": e["reason"]} for e in done["excluded"]]
        if not done["written"]:
            raise ApiError(409, "not_processable", "no session of the study could be exported: " +
                           "; ".join(f"{e['session']}: {e['reason']}" for e in excluded), "study_id")
        if excluded:
            (folder / "excluded.json").write_text(json.dumps(excluded, indent=1), encoding="utf-8")
        return tmp, _zipped(folder, sorted(f for f in folder.rglob("*") if f.is_file()),
                            tmp / f"handbench-{safe_name(study['name'])}-{fmt}.zip")
