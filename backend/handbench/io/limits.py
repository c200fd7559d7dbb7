"""How much one uploaded table may make the service hold: checked before the table is parsed.

A file's size says little about the memory its reading takes: a Parquet file of 3.9 kB declared 150
million rows and took 2.45 GB to read, and a CSV of one-character fields takes up to ≈ 17 bytes
of memory per byte to parse (pandas' tokens; measured).  So a table's values — rows × columns,
the rows counted without parsing — are bounded first, by :data:`MAX_TABLE_VALUES`.
"""

from __future__ import annotations

from pathlib import Path

__all__ = ["MAX_TABLE_VALUES", "line_count", "too_many_values"]

#: values (rows × columns) one table may hold: ≈ 1.1 h of an 18-sensor glove at 200 Hz (163
#: columns), 1 GiB as float64; reading one table then stays within a few GB whatever a file
#: claims or holds
MAX_TABLE_VALUES = 2**27


def line_count(path: str | Path) -> int:
    """The text file's lines (its newlines + 1), counted without parsing — an upper bound of its
    rows, as a quoted field may span lines."""
    lines = 0
    with open(path, "rb") as f:
        while chunk := f.read(1 << 22):
            lines += chunk.count(b"\n")
    return lines + 1


def too_many_values(rows: int, columns: int) -> str | None:
    """Why a table of ``rows`` × ``columns`` is refused, or None."""
    if rows * columns <= MAX_TABLE_VALUES:
        return None
    return (f"{rows:,} rows × {columns} columns: more than the {MAX_TABLE_VALUES:,} values handbench reads from "
            f"one table (≈ 1 h of an 18-sensor glove at 200 Hz); split the recording")
