"""numba's cache folder follows the numerical core's source: an edit of any of its modules (a
callee numba does not track) gives a new folder, an unchanged core the same one (an edit of the
service does not recompile); old folders go; the user's NUMBA_CACHE_DIR and an unwritable package
are respected.  (Each call here leaves numba's own settings alone — ``reload_numba=False`` — so the
rest of the test session keeps compiling into handbench's folder.)"""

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
