"""The service's outer wall, one ASGI middleware in front of everything (HTTP and websockets):

* **Host allow-list** — a request whose ``Host`` is not one of ours is refused (400), so a
  DNS-rebinding page (``evil.example`` resolving to 127.0.0.1) cannot read the API.
* **Cross-site requests** — a state-changing request (POST, PUT, PATCH, DELETE) and every
  websocket must come from the service's own origin (or the configured frontend origin): the
  browser's ``Sec-Fetch-Site`` header, else ``Origin``, decides.  A request with neither is not
  from a browser (curl, the CLI, scripts) and passes: CSRF is an attack through a browser.  This
  holds with and without an access token, so a ``multipart/form-data`` POST from another site
  (a "simple" request, which no preflight stops) is refused (403).
  The one exception: the dashboard frames the 3D viewer sandboxed (an opaque origin), whose
  websocket says ``Origin: null`` and carries no cookie; it is let through when it carries a
  viewer key, which the viewer's route compares with the open scene's (``routes/viewer.py``).
* **Body limits** — an upload larger than ``max_upload_mb`` and any other body larger than
  ``max_body_kb`` is refused with 413 from its ``Content-Length`` before it is read, or as soon as
  a chunked body crosses the limit.
* **Security headers** on every response: no MIME sniffing, no referrer (a ``?token=`` URL must
  not leak), resources not embeddable cross-origin, and a Content-Security-Policy per kind of page:
  the dashboard (its own scripts only, never framed), the 3D viewer (framed by the dashboard only;
  viser's client is an inline loader that decompresses its code with WebAssembly and evaluates
  code at run time, so its scripts cannot be restricted further), and the HTML reports (sandboxed: their
  inlined plotly runs, but in an opaque origin that cannot reach the API).
"""

from __future__ import annotations

import ipaddress
import json
from urllib.parse import parse_qsl, urlsplit

__all__ = ["Guard", "LOOPBACK_HOSTS", "allowed_hosts", "error_headers", "is_loopback"]

LOOPBACK_HOSTS = ("localhost", "127.0.0.1", "::1")
_UNSAFE = {"POST", "PUT", "PATCH", "DELETE"}

_CSP_DASHBOARD = ("default-src 'self'; script-src 'self'; style-src 'self' 'unsafe-inline'; "
                  "img-src 'self' data: blob:; font-src 'self' data:; connect-src 'self'; worker-src 'self' blob:; "
                  "frame-src 'self'; object-src 'none'; base-uri 'none'; form-action 'self'; frame-ancestors 'none'")
_CSP_VIEWER = ("default-src 'self'; script-src 'self' 'unsafe-inline' 'unsafe-eval' 'wasm-unsafe-eval' blob:; "
               "style-src 'self' 'unsafe-inline'; img-src 'self' data: blob:; font-src 'self' data:; "
               "connect-src 'self' data: blob:; worker-src 'self' blob:; object-src 'none'; base-uri 'none'; "
               "form-action 'none'; frame-ancestors 'self'")
_CSP_REPORT = ("sandbox allow-scripts allow-downloads allow-popups; default-src 'none'; "
               "script-src 'unsafe-inline' 'unsafe-eval'; style-src 'unsafe-inline'; img-src data: blob:; "
               "font-src data:; frame-ancestors 'self'")
_CSP_OTHER = "default-src 'none'; frame-ancestors 'none'"


def is_loopback(host: str) -> bool:
    """``host`` (a name or an address, as given to ``--host``) reaches this machine only."""
    if host.strip("[]").lower() == "localhost":
        return True
    try:
        return ipaddress.ip_address(host.strip("[]")).is_loopback
    except ValueError:
        return False


def allowed_hosts(spec: str | None, bind_host: str) -> frozenset[str] | None:
    """The host names a request may name in ``Host``: the loopback names, the bound address when
    it is a specific one, and the comma-separated ``spec`` (``HANDBENCH_ALLOWED_HOSTS``).  ``None``
    (any host) only when ``spec`` is ``*``."""
    names = {h.strip().lower().strip("[]") for h in (spec or "").split(",") if h.strip()}
    if "*" in names:
        return None
    names |= set(LOOPBACK_HOSTS)
    if bind_host not in ("0.0.0.0", "::", ""):
        names.add(bind_host.lower().strip("[]"))
    return frozenset(names)


