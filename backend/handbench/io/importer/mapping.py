"""The import mapping: which column of a logger's files is which sensor, quantity and axis, in
which unit, on which clock — saved as a small JSON file so the next recording of the same glove
imports in one step (``docs/bring-your-own-glove.md`` has the format).

Pure data and validation: no file is read here.
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, field

from handbench.io.session import RECORDING_KINDS, parse_manifest

__all__ = ["FORMAT", "QUANTITIES", "UNITS", "TIME_UNITS", "ColumnMap", "ImportIssue", "ImporterError", "Mapping",
           "TimeSpec", "si_factor"]

FORMAT = "handbench-import-mapping"
VERSION = 1
QUANTITIES = ("gyr", "acc", "mag")
AXES = ("x", "y", "z")
G = 9.80665
#: SI factor of each unit a column may be in (gyr → rad/s, acc → m/s², mag → µT); "counts" takes a
#: ``scale`` in one of these units per count
UNITS: dict[str, dict[str, float]] = {
    "gyr": {"rad/s": 1.0, "deg/s": math.pi / 180.0},
    "acc": {"m/s^2": 1.0, "g": G, "mg": G * 1e-3, "mm/s^2": 1e-3},
    "mag": {"uT": 1.0, "nT": 1e-3, "mT": 1e3, "T": 1e6, "G": 100.0, "mG": 0.1},
}
TIME_UNITS = {"s": 1.0, "ms": 1e-3, "us": 1e-6, "ns": 1e-9}
MAX_COLUMNS = 4096
MAX_NAME_CHARS = 200
MAX_MAPPING_BYTES = 1024 * 1024


@dataclass(frozen=True)
class ImportIssue:
    """One problem, named by the file and the column (or field) it is in."""
    file: str
    column: str
    problem: str

    def __str__(self) -> str:
        return f"{self.file}: {self.column}: {self.problem}" if self.column else f"{self.file}: {self.problem}"


class ImporterError(ValueError):
    """Recordings that cannot be imported; ``issues`` lists every problem found."""

    def __init__(self, issues: list[ImportIssue]):
        self.issues = list(issues)
        super().__init__("cannot import:\n" + "\n".join(f"  - {i}" for i in self.issues))


@dataclass(frozen=True)
class ColumnMap:
    """One column: ``sensor`` (a hand-model name; None: the sensor of the file it is in, from
    :attr:`Mapping.sensor_files`), ``quantity`` (gyr, acc, mag), ``axis`` (x, y, z), ``unit`` (one
    of :data:`UNITS` for the quantity, or ``counts``: SI = (raw − offset) · scale · scale_unit)."""
    column: str
    quantity: str
    axis: str
    unit: str
    sensor: str | None = None
    scale: float | None = None
    scale_unit: str | None = None
    offset: float = 0.0

    def factor(self) -> float:
        """SI value per raw unit (after subtracting ``offset``)."""
        if self.unit == "counts":
            return float(self.scale) * UNITS[self.quantity][self.scale_unit]
        return UNITS[self.quantity][self.unit]


@dataclass(frozen=True)
class TimeSpec:
    """The recordings' clock: a time ``column`` in ``unit``, or, without one, every row at ``rate_hz``."""
    column: str | None = None
    unit: str = "s"
    rate_hz: float | None = None


