"""Sessions: upload (a .zip or a folder's files), list, get, rename, delete."""

from __future__ import annotations

import errno
import shutil
import threading
import time
import zipfile
from pathlib import Path

from fastapi import APIRouter, Request, UploadFile
from starlette.concurrency import run_in_threadpool

from handbench.api.errors import ApiError, DuplicateBody, error_responses
from handbench.api.models import SessionInfo, SessionUpdate
from handbench.api.routes import found
from handbench.io.archive import MAX_MEMBERS, check_name, file_and_folder
from handbench.io.session import SessionError, confined, load_session, named_files, open_session_path, parse_manifest
from handbench.provenance import input_hash

router = APIRouter(prefix="/api/sessions", tags=["sessions"])
ERRORS = error_responses(400, 404, 413, 422)
NO_ROOM = "the server's disk is full (or refuses a file this large): the session was not stored"


def summary_of(session) -> dict:
    g = session.recordings[0].glove
    return {"hand_length_m": session.hand_length_m, "sensors": list(g.sensors),
            "magnetometers": [s for s, m in zip(g.sensors, g.has_mag) if m],
            "recordings": [{"id": r.id, "kind": r.kind, "duration_s": round(r.glove.duration_s, 3),
                            "events": len(r.events), "segments": [_event(e) for e in r.events], "has_vicon": r.vicon is not None, **_stream(r.glove)}
                           for r in session.recordings]}


def _event(e) -> dict:
    return {"name": e.name, "start_s": round(e.start_s, 3), "end_s": round(e.end_s, 3), "label": e.label, "trial": e.trial}


def _stream(glove) -> dict:
    s = glove.stream
    if s is None:
        return {}
    return {"missing_samples": s.missing_samples, "gaps": [list(g) for g in s.gap_intervals_s], "imperfect": s.summary()}


_ADDING = threading.Lock()
#: sessions read and checked at once: each may take a few GB while its tables parse (their values
#: are bounded one table at a time: handbench.io.limits), so uploads beyond two wait their turn
_READING = threading.BoundedSemaphore(2)


def import_session(store, src_zip_or_dir, *, name: str | None = None, allow_duplicate: bool = True) -> str:
    """Validate a session (zip or folder) in a staging folder and move it into the store: only
    ``session.json`` and the files it names are kept.  ``name``: the upload as the user called it,
    for messages (never a server path).  Unless ``allow_duplicate``, a session whose inputs equal a
    stored one's (same manifest, samples and markers: :func:`handbench.provenance.input_hash`) is
    refused with 409 naming that one."""
    staging = store.tmpdir()
    shown = name or Path(src_zip_or_dir).name
    try:
        if src_zip_or_dir.is_dir():
            root = src_zip_or_dir
        else:
            root = open_session_path(src_zip_or_dir, staging / "unzipped", name=shown)
        with _READING:
            session = load_session(root)
        content = input_hash(session).hexdigest()
        keep = staging / "s"
        for rel in named_files(session.manifest):
            src = confined(root, rel)  # load_session has checked each one is inside and exists
            dst = keep.joinpath(*[p for p in rel.split("/") if p not in ("", ".")])
            dst.parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(src, dst)
        with _ADDING:  # the check and the insert as one step: two uploads at once store one copy
            twin = store.session_with_content(content)
            if twin is not None and not allow_duplicate:
                when = time.strftime("%Y-%m-%d %H:%M", time.localtime(twin["created"]))
                raise ApiError(409, "duplicate", f"This session is already stored: {twin.get('name') or twin['subject']}, "
                               f"uploaded {when}. Open the existing one, or upload it again as a copy.", "file",
                               extra={"session_id": twin["id"]})
            return store.add_session(keep, session.subject_id, {**summary_of(session), "content_hash": content})
    except SessionError as e:
        first = e.issues[0]
        raise ApiError(422, "invalid_session", "; ".join(str(i) for i in e.issues[:20]),
                       field=f"{first.file}:{first.field}") from None
    except OSError as e:
        if e.errno in (errno.ENOSPC, errno.EFBIG):
            raise ApiError(507, "disk_full", NO_ROOM, "file") from None
        raise
    finally:
        shutil.rmtree(staging, ignore_errors=True)


async def _save(upload: UploadFile, dest, budget: list[int], limit_mb: int, field: str) -> None:
    dest.parent.mkdir(parents=True, exist_ok=True)
    try:
        with open(dest, "wb") as f:
            while chunk := await upload.read(1 << 20):
                budget[0] -= len(chunk)
                if budget[0] < 0:
                    raise ApiError(413, "too_large", f"upload larger than {limit_mb} MB", field)
                f.write(chunk)
    except OSError as e:
        if e.errno in (errno.ENOSPC, errno.EFBIG):
            raise ApiError(507, "disk_full", NO_ROOM, field) from None
        if e.errno in (errno.ENOTDIR, errno.EISDIR, errno.EEXIST, errno.ENAMETOOLONG):
            # the names are checked before anything is stored; one the file system refuses all the same
            raise ApiError(422, "unsafe_path", f"the file {dest.name[:80]!r} cannot be stored under its name",
                           field) from None
        raise


