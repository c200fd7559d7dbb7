"""A per-viewer secret on viser's own port.

Each :class:`~handbench.viewer.HandScene` runs a viser server on 127.0.0.1 and an ephemeral port.
Anything on the machine can reach that port — another user, or a web page in the researcher's
browser opening ``ws://127.0.0.1:<port>`` — and viser itself asks for no credential.  The service
reaches viser only through its authenticated proxy (``/viewer/{session}``), so every request to the
port (the page, its assets and the websocket handshake) must carry the viewer's secret in
:data:`HEADER`, which only the proxy adds; anything else is refused with 403 before viser sees it.

viser builds its server with ``websockets.asyncio.server.serve(..., process_request=...)`` (viser
1.x, ``viser.infra._infra``).  :func:`install` gives that module a ``websockets`` whose ``serve``
wraps ``process_request`` with the check; the rest of the package is the real one.  The secret is
looked up by the port the connection arrived on, so a port without a registered secret (the
instant between binding and registration) is refused too: the guard fails closed.
``tests/test_security.py`` fails when viser stops building its server this way.
"""

from __future__ import annotations

import hmac
import http
import inspect
import secrets
import threading
import types

__all__ = ["HEADER", "install", "register", "unregister"]

HEADER = "X-Handbench-Viewer-Key"
_keys: dict[int, str] = {}
_lock = threading.Lock()
_installed = False


def register(port: int) -> str:
    """A new secret for the viser server bound to ``port`` (which :func:`install` guards)."""
    key = secrets.token_urlsafe(24)
    with _lock:
        _keys[port] = key
    return key


def unregister(port: int) -> None:
    with _lock:
        _keys.pop(port, None)


def _refuse():
    from websockets.datastructures import Headers
    from websockets.http11 import Response

    body = b"this viewer is reached through handbench's /viewer/ proxy only\n"
    return Response(http.HTTPStatus.FORBIDDEN, "Forbidden",
                    Headers({"Content-Type": "text/plain", "Content-Length": str(len(body))}), body)


def _guarded(process_request):
    async def check(connection, request):
        port = connection.local_address[1]
        with _lock:
            key = _keys.get(port)
        given = request.headers.get(HEADER, "")
        if key is None or not hmac.compare_digest(given.encode(), key.encode()):
            return _refuse()
        if process_request is None:
            return None
        out = process_request(connection, request)
        return await out if inspect.isawaitable(out) else out

    return check


class _Module(types.ModuleType):
    """A stand-in for a module: the attributes given, the real module's for the rest."""

    def __init__(self, real, **overrides):
        super().__init__(real.__name__)
        self._real = real
        self.__dict__.update(overrides)

    def __getattr__(self, name):
        return getattr(self._real, name)


def install() -> None:
    """Guard every viser server created from now on (idempotent)."""
    global _installed
    with _lock:
        if _installed:
            return
        import websockets
        import websockets.asyncio.server as wss
        from viser.infra import _infra

        real_serve = wss.serve

        def serve(handler, *args, process_request=None, **kwargs):
            return real_serve(handler, *args, process_request=_guarded(process_request), **kwargs)

        _infra.websockets = _Module(websockets, asyncio=_Module(websockets.asyncio, server=_Module(wss, serve=serve)))
        _installed = True
