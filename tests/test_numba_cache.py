"""numba's cache folder follows the numerical core's source: an edit of any of its modules (a
callee numba does not track) gives a new folder, an unchanged core the same one (an edit of the
service does not recompile); old folders go; the user's NUMBA_CACHE_DIR and an unwritable package
are respected.  (Each call here leaves numba's own settings alone — ``reload_numba=False`` — so the
rest of the test session keeps compiling into handbench's folder.)"""

import json
import os

import handbench
from handbench import _numba_cache


def _package(root):
    (root / "filters").mkdir(parents=True)
    (root / "__init__.py").write_text("")
    (root / "filters" / "step.py").write_text("def step(x):\n    return x + 1\n")
    (root / "fused.py").write_text("from .filters.step import step\n")
    return root


def test_the_folder_changes_with_any_source_file_and_old_ones_go(tmp_path, monkeypatch):
    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    root = _package(tmp_path / "pkg")
    first = _numba_cache.configure(root, reload_numba=False)
    assert first == root / "__pycache__" / f"numba-{_numba_cache.source_digest(root)}" and first.is_dir()
    assert os.environ["NUMBA_CACHE_DIR"] == str(first)
    (first / "fused.step-1.py311.nbi").write_bytes(b"stale")  # what numba would keep there
    monkeypatch.delenv("NUMBA_CACHE_DIR")
    assert _numba_cache.configure(root, reload_numba=False) == first  # unchanged source: the same folder, kept
    assert (first / "fused.step-1.py311.nbi").is_file()
    (root / "filters" / "step.py").write_text("def step(x):\n    return x + 2\n")  # a callee edited
    monkeypatch.delenv("NUMBA_CACHE_DIR")
    second = _numba_cache.configure(root, reload_numba=False)
    assert second != first and second.is_dir() and not first.exists()
    monkeypatch.delenv("NUMBA_CACHE_DIR")
    (root / "filters" / "new.py").write_text("")  # a file added changes it too
    third = _numba_cache.configure(root, reload_numba=False)
    assert third != second
    monkeypatch.delenv("NUMBA_CACHE_DIR")
    (root / "report.py").write_text("x = 1  # numba is only mentioned\n")  # not the core, no numba: kept
    assert _numba_cache.configure(root, reload_numba=False) == third
    monkeypatch.delenv("NUMBA_CACHE_DIR")
    (root / "report.py").write_text("x = 1\nfrom numba import njit\n")  # but a module importing numba counts
    assert _numba_cache.configure(root, reload_numba=False) != third


def test_the_users_setting_and_an_unwritable_package_leave_numba_alone(tmp_path, monkeypatch):
    root = _package(tmp_path / "pkg")
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path / "mine"))
    assert _numba_cache.configure(root, reload_numba=False) is None and os.environ["NUMBA_CACHE_DIR"] == str(tmp_path / "mine")
    monkeypatch.delenv("NUMBA_CACHE_DIR")
    (root / "__pycache__").mkdir()
    (root / "__pycache__").chmod(0o500)
    try:
        if os.access(root / "__pycache__", os.W_OK):  # root ignores permissions: a file in the way instead
            (root / "__pycache__").chmod(0o700)
            (root / "__pycache__" / f"numba-{_numba_cache.source_digest(root)}").write_text("a file, not a folder")
        assert _numba_cache.configure(root, reload_numba=False) is None and "NUMBA_CACHE_DIR" not in os.environ
    finally:
        (root / "__pycache__").chmod(0o700)


def test_handbench_itself_uses_its_digest_folder():
    import numba

    expected = f"numba-{_numba_cache.source_digest()}"
    assert os.environ["NUMBA_CACHE_DIR"].endswith(expected)  # (fails where the user set NUMBA_CACHE_DIR)
    assert numba.config.CACHE_DIR == os.environ["NUMBA_CACHE_DIR"]
    assert handbench.__version__


def test_after_the_set_up_warm_up_the_sample_compiles_nothing(tmp_path):
    """#35: ``scripts/setup`` runs ``python -m handbench.warmup``, which compiles every kernel the
    sample's processing and the live path use into this source's cache folder and marks it.  A
    fresh process then processes the sample (every filter, traces) and compiles the live kernels
    with not one cache miss in any of handbench's compiled functions: the first ``scripts/run``
    loads machine code instead of compiling it (measured: 173 s cold, 2.4 s warm, quiet machine)."""
    import subprocess
    import sys

    from handbench.warmup import cache_dir, is_warm, warm_cache

    assert cache_dir() is not None  # the package's folder (a checkout is writable)
    if not is_warm():  # set-up skipped (HANDBENCH_NO_WARMUP): warm it here, as scripts/setup does
        assert warm_cache() and is_warm()
    code = r"""
import sys, json
from numba.core.registry import CPUDispatcher
from handbench.warmup import _evaluate_sample, compile_live_kernels
_evaluate_sample(lambda s: None)
compile_live_kernels()
misses = {}
for name, mod in list(sys.modules.items()):
    if not name.startswith("handbench"):
        continue
    for attr, obj in vars(mod).items():
        if isinstance(obj, CPUDispatcher) and obj.stats.cache_misses:
            misses[f"{name}.{attr}"] = sum(obj.stats.cache_misses.values())
hits = sum(sum(obj.stats.cache_hits.values()) for name, mod in list(sys.modules.items()) if name.startswith("handbench")
           for obj in vars(mod).values() if isinstance(obj, CPUDispatcher))
print("RESULT " + json.dumps({"misses": misses, "hits": hits}))
"""
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=600, cwd=tmp_path)
    assert r.returncode == 0, r.stderr[-3000:]
    out = json.loads(next(ln for ln in r.stdout.splitlines() if ln.startswith("RESULT "))[7:])
    assert out["misses"] == {} and out["hits"] > 20, out
