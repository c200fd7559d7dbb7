"""A mapping proposed from the files themselves: the column names (``gyr_x``, ``GyroX``,
``acc.y [g]``, ``H_IM_gx``, ``I_PRX.ACCX``, Nexus's ``accel.x`` with the device in the channel's
description), the file names (one file per sensor: ``H_IM.csv``), the units written in the names
(``[deg/s]``, ``(mg)``, ``_m/s/s``) or the C3D's ANALOG:UNITS, and where no unit is written, the
values (an accelerometer's median norm tells m/s², g, mg or int16 counts of a ±2/4/8/16 g range;
a magnetometer's tells µT, nT or gauss).  What cannot be told is left open and named in
:attr:`Proposal.open`, for the user to fill in (page or JSON) — never guessed silently."""

from __future__ import annotations

import dataclasses
import math
import re
from dataclasses import dataclass, field

import numpy as np

from handbench.io.importer.mapping import TIME_UNITS, UNITS, ColumnMap, G, Mapping, TimeSpec

__all__ = ["ColumnGuess", "Proposal", "parse_column", "propose", "sensor_of_name", "time_unit_from_spacing"]

_QTY = {
    "gyr": ("gyroscope", "gyro", "gyr", "angularvelocity", "angularrate", "angvel", "omega", "g", "w"),
    "acc": ("accelerometer", "acceleration", "accel", "acc", "ac", "a"),
    "mag": ("magnetometer", "magneticfield", "magnetic", "magneto", "magn", "mag", "m", "b"),
}
_QTY_RE = {q: re.compile(r"^(?:raw|imu|sensor|cal)?(" + "|".join(words) + r")(x|y|z)$") for q, words in _QTY.items()}
_AXIS_FIRST = re.compile(r"^(x|y|z)(" + "|".join(w for ws in _QTY.values() for w in ws if len(w) > 2) + r")$")
_TIME = {"t", "ts", "time", "timestamp", "timestamps", "times", "sampletime", "elapsed", "elapsedtime", "tsec", "tms"}
_INDEX = {"sample", "samples", "frame", "frames", "packet", "packets", "counter", "count", "index", "idx", "n", "seq",
          "sequence", "samplenumber", "framenumber"}
_UNIT_ALIASES = {
    "rad/s": "rad/s", "rads": "rad/s", "rad/sec": "rad/s", "rad.s-1": "rad/s", "rad/s^1": "rad/s",
    "deg/s": "deg/s", "degs": "deg/s", "deg/sec": "deg/s", "dps": "deg/s", "°/s": "deg/s", "º/s": "deg/s",
    "deg.s-1": "deg/s",
    "m/s^2": "m/s^2", "m/s2": "m/s^2", "m/s/s": "m/s^2", "m/s²": "m/s^2", "ms^-2": "m/s^2", "m.s-2": "m/s^2",
    "ms-2": "m/s^2", "mps2": "m/s^2",
    "g": "g", "mg": "mg", "mm/s^2": "mm/s^2", "mm/s2": "mm/s^2", "mm/s²": "mm/s^2",
    "ut": "uT", "µt": "uT", "μt": "uT", "microtesla": "uT", "nt": "nT", "mt": "mT", "t": "T", "tesla": "T",
    "gauss": "G", "mgauss": "mG", "mgs": "mG",
    "counts": "counts", "lsb": "counts", "raw": "counts", "adc": "counts",
    "s": "s", "sec": "s", "seconds": "s", "ms": "ms", "msec": "ms", "us": "us", "µs": "us", "μs": "us",
    "usec": "us", "ns": "ns",
}
_UNIT_IN_NAME = re.compile(r"[\[(]([^\])]{1,16})[\])]\s*$")
_UNIT_SUFFIX = re.compile(r"_((?:rad|deg|m|mm)/s(?:/s|\^?2|²)?|dps|g|mg|ut|µt|nt|mt|gauss|ms|us|s)$", re.I)


@dataclass
class ColumnGuess:
    """What a column looks like it holds (``quantity`` None: not a sensor column)."""
    column: str
    sensor: str | None = None
    quantity: str | None = None
    axis: str | None = None
    unit: str | None = None  # from the name (or the C3D's ANALOG:UNITS)
    role: str = "data"  # data, time, index, unknown