@dataclass(frozen=True)
class Mapping:
    """How a glove's files become a handbench session (see the module docstring).  ``gyr_rate_hz``
    and ``acc_rate_hz`` are the nominal rates (None: measured from the time column);
    ``kinds``: recording id → kind."""
    columns: tuple[ColumnMap, ...]
    time: TimeSpec = TimeSpec()
    sensor_files: dict[str, str] = field(default_factory=dict)
    gyr_rate_hz: float | None = None
    acc_rate_hz: float | None = None
    kinds: dict[str, str] = field(default_factory=dict)

    def to_json(self) -> dict:
        cols = []
        for c in self.columns:
            d = {"column": c.column, "sensor": c.sensor, "quantity": c.quantity, "axis": c.axis, "unit": c.unit}
            if c.unit == "counts":
                d.update(scale=c.scale, scale_unit=c.scale_unit)
                if c.offset:
                    d["offset"] = c.offset
            cols.append(d)
        return {"format": FORMAT, "version": VERSION, "time": {k: v for k, v in asdict(self.time).items() if v is not None},
                "rates": {k: v for k, v in (("gyr_hz", self.gyr_rate_hz), ("acc_hz", self.acc_rate_hz)) if v is not None},
                "sensor_files": dict(self.sensor_files), "columns": cols, "kinds": dict(self.kinds)}

    def dumps(self) -> str:
        return json.dumps(self.to_json(), indent=1, ensure_ascii=False) + "\n"

    @classmethod
    def loads(cls, data: bytes | str, *, name: str = "mapping.json") -> Mapping:
        """A mapping from its JSON text, strictly checked: :class:`ImporterError` naming every problem."""
        raw = data.encode("utf-8") if isinstance(data, str) else data
        if len(raw) > MAX_MAPPING_BYTES:
            raise ImporterError([ImportIssue(name, "", f"{len(raw)} bytes; a mapping may have at most 1 MiB")])
        from handbench.io.session import SessionError

        try:
            doc = parse_manifest(raw)  # the manifest's strict JSON rules: limits, finite numbers, depth
        except SessionError as e:
            raise ImporterError([ImportIssue(name, "json", i.problem) for i in e.issues]) from None
        return cls.from_json(doc, name=name)

    @classmethod
    def from_json(cls, doc, *, name: str = "mapping.json") -> Mapping:
        from handbench.model.hand import load_hand_model

        sensors = set(load_hand_model().sensor_names)
        issues: list[ImportIssue] = []

        def bad(where: str, problem: str) -> None:
            issues.append(ImportIssue(name, where, problem))

        if not isinstance(doc, dict):
            raise ImporterError([ImportIssue(name, "", "a mapping is a JSON object")])
        if doc.get("format") != FORMAT:
            bad("format", f"must be {FORMAT!r}")
        if doc.get("version") != VERSION:
            bad("version", f"unsupported version {doc.get('version')!r} (expected {VERSION})")
        t = doc.get("time", {})
        time = TimeSpec()
        if not isinstance(t, dict) or set(t) - {"column", "unit", "rate_hz"}:
            bad("time", "must be {\"column\": name, \"unit\": s|ms|us|ns} or {\"rate_hz\": Hz}")
        else:
            col, unit, rate = t.get("column"), t.get("unit", "s"), t.get("rate_hz")
            if col is not None and not _name_ok(col):
                bad("time.column", f"must be a column name of 1–{MAX_NAME_CHARS} characters")
            elif unit not in TIME_UNITS:
                bad("time.unit", f"unknown unit {_show(unit)}; one of {', '.join(TIME_UNITS)}")
            elif rate is not None and not _rate_ok(rate):
                bad("time.rate_hz", f"{_show(rate)}: a rate in Hz, positive and at most 10000")
            elif col is None and rate is None:
                bad("time", "give a time column, or the rows' rate_hz when the files have none")
            else:
                time = TimeSpec(column=col, unit=unit, rate_hz=None if rate is None else float(rate))
        rates = doc.get("rates", {})
        gr = ar = None
        if not isinstance(rates, dict) or set(rates) - {"gyr_hz", "acc_hz"}:
            bad("rates", "must be {\"gyr_hz\": Hz, \"acc_hz\": Hz} (either optional)")
        else:
            for key in ("gyr_hz", "acc_hz"):
                v = rates.get(key)
                if v is not None and not _rate_ok(v):
                    bad(f"rates.{key}", f"{_show(v)}: a rate in Hz, positive and at most 10000")
            gr, ar = (float(rates[k]) if _rate_ok(rates.get(k)) else None for k in ("gyr_hz", "acc_hz"))
        sf = doc.get("sensor_files", {})
        if not isinstance(sf, dict) or any(not _name_ok(k) or v not in sensors for k, v in sf.items()):
            bad("sensor_files", "must map file names (without extension) to hand-model sensors "
                                f"({', '.join(sorted(sensors))})")
            sf = {}
        kinds = doc.get("kinds", {})
        if not isinstance(kinds, dict) or any(not _name_ok(k) or v not in RECORDING_KINDS for k, v in kinds.items()):
            bad("kinds", f"must map recording ids to kinds ({', '.join(RECORDING_KINDS)})")
            kinds = {}
        cols_doc = doc.get("columns")
        cols: list[ColumnMap] = []
        if not isinstance(cols_doc, list) or not cols_doc:
            bad("columns", "required: a non-empty list of {column, sensor, quantity, axis, unit}")
            cols_doc = []
        if len(cols_doc) > MAX_COLUMNS:
            bad("columns", f"{len(cols_doc)} columns; at most {MAX_COLUMNS}")
            cols_doc = []
        seen = set()
        for i, c in enumerate(cols_doc):
            where = f"columns[{i}]"
            if not isinstance(c, dict) or not _name_ok(c.get("column")):
                bad(where, "needs a column name")
                continue
            where = f"columns[{i}] ({c['column'][:40]})"
            try:
                cm = column_map(c)
            except ValueError as e:
                bad(where, str(e))
                continue
            if cm.sensor is not None and cm.sensor not in sensors:
                bad(where, f"unknown sensor {_show(cm.sensor)}; the hand model has {', '.join(sorted(sensors))}")
                continue
            key = (cm.column, cm.sensor)
            if key in seen:
                bad(where, "the column is mapped twice")
            seen.add(key)
            cols.append(cm)
        if issues:
            raise ImporterError(issues)
        return cls(columns=tuple(cols), time=time, sensor_files=dict(sf), gyr_rate_hz=gr, acc_rate_hz=ar,
                   kinds=dict(kinds))


