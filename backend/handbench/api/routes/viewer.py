"""The 3D viewer: open / move / close a session's hand scene, and the proxy through which the
browser reaches its viser server (the page over HTTP, viser's websocket with its subprotocol), so
one port serves everything and the access token guards it.  The proxy adds the scene's secret
(``viewer.guard``), without which viser's own port refuses every request; the service's
:class:`~handbench.api.security.Guard` has checked the websocket's Host and Origin before — except
for a socket carrying a viewer key: the dashboard frames the viewer sandboxed (its own process and
an opaque origin: its socket says ``Origin: null`` and sends no cookie), and the key it was given
(:attr:`~handbench.viewer.scene.HandScene.socket_key`) is checked here instead."""

from __future__ import annotations

import asyncio
import hmac
from urllib.parse import quote

import httpx
from fastapi import APIRouter, Request, WebSocket, WebSocketDisconnect
from fastapi.responses import Response

from handbench.api.errors import ApiError, error_responses
from handbench.api.models import BonePoses, ViewerRequest, ViewerState, ViewerUpdate
from handbench.api.routes import check_overrides, found, has_recording, processable
from handbench.viewer.guard import HEADER

router = APIRouter(tags=["viewer"])
ERRORS = error_responses(400, 404, 409, 422)
_MAX_PATH = 512  # characters of a path the proxy passes to viser


def _session_or_404(request: Request, sid: str) -> dict:
    return found(request.app.state.store.session(sid), "session", sid, "session_id")


def _scene_or_404(request: Request, sid: str):
    _session_or_404(request, sid)
    scene = request.app.state.viewers.get(sid)
    if scene is None:
        raise ApiError(404, "not_open", f"the viewer of session {sid} is not open (POST …/viewer first)", "session_id")
    return scene


def _state(sid: str, scene) -> ViewerState:
    return ViewerState(session_id=sid, url=f"/viewer/{sid}/", socket=f"/viewer/{sid}?key={scene.socket_key}",
                       recording=scene.recording, t_s=scene.t_s,
                       layout=scene.layout, hands=sorted(scene.sent_poses()))


@router.post("/api/sessions/{session_id}/viewer", response_model=ViewerState, responses=ERRORS)
def open_viewer(request: Request, session_id: str, body: ViewerRequest) -> ViewerState:
    """Open the session's 3D viewer (or point it at another recording): one hand per algorithm at
    the given gains, and the optical reference when the recording has VICON data."""
    session = _session_or_404(request, session_id)
    has_recording(session, session_id, body.recording)
    processable(session, session_id, full=False)
    check_overrides(body.filters, body.overrides)
    try:
        scene = request.app.state.viewers.open(session_id, body.recording, t_s=body.t_s, layout=body.layout,
                                               overrides=body.overrides, filters=body.filters, method=body.method)
    except FileNotFoundError:  # deleted while the viewer opened
        raise ApiError(404, "not_found", f"no session {session_id!r}", "session_id") from None
    except ValueError as e:
        raise ApiError(422, "invalid_request", str(e), "recording") from None
    return _state(session_id, scene)


@router.patch("/api/sessions/{session_id}/viewer", response_model=ViewerState, responses=ERRORS)
def update_viewer(request: Request, session_id: str, body: ViewerUpdate) -> ViewerState:
    """Seek (the frontend's timeline drives playback through this) and/or change the layout."""
    scene = _scene_or_404(request, session_id)
    if body.layout is not None:
        scene.set_layout(body.layout)
    if body.t_s is not None:
        scene.seek(body.t_s)
    return _state(session_id, scene)


@router.get("/api/sessions/{session_id}/viewer", response_model=ViewerState, responses=ERRORS)
def get_viewer(request: Request, session_id: str) -> ViewerState:
    return _state(session_id, _scene_or_404(request, session_id))


@router.get("/api/sessions/{session_id}/viewer/poses", response_model=dict[str, BonePoses], responses=ERRORS)
def viewer_poses(request: Request, session_id: str) -> dict[str, BonePoses]:
    """The bone poses (hand frame) the viewer last sent, per hand — for auditing the 3D view."""
    scene = _scene_or_404(request, session_id)
    return {h: BonePoses(bones=list(scene.mesh.bone_names), wxyz=q.tolist(), position_m=p.tolist())
            for h, (q, p) in scene.sent_poses().items()}


@router.delete("/api/sessions/{session_id}/viewer", status_code=204, responses=ERRORS)
def close_viewer(request: Request, session_id: str) -> None:
    _session_or_404(request, session_id)
    request.app.state.viewers.close(session_id)


