"""Sessions: upload (a .zip), list, get, delete."""

from __future__ import annotations

import shutil
import zipfile

from fastapi import APIRouter, Request, UploadFile

from handbench.api.errors import ApiError, ErrorBody
from handbench.api.models import SessionInfo
from handbench.io.session import SessionError, load_session, open_session_path

router = APIRouter(prefix="/api/sessions", tags=["sessions"])
ERRORS = {400: {"model": ErrorBody}, 404: {"model": ErrorBody}, 413: {"model": ErrorBody}, 422: {"model": ErrorBody}}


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


@router.post("", response_model=SessionInfo, status_code=201, responses=ERRORS)
async def upload_session(request: Request, file: UploadFile) -> SessionInfo:
    """Upload a session as one ``.zip`` (the folder with ``session.json`` and its files)."""
    store, settings = request.app.state.store, request.app.state.settings
    staging = store.tmpdir()
    try:
        dest = staging / "upload.zip"
        size, limit = 0, settings.max_upload_mb * 1024 * 1024
        with open(dest, "wb") as f:
            while chunk := await file.read(1 << 20):
                size += len(chunk)
                if size > limit:
                    raise ApiError(413, "too_large", f"upload larger than {settings.max_upload_mb} MB", "file")
                f.write(chunk)
        if not zipfile.is_zipfile(dest):
            raise ApiError(400, "not_a_zip", f"{file.filename!r} is not a .zip file", "file")
        sid = import_session(store, dest)
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    return SessionInfo(**store.session(sid))


@router.get("", response_model=list[SessionInfo])
def list_sessions(request: Request) -> list[SessionInfo]:
    return [SessionInfo(**s) for s in request.app.state.store.sessions()]


@router.get("/{session_id}", response_model=SessionInfo, responses=ERRORS)
def get_session(request: Request, session_id: str) -> SessionInfo:
    s = request.app.state.store.session(session_id)
    if s is None:
        raise ApiError(404, "not_found", f"no session {session_id!r}", "session_id")
    return SessionInfo(**s)


@router.delete("/{session_id}", status_code=204, responses=ERRORS)
def delete_session(request: Request, session_id: str) -> None:
    store = request.app.state.store
    if store.session(session_id) is None:
        raise ApiError(404, "not_found", f"no session {session_id!r}", "session_id")
    request.app.state.jobs.forget(session_id)
    store.delete_session(session_id)
