"""The report's 3D replay: the first subject's example recording replayed with one hand per
algorithm and the optical reference (viser's scene serialiser, serialised once; self-contained)."""

from __future__ import annotations

import numpy as np

__all__ = ["study_replay"]


def study_replay(study: dict, *, kind: str = "circular_pointing", seconds: float = 20.0,
                 fps: float = 10.0) -> str:
    """HTML of the replay of the first ``seconds`` of the first subject's first recording of
    ``kind`` (from the study's example traces, keyed by recording id)."""
    from handbench.model.hand import load_hand_model
    from handbench.optical.angles import on_model_dofs
    from handbench.viewer.scene import replay_html

    ex = study.get("example_traces") or {}
    ids = {a: next((rid for rid, v in per_rec.items() if v.get("kind") == kind), None) for a, per_rec in ex.items()}
    if not ex or None in ids.values():
        raise ValueError(f"the study has no example traces of a {kind} recording for every algorithm")
    model = load_hand_model(study["per_subject"][0]["hand_length_m"])
    names = model.joint_names
    tracks = {}
    first = None
    for algo, per_rec in ex.items():
        tr = per_rec[ids[algo]]
        t = np.asarray(tr["t_s"], dtype=np.float64)
        cols = [tr["dofs"].index(n) for n in names]
        tracks[algo] = (t, np.radians(np.asarray(tr["imu_deg"], dtype=np.float64)[:, cols]))
        first = first or tr
    if "optical_deg" in first:
        opt = np.radians(np.asarray(first["optical_deg"], dtype=np.float64))
        tracks["optical"] = (np.asarray(first["t_s"], dtype=np.float64),
                             on_model_dofs(opt, first["optical_dofs"], names))
    t0 = float(np.asarray(first["t_s"])[0])
    t1 = min(float(np.asarray(first["t_s"])[-1]), t0 + seconds)
    return replay_html(model, tracks, t_start=t0, t_end=t1, fps=fps)
