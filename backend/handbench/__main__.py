"""The ``handbench`` command's process (its console script, and ``python -m handbench``).

:func:`handbench.cli.main` does the work; this keeps Python's cyclic garbage collector out of the
process's start-up and exit.  The command line's imports (numba, numpy, handbench: ≈ 90,000
objects tracked by the collector, none of them garbage) and numba's first dispatches allocate
enough to trigger the collector's passes, each over everything allocated so far, and at exit the
interpreter runs one more over every object left; so the collector is paused during the imports,
their objects frozen after them (``gc.freeze``: never traversed again; still freed by reference
counting) and everything frozen before exit (the figures: ``docs/performance.md``).  The collector is
on while the command runs.  What the freeze before exit leaves out is the last pass: garbage in
reference cycles left at that moment is not collected (its ``__del__`` does not run) — the process
is ending; handbench closes its files, pools and temporary folders explicitly, not by collection.
"""

from __future__ import annotations

import gc
from collections.abc import Sequence

from handbench._process import exit_with

__all__ = ["exit_with", "run"]


def run(argv: Sequence[str] | None = None) -> None:
    """Parse ``argv`` (default: the process's arguments), run the command, exit with its code."""
    enabled = gc.isenabled()
    gc.disable()
    try:
        from handbench.cli import main  # imports every module a command's parser names
    finally:
        gc.freeze()
        if enabled:
            gc.enable()
    exit_with(main(argv))


if __name__ == "__main__":  # pragma: no cover
    run()