@dataclass
class Proposal:
    """The proposed mapping, what was guessed from values (``guessed``: column → why) and what is
    left open (``open``: human-readable, each naming its file and column)."""
    mapping: Mapping
    guessed: dict[str, str] = field(default_factory=dict)
    open: list[str] = field(default_factory=list)
    ignored: list[str] = field(default_factory=list)  # "file: column" not mapped


def _tokens(text: str) -> list[str]:
    text = re.sub(r"([a-z0-9])([A-Z])", r"\1 \2", text)  # GyroX → Gyro X
    return [t.lower() for t in re.split(r"[^A-Za-z0-9µμ°]+", text) if t]


def _norm_unit(text: str) -> str | None:
    t = text.strip().replace(" ", "").replace("μ", "µ")
    if t in ("G",):  # gauss, not g: the case tells
        return "G"
    low = t.lower().replace("sec", "s") if t.lower() not in ("sec",) else "s"
    return _UNIT_ALIASES.get(t.lower()) or _UNIT_ALIASES.get(low)


def split_unit(name: str) -> tuple[str, str | None]:
    """``"acc.y [g]"`` → ``("acc.y", "g")``; ``"gx_deg/s"`` → ``("gx", "deg/s")``."""
    m = _UNIT_IN_NAME.search(name)
    if m:
        unit = _norm_unit(m.group(1))
        if unit:
            return name[:m.start()].strip(), unit
    m = _UNIT_SUFFIX.search(name)
    if m:
        unit = _norm_unit(m.group(1))
        stem = name[:m.start()]
        if unit and stem and unit not in ("s", "ms", "us") or unit and _tokens(stem) and _tokens(stem)[-1] in _TIME:
            return stem, unit
    return name, None


def sensor_of_name(text: str, sensors) -> str | None:
    """A hand-model sensor named in ``text`` (a file name, a C3D device description), case and
    separators ignored: ``i_prx``, ``I-PRX``, ``Glove:H_IM``."""
    toks = _tokens(text)
    compact = "".join(toks)
    hits = []
    for s in sensors:
        st = _tokens(s)
        n = len(st)
        if any(toks[i:i + n] == st for i in range(len(toks) - n + 1)) or compact == "".join(st):
            hits.append(s)
    return max(hits, key=len) if len(hits) >= 1 and len(set(hits)) == 1 else None


def parse_column(name: str, sensors, *, description: str = "", unit: str | None = None) -> ColumnGuess:
    """What a column's name (and a C3D channel's description and unit) says."""
    stem, name_unit = split_unit(name)
    toks = _tokens(stem)
    g = ColumnGuess(column=name, unit=name_unit or (_norm_unit(unit) if unit else None))
    compact = "".join(toks)
    if compact in _TIME or (len(toks) >= 1 and toks[0] in ("time", "timestamp") and len(toks) <= 2):
        g.role = "time"
        return g
    if compact in _INDEX:
        g.role = "index"
        return g
    sensor = None
    rest = toks
    for s in sorted(sensors, key=len, reverse=True):
        st = _tokens(s)
        n = len(st)
        for i in range(len(toks) - n + 1):
            if toks[i:i + n] == st:
                sensor, rest = s, toks[:i] + toks[i + n:]
                break
        if sensor:
            break
    if sensor is None and description:
        sensor = sensor_of_name(description, sensors)
    for k in range(min(3, len(rest)), 0, -1):  # the quantity and axis are the name's last words
        tail = "".join(rest[-k:])
        for q, rx in _QTY_RE.items():
            m = rx.match(tail)
            if m:
                g.sensor, g.quantity, g.axis = sensor, q, m.group(2)
                g.unit = unit_for(q, g.unit) or g.unit
                return g
        m = _AXIS_FIRST.match(tail)
        if m:
            word = m.group(2)
            q = next(q for q, ws in _QTY.items() if word in ws)
            g.sensor, g.quantity, g.axis = sensor, q, m.group(1)
            g.unit = unit_for(q, g.unit) or g.unit
            return g
    g.sensor = sensor
    g.role = "unknown"
    return g


