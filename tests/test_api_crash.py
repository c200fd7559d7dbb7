"""A real server process killed (SIGKILL) in the middle of an upload and of a run: on restart every
stored session is intact, nothing half-uploaded appears, and the interrupted run is failed and can
be started again."""

import hashlib
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import httpx
import pytest
from test_api import zip_of

from handbench.api.app import SAMPLE_SESSION


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Server:
    def __init__(self, data_dir: Path):
        self.data_dir = data_dir
        self.port = free_port()
        self.proc = None
        self.preexec = None  # run in the server's process before it starts (a resource limit)

    def start(self):
        self.proc = subprocess.Popen([sys.executable, "-m", "handbench.cli", "serve", "--port", str(self.port),
                                      "--data-dir", str(self.data_dir)], stdout=subprocess.DEVNULL,
                                     stderr=subprocess.DEVNULL, preexec_fn=self.preexec)
        t0 = time.time()
        while time.time() - t0 < 60:
            try:
                if httpx.get(self.url("/api/health"), timeout=1).status_code == 200:
                    return self
            except httpx.HTTPError:
                time.sleep(0.1)
        raise AssertionError("server did not start")

    def url(self, path: str) -> str:
        return f"http://127.0.0.1:{self.port}{path}"

    def kill(self):
        self.proc.send_signal(signal.SIGKILL)
        self.proc.wait(timeout=10)

    def stop(self):
        if self.proc and self.proc.poll() is None:
            self.proc.terminate()
            self.proc.wait(timeout=20)


def tree_digest(folder: Path) -> dict[str, str]:
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file()}


def partial_upload(port: int, body: bytes, fraction: float) -> socket.socket:
    """Start a multipart upload of ``body`` as ``file`` and send only ``fraction`` of it."""
    boundary = "handbenchcrashtest"
    head = (f"--{boundary}\r\nContent-Disposition: form-data; name=\"file\"; filename=\"S01.zip\"\r\n"
            f"Content-Type: application/zip\r\n\r\n").encode()
    tail = f"\r\n--{boundary}--\r\n".encode()
    payload = head + body + tail
    s = socket.create_connection(("127.0.0.1", port))
    s.sendall((f"POST /api/sessions HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Length: {len(payload)}\r\n"
               f"Content-Type: multipart/form-data; boundary={boundary}\r\n\r\n").encode())
    s.sendall(payload[:int(fraction * len(payload))])
    return s


@pytest.fixture
def server(tmp_path):
    srv = Server(tmp_path / "data").start()
    yield srv
    srv.stop()


def test_kill_mid_upload_and_mid_run_loses_nothing(server):
    sessions = httpx.get(server.url("/api/sessions")).json()
    assert len(sessions) == 1  # the bundled sample, imported on first start
    sid = sessions[0]["id"]
    stored = server.data_dir / "sessions" / sid
    before = tree_digest(stored)
    body = zip_of(SAMPLE_SESSION)

    # 1. killed while the body is arriving
    sock = partial_upload(server.port, body, 0.5)
    time.sleep(0.5)
    server.kill()
    sock.close()
    server.start()
    assert [s["id"] for s in httpx.get(server.url("/api/sessions")).json()] == [sid]
    assert tree_digest(stored) == before
    assert not any((server.data_dir / "tmp").iterdir())  # the half upload is gone

    # 2. killed while the complete upload is being validated and stored
    sock = partial_upload(server.port, body, 1.0)
    time.sleep(0.3)
    server.kill()
    sock.close()
    server.start()
    after = httpx.get(server.url("/api/sessions")).json()
    assert sid in [s["id"] for s in after]
    for s in after:  # either the new session is there whole, or not at all
        assert httpx.get(server.url(f"/api/sessions/{s['id']}")).status_code == 200
        assert (server.data_dir / "sessions" / s["id"] / "session.json").is_file()
    assert sorted(p.name for p in (server.data_dir / "sessions").iterdir()) == sorted(s["id"] for s in after)
    assert tree_digest(stored) == before

    # 3. killed during a run: failed on restart, and it can be run again
    rid = httpx.post(server.url(f"/api/sessions/{sid}/runs"), json={"filters": ["ekf"]}).json()["id"]
    t0 = time.time()
    while httpx.get(server.url(f"/api/runs/{rid}")).json()["status"] == "queued" and time.time() - t0 < 10:
        time.sleep(0.05)
    server.kill()
    server.start()
    run = httpx.get(server.url(f"/api/runs/{rid}")).json()
    assert run["status"] == "failed" and "interrupted" in run["error"]
    assert tree_digest(stored) == before
    rid2 = httpx.post(server.url(f"/api/sessions/{sid}/runs"), json={"filters": ["madgwick"]}).json()["id"]
    t0 = time.time()
    while (st := httpx.get(server.url(f"/api/runs/{rid2}")).json()["status"]) in ("queued", "running"):
        assert time.time() - t0 < 120
        time.sleep(0.2)
    assert st == "done"
    # a clean upload still works after all that
    r = httpx.post(server.url("/api/sessions?allow_duplicate=true"), files={"file": ("S01.zip", body, "application/zip")}, timeout=120)
    assert r.status_code == 201, r.text
