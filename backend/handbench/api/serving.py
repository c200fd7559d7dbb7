"""Running the service under uvicorn, with an HTTP protocol that answers what h11 refuses.

uvicorn's h11 protocol answers a malformed request with a bare ``400`` and, like any server that
answers before the request has been read, closes the socket while the client is still sending: the
kernel then resets the connection and the client often never sees the answer (a 1 MB header, an
upload refused for its size).  :class:`Protocol` answers ``431`` when the request line and headers
exceed ``max_header_kb`` (h11's "receive buffer too long"), gives every refusal the service's JSON
error body, and closes gracefully: it half-closes its side and discards what the client still sends
for up to :data:`DRAIN_S` seconds, so the client can read the answer.
"""

from __future__ import annotations

import h11
from uvicorn.protocols.http.h11_impl import H11Protocol

__all__ = ["Protocol", "serve"]

DRAIN_S = 30.0  # how long a refused request's remaining body is read and discarded


class Protocol(H11Protocol):
    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self._hint: int | None = None
        self._draining = False
        real_next_event = self.conn.next_event

        def next_event():  # remember why h11 refused the request (its status hint)
            try:
                return real_next_event()
            except h11.RemoteProtocolError as e:
                self._hint = e.error_status_hint
                raise

        self.conn.next_event = next_event

    def connection_made(self, transport) -> None:
        super().connection_made(transport)
        self.transport = _GracefulTransport(transport, self)

    def handle_websocket_upgrade(self, event) -> None:
        self.transport = self.transport._t  # the websocket protocol closes its own way
        super().handle_websocket_upgrade(event)

    def data_received(self, data: bytes) -> None:
        if self._draining:
            return  # the answer is out; what the client still sends is discarded
        super().data_received(data)

    def send_400_response(self, msg: str) -> None:
        import json

        if self._hint == 431:
            status, body = 431, {"code": "headers_too_large",
                                 "message": f"the request line and headers exceed {self.config.h11_max_incomplete_event_size // 1024} KiB",
                                 "field": None}
        else:
            status, body = 400, {"code": "invalid_http", "message": "not a valid HTTP/1.1 request", "field": None}
        payload = json.dumps(body).encode()
        headers = [(b"content-type", b"application/json"), (b"content-length", str(len(payload)).encode()),
                   (b"connection", b"close"), (b"x-content-type-options", b"nosniff")]
        reason = {431: b"Request Header Fields Too Large", 400: b"Bad Request"}[status]
        # h11's state machine is broken at this point: write the bytes ourselves
        out = b"HTTP/1.1 %d %s\r\n" % (status, reason) + b"".join(k + b": " + v + b"\r\n" for k, v in headers)
        self.transport.write(out + b"\r\n" + payload)
        self.transport.close()


class _GracefulTransport:
    """The socket seen by uvicorn: ``close()`` half-closes (FIN after the answer) and keeps reading
    until the client closes or :data:`DRAIN_S` passes, instead of resetting a client mid-send."""

    def __init__(self, transport, protocol: Protocol):
        self._t = transport
        self._p = protocol

    def __getattr__(self, name):
        return getattr(self._t, name)

    def close(self) -> None:
        t = self._t
        if t.is_closing() or self._p._draining:
            return
        if not t.can_write_eof():
            t.close()
            return
        self._p._draining = True
        try:
            t.write_eof()  # flushes what was written, then FIN
        except (OSError, RuntimeError):
            t.close()
            return
        self._p.flow.resume_reading()
        self._p.loop.call_later(DRAIN_S, t.close)


def serve(app, settings) -> None:
    """uvicorn, one worker, with :class:`Protocol` and the header limit of ``settings``."""
    import uvicorn

    uvicorn.run(app, host=settings.host, port=settings.port, workers=1, log_level="warning", http=Protocol,
                h11_max_incomplete_event_size=settings.max_header_kb * 1024)
