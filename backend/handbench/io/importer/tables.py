"""A logger's file as a table of numbers: CSV, TSV, semicolon- or space-separated text (the
delimiter, the header line, a decimal comma and metadata lines above the header are detected),
or a C3D file's analog channels.  Every cell must be a number (or empty); the first cell that is
not is reported with its column and row."""

from __future__ import annotations

import csv
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from handbench.io.importer.mapping import MAX_COLUMNS, ImporterError, ImportIssue
from handbench.io.limits import line_count, too_many_values

__all__ = ["TABLE_SUFFIXES", "Table", "read_table", "read_c3d_table", "sniff"]

TABLE_SUFFIXES = (".csv", ".tsv", ".txt")
MAX_TABLE_BYTES = 2 * 1024**3
SNIFF_BYTES = 256 * 1024
_DELIMITERS = (",", ";", "\t", "|")
_NUMBER = re.compile(r"^[+-]?(\d+([.,]\d*)?|[.,]\d+)([eE][+-]?\d+)?$")
_RATE = re.compile(r"(\d+(?:[.,]\d+)?)\s*(?:hz|sps|samples?/s)\b", re.I)


@dataclass
class Table:
    """One file: ``columns`` in file order, ``data`` (rows, columns) float64 with NaN for empty
    cells.  ``rate_hint_hz``: a rate named in the metadata lines above the header (``200 Hz``);
    ``units``: per column, a unit the file gives besides the name (a C3D's ANALOG:UNITS)."""
    name: str
    columns: list[str]
    data: np.ndarray
    rate_hint_hz: float | None = None
    units: dict[str, str] = field(default_factory=dict)
    descriptions: dict[str, str] = field(default_factory=dict)
    #: C3D only: the analog rate and whether markers are in the file
    c3d_rate_hz: float | None = None
    point_labels: tuple[str, ...] = ()

    def column(self, name: str) -> np.ndarray:
        return self.data[:, self.columns.index(name)]


@dataclass(frozen=True)
class Sniffed:
    delimiter: str | None  # None: runs of white space
    decimal: str
    header_line: int  # index among the file's lines
    columns: list[str]
    encoding: str
    rate_hint_hz: float | None


def _decode(head: bytes) -> tuple[str, str]:
    for enc in ("utf-8-sig", "cp1252"):  # Windows loggers write cp1252 (a degree sign in a header)
        try:
            return head.decode(enc), enc
        except UnicodeDecodeError as e:
            if enc == "utf-8-sig" and e.start >= len(head) - 4:  # a character cut by the sniff window
                return head[:e.start].decode(enc), enc
    return head.decode("latin-1"), "latin-1"


def _split(line: str, delim: str | None) -> list[str]:
    if delim is None:
        return line.split()
    return next(csv.reader([line], delimiter=delim))


def sniff(path: Path, name: str) -> Sniffed:
    """The layout of a delimited text file from its first 256 KiB (see the module docstring)."""
    with open(path, "rb") as f:
        head = f.read(SNIFF_BYTES)
    if b"\x00" in head:
        raise ImporterError([ImportIssue(name, "", "not a text table (binary data)")])
    text, enc = _decode(head)
    lines = text.splitlines()
    if len(head) == SNIFF_BYTES and lines:
        lines = lines[:-1]  # the last line may be cut
    best = None
    for delim in (*_DELIMITERS, None):
        rows = [(i, _split(ln, delim)) for i, ln in enumerate(lines) if ln.strip()
                and not ln.lstrip().startswith(("#", "%", "//"))]
        numeric = [(i, r) for i, r in rows if len(r) > 1 and all(_NUMBER.match(c.strip()) or not c.strip() for c in r)
                   and any(c.strip() for c in r)]
        if len(numeric) < 2:
            continue
        widths = [len(r) for _, r in numeric]
        width = max(set(widths), key=widths.count)
        share = widths.count(width) / len(widths)
        if share < 0.9:
            continue
        score = (width, share)
        if best is None or score > best[0]:
            best = (score, delim, width, numeric, rows)
    if best is None:
        raise ImporterError([ImportIssue(name, "", "not a table of numbers: no delimiter (comma, semicolon, tab, "
                                                   "bar or spaces) gives rows of numbers of one width")])
    _, delim, width, numeric, rows = best
    first_data = next(i for i, r in numeric if len(r) == width)
    header = [(i, r) for i, r in rows if i < first_data and len(r) == width]
    if not header:
        raise ImporterError([ImportIssue(name, "", "no header line above the numbers: every column needs a name")])
    h_line, cols = header[-1]
    cols = [c.strip() for c in cols]
    if len(cols) > MAX_COLUMNS:
        raise ImporterError([ImportIssue(name, "", f"{len(cols)} columns; at most {MAX_COLUMNS}")])
    empty = [i for i, c in enumerate(cols) if not c]
    if empty:
        raise ImporterError([ImportIssue(name, f"column {empty[0] + 1}", "has no name in the header")])
    twice = [c for c in cols if cols.count(c) > 1]
    if twice:
        raise ImporterError([ImportIssue(name, twice[0][:60], "the column name appears twice")])
    cells = [c.strip() for _, r in numeric[:200] for c in r]
    decimal = "."
    if delim != "," and any("," in c for c in cells) and not any("." in c for c in cells if "e" not in c.lower()):
        decimal = ","
    rate = None
    for ln in lines[:h_line]:
        m = _RATE.search(ln)
        if m:
            rate = float(m.group(1).replace(",", "."))
            break
    return Sniffed(delimiter=delim, decimal=decimal, header_line=h_line, columns=cols, encoding=enc,
                   rate_hint_hz=rate)


