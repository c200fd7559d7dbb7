"""Importing a glove's own recordings in the browser: upload the folder (the server reads it and
proposes a mapping), re-propose from a saved mapping, confirm (the session is written, stored like
an upload and checked).  The numerical work is :mod:`handbench.io.importer`'s; this module only
moves files and answers.  Every name, size and number in the upload is checked before it is used:
the file names as in a session upload, the sizes against the upload limit, the mapping by
:meth:`~handbench.io.importer.Mapping.from_json`."""

from __future__ import annotations

import errno
import re
import shutil
import threading
import time
from pathlib import Path

from fastapi import APIRouter, Request, UploadFile
from starlette.concurrency import run_in_threadpool

from handbench.api.errors import ApiError, error_responses
from handbench.api.models import (
    CheckRecording,
    ImportMapping,
    ImportProgress,
    ImportProposal,
    ImportRecording,
    ImportRequest,
    ImportResult,
    SessionInfo,
)
from handbench.api.routes import found
from handbench.api.routes.sessions import NO_ROOM, _save, import_session
from handbench.io.archive import check_name, file_and_folder

router = APIRouter(prefix="/api/imports", tags=["imports"])
_ID = re.compile(r"^[0-9a-f]{12}$")
_KEEP_S = 6 * 3600  # an upload not confirmed within this is dropped
#: a confirm's start and a discard are one at a time (a discard while the import is written is a 409)
_LIFECYCLE = threading.Lock()
_USED = (".csv", ".tsv", ".txt", ".c3d")


def _staged(store, import_id: str) -> Path:
    folder = store.root / "tmp" / f"import-{import_id}" if _ID.match(import_id or "") else None
    if folder is None or not (folder / "src").is_dir():
        raise ApiError(404, "not_found", f"no import {import_id[:40]!r} (an upload waits for its import 6 hours "
                                         f"at most, and only the newest ones are kept: upload it again)", "import_id")
    return folder


def _names(files: list[UploadFile]) -> tuple[str, list[str | None]]:
    """The folder's name and each file's path inside it (None: not a file the importer reads)."""
    from handbench.io.importer.convert import MAX_FILES

    if len(files) > MAX_FILES:
        raise ApiError(422, "too_many_files", f"{len(files)} files; an import may have at most {MAX_FILES}", "files")
    raw = []
    for f in files:
        name = (f.filename or "").replace("\\", "/")
        why = check_name(name)
        if why:
            raise ApiError(422, "unsafe_path", f"unsafe file name {name[:80]!r}: {why}", "files")
        raw.append([p for p in name.split("/") if p not in ("", ".")])
    tops = {p[0] for p in raw if len(p) > 1}
    folder = "recordings"
    if len(tops) == 1 and all(len(p) > 1 for p in raw):  # a browser's folder upload puts the folder's name first
        folder = tops.pop()
        raw = [p[1:] for p in raw]
    out: list[str | None] = []
    seen = set()
    for parts in raw:
        name = "/".join(parts)
        usable = 1 <= len(parts) <= 2 and not any(p.startswith(".") for p in parts) and name.lower().endswith(_USED)
        if name in seen:
            raise ApiError(422, "unsafe_path", f"the file {name[:80]!r} is sent twice", "files")
        seen.add(name)
        out.append(name if usable else None)
    clash = file_and_folder(n for n in out if n)
    if clash:
        raise ApiError(422, "unsafe_path", f"{clash[:80]!r} is both a file and a folder", "files")
    if not any(out):
        raise ApiError(422, "invalid_import", "the folder holds no .csv, .tsv, .txt or .c3d file (at its top or one "
                                              "folder down)", "files")
    return folder[:100], out


def _issues(e, status: int = 422) -> ApiError:
    first = e.issues[0]
    return ApiError(status, "invalid_import", "; ".join(str(i) for i in e.issues[:20]) +
                    (f" (and {len(e.issues) - 20} more)" if len(e.issues) > 20 else ""),
                    f"{first.file}:{first.column}" if first.column else first.file)


def _proposal(folder: Path, import_id: str, base=None) -> ImportProposal:
    """Read the staged folder and propose (from ``base`` where given)."""
    import json

    from handbench.io.importer import discover, guess_kind, propose, read_sources
    from handbench.io.importer.mapping import RECORDING_KINDS, UNITS
    from handbench.model.hand import load_hand_model

    src = folder / "src"
    meta = json.loads((folder / "meta.json").read_text(encoding="utf-8"))
    sensors = load_hand_model().sensor_names
    recs = discover(meta["files"], folder_name=meta["folder"], sensor_files=base.sensor_files if base else {},
                    sensors=sensors)
    tables = read_sources(src, recs)
    prop = propose(tables, sensors, base=base)
    kinds = prop.mapping.kinds
    return ImportProposal(
        id=import_id, folder=meta["folder"],
        recordings=[ImportRecording(id=r.id, kind=kinds.get(r.id) or guess_kind(r.id), files=r.tables, c3d=r.c3d,
                                    events=r.events) for r in recs],
        mapping=ImportMapping.model_validate(prop.mapping.to_json()), open=prop.open, guessed=prop.guessed,
        ignored=prop.ignored, columns_by_file={t.name: t.columns for ts in tables.values() for t in ts},
        sensors=list(sensors), kinds=list(RECORDING_KINDS), units={q: list(u) for q, u in UNITS.items()})