def _hostname(host_header: str) -> str | None:
    """The name in a ``Host`` header without its port, or None when it is not a host at all."""
    if not host_header or any(c in host_header for c in "/@?#\\ \t"):
        return None
    try:
        parts = urlsplit("//" + host_header)
        parts.port  # noqa: B018 — raises on a port that is not a number
    except ValueError:
        return None
    return (parts.hostname or "").lower() or None


def _origin_netloc(origin: str) -> str | None:
    try:
        parts = urlsplit(origin)
        parts.port  # noqa: B018
    except ValueError:
        return None
    if parts.scheme not in ("http", "https") or not parts.netloc:
        return None
    return parts.netloc.lower()


class Guard:
    """ASGI middleware: see the module docstring.  ``trusted_origins`` are the origins besides the
    service's own allowed to make state-changing requests (the dev frontend's, ``HANDBENCH_CORS_ORIGIN``)."""

    def __init__(self, app, *, hosts: frozenset[str] | None, trusted_origins: tuple[str, ...] = (),
                 max_upload_bytes: int, max_body_bytes: int, upload_paths: tuple[str, ...] = ("/api/sessions",)):
        self.app = app
        self.hosts = hosts
        self.trusted = {o.rstrip("/").lower() for o in trusted_origins if o}
        self.max_upload = max_upload_bytes
        self.max_body = max_body_bytes
        self.upload_paths = set(upload_paths)

    async def __call__(self, scope, receive, send):
        if scope["type"] not in ("http", "websocket"):
            return await self.app(scope, receive, send)
        headers = {}
        for k, v in scope["headers"]:
            headers.setdefault(k.decode("latin-1").lower(), v.decode("latin-1"))
        refusal = self._refusal(scope, headers)
        if refusal is not None:
            status, code, message = refusal
            if scope["type"] == "websocket":
                return await send({"type": "websocket.close", "code": 1008, "reason": message[:120]})
            return await _send_error(send, status, code, message)
        if scope["type"] == "websocket":
            return await self.app(scope, receive, send)

        path = scope["path"]
        limit = self.max_upload if (scope["method"] == "POST" and path.rstrip("/") in self.upload_paths) \
            else self.max_body
        what = (f"an upload larger than {self.max_upload // (1024 * 1024)} MB" if limit == self.max_upload
                else f"a request body larger than {self.max_body // 1024} KiB")
        declared = headers.get("content-length")
        if declared is not None:
            if not (declared.isascii() and declared.isdigit()):  # isdigit() accepts "²", which int() refuses
                return await _send_error(send, 400, "invalid_header", "Content-Length is not a number")
            if len(declared) > 18 or int(declared) > limit:  # (int() of 4,300 digits and more raises)
                return await _send_error(send, 413, "too_large", f"{what} is refused (HANDBENCH_MAX_UPLOAD_MB / "
                                                                 f"HANDBENCH_MAX_BODY_KB)")
        state = {"read": 0, "over": False, "started": False}

        async def counted_receive():
            message = await receive()
            if message["type"] == "http.request":
                state["read"] += len(message.get("body", b""))
                if state["read"] > limit:
                    state["over"] = True
                    raise _BodyTooLarge()
            return message

        csp = _csp_for(path)

        async def guarded_send(message):
            if message["type"] == "http.response.start":
                if state["over"]:  # the app failed on the cut-off body: answer what really happened
                    state["started"] = True
                    await _send_error(send, 413, "too_large", f"{what} is refused")
                    return
                state["started"] = True
                message = dict(message)
                message["headers"] = _with_security_headers(message.get("headers", []), csp,
                                                            revalidated_page=message.get("status") == 304 and _is_page(path))
            elif state["over"]:
                return
            await send(message)

        try:
            await self.app(scope, counted_receive, guarded_send)
        except _BodyTooLarge:
            if not state["started"]:
                await _send_error(send, 413, "too_large", f"{what} is refused")

    def _refusal(self, scope, headers) -> tuple[int, str, str] | None:
        host = _hostname(headers.get("host", ""))
        if self.hosts is not None and (host is None or host not in self.hosts):
            shown = (headers.get("host") or "")[:80]
            return 400, "invalid_host", (f"the Host {shown!r} is not served here; set HANDBENCH_ALLOWED_HOSTS to "
                                         f"the names this service is reached by")
        if scope["type"] == "http" and scope["method"] not in _UNSAFE:
            return None
        if scope["type"] == "websocket" and headers.get("origin") == "null" and _viewer_key_socket(scope):
            return None  # the sandboxed viewer's socket: its route checks the key it carries
        site = headers.get("sec-fetch-site")
        origin = headers.get("origin")
        trusted = origin is not None and origin.rstrip("/").lower() in self.trusted
        if site is not None:
            if site in ("same-origin", "none") or trusted:
                return None
            return 403, "cross_site", f"a {site} request may not change anything here (Sec-Fetch-Site)"
        if origin is None:
            return None  # not a browser: nothing to forge
        if trusted or _origin_netloc(origin) == (headers.get("host") or "").lower():
            return None
        return 403, "cross_site", "a request from another origin may not change anything here (Origin)"