def read_table(path: str | Path, name: str) -> Table:
    """One delimited text file (``name``: how messages call it).  :class:`ImporterError` naming the
    file, the column and the row of the first problem."""
    import pandas as pd

    path = Path(path)
    size = path.stat().st_size
    if size > MAX_TABLE_BYTES:
        raise ImporterError([ImportIssue(name, "", f"{size / 1e9:.1f} GB; a file may have at most 2 GiB")])
    if size == 0:
        raise ImporterError([ImportIssue(name, "", "the file is empty")])
    s = sniff(path, name)
    why = too_many_values(line_count(path), len(s.columns))  # before the values are parsed
    if why:
        raise ImporterError([ImportIssue(name, "", why)])
    try:
        df = pd.read_csv(path, sep=s.delimiter if s.delimiter else r"\s+", skiprows=s.header_line, header=0,
                         decimal=s.decimal, encoding=s.encoding, comment=None, skip_blank_lines=True,
                         low_memory=False, names=s.columns, na_values=["", "nan", "NaN", "NA", "-"],
                         keep_default_na=False, engine="c", on_bad_lines="error")
    except (ValueError, pd.errors.ParserError, UnicodeDecodeError) as e:
        m = re.search(r"line (\d+)", str(e))
        where = f" (line {m.group(1)} does not have the header's {len(s.columns)} columns)" if m else ""
        raise ImporterError([ImportIssue(name, "", f"not a readable table{where}")]) from None
    issues = []
    out = np.empty((len(df), len(s.columns)), dtype=np.float64)
    for j, c in enumerate(s.columns):
        col = df[c]
        if pd.api.types.is_bool_dtype(col):
            issues.append(ImportIssue(name, c[:60], "holds true/false values, not numbers"))
            continue
        if not pd.api.types.is_numeric_dtype(col):  # text (object or pandas' string dtype)
            col = col.astype(object)
            conv = pd.to_numeric(col.str.replace(",", ".", regex=False) if s.decimal == "," else col, errors="coerce")
            bad = conv.isna() & col.notna()
            if bad.any():
                row = int(np.flatnonzero(bad.to_numpy())[0])
                issues.append(ImportIssue(name, c[:60], f"holds a value that is not a number at data row {row + 1}: "
                                                        f"{str(col.iloc[row])[:30]!r}"))
                continue
            col = conv
        out[:, j] = col.to_numpy(dtype=np.float64, na_value=np.nan)
    if issues:
        raise ImporterError(issues[:20])
    if np.isinf(out).any():
        j = int(np.flatnonzero(np.isinf(out).any(axis=0))[0])
        raise ImporterError([ImportIssue(name, s.columns[j][:60], "holds an infinite value")])
    if len(out) < 2:
        raise ImporterError([ImportIssue(name, "", "fewer than two rows of data")])
    return Table(name=name, columns=list(s.columns), data=out, rate_hint_hz=s.rate_hint_hz)


def read_c3d_table(path: str | Path, name: str) -> Table:
    """A C3D file's analog channels as a table: one column per channel, named by its label (by
    ``description label`` when labels repeat, as Vicon Nexus writes one device's ``accel.x`` beside
    another's); units from ANALOG:UNITS."""
    from handbench.io.c3d import read_c3d_analogs

    try:
        a = read_c3d_analogs(path)
    except ValueError as e:
        raise ImporterError([ImportIssue(name, "", str(e))]) from None
    labels = list(a.labels)
    names = [f"{d} {lbl}".strip() if labels.count(lbl) > 1 else lbl for lbl, d in zip(labels, a.descriptions)]
    if len(set(names)) != len(names):
        twice = next(n for n in names if names.count(n) > 1)
        raise ImporterError([ImportIssue(name, twice[:60], "two analog channels have this label and description")])
    if len(names) > MAX_COLUMNS:
        raise ImporterError([ImportIssue(name, "", f"{len(names)} analog channels; at most {MAX_COLUMNS}")])
    values = np.asarray(a.values, dtype=np.float64).T.copy()
    if not np.isfinite(values).all():
        values[~np.isfinite(values)] = np.nan
    return Table(name=name, columns=names, data=values, units={n: u for n, u in zip(names, a.units) if u},
                 descriptions={n: d for n, d in zip(names, a.descriptions) if d}, c3d_rate_hz=a.rate_hz,
                 point_labels=a.point_labels)
