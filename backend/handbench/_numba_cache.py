"""numba's on-disk cache, made safe across edits.

numba keys a cached kernel on its own source file's timestamp, not on the modules it calls: edit a
callee (a filter step a fused kernel inlines) and the caller's stale machine code is loaded again
(the pitfall noted in handbench.fused and in the developers' notes).  Here the cache lives in a
folder named after a digest of the numerical core's source — every module of the subpackages
compiled code lives in or reads constants from (:data:`NUMERICAL`), and any other module that
imports numba — so an edit there starts a fresh cache (everything recompiles once), while an
edit of the service, the CLI or the reports keeps the compiled kernels.
Folders of older digests are removed.  A ``NUMBA_CACHE_DIR`` the user set is kept as it is; where
the package's folder is not writable (an installed wheel), numba's default is left alone.
"""

from __future__ import annotations

import hashlib
import os
import re
import shutil
from pathlib import Path

_PACKAGE = Path(__file__).resolve().parent


_USES_NUMBA = re.compile(rb"^\s*(from numba\b|import numba\b)", re.M)  # an import, not a mention
#: the subpackages whose modules compiled kernels are, call or take constants from
NUMERICAL = ("filters", "fused", "kinematics", "calibration", "metrics", "model")


def source_digest(root: Path = _PACKAGE) -> str:
    """sha256 over the numerical core's ``.py`` files (their paths and bytes), 16 hex digits."""
    h = hashlib.sha256()
    for p in sorted(root.rglob("*.py")):
        rel = p.relative_to(root)
        data = p.read_bytes()
        if rel.parts[0] in NUMERICAL or _USES_NUMBA.search(data):
            h.update(rel.as_posix().encode())
            h.update(data)
    return h.hexdigest()[:16]


def configure(root: Path = _PACKAGE, *, reload_numba: bool = True) -> Path | None:
    """Point numba at ``<package>/__pycache__/numba-<digest>`` (before numba is imported; if it
    was, and ``reload_numba``, numba reads its settings again); the folder, or None when the user's
    setting or an unwritable package leaves numba's default."""
    if os.environ.get("NUMBA_CACHE_DIR"):
        return None
    base = root / "__pycache__"
    target = base / f"numba-{source_digest(root)}"
    try:
        target.mkdir(parents=True, exist_ok=True)
        if not os.access(target, os.W_OK):
            return None
    except OSError:
        return None
    for old in base.glob("numba-*"):
        if old != target:
            shutil.rmtree(old, ignore_errors=True)
    os.environ["NUMBA_CACHE_DIR"] = str(target)
    import sys

    if reload_numba and "numba" in sys.modules:  # imported before handbench: make it read the setting again
        from numba.core import config

        config.reload_config()
    return target
