"""Every invalid request gets a 4xx JSON body ``{code, message, field}`` naming the problem."""

from __future__ import annotations

import logging
import uuid

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from pydantic import BaseModel, Field
from starlette.exceptions import HTTPException as StarletteHTTPException

__all__ = ["ApiError", "ErrorBody", "DuplicateBody", "error_responses", "install_error_handlers"]

log = logging.getLogger("handbench.api")


class ErrorBody(BaseModel):
    code: str
    message: str
    field: str | None = None


class DuplicateBody(ErrorBody):
    """An upload refused as a duplicate (409, code ``duplicate``): the stored session it equals."""
    session_id: str = Field(description="the stored session with the same content")


def error_responses(*codes: int) -> dict:
    """OpenAPI ``responses`` documenting the error body for these status codes."""
    return {c: {"model": ErrorBody} for c in codes}


class ApiError(Exception):
    def __init__(self, status: int, code: str, message: str, field: str | None = None, *, extra: dict | None = None):
        self.status, self.code, self.message, self.field = status, code, message, field
        self.extra = extra or {}  # more fields of a documented body (DuplicateBody's session_id)


def _methods_of(app: FastAPI, path: str) -> list[str]:
    """The methods the API takes at ``path`` (from its OpenAPI schema's path templates)."""
    import re

    table = getattr(app.state, "route_methods", None)
    if table is None:
        table = [(re.compile("^" + re.sub(r"\\\{[^/]+?\\\}", "[^/]+", re.escape(t)) + "$"),
                  {m.upper() for m in ops if m in ("get", "post", "put", "patch", "delete")})
                 for t, ops in app.openapi().get("paths", {}).items()]
        app.state.route_methods = table
    return sorted({m for rx, ms in table if rx.match(path) for m in ms})


def install_error_handlers(app: FastAPI) -> None:
    @app.exception_handler(ApiError)
    async def _api(_: Request, e: ApiError):
        return JSONResponse(status_code=e.status, content={**ErrorBody(code=e.code, message=e.message, field=e.field).model_dump(),
                                                                  **e.extra})

    @app.exception_handler(RequestValidationError)
    async def _validation(_: Request, e: RequestValidationError):
        err = e.errors()[0] if e.errors() else {"loc": (), "msg": "invalid request"}
        field = ".".join(str(x) for x in err.get("loc", ()) if x not in ("body", "query", "path"))
        return JSONResponse(status_code=422, content=ErrorBody(code="invalid_request", message=str(err.get("msg")),
                                                               field=field or None).model_dump())

    @app.exception_handler(StarletteHTTPException)
    async def _http(request: Request, e: StarletteHTTPException):
        message = str(e.detail)
        path = request.url.path[:200]
        headers = dict(e.headers or {})
        status = e.status_code
        if status in (404, 405) and request.url.path.startswith("/api/"):
            # an API address with another method falls through to the dashboard's files (GET, HEAD):
            # the methods are the API route's
            taken = _methods_of(request.app, request.url.path)
            if taken and request.method not in taken:
                status, message, headers = 405, "Method Not Allowed", {"allow": ", ".join(taken)}
        # the router's own answers say what a person can do (#34: "Not Found", "Method Not Allowed")
        if status == 404 and message == "Not Found":
            message = (f"no such address: {request.method} {path} (the API's routes are listed at /docs and in "
                       f"shared/openapi.json)")
        elif status == 405 and message == "Method Not Allowed":
            allowed = headers.get("allow") or headers.get("Allow") or ""
            message = f"{request.method} is not taken by {path}" + (f"; it takes {allowed}" if allowed else "")
        return JSONResponse(status_code=status, content=ErrorBody(
            code={400: "invalid_body", 404: "not_found", 405: "method_not_allowed", 401: "unauthorized"}.get(
                status, "http_error"),
            message=message).model_dump(), headers=headers or None)

    @app.exception_handler(Exception)
    async def _unexpected(request: Request, e: Exception):
        # the last resort: a bug.  The client gets a reference, the log the traceback; no internals leave.
        ref = uuid.uuid4().hex[:10]
        log.error("unexpected error %s on %s %s", ref, request.method, request.url.path, exc_info=e)
        from handbench.api.security import error_headers

        return JSONResponse(status_code=500, content=ErrorBody(
            code="internal_error", message=f"unexpected error (reference {ref}); the server's log has the details"
        ).model_dump(), headers=error_headers())
