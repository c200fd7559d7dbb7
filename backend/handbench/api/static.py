"""The built dashboard's files: pre-compressed copies (``.br``, ``.gz``, written at build time by
``frontend/scripts/compress.mjs``) when the browser accepts them, and cache headers that let it keep
the content-hashed assets for good while the page itself is always revalidated."""

from __future__ import annotations

import os
from pathlib import Path

from fastapi.staticfiles import StaticFiles
from starlette.datastructures import Headers
from starlette.responses import FileResponse, Response

__all__ = ["DashboardFiles", "accepted_encodings"]

_ENCODINGS = (("br", ".br"), ("gzip", ".gz"))  # preferred first
_IMMUTABLE = "public, max-age=31536000, immutable"  # assets/ names carry their content's hash


def accepted_encodings(header: str) -> set[str]:
    """The codings an ``Accept-Encoding`` header accepts (``q=0`` refuses one)."""
    out = set()
    for part in header.split(","):
        name, *params = (p.strip() for p in part.split(";"))
        q = 1.0
        for p in params:
            if p.startswith("q="):
                try:
                    q = float(p[2:])
                except ValueError:
                    q = 0.0
        if name and q > 0:
            out.add(name.lower())
    return out


class DashboardFiles(StaticFiles):
    async def get_response(self, path: str, scope) -> Response:
        resp = await super().get_response(path, scope)
        cache = _IMMUTABLE if path.startswith("assets/") else "no-cache"
        if resp.status_code == 200 and isinstance(resp, FileResponse):
            accepted = accepted_encodings(Headers(scope=scope).get("accept-encoding", ""))
            original = Path(resp.path)
            for coding, suffix in _ENCODINGS:
                packed = original.with_name(original.name + suffix)
                if coding in accepted and packed.is_file():
                    resp = FileResponse(packed, media_type=resp.media_type, stat_result=os.stat(packed),
                                        headers={"content-encoding": coding})
                    break
            resp.headers["vary"] = "Accept-Encoding"
        if resp.status_code in (200, 304):
            resp.headers["cache-control"] = cache
        return resp
