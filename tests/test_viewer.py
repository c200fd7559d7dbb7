"""The 3D view: the generated skinned hand, bone poses from forward kinematics, the viewer behind
the service's proxy in a real Chromium, and the self-contained replay."""

import asyncio
import shutil
import socket
import threading
import time

import httpx
import numpy as np
import pytest
import uvicorn

from handbench.api.app import SAMPLE_SESSION, create_app
from handbench.api.settings import Settings
from handbench.api.viewers import REPOSE_MAX_WAIT_S
from handbench.kinematics import quat_from_axis_angle, quat_rotate
from handbench.model import load_hand_model
from handbench.pipeline import Evaluator, make_params
from handbench.viewer import hand_mesh, replay_html
from handbench.viewer.scene import HandScene

CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
WEBGL_ARGS = ["--no-sandbox", "--use-gl=angle", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
              "--no-first-run", "--disable-background-networking", "--disable-component-update"]


def skin(mesh, q, p):
    """Linear-blend skinning (what three.js does with the bind pose as the bone inverses)."""
    out = np.zeros_like(mesh.vertices)
    for b in range(len(mesh.bone_names)):
        w = mesh.skin_weights[:, b]
        if not w.any():
            continue
        local = quat_rotate(mesh.bind_wxyz[b] * [1, -1, -1, -1], mesh.vertices - mesh.bind_position[b])
        out += w[:, None] * (quat_rotate(q[b], local) + p[b])
    return out


def test_hand_mesh_is_rigged_to_the_model_and_scaled_to_the_hand():
    small, big = load_hand_model(0.17), load_hand_model(0.21)
    ms, mb = hand_mesh(small), hand_mesh(big)
    assert ms.skin_weights.shape == (ms.vertices.shape[0], 16) and ms.bone_names == small.segment_names
    np.testing.assert_allclose(ms.skin_weights.sum(axis=1), 1.0, atol=1e-12)
    assert ms.faces.min() == 0 and ms.faces.max() == ms.vertices.shape[0] - 1
    np.testing.assert_allclose(mb.vertices, ms.vertices * (0.21 / 0.17), atol=1e-12)  # every size ∝ hand length
    q0, p0 = small.forward_kinematics(np.zeros(20))
    # the middle fingertip: its distal phalanx's end plus the capsule's rounding (radius 0.034·0.8 HL)
    dst = small.segment_names.index("M_DST")
    tip = p0[dst, 1] + small.segment_length_m[dst] + 0.17 * 0.034 * 0.8
    assert abs(ms.vertices[:, 1].max() - tip) < 1e-12 and 0.95 * 0.17 < tip < 1.02 * 0.17
    np.testing.assert_allclose(ms.bind_wxyz, q0)
    np.testing.assert_allclose(ms.bind_position, p0)


def test_skinning_the_mesh_with_fk_poses_bends_the_finger_about_its_joint():
    m = load_hand_model(0.19)
    mesh = hand_mesh(m)
    ang = np.zeros(20)
    ang[m.joint_index("I_PIP")] = np.pi / 2
    q, p = m.forward_kinematics(ang)
    moved = skin(mesh, q, p)
    dst = m.segment_names.index("I_DST")
    only = mesh.skin_weights[:, dst] == 1.0  # the fingertip's own vertices
    # closed form: a 90° flexion about the PIP's z axis (hand frame z, since the finger is straight)
    pip = p[m.segment_names.index("I_INT")]
    rot = quat_from_axis_angle([0, 0, 1], np.pi / 2)
    np.testing.assert_allclose(moved[only], quat_rotate(rot, mesh.vertices[only] - pip) + pip, atol=1e-12)
    palm = mesh.skin_weights[:, 0] == 1.0
    np.testing.assert_allclose(moved[palm], mesh.vertices[palm], atol=1e-12)


