"""Faults (issue #20): a real server killed with SIGKILL at random points of uploads, runs, studies,
gain optimisations and deletes, 20 times; and a full disk during an upload.  After every restart:
every stored session byte-identical, no half session, interrupted jobs marked and re-runnable, the
database's integrity check clean, the temporary folder empty, and no worker process of the killed
service left alive."""

import os
import sqlite3
import subprocess
import time
from pathlib import Path

import httpx
import numpy as np
import pytest
from test_api import zip_of
from test_api_crash import Server, partial_upload, tree_digest

from handbench.api.app import SAMPLE_SESSION
from handbench.simulate.session import simulate_study


def children(pid: int) -> list[int]:
    """Every live descendant of ``pid`` (from /proc)."""
    parent = {}
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                fields = (d / "stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if fields[0] != "Z":
                parent[int(d.name)] = int(fields[1])
    out, frontier = [], [pid]
    while frontier:
        p = frontier.pop()
        kids = [c for c, pp in parent.items() if pp == p]
        out += kids
        frontier += kids
    return out


def alive(pid: int) -> bool:
    try:
        return (Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]) != "Z"
    except OSError:
        return False


def stored_state(data: Path, client: httpx.Client) -> dict[str, dict[str, str]]:
    """Each stored session's files (without calibration.json, which processing derives and
    replaces atomically), checked against the database: no folder without a row and no row without
    its folder and manifest."""
    rows = {s["id"] for s in client.get("/api/sessions").json()}
    folders = {p.name for p in (data / "sessions").iterdir()}
    assert rows == folders, (rows, folders)
    out = {}
    for sid in rows:
        assert (data / "sessions" / sid / "session.json").is_file()
        out[sid] = {k: v for k, v in tree_digest(data / "sessions" / sid).items() if k != "calibration.json"}
    return out


def wait_status(client, url, until=("done", "failed", "cancelled"), timeout=300):
    t0 = time.time()
    while (st := client.get(url).json()["status"]) not in until:
        assert time.time() - t0 < timeout, (url, st)
        time.sleep(0.2)
    return st


@pytest.fixture(scope="module")
def subjects(tmp_path_factory):
    return simulate_study(tmp_path_factory.mktemp("sim"), 3, 17, "short", workers=2)


def test_twenty_kills_at_random_points_lose_nothing(tmp_path, subjects):
    rng = np.random.default_rng(20)
    data = tmp_path / "data"
    srv = Server(data).start()
    c = httpx.Client(base_url=srv.url(""), timeout=120)
    try:
        sample_id = c.get("/api/sessions").json()[0]["id"]
        ids = [c.post("/api/sessions?allow_duplicate=true", files={"file": (f"{p.name}.zip", zip_of(p), "application/zip")}).json()["id"]
               for p in subjects]
        study = {"name": "kill", "session_ids": ids, "filters": ["madgwick", "gncf"]}
        stid = c.post("/api/studies", json=study).json()["id"]
        assert wait_status(c, f"/api/studies/{stid}") == "done"
        body = zip_of(SAMPLE_SESSION)
        actions = ["partial upload", "upload", "run", "study", "optimisation", "delete during a run", "upload"]
        kills = []
        for i in range(20):
            action = actions[i % len(actions)]
            before = stored_state(data, c)
            sock = None
            if action == "partial upload":
                sock = partial_upload(srv.port, body, float(rng.uniform(0.05, 0.95)))
            elif action == "upload":
                sock = partial_upload(srv.port, body, 1.0)
            elif action == "run":
                c.post(f"/api/sessions/{rng.choice([sample_id, *ids])}/runs", json={"filters": ["madgwick", "ekf"]})
            elif action == "study":
                c.post("/api/studies", json=study)
            elif action == "optimisation":
                r = c.post(f"/api/studies/{stid}/optimisations",
                           json={"filters": ["madgwick"], "grids": {"madgwick": {"beta": [0.02, 0.04, 0.08, 0.16]}}})
                assert r.status_code in (202, 409), r.text
            elif action == "delete during a run":
                victim = c.post("/api/sessions?allow_duplicate=true", files={"file": ("v.zip", zip_of(subjects[0]), "application/zip")})
                if victim.status_code == 201:
                    vid = victim.json()["id"]
                    before = stored_state(data, c)
                    c.post(f"/api/sessions/{vid}/runs", json={"filters": ["madgwick"]})
                    c.delete(f"/api/sessions/{vid}")
                    before.pop(vid, None)
            time.sleep(float(rng.uniform(0.05, 2.5)))
            workers = children(srv.proc.pid)
            srv.kill()
            if sock is not None:
                sock.close()
            kills.append((action, len(workers)))
            # the killed service's worker processes die with it: a running one notices within half a
            # second; one still starting (a spawned interpreter importing numba and the numerical
            # core: seconds, tens of them on a loaded machine) checks first thing once it has
            t0 = time.time()
            while any(alive(p) for p in workers) and time.time() - t0 < 90:
                time.sleep(0.1)
            assert not any(alive(p) for p in workers), (action, [p for p in workers if alive(p)])
            srv.start()
            after = stored_state(data, c)
            # every session stored before is there, byte for byte; an upload is there whole or not at all
            assert {k: after[k] for k in before} == before, action
            assert all(after[k] for k in set(after) - set(before))
            assert not any((data / "tmp").iterdir())
            db = sqlite3.connect(f"file:{data / 'handbench.sqlite3'}?mode=ro", uri=True)
            assert db.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
            for table in ("runs", "studies", "optimisations"):
                assert db.execute(f"SELECT COUNT(*) FROM {table} WHERE status IN ('queued','running')").fetchone()[0] == 0
            orphans = db.execute("SELECT COUNT(*) FROM runs WHERE session_id NOT IN (SELECT id FROM sessions)").fetchone()
            assert orphans[0] == 0
            db.close()
        assert len(kills) == 20 and sum(n for _, n in kills) > 0  # some kills hit worker processes
        # interrupted jobs say so and can be run again
        runs = [r for s in c.get("/api/sessions").json() for r in c.get(f"/api/sessions/{s['id']}/runs").json()]
        assert any(r["status"] == "failed" and "interrupted" in r["error"] for r in runs)
        rid = c.post(f"/api/sessions/{sample_id}/runs", json={"filters": ["madgwick"]}).json()["id"]
        assert wait_status(c, f"/api/runs/{rid}") == "done"
        again = c.post("/api/studies", json=study).json()["id"]
        assert wait_status(c, f"/api/studies/{again}") == "done"
        for f in (data / "results").iterdir():  # no result without its job
            assert not f.name.endswith(".tmp")
    finally:
        c.close()
        srv.stop()