# ---- the proxy ------------------------------------------------------------------------------
@router.get("/viewer/{session_id}/{path:path}", include_in_schema=False)
async def viewer_page(request: Request, session_id: str, path: str) -> Response:
    """viser's client page and assets, fetched from the session's viser server."""
    scene = _scene_or_404(request, session_id)
    if len(path) > _MAX_PATH:  # viser's assets have short names; a long one only makes its server fail
        raise ApiError(404, "not_found", "no such file in the 3D view", "path")
    # the URL built from its parts: "/" + "/evil.example/x" would be a network-path reference,
    # sending the scene's key to another host
    url = httpx.URL(scheme="http", host="127.0.0.1", port=scene.port, path=quote("/" + path.lstrip("/"), safe="/"))
    try:
        async with httpx.AsyncClient(timeout=30, trust_env=False) as c:
            r = await c.get(url, headers={"accept-encoding": "identity", HEADER: scene.key})
    except httpx.HTTPError:  # the scene stopped (closed, or the service shutting down) while asked
        raise ApiError(502, "viewer_unavailable", "the 3D view did not answer; open it again", "path") from None
    if r.status_code >= 500:  # viser's own failure, its text not passed on
        raise ApiError(502, "viewer_unavailable", "the 3D view could not serve this file", "path")
    content = r.content
    if r.status_code == 200 and r.headers.get("content-type", "").startswith("text/html"):
        content = content.replace(b"<head>", b"<head>" + _SANDBOX_SHIM, 1)
    return Response(content=content, status_code=r.status_code,
                    headers={"content-type": r.headers.get("content-type", "application/octet-stream"),
                             "cache-control": "no-store"})


# What the dashboard's sandboxed frame (an opaque origin) needs of viser's page:
# - viser starts its websocket in a module worker made from a blob: URL, which such a page
#   ("blob:null/…") may not load as a module.  Its code is a classic script but for the first
#   statement, which revokes its own URL through import.meta: without it, the code runs as a classic
#   worker from a blob: URL, which a sandboxed page may load;
# - viser reconnects a dropped socket only while its document has the focus, which a framed page
#   rarely has (the user's focus is on the dashboard): it retries while it is visible instead.
_SANDBOX_SHIM = rb"""<script>(() => {
  if (self.origin !== "null") return;
  document.hasFocus = () => document.visibilityState === "visible";
  const W = window.Worker;
  window.Worker = function (url, opts) {
    if (opts && opts.type === "module" && String(url).startsWith("blob:")) {
      const x = new XMLHttpRequest();
      x.open("GET", String(url), false);
      x.send();
      const code = x.responseText.replace(/^URL\.revokeObjectURL\(import\.meta\.url\);?/, "");
      if (!code.includes("import.meta")) {
        URL.revokeObjectURL(String(url));
        url = URL.createObjectURL(new Blob([code], { type: "text/javascript" }));
        opts = Object.assign({}, opts, { type: "classic" });
      }
    }
    return new W(url, opts);
  };
  window.Worker.prototype = W.prototype;
})();</script>"""


@router.websocket("/viewer/{session_id}")
async def viewer_socket(websocket: WebSocket, session_id: str) -> None:
    """Forward viser's websocket both ways, with the subprotocol (``viser-v…``) the client asked for."""
    import websockets

    app = websocket.app
    scene = app.state.viewers.get(session_id)
    key = websocket.query_params.get("key")
    if key is not None:  # the sandboxed viewer's socket: the key is the credential (see HandScene)
        if scene is None or not hmac.compare_digest(key.encode(), scene.socket_key.encode()):
            await websocket.close(code=1008, reason="wrong viewer key")
            return
    elif not _authorised(app, websocket):
        await websocket.close(code=1008, reason="missing or wrong access token")
        return
    if scene is None:
        await websocket.close(code=1008, reason=f"the viewer of session {session_id} is not open")
        return
    asked = [p.strip() for p in websocket.headers.get("sec-websocket-protocol", "").split(",") if p.strip()]
    try:
        upstream = await websockets.connect(f"ws://127.0.0.1:{scene.port}", subprotocols=asked or None,
                                            max_size=64 * 1024 * 1024, compression=None,
                                            additional_headers={HEADER: scene.key})
    except (OSError, websockets.exceptions.WebSocketException):
        await websocket.close(code=1011, reason="the viewer is not reachable")
        return
    await websocket.accept(subprotocol=upstream.subprotocol)

    closed = (WebSocketDisconnect, websockets.exceptions.ConnectionClosed, RuntimeError, OSError)

    async def down():  # viser → browser
        try:
            async for msg in upstream:
                if isinstance(msg, bytes):
                    await websocket.send_bytes(msg)
                else:
                    await websocket.send_text(msg)
        except closed:
            return  # either side went away: the other is closed below

    async def up():  # browser → viser
        try:
            while True:
                m = await websocket.receive()
                if m["type"] == "websocket.disconnect":
                    return
                if m.get("bytes") is not None:
                    await upstream.send(m["bytes"])
                elif m.get("text") is not None:
                    await upstream.send(m["text"])
        except closed:
            return

    tasks = [asyncio.create_task(down()), asyncio.create_task(up())]
    try:
        await asyncio.wait(tasks, return_when=asyncio.FIRST_COMPLETED)
    finally:
        for t in tasks:
            t.cancel()
        await upstream.close()
        try:
            await websocket.close()
        except closed:
            pass  # the browser is gone already


def _authorised(app, websocket: WebSocket) -> bool:
    token = app.state.settings.access_token
    if not token:
        return True
    given = websocket.cookies.get("handbench_token") or websocket.query_params.get("token") or ""
    return hmac.compare_digest(given.encode(), token.encode())