def unit_for(quantity: str, unit: str | None) -> str | None:
    """``unit`` as one of the quantity's units (:data:`UNITS`), the case forgiven where the
    quantity decides (``G`` on an accelerometer is g; ``mg`` on a magnetometer is milligauss)."""
    if not unit or unit == "counts":
        return None
    if unit in UNITS[quantity]:
        return unit
    return next((u for u in UNITS[quantity] if u.lower() == unit.lower()), None)


def time_unit_from_spacing(dt: float) -> str | None:
    """The unit of a time column from its median row spacing, for sampling at 5–5000 Hz."""
    if not (dt > 0 and math.isfinite(dt)):
        return None
    for unit, lo, hi in (("s", 2e-4, 0.2), ("ms", 0.2, 200.0), ("us", 200.0, 2e5), ("ns", 2e5, 2e8)):
        if lo <= dt < hi:
            return unit
    return None


def _acc_unit(norm: float, integer: bool) -> tuple[str, float | None, str] | None:
    """(unit, counts per g or None, why) from an accelerometer's median norm."""
    if integer and norm > 200:
        for fs in (2, 4, 8, 16):
            per_g = 32768 / fs
            if abs(norm / per_g - 1) < 0.25:
                return "counts", per_g, f"median norm {norm:.0f} counts ≈ 1 g at ±{fs} g full scale"
    for unit, ref in (("m/s^2", G), ("g", 1.0), ("mg", 1000.0), ("mm/s^2", 1000 * G)):
        if abs(norm / ref - 1) < 0.25:
            return unit, None, f"median norm {norm:.4g} ≈ 1 g in {unit}"
    return None


def _mag_unit(norm: float) -> tuple[str, str] | None:
    """The earth's field is 25–65 µT."""
    for unit, f in (("uT", 1.0), ("G", 100.0), ("mG", 0.1), ("nT", 1e-3), ("T", 1e6), ("mT", 1e3)):
        if 15 <= norm * f <= 120:
            return unit, f"median norm {norm:.4g} ≈ the earth's field in {unit}"
    return None


