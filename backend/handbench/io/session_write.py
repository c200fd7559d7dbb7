"""Write a session in handbench's format (``docs/session-format.md``); used by the simulator and
by tools that convert real exports.  Files are written to a temporary name and renamed."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

__all__ = ["glove_columns", "write_glove_table", "write_manifest"]


def glove_columns(sensors: list[str], magnetometers: list[str]) -> list[str]:
    cols = ["t_s"]
    for s in sensors:
        cols += [f"{s}_g{a}" for a in "xyz"] + [f"{s}_a{a}" for a in "xyz"]
        if s in magnetometers:
            cols += [f"{s}_m{a}" for a in "xyz"]
    return cols


def write_glove_table(path: str | Path, t_s: np.ndarray, sensors: list[str], magnetometers: list[str],
                      gyr: np.ndarray, acc: np.ndarray, mag: np.ndarray, decimation: int, *,
                      written_rows: np.ndarray | None = None, t_jitter_s: np.ndarray | None = None) -> None:
    """One row per gyro sample; acc/mag cells only on every ``decimation``-th row (blank between).

    ``gyr`` (S, N, 3), ``acc``/``mag`` (S, M, 3) — int16 counts or floats in the declared unit.
    ``.csv`` or ``.parquet`` by the file name.  ``written_rows``, given, are the rows actually written, in
    order (a wireless logger's table: rows lost, some twice); ``t_jitter_s`` is added to each
    written row's timestamp."""
    import pandas as pd

    path = Path(path)
    n = t_s.shape[0]
    data: dict[str, object] = {"t_s": np.round(t_s, 6)}
    rows = np.arange(0, n, decimation)[: acc.shape[1]]
    integer = np.issubdtype(gyr.dtype, np.integer)
    for si, s in enumerate(sensors):
        for a in range(3):
            data[f"{s}_g{'xyz'[a]}"] = gyr[si, :, a]
        parts = [("a", acc)] + ([("m", mag)] if s in magnetometers else [])
        for q, arr in parts:
            for a in range(3):
                if integer:
                    mask = np.ones(n, bool)
                    mask[rows] = False
                    vals = np.zeros(n, dtype=np.int16)
                    vals[rows] = arr[si, :, a]
                    col = pd.arrays.IntegerArray(vals, mask)
                else:
                    col = np.full(n, np.nan)
                    col[rows] = arr[si, :, a]
                data[f"{s}_{q}{'xyz'[a]}"] = col
    df = pd.DataFrame(data, columns=glove_columns(sensors, magnetometers))
    if written_rows is not None:
        df = df.iloc[np.asarray(written_rows)].reset_index(drop=True)
    if t_jitter_s is not None:
        df["t_s"] = np.round(df["t_s"].to_numpy() + np.asarray(t_jitter_s, dtype=np.float64), 6)
    tmp = path.with_name(path.name + ".tmp")
    if path.suffix.lower() == ".csv":
        df.to_csv(tmp, index=False)
    elif path.suffix.lower() == ".parquet":
        # integer counts delta-encoded (a sensor's successive readings differ by little), then
        # zstd: half the bytes of zstd over plain values, and a third less CPU to write and to
        # read (measured on a simulated subject's seven tables: 16.7 vs 32.6 MB, 0.56 vs 0.85 s to
        # write, 0.44 vs 0.72 s to read back with pandas); the same values read back
        ints = [c for c in df.columns if pd.api.types.is_integer_dtype(df[c].dtype)]
        df.to_parquet(tmp, index=False, compression="zstd", use_dictionary=False,
                      column_encoding={c: "DELTA_BINARY_PACKED" for c in ints})
    else:
        raise ValueError(f"{path}: glove files must be .csv or .parquet")
    os.replace(tmp, path)


def write_manifest(path: str | Path, manifest: dict) -> None:
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(manifest, indent=1) + "\n", encoding="utf-8")
    os.replace(tmp, path)
