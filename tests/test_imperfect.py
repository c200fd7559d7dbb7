"""Imperfect glove streams are data (issue #16.3): the sample session's pointing recording with 5 %
of its rows dropped (the case that once gave "exit 1, 189 problems"), timestamps jittered and rows
duplicated, loads, is processed, and gives the clean recording's answer to within a fraction of a
degree; the service shows what was found."""

import io
import shutil
import zipfile

import numpy as np
import pandas as pd
import pytest
from fastapi.testclient import TestClient

from handbench.api.app import SAMPLE_SESSION, create_app
from handbench.api.settings import Settings
from handbench.pipeline import Evaluator


@pytest.fixture(scope="module")
def sessions(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("imperfect")
    clean = tmp / "clean"
    shutil.copytree(SAMPLE_SESSION, clean, ignore=shutil.ignore_patterns("truth"))
    Evaluator(clean)  # fits the calibration once; the copy below reuses it (its calibration recordings are the same)
    lossy = tmp / "lossy"
    shutil.copytree(clean, lossy)
    path = lossy / "glove/circular_pointing.parquet"
    df = pd.read_parquet(path)
    rng = np.random.default_rng(16)
    n = len(df)
    drop = rng.choice(np.arange(1, n - 1), size=n // 20, replace=False)
    df = df.drop(index=df.index[drop])
    df["t_s"] = df["t_s"] + rng.uniform(-5e-4, 5e-4, len(df))
    df = pd.concat([df, df.iloc[rng.choice(len(df), size=25, replace=False)]]).sort_index(kind="stable")
    df.to_parquet(path)
    return clean, lossy, n, np.sort(drop)


def test_a_lossy_stream_gives_the_clean_streams_answer(sessions):
    clean, lossy, n, drop = sessions
    dropped = len(drop)
    rep = Evaluator(lossy).session.recording("circular_pointing").glove.stream
    assert (rep.samples, rep.missing_samples, rep.duplicates) == (n, dropped, 25)
    a = Evaluator(clean).retune("madgwick", {}, "circular_pointing")["metrics"]
    b = Evaluator(lossy).retune("madgwick", {}, "circular_pointing")["metrics"]
    assert np.isfinite(b["pointing_rmse_deg"])
    # 5 % of 200 Hz gyro samples bridged linearly, 5 % of acc/mag corrections skipped
    assert abs(b["pointing_rmse_deg"] - a["pointing_rmse_deg"]) < 0.25, (a["pointing_rmse_deg"], b["pointing_rmse_deg"])


def test_the_service_shows_the_gaps(sessions, tmp_path):
    _, lossy, n, drop = sessions
    dropped, runs = len(drop), 1 + int(np.count_nonzero(np.diff(drop) > 1))
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as z:
        for p in sorted(lossy.rglob("*")):
            if p.is_file() and p.name != "calibration.json":
                z.write(p, f"S/{p.relative_to(lossy)}")
    app = create_app(Settings(data_dir=tmp_path / "data", import_sample=False))
    with TestClient(app, base_url="http://localhost") as c:
        r = c.post("/api/sessions?allow_duplicate=true", files={"file": ("lossy.zip", buf.getvalue(), "application/zip")})
        assert r.status_code == 201, r.text
        rec = next(x for x in r.json()["recordings"] if x["id"] == "circular_pointing")
        assert rec["missing_samples"] == dropped and len(rec["gaps"]) == min(50, runs)
        assert f"{dropped} of {n} samples missing" in rec["imperfect"] and "25 duplicated rows dropped" in rec["imperfect"]
        assert all(0 <= a < b for a, b in rec["gaps"])
        other = next(x for x in r.json()["recordings"] if x["id"] == "static_grasps")
        assert other["missing_samples"] == 0 and other["imperfect"] == "" and other["gaps"] == []


def test_a_sensor_silent_for_a_second_leaves_its_dofs_unmeasured_there(sessions, tmp_path):
    """I_PRX silent for 1 s of the pointing: its gyro is bridged for the filters, but the DoFs it
    measures (index MCP flexion and abduction, PIP) are NaN in that second — the orientation there
    is the gyro's guess — and every other DoF is as it was."""
    clean, _, n, _ = sessions
    silent = tmp_path / "silent"
    shutil.copytree(clean, silent)
    path = silent / "glove/circular_pointing.parquet"
    df = pd.read_parquet(path)
    cols = [c for c in df.columns if c.startswith("I_PRX_")]
    df[cols] = df[cols].astype("float64")
    df.loc[1000:1199, cols] = np.nan  # 200 samples at 200 Hz
    df.to_parquet(path)
    a, b = Evaluator(clean), Evaluator(silent)
    from handbench.filters import make_params

    p = make_params("madgwick")
    qa, qb = a.imu_angles("madgwick", p, "circular_pointing"), b.imu_angles("madgwick", p, "circular_pointing")
    names = b.model.joint_names
    blind = [names.index(d) for d in ("I_MCP_flex", "I_MCP_abd", "I_PIP")]
    assert np.isnan(qb[1000:1200, blind]).all() and np.isfinite(qb[:1000, blind]).all()
    assert np.isfinite(qb[1200:, blind]).all()
    others = [j for j in range(len(names)) if j not in blind]
    np.testing.assert_array_equal(qb[:, others], qa[:, others])
    m = b.retune("madgwick", {}, "circular_pointing")["metrics"]
    assert np.isfinite(m["pointing_rmse_deg"])
