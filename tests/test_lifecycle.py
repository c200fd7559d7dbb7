"""A session's life against requests racing it (a lifecycle audit's findings): a delete while
something is made for the session leaves nothing behind, two deletes or a late request are 404s
and not server errors, two uploads of one content store one, and the server's paths never reach
a client.  Each race is made deterministic by holding one side at the point where it raced."""

import threading

import pytest
from fastapi.testclient import TestClient

from handbench.api.app import SAMPLE_SESSION, create_app
from handbench.api.errors import ApiError
from handbench.api.jobs import Jobs, _failed, scrubbed
from handbench.api.routes.sessions import import_session
from handbench.api.settings import Settings
from handbench.api.storage import Store
from handbench.pipeline import Cancelled


@pytest.fixture()
def store(tmp_path):
    return Store(tmp_path / "data")


def test_two_deletes_and_a_run_after_the_delete(store):
    sid = import_session(store, SAMPLE_SESSION)
    assert store.add_run(sid, {"filters": []}) is not None
    store.delete_session(sid)
    store.delete_session(sid)  # the second finds the folder gone: no error (it raised FileNotFoundError)
    assert store.session(sid) is None and not store.session_dir(sid).exists()
    assert store.add_run(sid, {"filters": []}) is None  # no run without its session
    assert store.runs(sid) == []
    assert not list((store.root / "tmp").iterdir())


def test_an_evaluator_being_made_when_its_session_is_deleted_is_not_kept(store, monkeypatch):
    """The audit: +77 MB per session deleted while its first tune call made its evaluator."""
    import handbench.api.jobs as jobs_module

    sid = import_session(store, SAMPLE_SESSION)
    jobs = Jobs(store)
    making, release = threading.Event(), threading.Event()
    real = jobs_module.Evaluator

    def slow(*a, **kw):
        making.set()
        assert release.wait(30)
        return real(*a, **kw)

    monkeypatch.setattr(jobs_module, "Evaluator", slow)
    got = []
    maker = threading.Thread(target=lambda: got.append(jobs.evaluator(sid)))
    maker.start()
    assert making.wait(30)
    forgetting = threading.Thread(target=jobs.forget, args=(sid,))
    forgetting.start()
    forgetting.join(0.2)
    assert forgetting.is_alive()  # it waits for the evaluator being made …
    release.set()
    maker.join(30)
    forgetting.join(30)
    assert len(got) == 1 and jobs._evaluators == {}  # … and drops it: nothing outlives the session
    with pytest.raises(FileNotFoundError):
        jobs.evaluator(sid)
    assert jobs.start(sid, {"filters": ["madgwick"], "overrides": {}, "method": "anatomical"}) is None


def test_a_viewer_opened_as_its_session_is_deleted_is_closed(tmp_path, monkeypatch):
    """The audit: viser servers left listening for deleted sessions (each counting against the
    four kept open, holding the subject's data)."""
    import handbench.api.viewers as viewers_module

    app = create_app(Settings(data_dir=tmp_path / "data", import_sample=False))
    with TestClient(app, base_url="http://localhost") as c:
        sid = import_session(app.state.store, SAMPLE_SESSION)
        real = viewers_module.HandScene

        def scene_then_delete(model):  # the delete lands just after the scene is made
            scene = real(model)
            app.state.jobs.forget(sid)
            app.state.viewers.close(sid)
            return scene

        monkeypatch.setattr(viewers_module, "HandScene", scene_then_delete)
        r = c.post(f"/api/sessions/{sid}/viewer", json={"recording": "circular_pointing"})
        assert r.status_code == 404 and r.json()["code"] == "not_found", r.text
        assert app.state.viewers.get(sid) is None
        # and once gone, no viewer is made at all
        monkeypatch.setattr(viewers_module, "HandScene", real)
        assert c.post(f"/api/sessions/{sid}/viewer", json={"recording": "circular_pointing"}).status_code == 404
        assert app.state.viewers.get(sid) is None


def test_requests_whose_session_or_run_vanishes_between_two_reads_are_404(tmp_path, monkeypatch):
    app = create_app(Settings(data_dir=tmp_path / "data", import_sample=False))
    with TestClient(app, base_url="http://localhost") as c:
        store = app.state.store
        sid = import_session(store, SAMPLE_SESSION)
        monkeypatch.setattr(store, "add_run", lambda *a: None)  # deleted between the check and the insert
        r = c.post(f"/api/sessions/{sid}/runs", json={})
        assert r.status_code == 404 and r.json()["field"] == "session_id", r.text
        monkeypatch.undo()
        real_update = store.update_session

        def rename_then_gone(s, **fields):
            real_update(s, **fields)
            store.delete_session(s)

        monkeypatch.setattr(store, "update_session", rename_then_gone)
        r = c.patch(f"/api/sessions/{sid}", json={"name": "x"})
        assert r.status_code == 404, r.text


