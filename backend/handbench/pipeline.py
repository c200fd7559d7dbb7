"""The one module that chains handbench's steps; CLI and (later) the service call only this.

So far: the BROAD benchmark (one filter over many trials) and a session's calibration — fitted
once, stored beside the session, and applied to every recording before the filters.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Callable, Sequence

from handbench.benchmarks.broad import broad_errors, broad_initial_state
from handbench.filters import FILTERS, make_params
from handbench.io.broad import read_broad

__all__ = ["BroadTrialResult", "run_broad", "session_calibration", "calibrated_glove"]


@dataclass(frozen=True)
class BroadTrialResult:
    name: str
    total_rmse_deg: float
    heading_rmse_deg: float
    inclination_rmse_deg: float


def run_broad(paths: Sequence[str | Path], filter_name: str, overrides: dict[str, object] | None = None,
              *, progress: Callable[[str], None] | None = None) -> dict:
    """Run one filter over BROAD trials exactly as the benchmark does.

    Initial state from the first acc/mag sample (the benchmark's construction), every sample an
    update at the trial's rate, NWU output turned into ENU, errors over the ``movement`` samples.
    Returns ``{"filter", "params", "trials": [...], "mean_total_rmse_deg"}``.
    """
    params = make_params(filter_name, overrides)
    fn = FILTERS[filter_name][1]
    trials = [read_broad(p) for p in paths]  # read (and validate) all before the long work
    results = []
    for t in trials:
        q0 = broad_initial_state(t.acc_m_s2[0], t.mag_uT[0])
        out = fn(t.gyr_rad_s, t.acc_m_s2, t.mag_uT, rate_hz=t.rate_hz, params=params, q0=q0)
        e = broad_errors(out.quat_wxyz, t.opt_quat_enu, t.movement)
        results.append(BroadTrialResult(name=t.name, **asdict(e)))
        if progress is not None:
            progress(t.name)
    mean_total = sum(r.total_rmse_deg for r in results) / len(results)
    return {
        "filter": filter_name,
        "params": asdict(params),
        "trials": [asdict(r) for r in results],
        "mean_total_rmse_deg": mean_total,
    }


def session_calibration(session, *, refit: bool = False, progress=None):
    """The session's calibration: read from ``calibration.json`` when it was fitted from these very
    calibration recordings (same input hash), otherwise fitted and stored (folders only)."""
    from handbench.calibration import calibrate_session, load_calibration, save_calibration
    from handbench.calibration.session import FILE, _hash_recordings

    root = Path(session.root)
    if not refit and (root / FILE).is_file():
        try:
            cal = load_calibration(root)
        except (ValueError, KeyError, TypeError):
            cal = None  # unreadable or from another version: fit again
        if cal is not None:
            recs = [session.recording(r) for r in cal.provenance.get("recordings", []) if _has(session, r)]
            if len(recs) == 3 and _hash_recordings(recs) == cal.provenance.get("input_sha256"):
                return cal
    cal = calibrate_session(session, progress=progress)
    if root.is_dir():
        save_calibration(cal, root)
    return cal


def _has(session, rec_id: str) -> bool:
    try:
        session.recording(rec_id)
        return True
    except KeyError:
        return False


def calibrated_glove(session, recording_id: str, calibration=None):
    """One recording's glove data smoothed, calibrated and in segment frames — what the filters get."""
    cal = calibration or session_calibration(session)
    return cal.apply(session.recording(recording_id).glove)
