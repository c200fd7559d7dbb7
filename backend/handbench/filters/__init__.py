"""The three orientation filters compared by Kieliba et al. (§II.C), one module each — and VQF
(Laidig & Seel 2023) as a state-of-the-art comparator beyond the paper.

Every filter is a frozen params dataclass (defaults = the paper's values) plus one batch call::

    result = madgwick(gyr, acc, mag, rate_hz=200.0, acc_rate_hz=100.0, params=MadgwickParams())
    result.quat_wxyz          # (N, 4) sensor→earth, NWU (handbench.kinematics.frames)

Every filter is registered once (:mod:`handbench.filters.registry`: label, colour, gains with
their ranges and grids, cost); ``FILTERS`` maps the names used by the CLI and the service to
``(params class, function)``.  Plug-ins add filters through the ``handbench.filters`` entry points.
"""

from __future__ import annotations

from handbench.filters._common import FilterResult, params_replace
from handbench.filters.chain import ChainParams, chain
from handbench.filters.ekf import EKFParams, ekf
from handbench.filters.gncf import GNCFParams, gncf
from handbench.filters.madgwick import MadgwickParams, madgwick
from handbench.filters.registry import FilterSpec, register, registry, spec
from handbench.filters.vqf_filter import VQFParams, vqf

__all__ = ["FILTERS", "PAPER_FILTERS", "BEYOND_PAPER", "SYNC_REFERENCE", "FilterResult", "FilterSpec", "MadgwickParams", "GNCFParams",
           "EKFParams", "VQFParams", "ChainParams", "madgwick", "gncf", "ekf", "vqf", "chain", "make_params", "run_filter", "register",
           "registry", "spec"]

# the built-in filters: one registration each (the paper's three, then comparators beyond it)
register(FilterSpec("ekf", "EKF", "#e6b400", EKFParams, ekf, cost=4.0,
                    streamed="handbench.fused.ekf_angles:ekf_joint_angles",
                    streamed_part="handbench.fused.ekf_angles:ekf_part",
                    description="7-state extended Kalman filter (Kieliba et al. §II.C.1)"))
register(FilterSpec("gncf", "GN+CF", "#d62728", GNCFParams, gncf,
                    streamed="handbench.fused.gncf_angles:gncf_joint_angles",
                    streamed_part="handbench.fused.gncf_angles:gncf_part",
                    description="Gauss–Newton + complementary filter (Comotti 2011; Kieliba et al. §II.C.2)"))
register(FilterSpec("madgwick", "Madgwick", "#1f77b4", MadgwickParams, madgwick,
                    streamed="handbench.fused.madgwick_angles:madgwick_joint_angles",
                    streamed_part="handbench.fused.madgwick_angles:madgwick_part",
                    description="Madgwick's gradient-descent filter with gyro-bias drift compensation (§II.C.3)"))
register(FilterSpec("vqf", "VQF (beyond the paper)", "#2ca02c", VQFParams, vqf, beyond_paper=True,
                    description="VQF (Laidig & Seel 2023), a state-of-the-art comparator"))
register(FilterSpec("chain", "Hand chain (beyond the paper)", "#8c564b", ChainParams, chain, beyond_paper=True,
                    cost=1.5, whole_hand=True,
                    description="every segment at once: VQF's tilt per segment, headings from the magnetometers "
                                "where undisturbed and from the hand's hinge and 2-DoF joint constraints"))

#: the filter (at the paper's gains) whose joint angles find each recording's VICON clock: one fixed
#: reference, whatever is evaluated (handbench.pipeline.Evaluator.sync)
SYNC_REFERENCE = "madgwick"


def __getattr__(name: str):
    """``FILTERS``, ``PAPER_FILTERS`` and ``BEYOND_PAPER`` are made at their first use, once every
    plug-in is registered (a plug-in may import this package before it is itself complete).

    ``FILTERS``: name → (params class, batch function) of every registered filter; ``PAPER_FILTERS``:
    the filters Kieliba et al. compared; ``BEYOND_PAPER``: the comparators beyond the paper."""
    if name not in ("FILTERS", "PAPER_FILTERS", "BEYOND_PAPER"):
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    specs = registry()
    made = {"FILTERS": {n: (s.params, s.run) for n, s in specs.items()},
            "PAPER_FILTERS": tuple(n for n, s in specs.items() if not s.beyond_paper),
            "BEYOND_PAPER": tuple(n for n, s in specs.items() if s.beyond_paper)}
    globals().update(made)
    return made[name]


def make_params(name: str, overrides: dict[str, object] | None = None):
    """The params dataclass of filter ``name`` with ``overrides`` applied (unknown names raise)."""
    return params_replace(spec(name).params(), dict(overrides or {}))


def run_filter(name: str, gyr, acc, mag=None, *, rate_hz: float, acc_rate_hz: float | None = None,
               params=None, q0=None, sensors=None) -> FilterResult:
    """Run filter ``name`` with ``params`` (default: the paper's); ``sensors`` (the sensors' names)
    reach a filter that fuses the whole hand (:attr:`FilterSpec.whole_hand`)."""
    s = spec(name)
    extra = {"sensors": sensors} if s.whole_hand else {}
    return s.run(gyr, acc, mag, rate_hz=rate_hz, acc_rate_hz=acc_rate_hz,
                 params=s.params() if params is None else params, q0=q0, **extra)
