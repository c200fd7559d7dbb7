"""Shared fixtures.  Real data comes from ``sample_data/broad`` (BROAD, CC BY 4.0, committed)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
BROAD_DIR = ROOT / "sample_data" / "broad"
BROAD_FILES = sorted(BROAD_DIR.glob("*.hdf5"))


# The test files that take longest (measured: `pytest --durations`, a parallel run at load 5-7),
# run first.  scripts/test gives each worker whole files (pytest-xdist --dist loadfile) in the
# order collected: long files first keeps one of them from starting last while the other worker
# idles (largest-first scheduling).
LONGEST_FIRST = ["test_api_studies.py", "test_dashboard_e2e.py", "test_optimise.py", "test_faults.py",
                 "test_filters_closed_form.py", "test_filter_lanes.py", "test_wheel.py", "test_opensense.py",
                 "test_report.py", "test_import.py"]


def pytest_collection_modifyitems(config, items):
    rank = {name: i for i, name in enumerate(LONGEST_FIRST)}
    items.sort(key=lambda it: rank.get(it.path.name, len(rank)))  # stable: the rest as collected


@pytest.fixture(scope="session")
def broad_trials():
    from handbench.io.broad import read_broad

    assert len(BROAD_FILES) == 6, f"expected the six BROAD trials in {BROAD_DIR}"
    return {p.name[:2]: read_broad(p) for p in BROAD_FILES}


@pytest.fixture
def rng():
    return np.random.default_rng(20261213)


@pytest.fixture(scope="session")
def full_subject(tmp_path_factory):
    """One simulated subject, full protocol (seed 5), written as a session: shared by the
    calibration and evaluation tests (≈ 15 s to make)."""
    from handbench.simulate.session import write_subject

    return write_subject(tmp_path_factory.mktemp("full"), 0, 5, "full")
