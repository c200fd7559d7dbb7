"""Read a Qualisys QTM marker export (``.tsv``): header lines ``KEY<TAB>value…`` (``FREQUENCY``,
``MARKER_NAMES``, ``NO_OF_FRAMES``…), then one row per frame with x, y, z (mm) per marker,
optionally preceded by ``Frame`` and ``Time`` columns.  Lost markers are written as zeros;
they come back as NaN.  Returns the same :class:`~handbench.io.c3d.MarkerData` as the C3D reader."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from handbench.io.c3d import MarkerData

__all__ = ["read_qualisys_tsv"]


def read_qualisys_tsv(path: str | Path) -> MarkerData:
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"{path}: no such file")
    header: dict[str, list[str]] = {}
    with open(path, encoding="utf-8", errors="replace") as f:
        lines = f.read().splitlines()
    i = 0
    while i < len(lines):
        parts = lines[i].split("\t")
        if parts and parts[0] and parts[0].replace("_", "").isupper() and not _is_number(parts[0]):
            header[parts[0]] = parts[1:]
            i += 1
            continue
        break
    if "MARKER_NAMES" not in header or "FREQUENCY" not in header:
        raise ValueError(f"{path}: not a Qualisys TSV export (no MARKER_NAMES / FREQUENCY header)")
    names = [n for n in header["MARKER_NAMES"] if n]
    try:
        rate = float(header["FREQUENCY"][0])
    except (ValueError, IndexError):
        raise ValueError(f"{path}: FREQUENCY is not a number") from None
    body = [ln for ln in lines[i:] if ln.strip()]
    if body and not _is_number(body[0].split("\t")[0]):
        body = body[1:]  # a column-title row (Frame, Time, …)
    try:
        data = np.array([[float(v) for v in ln.split("\t") if v != ""] for ln in body], dtype=np.float64)
    except ValueError as e:
        raise ValueError(f"{path}: non-numeric marker data ({e})") from None
    if data.ndim != 2 or data.shape[0] == 0:
        raise ValueError(f"{path}: no marker frames")
    extra = data.shape[1] - 3 * len(names)
    if extra < 0:
        raise ValueError(f"{path}: {data.shape[1]} columns for {len(names)} markers")
    pts = data[:, extra:].reshape(data.shape[0], len(names), 3) / 1000.0
    pts[np.all(pts == 0.0, axis=-1)] = np.nan
    return MarkerData(labels=tuple(names), rate_hz=rate, points_m=pts)


def _is_number(s: str) -> bool:
    try:
        float(s)
        return True
    except ValueError:
        return False
