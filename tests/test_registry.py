"""The filter registry (#19.1): one place per filter, checked when registered, read by every room
that lists filters."""

import dataclasses

import pytest

from handbench.filters import BEYOND_PAPER, FILTERS, PAPER_FILTERS, MadgwickParams, madgwick, make_params
from handbench.filters.registry import FilterSpec, colors, gain, labels, register, registry, spec


def test_the_built_ins_in_the_papers_order():
    assert list(registry()) == ["ekf", "gncf", "madgwick", "vqf", "chain"]
    assert PAPER_FILTERS == ("ekf", "gncf", "madgwick") and BEYOND_PAPER == ("vqf", "chain")
    assert {n: v[0] for n, v in FILTERS.items()} == {n: s.params for n, s in registry().items()}
    assert labels()["gncf"] == "GN+CF" and labels()["optical"] == "optical (VICON)"
    assert colors()["madgwick"] == "#1f77b4" and "optical" not in labels(optical=False)


def test_gains_carry_their_ranges_and_the_optimiser_grids():
    from handbench.optimise import GRIDS, log_gains

    # the grids the optimiser used before the registry held them (its results stay the same)
    assert GRIDS == {
        "madgwick": {"beta": [0.01, 0.02, 0.041, 0.08, 0.16, 0.32], "zeta": [0.0, 0.005, 0.01, 0.02, 0.05, 0.1, 0.2]},
        "gncf": {"alpha": [0.5, 0.7, 0.8, 0.85, 0.9, 0.95, 0.98, 0.99]},
        "ekf": {"gyr_noise": [1e-5, 3e-5, 8.7266e-5, 3e-4, 1e-3], "acc_noise": [1e-3, 3.9227e-3, 1e-2, 3e-2, 1e-1]},
        "vqf": {"tau_acc": [0.5, 1.0, 2.0, 3.0, 5.0, 10.0], "tau_mag": [3.0, 9.0, 20.0, 60.0]},
        "chain": {"tau_mag": [3.0, 9.0, 30.0], "tau_joint": [0.3, 1.0, 3.0]},
    }
    assert log_gains("madgwick") == {"beta"} and log_gains("gncf") == set()
    assert log_gains("ekf") == {"gyr_noise", "acc_noise", "mag_noise", "bias_rw"}
    for s in registry().values():
        for name, g, default in s.gains():
            assert g.lo <= default <= g.hi and default == getattr(make_params(s.name), name)
    assert [n for n, _, _ in spec("madgwick").gains()] == ["beta", "zeta", "beta_startup", "startup_s"]


@dataclasses.dataclass(frozen=True)
class _P:
    k: float = gain(1.0, label="k", unit="1/s", lo=0.0, hi=2.0, grid=(0.5, 1.0))

    def __post_init__(self):
        if not 0 <= self.k <= 5:
            raise ValueError(f"k must be in [0, 5], got {self.k}")


@dataclasses.dataclass
class _Mutable:
    k: float = 1.0


@dataclasses.dataclass(frozen=True)
class _OutOfRange:
    k: float = gain(3.0, label="k", unit="", lo=0.0, hi=2.0)


@dataclasses.dataclass(frozen=True)
class _BadGrid:
    k: float = gain(1.0, label="k", unit="", lo=0.0, hi=2.0, grid=(1.0, 9.0))

    def __post_init__(self):
        if self.k > 5:
            raise ValueError("k must be ≤ 5")


@dataclasses.dataclass(frozen=True)
class _SliderBeyondAccepted:
    k: float = gain(1.0, label="k", unit="", lo=0.0, hi=2.0, accepts=(0.0, 1.5))


@dataclasses.dataclass(frozen=True)
class _OpenLowAtSlider:
    k: float = gain(1.0, label="k", unit="", lo=0.0, hi=2.0, open_low=True)


@pytest.mark.parametrize("bad,message", [
    (FilterSpec("ok", "x", "#000000", _SliderBeyondAccepted, madgwick), "not within the accepted"),
    (FilterSpec("ok", "x", "#000000", _OpenLowAtSlider, madgwick), "not within the accepted"),
    (FilterSpec("Bad Name", "x", "#000000", _P, madgwick), "a name is"),
    (FilterSpec("optical", "x", "#000000", _P, madgwick), "a name is"),
    (FilterSpec("ok", "x", "red", _P, madgwick), "colour must be"),
    (FilterSpec("ok", "x", "#000000", _Mutable, madgwick), "frozen dataclass"),
    (FilterSpec("ok", "x", "#000000", _OutOfRange, madgwick), "outside its range"),
    (FilterSpec("ok", "x", "#000000", _BadGrid, madgwick), "k must be ≤ 5"),
    (FilterSpec("ok", "x", "#000000", _P, madgwick, cost=0.0), "cost must be"),
    (FilterSpec("madgwick", "x", "#000000", MadgwickParams, madgwick), "registered already"),
])
def test_a_bad_spec_is_refused_with_its_reason(bad, message):
    before = dict(registry())
    with pytest.raises(ValueError, match=message):
        register(bad)
    assert registry() == before  # nothing half-registered


def test_unknown_names_are_errors_that_list_the_choices():
    with pytest.raises(ValueError, match="unknown filter 'kalman'; choose one of ekf, gncf, madgwick, vqf"):
        make_params("kalman")
