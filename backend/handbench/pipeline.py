"""The one module that chains handbench's steps; CLI and (later) the service call only this.

For now: the BROAD benchmark, one filter over many trials.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Callable, Sequence

from handbench.benchmarks.broad import broad_errors, broad_initial_state
from handbench.filters import FILTERS, make_params
from handbench.io.broad import read_broad

__all__ = ["BroadTrialResult", "run_broad"]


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