def _folder_names(files: list[UploadFile]) -> list[str]:
    """The upload's file names as paths inside the session folder, each checked (no absolute path,
    ``..``, NUL, overlong part; no name twice, none both a file and a folder), without the folder's
    own name that a browser's folder upload puts in front of every name."""
    if len(files) > MAX_MEMBERS:
        raise ApiError(422, "too_many_files", f"{len(files)} files; a session upload may have at most {MAX_MEMBERS}",
                       "files")
    names = []
    for f in files:
        name = (f.filename or "").replace("\\", "/")
        why = check_name(name)
        if why:
            raise ApiError(422, "unsafe_path", f"unsafe file name {name[:80]!r}: {why}", "files")
        names.append("/".join(p for p in name.split("/") if p not in ("", ".")))
    parts = [n.split("/") for n in names]
    if all(len(p) > 1 for p in parts) and len({p[0] for p in parts}) == 1 and f"{parts[0][0]}/session.json" in names:
        names = ["/".join(p[1:]) for p in parts]
    if len(set(names)) != len(names):
        twice = next(n for n in names if names.count(n) > 1)
        raise ApiError(422, "unsafe_path", f"the file {twice[:80]!r} is sent twice", "files")
    clash = file_and_folder(names)
    if clash:
        raise ApiError(422, "unsafe_path", f"{clash[:80]!r} is both a file and a folder", "files")
    return names


@router.post("", response_model=SessionInfo, status_code=201, responses={**error_responses(400, 404, 413, 422, 507), 409: {"model": DuplicateBody}})
async def upload_session(request: Request, file: UploadFile | None = None,
                         files: list[UploadFile] | None = None, allow_duplicate: bool = False) -> SessionInfo:
    """Upload a session: one ``.zip`` as ``file`` (the folder with ``session.json`` and its files),
    or the folder's files as ``files``, each named by its path inside the folder (``session.json``,
    ``glove/…``, ``vicon/…``), in one multipart request.  Only ``session.json`` and the files it
    names are stored.  The same content twice is refused (409, ``session_id`` names the stored
    one) unless ``allow_duplicate``."""
    store, settings = request.app.state.store, request.app.state.settings
    if (file is None) == (not files):
        raise ApiError(422, "invalid_request", "send either one .zip as 'file' or the session's files as 'files'",
                       "file")
    staging = store.tmpdir()
    budget = [settings.max_upload_mb * 1024 * 1024]
    try:
        if file is not None:
            shown = (file.filename or "upload.zip").replace("\x00", "")[-80:]
            dest = staging / "upload.zip"
            await _save(file, dest, budget, settings.max_upload_mb, "file")
            if not zipfile.is_zipfile(dest):
                raise ApiError(400, "not_a_zip", f"{shown!r} is not a .zip file", "file")
            # seconds of parsing: off the event loop
            sid = await run_in_threadpool(lambda: import_session(store, dest, name=shown, allow_duplicate=allow_duplicate))
        else:
            names = _folder_names(files)
            if "session.json" not in names:
                raise ApiError(422, "invalid_session", "session.json: missing manifest", "session.json:file")
            root = staging / "folder"
            manifest = files[names.index("session.json")]
            await _save(manifest, root / "session.json", budget, settings.max_upload_mb, "files")
            try:
                wanted = set(named_files(parse_manifest((root / "session.json").read_bytes())))
            except SessionError as e:
                raise ApiError(422, "invalid_session", "; ".join(str(i) for i in e.issues[:20]),
                               f"{e.issues[0].file}:{e.issues[0].field}") from None
            for up, name in zip(files, names):
                if name in wanted and name != "session.json":  # nothing the manifest does not name
                    await _save(up, root.joinpath(*name.split("/")), budget, settings.max_upload_mb, "files")
            sid = await run_in_threadpool(lambda: import_session(store, root, name="the uploaded folder",
                                                                 allow_duplicate=allow_duplicate))
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    return SessionInfo(**found(store.session(sid), "session", sid, "session_id"))  # (deleted at once: 404)


@router.get("", response_model=list[SessionInfo])
def list_sessions(request: Request) -> list[SessionInfo]:
    return [SessionInfo(**s) for s in request.app.state.store.sessions()]


@router.get("/{session_id}", response_model=SessionInfo, responses=ERRORS)
def get_session(request: Request, session_id: str) -> SessionInfo:
    return SessionInfo(**found(request.app.state.store.session(session_id), "session", session_id, "session_id"))


@router.patch("/{session_id}", response_model=SessionInfo, responses=ERRORS)
def rename_session(request: Request, session_id: str, body: SessionUpdate) -> SessionInfo:
    """Give the session a name of the user's (shown instead of the subject code)."""
    store = request.app.state.store
    found(store.session(session_id), "session", session_id, "session_id")
    store.update_session(session_id, name=body.name.strip())
    return SessionInfo(**found(store.session(session_id), "session", session_id, "session_id"))


@router.delete("/{session_id}", status_code=204, responses=ERRORS)
def delete_session(request: Request, session_id: str) -> None:
    store = request.app.state.store
    found(store.session(session_id), "session", session_id, "session_id")
    request.app.state.jobs.forget(session_id)  # first: no evaluator or viewer is made for it after this
    request.app.state.viewers.close(session_id)
    store.delete_session(session_id)
