"""How the ``handbench`` command's process ends (shared by :mod:`handbench.__main__` and
``python -m handbench.cli``)."""

from __future__ import annotations

import gc
import sys

__all__ = ["exit_with"]


def exit_with(code: int) -> None:
    """Exit with ``code``, the interpreter's teardown without a last pass of the cyclic collector
    over every object (:mod:`handbench.__main__` says why; the interpreter flushes its streams itself)."""
    gc.freeze()
    sys.exit(code)