def test_scene_poses_equal_the_models_forward_kinematics():
    m = load_hand_model(0.19)
    scene = HandScene(m)
    try:
        t = np.linspace(0.0, 4.0, 81)
        a = np.zeros((81, 20))
        a[:, m.joint_index("M_MCP_flex")] = np.linspace(0.0, 1.6, 81)
        a[:, m.joint_index("T_IP")] = 0.3
        opt = np.full((41, 20), np.nan)
        opt[:, m.joint_index("M_MCP_flex")] = 0.5
        scene.set_recording("r", {"madgwick": (t, a), "optical": (t[::2], opt)})
        scene.seek(2.025)  # between samples: linear interpolation
        sent = scene.sent_poses()
        want = a[40] + (a[41] - a[40]) * 0.5
        q, p = m.forward_kinematics(want)
        np.testing.assert_allclose(sent["madgwick"][0], q, atol=1e-12)
        np.testing.assert_allclose(sent["madgwick"][1], p, atol=1e-12)
        o = np.zeros(20)
        o[m.joint_index("M_MCP_flex")] = 0.5  # unseen DoFs pose as zero
        np.testing.assert_allclose(scene.sent_poses()["optical"][0], m.forward_kinematics(o)[0], atol=1e-12)
        # a retune re-poses that hand at the same instant; the reference keeps its pose
        b = a.copy()
        b[:, m.joint_index("M_MCP_flex")] *= 0.5
        before = scene.sent_poses()["optical"]
        scene.set_track("madgwick", t, b)
        halved = want.copy()
        halved[m.joint_index("M_MCP_flex")] *= 0.5
        np.testing.assert_allclose(scene.sent_poses()["madgwick"][0], m.forward_kinematics(halved)[0], atol=1e-12)
        np.testing.assert_array_equal(scene.sent_poses()["optical"][0], before[0])
        with pytest.raises(ValueError, match="layout"):
            scene.set_layout("stacked")
    finally:
        scene.stop()


# ---- through the service -------------------------------------------------------------------
def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def service(tmp_path_factory):
    app = create_app(Settings(data_dir=tmp_path_factory.mktemp("data"), access_token="tok3n"))
    port = free_port()
    server = uvicorn.Server(uvicorn.Config(app, host="127.0.0.1", port=port, log_level="warning"))
    th = threading.Thread(target=server.run, daemon=True)
    th.start()
    while not server.started:
        time.sleep(0.05)
    c = httpx.Client(base_url=f"http://127.0.0.1:{port}", headers={"Authorization": "Bearer tok3n"}, timeout=120)
    yield c, port, app
    c.close()
    server.should_exit = True
    th.join(timeout=20)


def test_viewer_routes_send_the_evaluators_angles(service):
    c, _, _ = service
    sid = c.get("/api/sessions").json()[0]["id"]
    assert c.get(f"/api/sessions/{sid}/viewer").json()["code"] == "not_open"
    r = c.post(f"/api/sessions/{sid}/viewer", json={"recording": "nope"})
    assert r.status_code == 404 and r.json()["field"] == "recording"
    r = c.post(f"/api/sessions/{sid}/viewer", json={"recording": "circular_pointing", "t_s": 5.0,
                                                   "overrides": {"madgwick": {"beta": -1}}})
    assert r.status_code == 422 and r.json()["code"] == "invalid_gain"
    r = c.post(f"/api/sessions/{sid}/viewer", json={"recording": "circular_pointing", "t_s": 5.0})
    assert r.status_code == 200, r.text
    assert r.json()["hands"] == ["chain", "ekf", "gncf", "madgwick", "optical", "vqf"] and r.json()["url"] == f"/viewer/{sid}/"
    r = c.patch(f"/api/sessions/{sid}/viewer", json={"t_s": 7.3})
    assert r.json()["t_s"] == 7.3
    poses = c.get(f"/api/sessions/{sid}/viewer/poses").json()
    ev = Evaluator(SAMPLE_SESSION)
    g = ev.glove("circular_pointing")
    ang = ev.imu_angles("ekf", make_params("ekf"), "circular_pointing")
    at = np.array([np.interp(7.3, g.t_s, ang[:, j]) for j in range(20)])
    q, p = ev.model.forward_kinematics(at)
    np.testing.assert_allclose(poses["ekf"]["wxyz"], q, atol=1e-12)
    np.testing.assert_allclose(poses["ekf"]["position_m"], p, atol=1e-12)
    assert c.patch(f"/api/sessions/{sid}/viewer", json={"t_s": -1}).status_code == 422
    for bad in ("Infinity", "NaN"):  # JSON's extensions: no glove time (Infinity was taken and echoed as null)
        r = c.patch(f"/api/sessions/{sid}/viewer", content=f'{{"t_s": {bad}}}', headers={"content-type": "application/json"})
        assert r.status_code == 422 and r.json()["field"] == "t_s", r.text
    assert c.get(f"/api/sessions/{sid}/viewer").json()["t_s"] == 7.3