def _viewer_key_socket(scope) -> bool:
    """A websocket to the 3D viewer's proxy (``/viewer/{session}``) that carries a ``key``: the
    dashboard's sandboxed viewer frame, whose key the route compares with the scene's."""
    parts = scope["path"].strip("/").split("/")
    query = parse_qsl(scope.get("query_string", b"").decode("latin-1"), keep_blank_values=True)
    return len(parts) == 2 and parts[0] == "viewer" and any(k == "key" for k, _ in query)


class _BodyTooLarge(Exception):
    pass


def _csp_for(path: str) -> str:
    if path.startswith("/viewer/"):
        return _CSP_VIEWER
    if path.startswith("/api/"):
        return _CSP_REPORT  # the only HTML under /api/ are the self-contained reports
    return _CSP_DASHBOARD


def _is_page(path: str) -> bool:
    """A path the static files answer with an HTML page (the dashboard, the viewer's page)."""
    return path.endswith("/") or path.endswith(".html")


def _with_security_headers(raw: list, csp: str, *, revalidated_page: bool = False) -> list:
    """``revalidated_page``: a 304 for an HTML page.  It carries no Content-Type, but the browser
    merges its headers into the cached page's, so it must carry the page's CSP (else a reload
    keeps the page and refuses its scripts)."""
    have = {k.lower() for k, _ in raw}
    ctype = next((v for k, v in raw if k.lower() == b"content-type"), b"text/html" if revalidated_page else b"")
    out = list(raw)
    extra = [(b"x-content-type-options", b"nosniff"), (b"referrer-policy", b"no-referrer"),
             (b"cross-origin-resource-policy", b"same-origin")]
    if b"content-security-policy" not in have:
        extra.append((b"content-security-policy", (csp if ctype.startswith(b"text/html") else _CSP_OTHER).encode()))
    if b"x-frame-options" not in have:
        extra.append((b"x-frame-options", b"SAMEORIGIN" if csp is not _CSP_DASHBOARD else b"DENY"))
    out += [(k, v) for k, v in extra if k not in have]
    return out


def error_headers() -> dict[str, str]:
    """The security headers of a JSON answer, for the one answer that does not pass through
    :class:`Guard`: the last-resort 500 (Starlette sends it from outside every middleware)."""
    return {k.decode(): v.decode() for k, v in _with_security_headers([(b"content-type", b"application/json")],
                                                                       _CSP_OTHER) if k != b"content-type"}


async def _send_error(send, status: int, code: str, message: str) -> None:
    body = json.dumps({"code": code, "message": message, "field": None}).encode()
    await send({"type": "http.response.start", "status": status,
                "headers": _with_security_headers([(b"content-type", b"application/json"),
                                                   (b"content-length", str(len(body)).encode()),
                                                   (b"connection", b"close")], _CSP_OTHER)})
    await send({"type": "http.response.body", "body": body})