def _mapping(doc: ImportMapping):
    from handbench.io.importer import ImporterError, Mapping

    try:
        return Mapping.from_json(doc.model_dump(exclude_none=True), name="mapping")
    except ImporterError as e:
        raise _issues(e) from None


def _folder_bytes(d: Path) -> int:
    total = 0
    for p in d.rglob("*"):
        try:
            total += p.stat().st_size if p.is_file() else 0
        except OSError:
            pass
    return total


def drop_staged(store, settings, *, keep: str | None = None, busy=()) -> list[str]:
    """Remove uploads waiting for their import: those older than 6 hours, then the oldest beyond
    ``settings.max_staged_imports`` in number or ``max_staged_import_mb`` in bytes — never ``keep``
    (the one being made) nor one whose import is being written (``busy``).  Called on every upload,
    when the service starts and on a timer; the ids removed."""
    now = time.time()
    staged = []
    for d in (store.root / "tmp").glob("import-*"):
        try:
            staged.append((d.stat().st_mtime, d))
        except OSError:
            pass
    staged.sort()
    gone = []
    with _LIFECYCLE:
        alive = []
        for mtime, d in staged:
            iid = d.name[len("import-"):]
            if iid == keep or iid in busy:
                continue
            if now - mtime > _KEEP_S:
                shutil.rmtree(d, ignore_errors=True)
                gone.append(iid)
            else:
                alive.append((d, iid, _folder_bytes(d)))
        room = settings.max_staged_imports - (1 if keep else 0)
        budget = settings.max_staged_import_mb * 1024 * 1024
        total = sum(b for *_, b in alive)
        while alive and (len(alive) > room or total > budget):  # the oldest first
            d, iid, b = alive.pop(0)
            shutil.rmtree(d, ignore_errors=True)
            total -= b
            gone.append(iid)
    return gone


@router.post("", response_model=ImportProposal, status_code=201, responses=error_responses(400, 404, 413, 422, 507))
async def upload_import(request: Request, files: list[UploadFile], mapping: UploadFile | None = None) -> ImportProposal:
    """Upload a folder of a glove's recordings as ``files`` (each named by its path in the folder,
    as a browser's folder upload sends them), optionally with a saved ``mapping`` (JSON); the
    answer is what was found and the proposed mapping, to be confirmed with ``POST
    /api/imports/{id}/session``.  Files other than .csv, .tsv, .txt and .c3d are not stored."""
    from handbench.io.importer import ImporterError, Mapping

    store, settings = request.app.state.store, request.app.state.settings
    folder_name, names = _names(files)
    import uuid

    import_id = uuid.uuid4().hex[:12]
    drop_staged(store, settings, keep=import_id, busy=set(request.app.state.import_progress))  # room for this one
    folder = store.root / "tmp" / f"import-{import_id}"
    budget = [settings.max_upload_mb * 1024 * 1024]
    ok = False
    try:
        for up, name in zip(files, names):
            if name is not None:
                await _save(up, folder / "src" / Path(*name.split("/")), budget, settings.max_upload_mb, "files")
        base = None
        if mapping is not None:
            data = await mapping.read(1024 * 1024 + 1)
            try:
                base = Mapping.loads(data, name=(mapping.filename or "mapping.json")[-80:])
            except ImporterError as e:
                raise _issues(e) from None
        (folder / "meta.json").write_text(__import__("json").dumps(
            {"folder": folder_name, "files": [n for n in names if n]}), encoding="utf-8")
        try:
            answer = await run_in_threadpool(_proposal, folder, import_id, base)
        except ImporterError as e:
            raise _issues(e) from None
        ok = True
        return answer
    except OSError as e:
        if e.errno in (errno.ENOSPC, errno.EFBIG):
            raise ApiError(507, "disk_full", NO_ROOM, "files") from None
        raise
    finally:
        if not ok:
            shutil.rmtree(folder, ignore_errors=True)


@router.post("/{import_id}/proposal", response_model=ImportProposal, responses=error_responses(400, 404, 422))
async def repropose(request: Request, import_id: str, body: ImportMapping) -> ImportProposal:
    """The staged folder read again with ``body`` as the mapping (a saved one, or the page's edits):
    its columns are kept, the columns it does not name are proposed, and what is still open is listed."""
    from handbench.io.importer import ImporterError

    folder = _staged(request.app.state.store, import_id)
    base = _mapping(body)
    try:
        return await run_in_threadpool(_proposal, folder, import_id, base)
    except ImporterError as e:
        raise _issues(e) from None