def test_visers_own_port_answers_only_the_proxy(service):
    """viser's port is reachable by anything on the machine: without the scene's key (which only
    the proxy sends) its page, assets and websocket are all refused."""
    import websockets

    from handbench.viewer.guard import HEADER

    c, port, app = service
    sid = c.get("/api/sessions").json()[0]["id"]
    assert c.post(f"/api/sessions/{sid}/viewer", json={"recording": "static_grasps"}).status_code == 200
    scene = app.state.viewers.get(sid)
    direct = f"http://127.0.0.1:{scene.port}"
    for path in ("/", "/index.html", "/favicon.ico"):
        assert httpx.get(direct + path).status_code == 403
        assert httpx.get(direct + path, headers={HEADER: "wrong"}).status_code == 403
    assert httpx.get(direct + "/", headers={HEADER: scene.key}).status_code == 200  # the guard, not viser, refused

    async def handshake(headers):
        try:
            async with websockets.connect(f"ws://127.0.0.1:{scene.port}", subprotocols=["viser-v1"],
                                          additional_headers=headers, origin="http://evil.example"):
                return 101
        except websockets.exceptions.InvalidStatus as e:
            return e.response.status_code

    assert asyncio.run(handshake({})) == 403
    assert asyncio.run(handshake({HEADER: "x" * len(scene.key)})) == 403
    # through the proxy the page is served, and a path cannot send the key to another host
    assert c.get(f"/viewer/{sid}/").status_code == 200
    assert c.get(f"/viewer/{sid}//127.0.0.2:9/x").status_code == 404
    assert c.get(f"/viewer/{sid}/a?b#c").status_code == 404
    r = c.get(f"/viewer/{sid}/" + "x" * 5000)  # viser failed on the long name (500, its text passed on)
    assert r.status_code == 404 and r.json()["code"] == "not_found", r.text
    # viser's own failure, or no answer at all (a scene stopping): a JSON 502, not its text or a 500
    real_get = httpx.AsyncClient.get

    async def failing(self, url, **kw):
        return httpx.Response(500, text="Traceback (most recent call last): …")

    async def silent(self, url, **kw):
        raise httpx.ConnectError("connection refused")

    try:
        for fake in (failing, silent):
            httpx.AsyncClient.get = fake
            r = c.get(f"/viewer/{sid}/")
            assert r.status_code == 502 and r.json()["code"] == "viewer_unavailable" and "Traceback" not in r.text
    finally:
        httpx.AsyncClient.get = real_get
    assert c.get(f"/viewer/{sid}/").status_code == 200
    # a websocket to the proxy from another site is refused before it reaches viser
    async def via_proxy(origin):
        try:
            async with websockets.connect(f"ws://127.0.0.1:{port}/viewer/{sid}", subprotocols=["viser-v1"],
                                          additional_headers={"Cookie": "handbench_token=tok3n"}, origin=origin):
                return 101
        except websockets.exceptions.InvalidStatus as e:
            return e.response.status_code

    assert asyncio.run(via_proxy("http://evil.example")) == 403
    assert asyncio.run(via_proxy(f"http://127.0.0.1:{port}")) == 101
    # the dashboard's sandboxed frame (Origin null, no cookie) gets in with the viewer's key only
    socket = c.get(f"/api/sessions/{sid}/viewer").json()["socket"]
    key = socket.split("?key=")[1]
    assert socket == f"/viewer/{sid}?key={key}" and len(key) >= 32

    async def sandboxed(query, origin="null"):
        try:
            async with websockets.connect(f"ws://127.0.0.1:{port}/viewer/{sid}{query}", subprotocols=["viser-v1"],
                                          origin=origin):
                return 101
        except websockets.exceptions.InvalidStatus as e:
            return e.response.status_code

    assert asyncio.run(sandboxed(f"?key={key}")) == 101
    for query in ("", "?key=", f"?key={key[:-1]}x", f"?monkey={key}", f"?key={key}".upper()):
        assert asyncio.run(sandboxed(query)) == 403, query
    assert asyncio.run(sandboxed(f"?key={key}", origin="http://evil.example")) == 403  # only an opaque origin