def test_two_uploads_of_one_content_at_once_store_one(store, monkeypatch):
    import handbench.api.routes.sessions as sessions_module

    checked = threading.Barrier(3, timeout=30)
    real = store.session_with_content

    def check_together(h):  # all three at the check at once: before, each found no twin and stored
        found = real(h)
        if found is None:
            try:
                checked.wait(0.5)
            except threading.BrokenBarrierError:
                pass
        return found

    monkeypatch.setattr(store, "session_with_content", check_together)
    out = []

    def one():
        try:
            out.append(import_session(store, SAMPLE_SESSION, allow_duplicate=False))
        except ApiError as e:
            out.append(e.status)

    threads = [threading.Thread(target=one) for _ in range(3)]
    [t.start() for t in threads]
    [t.join(120) for t in threads]
    assert out.count(409) == 2 and len(store.sessions()) == 1, out
    assert sessions_module._ADDING.acquire(blocking=False)
    sessions_module._ADDING.release()


def test_the_servers_paths_are_scrubbed_from_what_jobs_report(tmp_path):
    root = tmp_path / "data"
    text = f"invalid session: {root}/sessions/356b0c1d2e3f: path: no such file or folder; see {root}/tmp/x"
    assert scrubbed(text, root) == "invalid session: session 356b0c1d2e3f: path: no such file or folder; see <data>/tmp/x"
    seen = {}
    _failed(lambda **f: seen.update(f), ValueError(text), root)
    assert seen["status"] == "failed" and str(root) not in seen["error"] and "session 356b0c1d2e3f" in seen["error"]


def test_a_tune_call_whose_client_has_gone_does_no_work():
    """The audit: 40 hung-up tune calls right after an upload each made the recording's inputs
    (calibration, optical reference, clock), and the first real answer took 8 s instead of 1."""
    from handbench.pipeline import Evaluator

    ev = Evaluator(SAMPLE_SESSION)
    with pytest.raises(Cancelled):
        ev.retune("madgwick", {"beta": 0.05}, "circular_pointing", cancelled=lambda: True)
    assert ev._grids == {} and ev._optical == {}


def test_at_most_two_sessions_are_read_at_once(store, monkeypatch):
    """Reading a session may take a few GB (its tables' values bounded one table at a time): a
    third upload waits for one of two being read."""
    import handbench.api.routes.sessions as sessions_module

    inside, release = [], threading.Event()
    lock = threading.Lock()
    real = sessions_module.load_session

    def held(root):
        with lock:
            inside.append(1)
        assert release.wait(60)
        s = real(root)
        with lock:
            inside.append(-1)
        return s

    monkeypatch.setattr(sessions_module, "load_session", held)
    threads = [threading.Thread(target=import_session, args=(store, SAMPLE_SESSION)) for _ in range(3)]
    [t.start() for t in threads]
    for _ in range(100):
        if len(inside) >= 2:
            break
        threading.Event().wait(0.05)
    threading.Event().wait(0.3)
    assert len(inside) == 2  # the third waits
    release.set()
    [t.join(120) for t in threads]
    assert sum(inside) == 0 and len(inside) == 6 and len(store.sessions()) == 3


def test_the_service_keeps_the_most_recently_used_evaluators_only(tmp_path):
    """#33.2: an evaluator (a session's cached intermediate results) was made per session and
    method and dropped only on delete, so the memory grew with every session opened.  At most
    ``max_evaluators`` are kept, the least recently used dropped first; one dropped while in use
    keeps working, and asking again makes a fresh one."""
    store = Store(tmp_path / "data")
    sids = [import_session(store, SAMPLE_SESSION) for _ in range(3)]
    jobs = Jobs(store, max_evaluators=2)
    a = jobs.evaluator(sids[0])
    b = jobs.evaluator(sids[1])
    assert jobs.evaluator(sids[0]) is a  # used again: now the most recent
    c = jobs.evaluator(sids[2])
    assert list(jobs._evaluators) == [f"{sids[0]}:anatomical", f"{sids[2]}:anatomical"]
    assert jobs.evaluator(sids[1]) is not b  # dropped (least recently used), made afresh
    assert list(jobs._evaluators) == [f"{sids[2]}:anatomical", f"{sids[1]}:anatomical"]
    assert a.session.subject_id == "S01" and c.glove("static_grasps") is not None  # still usable
