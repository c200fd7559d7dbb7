"""Strict JSON out: what handbench writes for people and other programs (the CLI's ``--json``, a
report's ``study.json``, an export's ``export.json``) parses in every reader — ``JSON.parse``,
``jq``, R's jsonlite.  A gap (NaN, ±inf: an optical frame missing, an undefined statistic) is
``null``, never the ``NaN`` token Python's :mod:`json` writes by default; numpy scalars and
arrays are plain numbers and lists."""

from __future__ import annotations

import json
import math

__all__ = ["dumps", "strict"]


def strict(obj):
    """``obj`` as plain JSON values: non-finite floats ``None``, numpy scalars and arrays Python
    numbers and lists, tuples lists."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {str(k) if not isinstance(k, str) else k: strict(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [strict(v) for v in obj]
    if hasattr(obj, "tolist") and not isinstance(obj, (str, bytes)):  # a numpy array or scalar
        return strict(obj.tolist())
    return obj


def dumps(obj, **kwargs) -> str:
    """:func:`json.dumps` of :func:`strict` ``(obj)``; refuses (``ValueError``) anything left non-finite."""
    return json.dumps(strict(obj), allow_nan=False, **kwargs)
