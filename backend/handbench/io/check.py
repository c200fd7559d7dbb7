"""What ``handbench check`` reports about a session: :func:`check_session` (one JSON-able
document, valid or with every problem) and :func:`check_lines` (its text).  Shared by the CLI
and the service's import step."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

__all__ = ["check_lines", "check_session", "gap_stats", "summarise"]


def gap_stats(points_m) -> tuple[int, int, float]:
    """Number of marker gaps, how many are longer than 20 frames, fraction of missing samples."""
    miss = np.any(np.isnan(points_m), axis=-1)  # (F, markers)
    d = np.diff(np.vstack([np.zeros((1, miss.shape[1]), bool), miss, np.zeros((1, miss.shape[1]), bool)]).astype(np.int8), axis=0)
    starts = np.argwhere(d == 1)
    ends = np.argwhere(d == -1)
    lengths = ends[:, 0] - starts[:, 0]
    return int(lengths.size), int(np.sum(lengths > 20)), float(miss.mean())


def summarise(session) -> dict:
    """A loaded session's check document (``valid: True``)."""
    recs = []
    for r in session.recordings:
        g = r.glove
        entry = {"id": r.id, "kind": r.kind, "duration_s": round(g.duration_s, 3), "events": len(r.events),
                 "gyr_rate_hz": g.gyr_rate_hz, "acc_rate_hz": g.acc_rate_hz, "glove": r.glove_file}
        if g.stream is not None:
            entry["stream"] = dataclasses.asdict(g.stream)
            entry["stream"]["imperfect"] = g.stream.summary()
        if r.vicon is not None:
            n_gaps, n_long, frac = gap_stats(r.vicon.points_m)
            entry["vicon"] = {"file": r.vicon_file, "markers": len(r.vicon.labels), "rate_hz": r.vicon.rate_hz,
                              "frames": int(r.vicon.points_m.shape[0]), "gaps": n_gaps,
                              "gaps_over_20_frames": n_long, "missing_fraction": round(frac, 4)}
        recs.append(entry)
    g0 = session.recordings[0].glove
    return {"valid": True, "subject": session.subject_id, "hand_length_m": session.hand_length_m,
            "handedness": session.handedness, "sensors": list(g0.sensors),
            "magnetometers": [s for s, m in zip(g0.sensors, g0.has_mag) if m], "recordings": recs}


def check_session(path: str | Path) -> dict:
    """``{"valid": True, …}`` (:func:`summarise`) or ``{"valid": False, "errors": [{file, field, problem}]}``."""
    from handbench.io.session import SessionError, load_session

    try:
        return summarise(load_session(path))
    except SessionError as e:
        return {"valid": False, "errors": [vars(i) for i in e.issues]}


def check_lines(doc: dict, session_hand_length_m: float | None = None) -> list[str]:
    """The text ``handbench check`` prints for a valid session's document."""
    hl = doc["hand_length_m"] if session_hand_length_m is None else session_hand_length_m
    out = [f"session {doc['subject']}: hand length {hl:.3f} m, {doc['handedness']} hand; "
           f"{len(doc['sensors'])} sensors ({len(doc['magnetometers'])} with magnetometers: "
           f"{', '.join(doc['magnetometers'])})",
           f"{'recording':<26} {'kind':<26} {'duration':>9} {'gyro/acc Hz':>12} {'events':>6}  vicon"]
    for e in doc["recordings"]:
        v = e.get("vicon")
        vtxt = (f"{v['markers']} markers @ {v['rate_hz']:g} Hz, {v['frames']} frames, {v['gaps']} gaps "
                f"({v['gaps_over_20_frames']} > 20 frames), {100 * v['missing_fraction']:.1f} % missing") if v else "-"
        out.append(f"{e['id']:<26} {e['kind']:<26} {e['duration_s']:8.1f}s {e['gyr_rate_hz']:>5g}/{e['acc_rate_hz']:<6g} "
                   f"{e['events']:>6}  {vtxt}")
    for e in doc["recordings"]:  # what placing the rows on the time grid found (accepted: the data is usable)
        if e.get("stream", {}).get("imperfect"):
            out.append(f"warning: {e['id']}: {e['stream']['imperfect']}")
    out.append("valid")
    return out
