"""Load (issue #20): ten clients tune for ``HANDBENCH_LOAD_S`` seconds (20 in CI; the issue's 60 with
``HANDBENCH_LOAD_S=60``) while another uploads sessions, starts runs on them and deletes them with
the run in flight, and a third runs a study — against a real server process.  No request fails, no
tune answer is for other gains than its request's (no stale results), every deleted session's run
and result are gone, the study finishes, and the server's memory stays bounded (the tune cache and
the viewers are capped: memory in the last third of the run does not grow past the first two
thirds' peak by more than the size of a few cached runs)."""

import os
import threading
import time
from pathlib import Path

import httpx
import numpy as np
import pytest
from test_api import zip_of
from test_api_crash import Server
from test_faults import stored_state, wait_status

from handbench.simulate.session import simulate_study

SECONDS = float(os.environ.get("HANDBENCH_LOAD_S", "20"))


def rss_mb(pid: int) -> float:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    return float("nan")


@pytest.fixture(scope="module")
def subjects(tmp_path_factory):
    return simulate_study(tmp_path_factory.mktemp("sim"), 3, 29, "short", workers=2)


def test_ten_tuners_with_uploads_deletes_and_a_study(tmp_path, subjects):
    data = tmp_path / "data"
    srv = Server(data).start()
    errors: list[str] = []
    counts = {"tune": 0, "churn": 0}
    stop = threading.Event()
    try:
        with httpx.Client(base_url=srv.url(""), timeout=120) as c:
            sample = c.get("/api/sessions").json()[0]["id"]
            first = c.get(f"/api/sessions/{sample}/runs").json()[0]["id"]  # the sample, processed on start
            assert wait_status(c, f"/api/runs/{first}") == "done"
            ids = [c.post("/api/sessions?allow_duplicate=true", files={"file": (f"{p.name}.zip", zip_of(p), "application/zip")}).json()["id"]
                   for p in subjects]
        churn_zip = zip_of(subjects[0])

        def tuner(k: int):
            rng = np.random.default_rng(k)
            with httpx.Client(base_url=srv.url(""), timeout=120) as c:
                done = 0
                while not stop.is_set() or done < 1:  # each tuner tunes at least once, however slow the machine
                    done += 1
                    f, gain = ("madgwick", "beta") if rng.random() < 0.7 else ("gncf", "alpha")
                    v = round(float(rng.uniform(0.01, 0.3) if f == "madgwick" else rng.uniform(0.5, 0.99)), 6)
                    rec = "circular_pointing" if rng.random() < 0.5 else "static_grasps"
                    r = c.post(f"/api/sessions/{sample}/retune", json={"filter": f, "params": {gain: v}, "recording": rec})
                    if r.status_code != 200:
                        errors.append(f"tune {r.status_code}: {r.text[:200]}")
                        if stop.is_set():
                            break
                    elif r.json()["params"][gain] != v:
                        errors.append(f"stale: asked {gain}={v}, answered {r.json()['params'][gain]}")
                    else:
                        counts["tune"] += 1

        def churn():
            with httpx.Client(base_url=srv.url(""), timeout=120) as c:
                # two cycles at least, however slow the machine (the test checks what happens, not how often)
                while not stop.is_set() or counts["churn"] < 2:
                    r = c.post("/api/sessions?allow_duplicate=true", files={"file": ("churn.zip", churn_zip, "application/zip")})
                    if r.status_code != 201:
                        errors.append(f"upload {r.status_code}: {r.text[:200]}")
                        if stop.is_set():
                            break  # failing: the test fails on the error, it does not wait for two cycles
                        continue
                    sid = r.json()["id"]
                    run = c.post(f"/api/sessions/{sid}/runs", json={"filters": ["madgwick", "ekf"]})
                    time.sleep(0.3)  # the run is in flight
                    d = c.delete(f"/api/sessions/{sid}")
                    gone = c.get(f"/api/runs/{run.json()['id']}").status_code if run.status_code == 202 else None
                    if run.status_code != 202 or d.status_code != 204 or gone != 404:
                        errors.append(f"churn: run {run.status_code}, delete {d.status_code}, run after {gone}")
                    counts["churn"] += 1

        study_state = {}

        def study():
            with httpx.Client(base_url=srv.url(""), timeout=120) as c:
                r = c.post("/api/studies", json={"name": "load", "session_ids": ids, "filters": ["madgwick", "gncf"]})
                study_state["status"] = wait_status(c, f"/api/studies/{r.json()['id']}", timeout=SECONDS + 300)

        memory = []
        threads = [threading.Thread(target=tuner, args=(k,)) for k in range(10)]
        threads += [threading.Thread(target=churn), threading.Thread(target=study)]
        for t in threads:
            t.start()
        t0 = time.time()
        while time.time() - t0 < SECONDS:
            memory.append(rss_mb(srv.proc.pid))
            time.sleep(0.5)
        stop.set()
        for t in threads:
            t.join(timeout=SECONDS + 360)
        assert errors == [], errors[:10]
        # what ran is the workload's minimum, not a throughput (#35: a throughput asserted here failed
        # on a loaded machine; bench/api.py measures it)
        assert counts["tune"] >= 10 and counts["churn"] >= 2, counts
        assert study_state.get("status") == "done"
        n = len(memory)
        early, late = max(memory[: 2 * n // 3]), max(memory[2 * n // 3:])
        print(f"load {SECONDS:.0f} s: {counts['tune']} tune calls, {counts['churn']} upload-run-delete cycles; "
              f"server RSS peak {early:.0f} MB (first two thirds), {late:.0f} MB (last third)")
        # a cached tune result is ≈ 15 MB (pipeline._TUNE_KEEP of them per session)
        assert late <= early + 8 * 15, (early, late)
        with httpx.Client(base_url=srv.url(""), timeout=120) as c:
            state = stored_state(data, c)
            assert set(state) == {sample, *ids}  # every churned session is gone, folder and row
            runs = {r["id"] for s in state for r in c.get(f"/api/sessions/{s}/runs").json()}
        results = {p.stem for p in (data / "results").glob("*.json") if not p.name.startswith(("study-", "optim"))}
        assert results <= runs  # no result left of a deleted session's run
    finally:
        stop.set()
        srv.stop()
