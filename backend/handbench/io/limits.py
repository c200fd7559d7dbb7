"""How much one uploaded table may make the service hold: checked before the table is parsed.

A file's size says little about the memory its reading takes: a Parquet file of 3.9 kB declared 150
million rows and took 2.45 GB to read, a CSV of one-character fields takes up to ≈ 17 bytes of
memory per byte to parse (pandas' tokens; measured), and a header of 80,000 columns took pandas 8 s
and 356 MB.  So a table's header is read with a bound first, then its values — rows × columns, the
rows counted without parsing — are bounded by :data:`MAX_TABLE_VALUES`.
"""

from __future__ import annotations

import os
from pathlib import Path

__all__ = ["MAX_COLUMNS", "MAX_HEADER_BYTES", "MAX_MANIFEST_BYTES", "MAX_PARQUET_FOOTER_BYTES", "MAX_TABLE_VALUES", "TableTooLarge",
           "csv_header_columns", "line_count", "max_table_values", "parquet_metadata", "parquet_rows",
           "too_many_values"]

#: values (rows × columns) one table may hold: ≈ 1.1 h of an 18-sensor glove at 200 Hz (163
#: columns), 1 GiB as float64; reading one table then stays within a few GB whatever a file
#: claims or holds.  ``HANDBENCH_MAX_TABLE_VALUES`` sets another (a long recording read by the
#: command line on one's own machine, say)
MAX_TABLE_VALUES = 2**27
#: a CSV header's bytes and columns at most (a glove of 18 sensors has 163)
MAX_HEADER_BYTES = 1024**2
MAX_COLUMNS = 10_000
#: a session manifest's (``session.json``'s) bytes at most, on disk or in an archive before it is inflated
MAX_MANIFEST_BYTES = 4 * 1024**2
#: a Parquet footer's bytes at most (its schema and row-group metadata; the simulator's are ≈ 30 kB)
MAX_PARQUET_FOOTER_BYTES = 16 * 1024**2


class TableTooLarge(ValueError):
    """The table is refused before it is parsed; the message says why, in the user's terms."""


def max_table_values() -> int:
    """:data:`MAX_TABLE_VALUES`, or ``HANDBENCH_MAX_TABLE_VALUES`` when set (a positive integer)."""
    text = os.environ.get("HANDBENCH_MAX_TABLE_VALUES", "").strip()
    if text:
        try:
            value = int(text)
        except ValueError:
            value = 0
        if value <= 0:
            raise ValueError(f"HANDBENCH_MAX_TABLE_VALUES must be a positive whole number, got {text[:40]!r}")
        return value
    return MAX_TABLE_VALUES


def line_count(path: str | Path) -> int:
    """The text file's lines, counted without parsing — ended by ``\\n``, ``\\r\\n`` or a lone ``\\r``
    (as pandas' parser ends rows) — plus one: an upper bound of its rows, as a quoted field may
    span lines (and a ``\\r\\n`` split between two reads counts twice)."""
    lines = 0
    with open(path, "rb") as f:
        while chunk := f.read(1 << 22):
            lines += chunk.count(b"\n") + chunk.count(b"\r") - chunk.count(b"\r\n")
    return lines + 1


def csv_header_columns(path: str | Path) -> int:
    """The columns of a CSV file's first line, read within :data:`MAX_HEADER_BYTES`;
    :class:`TableTooLarge` past that or past :data:`MAX_COLUMNS`."""
    with open(path, "rb") as f:
        head = f.read(MAX_HEADER_BYTES + 1)
    ends = [i for i in (head.find(b"\n"), head.find(b"\r")) if i >= 0]
    if not ends and len(head) > MAX_HEADER_BYTES:
        raise TableTooLarge(f"its header line is longer than {MAX_HEADER_BYTES // 1024**2} MiB")
    columns = head[:min(ends) if ends else len(head)].count(b",") + 1
    if columns > MAX_COLUMNS:
        raise TableTooLarge(f"{columns:,} columns; at most {MAX_COLUMNS:,}")
    return columns


def parquet_metadata(path: str | Path):
    """A Parquet file's footer (``pyarrow.parquet.FileMetaData``), parsed only once its length —
    the file's last 8 bytes — is within :data:`MAX_PARQUET_FOOTER_BYTES` (:class:`TableTooLarge`
    past that)."""
    import struct

    with open(path, "rb") as f:
        f.seek(0, 2)
        size = f.tell()
        f.seek(max(0, size - 8))
        tail = f.read(8)
    if len(tail) == 8 and tail[4:] == b"PAR1" and struct.unpack("<I", tail[:4])[0] > MAX_PARQUET_FOOTER_BYTES:
        raise TableTooLarge(f"its Parquet footer is larger than {MAX_PARQUET_FOOTER_BYTES // 1024**2} MiB")
    import pyarrow.parquet as pq

    return pq.ParquetFile(path).metadata


def parquet_rows(source) -> int:
    """A Parquet file's rows as its footer declares them (``source``: the file, or its
    :func:`parquet_metadata`) — the larger of the file's count and its row groups' sum (the reader
    reads what the row groups declare)."""
    md = parquet_metadata(source) if isinstance(source, (str, Path)) else source
    return max(int(md.num_rows), sum(int(md.row_group(i).num_rows) for i in range(md.num_row_groups)))


def too_many_values(rows: int, columns: int) -> str | None:
    """Why a table of ``rows`` × ``columns`` is refused, or None."""
    most = max_table_values()
    if rows * columns <= most:
        return None
    return (f"{rows:,} rows × {columns} columns: more than the {most:,} values handbench reads from one "
            f"table (≈ 1 h of an 18-sensor glove at 200 Hz; HANDBENCH_MAX_TABLE_VALUES sets another); split "
            f"the recording")