def test_a_full_disk_during_an_upload_is_a_clear_error_and_leaves_nothing_half_written(tmp_path):
    """The data folder on a 30 MB tmpfs (or, where mounting is not allowed, the service under a
    15 MB file-size limit): the sample session's upload needs more."""
    data = tmp_path / "data"
    data.mkdir()
    mounted = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=30m", "tmpfs", str(data)],
                             capture_output=True).returncode == 0
    srv = Server(data)
    if not mounted:
        import resource

        srv.preexec = lambda: resource.setrlimit(resource.RLIMIT_FSIZE, (15 * 1024**2, 15 * 1024**2))
    try:
        srv.start()
        c = httpx.Client(base_url=srv.url(""), timeout=120)
        sid = c.get("/api/sessions").json()[0]["id"]  # the sample, imported on first start
        before = stored_state(data, c)
        big = zip_of(SAMPLE_SESSION)
        r = c.post("/api/sessions?allow_duplicate=true", files={"file": ("S01.zip", big + b"\0" * (8 * 1024**2), "application/zip")})
        assert r.status_code == 507 and r.json()["code"] == "disk_full", r.text
        assert "disk is full" in r.json()["message"] and str(data) not in r.text
        assert stored_state(data, c) == before and not any((data / "tmp").iterdir())
        assert c.get(f"/api/sessions/{sid}").status_code == 200 and c.get("/api/health").status_code == 200
        c.close()
    finally:
        srv.stop()
        if mounted:  # the service's C3D readers may still be finishing for a moment
            t0 = time.time()
            while subprocess.run(["umount", str(data)], capture_output=True).returncode != 0 and time.time() - t0 < 20:
                time.sleep(0.5)
            if os.path.ismount(data):
                subprocess.run(["umount", "-l", str(data)], check=False)
    assert not os.path.ismount(data)


def test_tuning_a_session_while_it_is_deleted_answers_404_not_500(tmp_path):
    """Tune calls in flight on a session being deleted (and its viewer open): each answers 200 (it
    finished first), 404 or 409 — never a server error — and the session is gone, folder and row."""
    import threading

    srv = Server(tmp_path / "data").start()
    try:
        with httpx.Client(base_url=srv.url(""), timeout=120) as c:
            r = c.post("/api/sessions?allow_duplicate=true", files={"file": ("S01.zip", zip_of(SAMPLE_SESSION), "application/zip")})
            sid = r.json()["id"]
            body = {"filter": "madgwick", "params": {"beta": 0.05}, "recording": "circular_pointing"}
            assert c.post(f"/api/sessions/{sid}/retune", json=body).status_code == 200  # warm: calibrated, compiled
            assert c.post(f"/api/sessions/{sid}/viewer", json={"recording": "circular_pointing"}).status_code == 200
        statuses: list[int] = []

        def tuner(k: int):
            with httpx.Client(base_url=srv.url(""), timeout=120) as c:
                for i in range(30):
                    b = dict(body, params={"beta": 0.01 + 0.001 * (30 * k + i)})
                    statuses.append(c.post(f"/api/sessions/{sid}/retune", json=b).status_code)

        threads = [threading.Thread(target=tuner, args=(k,)) for k in range(4)]
        for t in threads:
            t.start()
        time.sleep(0.5)
        with httpx.Client(base_url=srv.url(""), timeout=120) as c:
            assert c.delete(f"/api/sessions/{sid}").status_code == 204
            for t in threads:
                t.join(timeout=120)
            assert set(statuses) <= {200, 404, 409}, sorted(set(statuses))
            assert 404 in statuses  # some calls came after the delete
            assert c.get(f"/api/sessions/{sid}").status_code == 404
            assert not (tmp_path / "data" / "sessions" / sid).exists()
            assert c.get("/api/health").status_code == 200
    finally:
        srv.stop()
