"""The three orientation filters compared by Kieliba et al. (§II.C), one module each — and VQF
(Laidig & Seel 2023) as a state-of-the-art comparator beyond the paper.

Every filter is a frozen params dataclass (defaults = the paper's values) plus one batch call::

    result = madgwick(gyr, acc, mag, rate_hz=200.0, acc_rate_hz=100.0, params=MadgwickParams())
    result.quat_wxyz          # (N, 4) sensor→earth, NWU (handbench.kinematics.frames)

``FILTERS`` maps the names used by the CLI and the service to ``(params class, function)``.
"""

from __future__ import annotations

from typing import Callable

from handbench.filters._common import FilterResult, params_replace
from handbench.filters.ekf import EKFParams, ekf
from handbench.filters.gncf import GNCFParams, gncf
from handbench.filters.madgwick import MadgwickParams, madgwick
from handbench.filters.vqf_filter import VQFParams, vqf

__all__ = ["FILTERS", "PAPER_FILTERS", "BEYOND_PAPER", "FilterResult", "MadgwickParams", "GNCFParams", "EKFParams",
           "VQFParams", "madgwick", "gncf", "ekf", "vqf", "make_params", "run_filter"]

FILTERS: dict[str, tuple[type, Callable[..., FilterResult]]] = {
    "madgwick": (MadgwickParams, madgwick),
    "gncf": (GNCFParams, gncf),
    "ekf": (EKFParams, ekf),
    "vqf": (VQFParams, vqf),
}
#: the filters Kieliba et al. compared; the others are comparators beyond the paper
PAPER_FILTERS = ("ekf", "gncf", "madgwick")
BEYOND_PAPER = ("vqf",)


def make_params(name: str, overrides: dict[str, object] | None = None):
    """The params dataclass of filter ``name`` with ``overrides`` applied (unknown names raise)."""
    if name not in FILTERS:
        raise ValueError(f"unknown filter {name!r}; choose one of {', '.join(FILTERS)}")
    return params_replace(FILTERS[name][0](), dict(overrides or {}))


def run_filter(name: str, gyr, acc, mag=None, *, rate_hz: float, acc_rate_hz: float | None = None,
               params=None, q0=None) -> FilterResult:
    """Run filter ``name`` with ``params`` (default: the paper's)."""
    cls, fn = FILTERS[name] if name in FILTERS else (None, None)
    if fn is None:
        raise ValueError(f"unknown filter {name!r}; choose one of {', '.join(FILTERS)}")
    return fn(gyr, acc, mag, rate_hz=rate_hz, acc_rate_hz=acc_rate_hz,
              params=cls() if params is None else params, q0=q0)