@router.post("/{import_id}/session", response_model=ImportResult, status_code=201,
             responses=error_responses(400, 404, 409, 413, 422, 507))
async def confirm_import(request: Request, import_id: str, body: ImportRequest) -> ImportResult:
    """Write the session from the staged folder with ``body.mapping``, store it like an upload and
    answer with ``handbench check``'s report; the upload is then dropped."""
    import json

    from handbench.io.check import check_lines, check_session
    from handbench.io.importer import ImporterError, discover, read_sources, write_session
    from handbench.io.session import RECORDING_KINDS
    from handbench.model.hand import load_hand_model

    store = request.app.state.store
    folder = _staged(store, import_id)
    mapping = _mapping(body.mapping)
    for rid, kind in body.kinds.items():
        if kind not in RECORDING_KINDS:
            raise ApiError(422, "invalid_import", f"{rid[:60]}: unknown kind {kind[:40]!r}; one of "
                                                  f"{', '.join(RECORDING_KINDS)}", "kinds")

    progress = request.app.state.import_progress

    def work():
        meta = json.loads((folder / "meta.json").read_text(encoding="utf-8"))
        recs = discover(meta["files"], folder_name=meta["folder"], sensor_files=mapping.sensor_files,
                        sensors=load_hand_model().sensor_names)
        total, done = 3 * len(recs) + 2, [0]

        def step(what: str) -> None:
            done[0] += 1
            progress[import_id] = {"step": what, "progress": min(done[0] / total, 1.0)}

        tables = read_sources(folder / "src", recs, progress=step)
        out = folder / "session"
        shutil.rmtree(out, ignore_errors=True)
        write_session(folder / "src", recs, tables, mapping, out, subject=body.subject,
                      hand_length_m=body.hand_length_m, kinds=body.kinds, progress=step)
        from handbench.io.importer import guess_kind

        kinds = {r.id: {**mapping.kinds, **body.kinds}.get(r.id) or guess_kind(r.id) for r in recs}
        sid = import_session(store, out, name="the imported session")
        step("stored; checking")
        doc = check_session(store.session_dir(sid))
        step("checked")
        return sid, doc, kinds

    with _LIFECYCLE:  # against a discard in between: it is refused (409) while the import is written
        if import_id in progress:
            raise ApiError(409, "busy", f"import {import_id} is being written already", "import_id")
        folder = _staged(store, import_id)  # (again: discarded since the first look is a 404)
        progress[import_id] = {"step": "starting", "progress": 0.0}
    try:
        sid, doc, kinds = await run_in_threadpool(work)
    except ImporterError as e:
        raise _issues(e) from None
    except FileNotFoundError:  # its staged files went (the 6-hour clean-up): nothing was stored
        raise ApiError(404, "not_found", f"import {import_id} was discarded while it was being written",
                       "import_id") from None
    except OSError as e:
        if e.errno in (errno.ENOSPC, errno.EFBIG):
            raise ApiError(507, "disk_full", NO_ROOM, "files") from None
        raise
    finally:
        progress.pop(import_id, None)
    shutil.rmtree(folder, ignore_errors=True)
    saved = body.mapping.model_copy(update={"kinds": kinds})
    recs = [CheckRecording(id=r["id"], kind=r["kind"], duration_s=r["duration_s"], events=r["events"],
                           gyr_rate_hz=r["gyr_rate_hz"], acc_rate_hz=r["acc_rate_hz"],
                           imperfect=r.get("stream", {}).get("imperfect", ""),
                           vicon_markers=r["vicon"]["markers"] if "vicon" in r else None) for r in doc["recordings"]]
    stored = found(store.session(sid), "session", sid, "session_id")  # (deleted at once: 404)
    return ImportResult(session=SessionInfo(**stored), valid=doc["valid"], recordings=recs,
                        check_text=check_lines(doc), mapping=saved)


@router.get("/{import_id}/progress", response_model=ImportProgress, responses=error_responses(400, 404))
def import_progress(request: Request, import_id: str) -> ImportProgress:
    """How far the confirmed import of this upload is (while ``POST …/session`` runs; 404 before and after)."""
    state = request.app.state.import_progress.get(import_id) if _ID.match(import_id or "") else None
    if state is None:
        raise ApiError(404, "not_found", f"no import {import_id[:40]!r} is being written", "import_id")
    return ImportProgress(**state)


@router.delete("/{import_id}", status_code=204, responses=error_responses(400, 404, 409))
def discard_import(request: Request, import_id: str) -> None:
    """Drop an upload that is not to be imported (409 while its confirmed import is being written:
    discard the session it makes, or wait)."""
    with _LIFECYCLE:
        folder = _staged(request.app.state.store, import_id)
        if import_id in request.app.state.import_progress:
            raise ApiError(409, "busy", f"import {import_id} is being written: it can be discarded once it "
                                        f"has finished (or failed)", "import_id")
        shutil.rmtree(folder, ignore_errors=True)
