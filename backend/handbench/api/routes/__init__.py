"""One router per resource."""

from __future__ import annotations

import re
from urllib.parse import quote

from handbench.api.errors import ApiError
from handbench.filters import make_params


def found(row: dict | None, kind: str, key: str, field: str) -> dict:
    """A stored row, or a 404 naming the ``kind`` and ``key`` looked for."""
    if row is None:
        raise ApiError(404, "not_found", f"no {kind} {short(key)!r}", field)
    return row


def short(text: str, limit: int = 64) -> str:
    """A value from the request, cut short for a message."""
    return text if len(text) <= limit else text[:limit - 1] + "…"


def finished(row: dict, kind: str, key: str, field: str) -> dict:
    """A job's row once it is done, else a 409 saying what state it is in (and why it failed)."""
    if row["status"] != "done":
        why = f": {row['error']}" if row.get("error") else ""
        raise ApiError(409, "not_ready", f"{kind} {key} is {row['status']}{why}", field)
    return row


def has_recording(session: dict, sid: str, recording: str) -> None:
    """A 404 naming the recording when the session has none of that id."""
    if recording not in {r["id"] for r in session["recordings"]}:
        raise ApiError(404, "not_found", f"session {sid} has no recording {short(recording)!r}", "recording")


def processable(session: dict, sid: str, *, full: bool) -> None:
    """A 409 naming what the stored session lacks to be processed (``full``: a whole run, Table II)."""
    from handbench.requirements import processing_problems, run_problems

    recs = session["recordings"]
    problems = processing_problems([r["kind"] for r in recs], session["sensors"],
                                   session.get("magnetometers", session["sensors"]))
    if full:
        problems += run_problems((r["kind"], r["has_vicon"]) for r in recs)
    if problems:
        raise ApiError(409, "not_processable", f"session {sid} cannot be processed: {'; '.join(problems)}",
                       "session_id")


def method_available(method: str) -> None:
    """A joint-angle method whose optional package the server lacks (``opensense`` without the
    ``opensim`` extra) is a 409 saying how to install it, before any work starts."""
    from handbench.kinematics.joints import method_problem

    problem = method_problem(method)
    if problem:
        raise ApiError(409, "method_unavailable", problem, "method")


def evaluator_or_409(app, sid: str, method: str = "anatomical"):
    """The session's evaluator; a session that cannot be processed (or was deleted meanwhile) is
    a 409 / 404 saying so, not a server error."""
    method_available(method)
    try:
        return app.state.jobs.evaluator(sid, method)
    except FileNotFoundError:
        raise ApiError(404, "not_found", f"no session {sid!r}", "session_id") from None
    except ValueError as e:
        if app.state.store.session(sid) is None:
            raise ApiError(404, "not_found", f"no session {sid!r}", "session_id") from None
        raise ApiError(409, "not_processable", str(e), "session_id") from None


def check_overrides(filters, overrides) -> None:
    """Every gain names an evaluated filter and a valid field of its params: else a 422 naming it."""
    for name, gains in overrides.items():
        if name not in filters:
            raise ApiError(422, "invalid_request", f"gains given for {name}, which is not among filters", "overrides")
        try:
            make_params(name, gains)
        except ValueError as e:
            raise ApiError(422, "invalid_gain", str(e), f"overrides.{name}") from None


def attachment(filename: str) -> dict[str, str]:
    """A ``Content-Disposition`` header for a download whose name may hold any character (a subject
    id): an ASCII fallback and the UTF-8 name (RFC 6266)."""
    ascii_name = re.sub(r"[^A-Za-z0-9._-]+", "_", filename) or "download"
    return {"Content-Disposition": f"attachment; filename=\"{ascii_name}\"; filename*=UTF-8''{quote(filename, safe='')}"}