def column_map(c: dict) -> ColumnMap:
    """One column's entry checked: ``ValueError`` saying what is wrong."""
    extra = set(c) - {"column", "sensor", "quantity", "axis", "unit", "scale", "scale_unit", "offset"}
    if extra:
        raise ValueError(f"unknown field(s) {', '.join(sorted(extra))[:60]}")
    q, axis, unit = c.get("quantity"), c.get("axis"), c.get("unit")
    if q not in QUANTITIES:
        raise ValueError(f"quantity {_show(q)}: one of {', '.join(QUANTITIES)}")
    if axis not in AXES:
        raise ValueError(f"axis {_show(axis)}: one of x, y, z")
    sensor = c.get("sensor")
    if sensor is not None and not isinstance(sensor, str):
        raise ValueError("sensor must be a hand-model sensor name or null (the file's sensor)")
    if unit == "counts":
        scale, su, off = c.get("scale"), c.get("scale_unit"), c.get("offset", 0.0)
        if not _num(scale) or not 0 < scale < 1e9:
            raise ValueError("counts need a positive scale (the value of one count in scale_unit)")
        if su not in UNITS[q]:
            raise ValueError(f"scale_unit {_show(su)}: one of {', '.join(UNITS[q])}")
        if not _num(off) or abs(off) > 1e12:
            raise ValueError("offset must be a number (subtracted from the counts before scaling)")
        return ColumnMap(column=c["column"], sensor=sensor, quantity=q, axis=axis, unit="counts", scale=float(scale),
                         scale_unit=su, offset=float(off))
    if unit not in UNITS[q]:
        raise ValueError(f"unit {_show(unit)} is not a {q} unit; one of counts, {', '.join(UNITS[q])}")
    return ColumnMap(column=c["column"], sensor=sensor, quantity=q, axis=axis, unit=unit)


def si_factor(quantity: str, unit: str) -> float:
    return UNITS[quantity][unit]


def _num(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _rate_ok(v) -> bool:
    return _num(v) and 0 < v <= 10_000


def _name_ok(v) -> bool:
    return isinstance(v, str) and 0 < len(v) <= MAX_NAME_CHARS and not any(ord(ch) < 32 for ch in v)


def _show(v, limit: int = 30) -> str:
    t = repr(v)
    return t if len(t) <= limit else t[:limit - 1] + "…"