def propose(tables: dict[str, list], sensors, *, base: Mapping | None = None) -> Proposal:
    """A mapping for ``tables`` (recording id → its :class:`~handbench.io.importer.tables.Table`
    list).  ``base``: a mapping the user gave — its columns are kept as they are and only columns
    it does not name are proposed."""
    sensors = tuple(sensors)
    all_tables = [t for ts in tables.values() for t in ts]
    sensor_files = dict(base.sensor_files) if base else {}
    for t in all_tables:  # a file named by a sensor whose columns name none: that sensor's file
        stem = _stem(t.name)
        if stem not in sensor_files and t.c3d_rate_hz is None and not any(
                parse_column(c, sensors).sensor for c in t.columns):
            s = sensor_of_name(stem, sensors)
            if s:
                sensor_files[stem] = s
    base_cols = list(base.columns) if base else []
    generic = {c.column for c in base_cols if c.sensor is None}
    explicit = {(c.column, c.sensor) for c in base_cols if c.sensor is not None}
    # every column keyed by the sensor it is of (the column's name or its file's); in_file: the
    # sensor came from the file name (such entries are merged into one per column name below)
    found: dict[tuple[str, str], tuple[ColumnGuess, bool]] = {}
    prop = Proposal(mapping=base or Mapping(columns=()))
    time_cols: dict[str, int] = {}
    values: dict[tuple[str, str], tuple[str, dict[str, np.ndarray]]] = {}  # (sensor, q) → (file, axis → values)
    for t in all_tables:
        file_sensor = sensor_files.get(_stem(t.name))
        for j, c in enumerate(t.columns):
            g = parse_column(c, sensors, description=t.descriptions.get(c, ""), unit=t.units.get(c))
            if g.role == "time":
                time_cols[c] = time_cols.get(c, 0) + 1
                continue
            sensor = g.sensor or file_sensor
            covered = (c, sensor) in explicit or (file_sensor is not None and c in generic)
            if g.role != "data":
                if not covered and c != (base.time.column if base else None):
                    prop.ignored.append(f"{t.name}: {c}")
                continue
            if sensor is None:
                if not covered:
                    prop.open.append(f"{t.name}: {c}: which sensor? (no sensor name in the column or the file name)")
                continue
            if covered or (c, sensor) in found:
                continue
            found[(c, sensor)] = (g, g.sensor is None)
            slot = values.setdefault((sensor, g.quantity), (t.name, {}))
            if slot[0] == t.name:
                slot[1][g.axis] = t.data[:, j]
    cols: dict[tuple[str, str], ColumnMap] = {}
    for (c, sensor), (g, _in_file) in found.items():  # units written in the name (or the C3D's UNITS)
        unit = unit_for(g.quantity, g.unit)
        if unit:
            cols[(c, sensor)] = ColumnMap(column=c, sensor=sensor, quantity=g.quantity, axis=g.axis, unit=unit)
    what = {"gyr": "rad/s, deg/s or counts with their scale", "acc": "m/s^2, g, mg or counts with their scale",
            "mag": "uT, nT, G or counts with their scale"}
    for (sensor, q), (tname, axes) in values.items():  # else from the values of the sensor's three axes together
        members = [k for k, (g, _) in found.items() if k[1] == sensor and g.quantity == q and k not in cols]
        if not members:
            continue
        unit = scale = None
        why = ""
        if sorted(axes) == ["x", "y", "z"] and q != "gyr":
            v = np.column_stack([axes[a] for a in "xyz"])
            v = v[np.all(np.isfinite(v), axis=1)]
            integer = v.size > 0 and bool(np.all(v == np.round(v)))
            norm = float(np.median(np.linalg.norm(v, axis=1))) if v.size else float("nan")
            r = (_acc_unit(norm, integer) if q == "acc" else None if integer else _mag_unit(norm)) \
                if math.isfinite(norm) else None
            if r and q == "acc":
                unit, per_g, why = r
                scale = None if per_g is None else 1.0 / per_g
            elif r:
                unit, why = r
        for k in members:
            if unit is None:
                prop.open.append(f"{tname}: {k[0]}: which unit? (not in the name; {what[q]})")
                continue
            g = found[k][0]
            cols[k] = ColumnMap(column=k[0], sensor=sensor, quantity=q, axis=g.axis, unit=unit, scale=scale,
                                scale_unit="g" if unit == "counts" else None)
            prop.guessed[f"{tname}: {k[0]}"] = why
    # columns of per-sensor files that read the same in every file: one entry, for any sensor's file
    by_name: dict[str, list[tuple[str, str]]] = {}
    for k in cols:
        if found[k][1]:
            by_name.setdefault(k[0], []).append(k)
    for name, keys in by_name.items():
        first = cols[keys[0]]
        if all(dataclasses.replace(cols[k], sensor=None) == dataclasses.replace(first, sensor=None) for k in keys):
            for k in keys:
                del cols[k]
            cols[(name, None)] = dataclasses.replace(first, sensor=None)
    cols.update({(c.column, c.sensor): c for c in base_cols})
    base_time = base.time if base else None
    if base_time and (base_time.column or base_time.rate_hz):
        time = base_time
    elif time_cols:
        name = max(time_cols, key=time_cols.get)
        unit = split_unit(name)[1]
        if unit not in TIME_UNITS:
            dts = [np.nanmedian(np.diff(t.column(name))) for t in all_tables if name in t.columns and len(t.data) > 1]
            unit = time_unit_from_spacing(float(np.median(dts))) if dts else None
        if unit is None:
            prop.open.append(f"time column {name!r}: which unit? (s, ms, us or ns)")
            unit = "s"
        time = TimeSpec(column=name, unit=unit)
    else:
        hints = [t.rate_hint_hz or t.c3d_rate_hz for t in all_tables if t.rate_hint_hz or t.c3d_rate_hz]
        time = TimeSpec(column=None, rate_hz=hints[0] if hints else None)
        if not hints:
            prop.open.append("no time column: give the rows' rate (Hz)")
    ordered = sorted(cols.values(), key=lambda c: (c.sensor or "", "gam".index(c.quantity[0]), c.axis, c.column))
    kinds = dict(base.kinds) if base else {}
    prop.mapping = Mapping(columns=tuple(ordered), time=time, sensor_files=sensor_files,
                           gyr_rate_hz=base.gyr_rate_hz if base else None, acc_rate_hz=base.acc_rate_hz if base else None,
                           kinds=kinds)
    return prop


def _stem(name: str) -> str:
    base = name.replace("\\", "/").rsplit("/", 1)[-1]
    return base.rsplit(".", 1)[0] if "." in base else base
