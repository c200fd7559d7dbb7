"""Latest wins: a tune request whose client hangs up while it waits for a filter thread (the
dashboard aborts a slider's stale requests) gives its turn up — its filter never runs — and the
next request is answered as usual.  A real uvicorn server (in a thread, so the test can look at
the evaluator's cache) and real sockets."""

import threading
import time

import httpx
import pytest
import uvicorn
from test_api import zip_of
from test_api_crash import free_port

from handbench import runner
from handbench.api.app import SAMPLE_SESSION, create_app
from handbench.api.settings import Settings
from handbench.filters import make_params


@pytest.fixture
def served(tmp_path):
    app = create_app(Settings(data_dir=tmp_path / "data", import_sample=False))
    port = free_port()
    server = uvicorn.Server(uvicorn.Config(app, host="127.0.0.1", port=port, log_level="warning"))
    th = threading.Thread(target=server.run, daemon=True)
    th.start()
    t0 = time.time()
    while not server.started:
        assert time.time() - t0 < 30 and th.is_alive(), "the server did not start"
        time.sleep(0.05)
    yield app, f"http://127.0.0.1:{port}"
    server.should_exit = True
    th.join(timeout=20)


def test_a_tune_request_whose_client_left_is_not_computed(served):
    app, base = served
    sid = httpx.post(f"{base}/api/sessions?allow_duplicate=true", files={"file": ("S01.zip", zip_of(SAMPLE_SESSION), "application/zip")},
                     timeout=120).json()["id"]
    rec = "circular_pointing"
    url = f"{base}/api/sessions/{sid}/retune"
    assert httpx.post(url, json={"filter": "madgwick", "params": {"beta": 0.05}, "recording": rec},
                      timeout=120).status_code == 200  # evaluator, calibration and kernels ready
    ev = app.state.jobs.evaluator(sid)
    stale, fresh = make_params("madgwick", {"beta": 0.07}), make_params("madgwick", {"beta": 0.09})

    gate = threading.Event()
    busy = [runner._pool().submit(gate.wait) for _ in range(2)]  # both filter threads taken
    try:
        with pytest.raises(httpx.ReadTimeout):  # the client gives up while the request is queued
            httpx.post(url, json={"filter": "madgwick", "params": {"beta": 0.07}, "recording": rec}, timeout=0.5)
        time.sleep(0.3)  # the server notices the hang-up (it looks every 50 ms)
    finally:
        gate.set()
    for f in busy:
        f.result(timeout=10)
    r = httpx.post(url, json={"filter": "madgwick", "params": {"beta": 0.09}, "recording": rec}, timeout=120)
    assert r.status_code == 200 and r.json()["params"]["beta"] == 0.09
    assert ("madgwick", fresh, rec) in ev._tuned  # its answer is kept (its angles are not: streamed, at some samples)
    assert all(("madgwick", stale, rec) not in kept for kept in (ev._tuned, ev._angles, ev._orient))  # never ran
