"""What the dashboard's gain controls need: each filter's tunable gains with the paper's defaults
(read from the params dataclasses, the one source of truth), units and sensible slider ranges."""

from __future__ import annotations

from dataclasses import fields

from fastapi import APIRouter

from handbench.api.models import FilterInfo, GainInfo
from handbench.filters import BEYOND_PAPER, PAPER_FILTERS, make_params
from handbench.report.export import ALGO_LABELS

router = APIRouter(tags=["filters"])

# (unit, min, max, scale, label): slider ranges, wide enough for every sensible setting
_GAINS = {
    "madgwick": {
        "beta": ("rad/s", 0.0, 0.5, "linear", "β (gradient-descent gain)"),
        "zeta": ("rad/s²", 0.0, 0.2, "linear", "ζ (gyro-bias drift gain)"),
        "beta_startup": ("rad/s", 0.0, 5.0, "linear", "β during start-up"),
        "startup_s": ("s", 0.0, 5.0, "linear", "start-up phase"),
    },
    "gncf": {
        "alpha": ("", 0.0, 1.0, "linear", "α (weight of the gyro prediction)"),
    },
    "ekf": {
        "gyr_noise": ("rad/s/√Hz", 1e-6, 1e-2, "log", "gyro noise density"),
        "acc_noise": ("m/s²/√Hz", 1e-4, 1.0, "log", "accelerometer noise density"),
        "mag_noise": ("", 1e-4, 1.0, "log", "magnetometer noise (relative)"),
        "bias_rw": ("rad/s/√s", 1e-7, 1e-2, "log", "gyro-bias random walk"),
    },
    "vqf": {
        "tau_acc": ("s", 0.1, 30.0, "log", "τ_acc (tilt correction time constant)"),
        "tau_mag": ("s", 0.3, 100.0, "log", "τ_mag (heading correction time constant)"),
    },
}


@router.get("/api/filters", response_model=list[FilterInfo])
def list_filters() -> list[FilterInfo]:
    out = []
    for name in PAPER_FILTERS + BEYOND_PAPER:
        defaults = make_params(name)
        gains = []
        for f in fields(defaults):
            if f.name not in _GAINS[name]:
                continue  # not a gain (switches, iteration counts, initial uncertainty)
            unit, lo, hi, scale, label = _GAINS[name][f.name]
            gains.append(GainInfo(name=f.name, label=label, unit=unit, default=getattr(defaults, f.name),
                                  min=lo, max=hi, scale=scale))
        out.append(FilterInfo(name=name, label=ALGO_LABELS[name], beyond_paper=name in BEYOND_PAPER, gains=gains))
    return out