def test_viewer_in_chromium_through_the_proxy_follows_seek_and_gain_change(service, tmp_path):
    from playwright.sync_api import sync_playwright

    c, port, _ = service
    sid = c.get("/api/sessions").json()[0]["id"]
    assert c.post(f"/api/sessions/{sid}/viewer", json={"recording": "static_grasps", "t_s": 1.0}).status_code == 200
    base = f"http://127.0.0.1:{port}"
    # without the token neither the page nor its websocket is served
    assert httpx.get(f"{base}/viewer/{sid}/").status_code == 401
    # the dashboard's address takes ?token= once and sets a cookie for the pages — not for the API,
    # which takes the header only (another page cannot ride the cookie into it)
    r = httpx.get(f"{base}/?token=tok3n")
    assert r.status_code == 200 and r.cookies.get("handbench_token") == "tok3n"
    assert httpx.get(f"{base}/", cookies={"handbench_token": "tok3n"}).status_code == 200
    assert httpx.get(f"{base}/api/sessions", cookies={"handbench_token": "tok3n"}).status_code == 401
    assert "handbench_token" not in httpx.get(f"{base}/viewer/nope/?token=tok3n").cookies
    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=CHROMIUM, args=WEBGL_ARGS)
        page = browser.new_page(viewport={"width": 1280, "height": 720})
        sockets = []
        page.on("websocket", lambda ws: sockets.append(ws.url))
        page.goto(f"{base}/viewer/{sid}/?token=tok3n")
        page.get_by_text("Connected").wait_for(timeout=30000)
        assert sockets == [f"ws://127.0.0.1:{port}/viewer/{sid}"]  # via the proxy, not viser's own port
        # viser's own panel (connection, scene tree, dev settings) starts folded away
        assert not page.get_by_role("button", name="Reset View").is_visible()
        canvas = page.locator("canvas").first

        def settled_shot(name):
            time.sleep(1.5)
            shot = canvas.screenshot(path=str(tmp_path / name))
            return np.frombuffer(shot, dtype=np.uint8)

        flat = settled_shot("viewer-flat.png")
        before = c.get(f"/api/sessions/{sid}/viewer/poses").json()
        # seek into the first grasp: every hand's bones move, and the picture with them
        events = c.get(f"/api/sessions/{sid}").json()
        c.patch(f"/api/sessions/{sid}/viewer", json={"t_s": 12.0})
        grasp = settled_shot("viewer-grasp.png")
        after_seek = c.get(f"/api/sessions/{sid}/viewer/poses").json()
        assert all(not np.allclose(before[h]["wxyz"], after_seek[h]["wxyz"]) for h in ("ekf", "madgwick")), events
        assert flat.shape != grasp.shape or np.any(flat != grasp)
        # a gain change re-poses the tuned hand only
        r = c.post(f"/api/sessions/{sid}/retune", json={"filter": "madgwick", "params": {"beta": 3.0, "zeta": 0.5},
                                                     "recording": "static_grasps"})
        assert r.status_code == 200, r.text
        tuned = settled_shot("viewer-tuned.png")
        after_tune = c.get(f"/api/sessions/{sid}/viewer/poses").json()
        assert not np.allclose(after_tune["madgwick"]["wxyz"], after_seek["madgwick"]["wxyz"], atol=1e-6)
        np.testing.assert_allclose(after_tune["ekf"]["wxyz"], after_seek["ekf"]["wxyz"])
        # two more changes at once: the hand is re-posed once the gains rest, with the newest
        def retune_and_settle(*betas):
            for beta in betas:
                r = c.post(f"/api/sessions/{sid}/retune", json={"filter": "madgwick", "params": {"beta": beta, "zeta": 0.5},
                                                             "recording": "static_grasps"})
                assert r.status_code == 200, r.text
            time.sleep(REPOSE_MAX_WAIT_S + 0.5)
            return np.array(c.get(f"/api/sessions/{sid}/viewer/poses").json()["madgwick"]["wxyz"])

        newest = retune_and_settle(1.0, 0.2)
        assert not np.allclose(newest, after_tune["madgwick"]["wxyz"], atol=1e-6)
        assert not np.allclose(retune_and_settle(1.0), newest, atol=1e-6)  # β 1.0 poses it otherwise
        np.testing.assert_array_equal(retune_and_settle(0.2), newest)  # what the pair left: β 0.2's
        assert grasp.shape != tuned.shape or np.any(grasp != tuned)
        browser.close()
    # the websocket refuses a client without the token
    import websockets

    async def refused():
        try:
            async with websockets.connect(f"ws://127.0.0.1:{port}/viewer/{sid}", subprotocols=["viser-v1"]) as w:
                await w.recv()
        except websockets.exceptions.ConnectionClosed as e:
            return e.rcvd.code if e.rcvd else None
        except websockets.exceptions.InvalidStatus as e:
            return e.response.status_code

    assert asyncio.run(refused()) in (1008, 403)
    assert c.delete(f"/api/sessions/{sid}/viewer").status_code == 204
    assert c.get(f"/api/sessions/{sid}/viewer").status_code == 404


