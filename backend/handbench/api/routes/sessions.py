"""Sessions: upload (a .zip), list, get, delete."""

from __future__ import annotations

import shutil
import zipfile
from pathlib import PurePosixPath

from fastapi import APIRouter, Request, UploadFile
from starlette.concurrency import run_in_threadpool

from handbench.api.errors import ApiError, error_responses
from handbench.api.models import SessionInfo
from handbench.api.routes import found
from handbench.io.session import SessionError, load_session, open_session_path

router = APIRouter(prefix="/api/sessions", tags=["sessions"])
ERRORS = error_responses(400, 404, 413, 422)


def summary_of(session) -> dict:
    return {"hand_length_m": session.hand_length_m, "sensors": list(session.recordings[0].glove.sensors),
            "recordings": [{"id": r.id, "kind": r.kind, "duration_s": round(r.glove.duration_s, 3),
                            "events": len(r.events), "has_vicon": r.vicon is not None} for r in session.recordings]}


def import_session(store, src_zip_or_dir) -> str:
    """Validate a session (zip or folder) in a staging folder and move it into the store."""
    staging = store.tmpdir()
    try:
        if src_zip_or_dir.is_dir():
            root = staging / "s"
            shutil.copytree(src_zip_or_dir, root)
        else:
            root = open_session_path(src_zip_or_dir, staging / "unzipped")
        session = load_session(root)
        if root != staging / "s":
            shutil.move(str(root), staging / "s")
        return store.add_session(staging / "s", session.subject_id, summary_of(session))
    except SessionError as e:
        first = e.issues[0]
        raise ApiError(422, "invalid_session", "; ".join(str(i) for i in e.issues[:20]),
                       field=f"{first.file}:{first.field}") from None
    finally:
        shutil.rmtree(staging, ignore_errors=True)


async def _save(upload: UploadFile, dest, budget: list[int], limit_mb: int, field: str) -> None:
    dest.parent.mkdir(parents=True, exist_ok=True)
    with open(dest, "wb") as f:
        while chunk := await upload.read(1 << 20):
            budget[0] -= len(chunk)
            if budget[0] < 0:
                raise ApiError(413, "too_large", f"upload larger than {limit_mb} MB", field)
            f.write(chunk)


@router.post("", response_model=SessionInfo, status_code=201, responses=ERRORS)
async def upload_session(request: Request, file: UploadFile | None = None,
                         files: list[UploadFile] | None = None) -> SessionInfo:
    """Upload a session: one ``.zip`` as ``file`` (the folder with ``session.json`` and its files),
    or the folder's files as ``files``, each named by its path inside the folder (``session.json``,
    ``glove/…``, ``vicon/…``), in one multipart request."""
    store, settings = request.app.state.store, request.app.state.settings
    if (file is None) == (not files):
        raise ApiError(422, "invalid_request", "send either one .zip as 'file' or the session's files as 'files'",
                       "file")
    staging = store.tmpdir()
    budget = [settings.max_upload_mb * 1024 * 1024]
    try:
        if file is not None:
            dest = staging / "upload.zip"
            await _save(file, dest, budget, settings.max_upload_mb, "file")
            if not zipfile.is_zipfile(dest):
                raise ApiError(400, "not_a_zip", f"{file.filename!r} is not a .zip file", "file")
            sid = await run_in_threadpool(import_session, store, dest)  # seconds of parsing: off the event loop
        else:
            root = staging / "folder"
            names = [PurePosixPath((f.filename or "").replace("\\", "/")) for f in files]
            bad = [str(n) for n in names if not n.parts or n.is_absolute() or ".." in n.parts]
            if bad:
                raise ApiError(422, "unsafe_path", f"unsafe file name(s): {', '.join(bad[:5])}", "files")
            # a browser's folder upload prefixes every name with the folder's own name
            parts = [n.parts for n in names]
            if all(len(p) > 1 for p in parts) and len({p[0] for p in parts}) == 1 and \
                    PurePosixPath(*parts[0][:1], "session.json") in names:
                names = [PurePosixPath(*p[1:]) for p in parts]
            for up, name in zip(files, names):
                await _save(up, root / name, budget, settings.max_upload_mb, "files")
            sid = await run_in_threadpool(import_session, store, root)
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    return SessionInfo(**store.session(sid))


@router.get("", response_model=list[SessionInfo])
def list_sessions(request: Request) -> list[SessionInfo]:
    return [SessionInfo(**s) for s in request.app.state.store.sessions()]


@router.get("/{session_id}", response_model=SessionInfo, responses=ERRORS)
def get_session(request: Request, session_id: str) -> SessionInfo:
    return SessionInfo(**found(request.app.state.store.session(session_id), "session", session_id, "session_id"))


@router.delete("/{session_id}", status_code=204, responses=ERRORS)
def delete_session(request: Request, session_id: str) -> None:
    store = request.app.state.store
    found(store.session(session_id), "session", session_id, "session_id")
    request.app.state.viewers.close(session_id)
    request.app.state.jobs.forget(session_id)
    store.delete_session(session_id)
