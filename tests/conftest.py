"""Shared fixtures.  Real data comes from ``sample_data/broad`` (BROAD, CC BY 4.0, committed)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
BROAD_DIR = ROOT / "sample_data" / "broad"
BROAD_FILES = sorted(BROAD_DIR.glob("*.hdf5"))


# Longest test files first.  scripts/test gives each worker whole files (pytest-xdist --dist
# loadfile) in the order collected: long files first keeps one of them from starting last while
# the other worker idles (largest-first scheduling).  The order comes from the durations the last
# complete, passing run recorded (tests/durations.json: seconds per file, setup and teardown of its
# fixtures included), not from a list kept by hand; a file not recorded yet counts as the median.
DURATIONS = Path(__file__).with_name("durations.json")
_SPENT: dict[str, float] = {}


def _recorded() -> dict[str, float]:
    import json

    try:
        doc = json.loads(DURATIONS.read_text(encoding="utf-8"))
        return {str(k): float(v) for k, v in doc.get("seconds", {}).items()}
    except (OSError, ValueError, AttributeError):
        return {}


def pytest_collection_modifyitems(config, items):
    # schemathesis names each operation's item "test_no_server_errors[GET /api/…]" but gives all of
    # them the function's node id: pytest-xdist, which keys reports by node id, then counted 36 of
    # them as one (#35: "507 collected, 472 in the summary").  Each gets the id its name says.
    for it in items:
        if type(it).__name__ == "SchemathesisFunction" and "[" in it.name and not it.nodeid.endswith("]"):
            it._id = it.parent.id.child(it.name)  # as pytest makes a node's id from its name
    known = _recorded()
    guess = float(np.median(list(known.values()))) if known else 0.0
    items.sort(key=lambda it: -known.get(it.path.name, guess))  # stable: ties as collected


def pytest_runtest_logreport(report):
    name = report.nodeid.split("::", 1)[0].rsplit("/", 1)[-1]
    _SPENT[name] = _SPENT.get(name, 0.0) + float(getattr(report, "duration", 0.0) or 0.0)


def pytest_sessionfinish(session, exitstatus):
    """After a complete run that passed (every test file, no selection), the files' durations are
    written for the next run's order (in the controller only, under pytest-xdist)."""
    import json

    config = session.config
    if hasattr(config, "workerinput") or exitstatus != 0 or config.option.keyword or config.option.markexpr:
        return
    if set(_SPENT) != {p.name for p in DURATIONS.parent.glob("test_*.py")}:
        return  # not every test file ran (a selection, or a run stopped early): not the whole suite
    doc = {"about": "seconds per test file in the last complete passing run (tests/conftest.py orders the "
                    "files longest first from it; written by that run)",
           "seconds": {k: round(v, 1) for k, v in sorted(_SPENT.items(), key=lambda kv: -kv[1])}}
    try:
        DURATIONS.write_text(json.dumps(doc, indent=1) + "\n", encoding="utf-8")
    except OSError:
        pass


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