def test_replay_is_self_contained():
    m = load_hand_model(0.19)
    t = np.linspace(0.0, 2.0, 41)
    a = np.zeros((41, 20))
    a[:, m.joint_index("I_PIP")] = np.linspace(0.0, 1.5, 41)
    html = replay_html(m, {"ekf": (t, a), "optical": (t, 0.5 * a)}, t_start=0.0, t_end=2.0, fps=10)
    assert "window.__VISER_EMBED_DATA__=" in html and "<script src=\"http" not in html
    with pytest.raises(ValueError, match="t_end"):
        replay_html(m, {"ekf": (t, a)}, t_start=1.0, t_end=1.0)


def test_hands_stand_in_the_plots_order_left_to_right():
    """#35: the 3D hands ran in the reverse order of the plots (VICON, VQF, Madgwick, GN+CF, EKF).
    The camera looks along +x with z up, so the screen's left is +y: the first filter stands at the
    largest y, the optical reference last, one hand's spacing apart."""
    m = load_hand_model(0.19)
    scene = HandScene(m)
    try:
        t = np.linspace(0.0, 1.0, 11)
        a = np.zeros((11, 20))
        scene.set_recording("r", {name: (t, a) for name in ("optical", "vqf", "madgwick", "ekf")})
        ys = [float(scene._handles[n][0].position[1]) for n in ("ekf", "madgwick", "vqf", "optical")]
        assert ys == sorted(ys, reverse=True)
        np.testing.assert_allclose(np.diff(ys), -1.1 * m.hand_length_m, atol=1e-12)
        cam = np.asarray(scene.server.initial_camera.position) - np.asarray(scene.server.initial_camera.look_at)
        left = np.cross([0.0, 0.0, 1.0], -cam)  # up × forward: the screen's left
        assert left[1] / np.linalg.norm(left) > 0.99
    finally:
        scene.stop()
