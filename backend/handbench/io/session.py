"""Load and validate a recording session (folder or ``.zip``); format in ``docs/session-format.md``.

Loading returns typed objects in SI units (rad/s, m/s², µT, s, m).  Everything wrong with a
session is collected as :class:`SessionIssue` (file, field, problem) and raised together as
:class:`SessionError`, so ``handbench check`` can list every problem at once.
"""

from __future__ import annotations

import dataclasses
import json
import math
import shutil
import tempfile
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from handbench.io.archive import short_name
from handbench.io.c3d import MarkerData, read_c3d_many
from handbench.io.limits import MAX_MANIFEST_BYTES, TableTooLarge, csv_header_columns, line_count, parquet_metadata, parquet_rows, too_many_values
from handbench.io.stream import StreamReport, missing_runs, place_on_grid
from handbench.model.hand import load_hand_model

__all__ = ["RECORDING_KINDS", "GRASPS", "Event", "GloveData", "Recording", "Session", "SessionIssue",
           "SessionError", "confined", "load_session", "named_files", "open_session_path", "parse_manifest"]

FORMAT = "handbench-session"
VERSION = 1
RECORDING_KINDS = ("sensor_calibration", "magnetometer_calibration", "anatomical_calibration",
                   "repeatability_flat", "repeatability_clenched", "static_grasps", "circular_pointing")
#: The ten grasps of Kieliba et al. Fig. 3 (GRASP taxonomy, Feix et al.).
GRASPS = ("book", "pencil", "open_hand", "hook_bag", "pinch_pin", "spherical_ball", "credit_card",
          "power_hammer", "lateral_key", "cylindrical_glass")
G = 9.80665
_GYR = {"rad/s": 1.0, "deg/s": math.pi / 180.0}
_ACC = {"m/s^2": 1.0, "g": G}
_MAG = {"uT": 1.0, "nT": 1e-3, "mT": 1e3, "G": 100.0}
MAX_JSON_DEPTH = 16
MAX_NUMBER_DIGITS = 40
MAX_RECORDINGS = 64
MAX_EVENTS = 10_000  # per recording
MAX_ID_CHARS = 128
MAX_GYR_RATE_HZ = 10_000.0
MAX_RATE_RATIO = 100


@dataclass(frozen=True)
class SessionIssue:
    file: str
    field: str
    problem: str

    def __str__(self) -> str:
        return f"{self.file}: {self.field}: {self.problem}"


class SessionError(ValueError):
    """A session that cannot be used; ``issues`` lists every problem found."""

    def __init__(self, issues: list[SessionIssue]):
        self.issues = list(issues)
        super().__init__("invalid session:\n" + "\n".join(f"  - {i}" for i in self.issues))


@dataclass(frozen=True)
class Event:
    name: str
    start_s: float
    end_s: float
    label: str | None = None
    trial: int | None = None


@dataclass(frozen=True)
class GloveData:
    """One recording of the glove, SI units.  Gyro at ``gyr_rate_hz``, acc/mag at ``acc_rate_hz``."""

    sensors: tuple[str, ...]
    t_s: np.ndarray  # (N,) gyro sample times
    gyr_rad_s: np.ndarray  # (S, N, 3)
    acc_m_s2: np.ndarray  # (S, M, 3)
    mag_uT: np.ndarray  # (S, M, 3), NaN for sensors without a magnetometer
    has_mag: np.ndarray  # (S,)
    gyr_rate_hz: float
    acc_rate_hz: float
    #: what placing the rows on the time grid found and did (None for data made in memory)
    stream: StreamReport | None = field(default=None, compare=False, repr=False)
    #: (S, N) True where a gyro sample was missing and bridged (None: every sample was there)
    gyr_bridged: np.ndarray | None = field(default=None, compare=False, repr=False)

    @property
    def duration_s(self) -> float:
        return float(self.t_s[-1] - self.t_s[0]) + 1.0 / self.gyr_rate_hz


@dataclass(frozen=True)
class Recording:
    id: str
    kind: str
    glove: GloveData
    vicon: MarkerData | None
    events: tuple[Event, ...]
    glove_file: str
    vicon_file: str | None
    #: the VICON clock given by hand (``{"offset_s", "drift"}``), used instead of estimating it
    vicon_sync: dict | None = None


@dataclass(frozen=True)
class Session:
    root: Path
    subject_id: str
    hand_length_m: float
    handedness: str
    recordings: tuple[Recording, ...]
    manifest: dict = field(repr=False)

    def recording(self, rec_id: str) -> Recording:
        for r in self.recordings:
            if r.id == rec_id:
                return r
        raise KeyError(rec_id)

    def by_kind(self, kind: str) -> tuple[Recording, ...]:
        return tuple(r for r in self.recordings if r.kind == kind)


def open_session_path(path: str | Path, workdir: str | Path, *, name: str | None = None) -> Path:
    """The folder holding ``session.json``: ``path`` itself, or the session in ``path`` (a
    ``.zip``) extracted into ``workdir`` — only the manifest and the files it names, every name and
    size checked (:mod:`handbench.io.archive`).  ``name`` is how problems call the file (the
    user's own name for it, never a server path); default ``path``."""
    from handbench.io.archive import ArchiveError, extract_session

    path = Path(path)
    shown = name or str(path)
    if path.is_dir():
        return path
    if not path.is_file():
        raise SessionError([SessionIssue(shown, "path", "no such file or folder")])
    if not zipfile.is_zipfile(path):
        raise SessionError([SessionIssue(shown, "path", "neither a session folder nor a .zip file")])
    try:
        return extract_session(path, Path(workdir), read_manifest=lambda data: named_files(parse_manifest(data)))
    except ArchiveError as e:
        raise SessionError([SessionIssue(shown, e.field, e.problem)]) from None


def parse_manifest(data: bytes) -> dict:
    """``session.json``'s bytes as an object, strictly: at most :data:`MAX_MANIFEST_BYTES`, UTF-8,
    standard JSON (no NaN or Infinity), numbers of at most :data:`MAX_NUMBER_DIGITS` characters and
    finite, nesting at most :data:`MAX_JSON_DEPTH` deep.  Raises :class:`SessionError`."""
    def bad(problem: str):
        return SessionError([SessionIssue("session.json", "json", problem)])

    if len(data) > MAX_MANIFEST_BYTES:
        raise bad(f"{len(data) / 1e6:.1f} MB; a manifest may have at most {MAX_MANIFEST_BYTES // 1024**2} MiB")

    def number(text: str):
        if len(text) > MAX_NUMBER_DIGITS:
            raise _NotJson(f"a number of {len(text)} characters (at most {MAX_NUMBER_DIGITS})")
        v = float(text) if any(c in text for c in ".eE") else int(text)
        if isinstance(v, float) and not math.isfinite(v):
            raise _NotJson(f"the number {text[:20]} is out of range")
        return v

    def constant(text: str):
        raise _NotJson(f"{text} is not a JSON number")

    try:
        man = json.loads(data.decode("utf-8"), parse_int=number, parse_float=number, parse_constant=constant)
    except UnicodeDecodeError:
        raise bad("not UTF-8 text") from None
    except _NotJson as e:
        raise bad(f"not valid JSON: {e}") from None
    except RecursionError:
        raise bad(f"nested deeper than {MAX_JSON_DEPTH} levels") from None
    except json.JSONDecodeError as e:
        raise bad(f"not valid JSON ({e.msg} at line {e.lineno}, column {e.colno})") from None
    if _depth(man) > MAX_JSON_DEPTH:
        raise bad(f"nested deeper than {MAX_JSON_DEPTH} levels")
    if not isinstance(man, dict):
        raise bad("the manifest must be an object")
    return man


class _NotJson(ValueError):
    pass


def _depth(obj) -> int:
    """Nesting depth of parsed JSON, without recursion (a hostile document may be deep)."""
    deepest, stack = 0, [(obj, 1)]
    while stack:
        o, d = stack.pop()
        if isinstance(o, (dict, list)):
            deepest = max(deepest, d)
            if d > MAX_JSON_DEPTH:
                return d
            stack.extend((v, d + 1) for v in (o.values() if isinstance(o, dict) else o))
    return deepest


def named_files(man: dict) -> list[str]:
    """The files a manifest names (itself, glove and VICON of each recording), relative to its folder."""
    recs = man.get("recordings")
    out = ["session.json"]
    for rec in recs if isinstance(recs, list) else []:
        if isinstance(rec, dict):
            out += [v for k in ("glove", "vicon") if isinstance(v := rec.get(k), str)]
    return out


def confined(root: Path, name) -> Path | None:
    """``root / name`` when ``name`` is a relative path that stays inside ``root`` (no absolute
    path, ``..`` or symlink out), else None.  Whether anything exists there is not looked at."""
    from handbench.io.archive import check_name

    if not isinstance(name, str) or check_name(name) is not None:
        return None
    target = root.joinpath(*[p for p in name.split("/") if p not in ("", ".")])
    try:
        if not target.resolve().is_relative_to(root.resolve()):
            return None
    except (OSError, RuntimeError, ValueError):
        return None
    return target


def load_session(path: str | Path, *, read_vicon: bool = True, name: str | None = None) -> Session:
    """Load a session folder or ``.zip``; raises :class:`SessionError` listing every problem
    (``name``: how they call the zip, default its path)."""
    path = Path(path)
    if path.is_file() and zipfile.is_zipfile(path):
        tmp = tempfile.mkdtemp(prefix="handbench-session-")
        try:
            root = open_session_path(path, tmp, name=name)
            return _load_folder(root, read_vicon=read_vicon)
        finally:
            shutil.rmtree(tmp, ignore_errors=True)
    return _load_folder(open_session_path(path, ".", name=name), read_vicon=read_vicon)


def _load_folder(root: Path, *, read_vicon: bool) -> Session:
    issues: list[SessionIssue] = []
    mpath = root / "session.json"
    if not mpath.is_file():
        raise SessionError([SessionIssue("session.json", "file", "missing manifest")])
    if mpath.stat().st_size > MAX_MANIFEST_BYTES:
        raise SessionError([SessionIssue("session.json", "json", f"larger than {MAX_MANIFEST_BYTES // 1024**2} MiB")])
    man = parse_manifest(mpath.read_bytes())

    def need(obj, key, typ, where):
        v = obj.get(key) if isinstance(obj, dict) else None
        if not isinstance(v, typ) or isinstance(v, bool) and typ is not bool:
            issues.append(SessionIssue("session.json", f"{where}{key}",
                                       f"required, must be {_TYPE_NAMES.get(typ, getattr(typ, '__name__', typ))}"))
            return None
        return v

    def name_of(obj, key, where):
        """A short identifier string (subject, recording id)."""
        v = need(obj, key, str, where)
        if v is None:
            return None
        if not 0 < len(v) <= MAX_ID_CHARS or any(ord(c) < 32 for c in v):
            issues.append(SessionIssue("session.json", f"{where}{key}",
                                       f"must be 1–{MAX_ID_CHARS} characters without control characters"))
            return None
        return v

    if man.get("format") != FORMAT:
        issues.append(SessionIssue("session.json", "format", f"must be {FORMAT!r}"))
    if man.get("version") != VERSION:
        issues.append(SessionIssue("session.json", "version", f"unsupported version {_show(man.get('version'))} (expected {VERSION})"))
    subj = man.get("subject") if isinstance(man.get("subject"), dict) else {}
    sid = name_of(subj, "id", "subject.")
    hl = need(subj, "hand_length_m", (int, float), "subject.")
    if hl is not None and not 0.10 <= hl <= 0.30:
        issues.append(SessionIssue("session.json", "subject.hand_length_m", f"{_show(hl)} m is not a human hand length (0.10–0.30 m)"))
        hl = None
    hand = subj.get("handedness")
    if hand != "right":
        issues.append(SessionIssue("session.json", "subject.handedness",
                                   f"{_show(hand)}: only right-hand gloves are supported (the model is a right hand)"))
    glove = man.get("glove") if isinstance(man.get("glove"), dict) else {}
    model = load_hand_model(hl or 0.194)
    sensors = need(glove, "sensors", list, "glove.") or []
    if any(not isinstance(x, str) for x in sensors):
        issues.append(SessionIssue("session.json", "glove.sensors", "must be a list of sensor names (strings)"))
        sensors = []
    elif "sensors" in glove and not sensors:
        issues.append(SessionIssue("session.json", "glove.sensors", "lists no sensor"))
    unknown = [x for x in sensors if x not in model.sensor_names]
    if unknown:
        issues.append(SessionIssue("session.json", "glove.sensors",
                                   f"unknown sensor(s) {', '.join(u[:40] for u in unknown[:5])}; the hand model has {', '.join(model.sensor_names)}"))
    if len(set(sensors)) != len(sensors):
        issues.append(SessionIssue("session.json", "glove.sensors", "a sensor is listed twice"))
    mags = glove.get("magnetometers", [])
    if not isinstance(mags, list) or any(not isinstance(m, str) or m not in sensors for m in mags):
        issues.append(SessionIssue("session.json", "glove.magnetometers", "must list sensors from glove.sensors"))
        mags = []
    gr = need(glove, "gyr_rate_hz", (int, float), "glove.")
    ar = need(glove, "acc_rate_hz", (int, float), "glove.")
    k = None
    for key, rate in (("gyr_rate_hz", gr), ("acc_rate_hz", ar)):
        if rate is not None and not 0 < rate <= MAX_GYR_RATE_HZ:
            issues.append(SessionIssue("session.json", f"glove.{key}", f"{_show(rate)} Hz: must be positive and at most "
                                                                       f"{MAX_GYR_RATE_HZ:g} Hz"))
            gr = None if key == "gyr_rate_hz" else gr
            ar = None if key == "acc_rate_hz" else ar
    if gr and ar:
        ratio = gr / ar
        if abs(ratio - round(ratio)) > 1e-9 or not 1 <= round(ratio) <= MAX_RATE_RATIO:
            issues.append(SessionIssue("session.json", "glove.acc_rate_hz",
                                       f"gyr_rate_hz must be a whole multiple (1–{MAX_RATE_RATIO}×) of acc_rate_hz"))
        else:
            k = int(round(ratio))
    units = glove.get("units") if isinstance(glove.get("units"), dict) else {}
    conv = {}
    for key, table in (("gyr", _GYR), ("acc", _ACC), ("mag", _MAG)):
        conv[key] = _unit_factor(units.get(key), key, table, issues)
    if issues:
        raise SessionError(issues)

    recs = man.get("recordings")
    if not isinstance(recs, list) or not recs:
        raise SessionError([SessionIssue("session.json", "recordings", "required, a non-empty list")])
    if len(recs) > MAX_RECORDINGS:
        raise SessionError([SessionIssue("session.json", "recordings", f"{len(recs)} recordings; at most {MAX_RECORDINGS}")])
    recordings = []
    seen = set()
    expected_markers = set(model.marker_names)
    for ri, rec in enumerate(recs):
        where = f"recordings[{ri}]."
        rid = name_of(rec, "id", where)
        kind = need(rec, "kind", str, where)
        gfile = need(rec, "glove", str, where)
        if rid in seen:
            issues.append(SessionIssue("session.json", f"{where}id", f"duplicate recording id {rid!r}"))
        seen.add(rid)
        if kind is not None and kind not in RECORDING_KINDS:
            issues.append(SessionIssue("session.json", f"{where}kind", f"unknown kind {_show(kind)}; one of {', '.join(RECORDING_KINDS)}"))
        gpath = confined(root, gfile) if gfile is not None else None
        if gfile is not None and gpath is None:
            issues.append(SessionIssue("session.json", f"{where}glove", _OUTSIDE))
        vfile = rec.get("vicon") if isinstance(rec, dict) else None
        vpath = None
        if vfile is not None:
            if not isinstance(vfile, str):
                issues.append(SessionIssue("session.json", f"{where}vicon", "must be a file name or null"))
            elif (vpath := confined(root, vfile)) is None:
                issues.append(SessionIssue("session.json", f"{where}vicon", _OUTSIDE))
            elif not vpath.is_file():
                issues.append(SessionIssue(short_name(vfile), "file", "missing file"))
        vsync = rec.get("vicon_sync") if isinstance(rec, dict) else None
        if vsync is not None:
            ok = isinstance(vsync, dict) and set(vsync) <= {"offset_s", "drift"} and "offset_s" in vsync and all(
                isinstance(v, (int, float)) and not isinstance(v, bool) for v in vsync.values())
            if not ok or abs(vsync.get("offset_s", 0)) > 1e6 or abs(vsync.get("drift", 0)) > 1e-3:
                issues.append(SessionIssue("session.json", f"{where}vicon_sync",
                                           "must be {\"offset_s\": seconds, \"drift\": fraction} (|drift| ≤ 0.001; "
                                           "drift optional)"))
                vsync = None
            elif vfile is None:
                issues.append(SessionIssue("session.json", f"{where}vicon_sync", "given for a recording without VICON"))
                vsync = None
            else:
                vsync = {"offset_s": float(vsync["offset_s"]), "drift": float(vsync.get("drift", 0.0))}
        if None in (rid, kind, gpath):
            continue
        n_before = len(issues)
        gdata = _read_glove(gpath, short_name(gfile), sensors, mags, gr, ar, k, conv, issues, kind)
        events = _read_events(rec.get("events", []), f"{where}events", gdata, kind, issues)
        if len(issues) == n_before and gdata is not None:
            recordings.append(Recording(id=rid, kind=kind, glove=gdata, vicon=None, events=events,
                                        glove_file=gfile, vicon_file=vfile, vicon_sync=vsync))
    if read_vicon and not issues:  # all C3D files at once, each parsed in its own process
        with_vicon = [i for i, r in enumerate(recordings) if r.vicon_file]
        data = read_c3d_many([confined(root, recordings[i].vicon_file) for i in with_vicon])
        for i, v in zip(with_vicon, data):
            vf = recordings[i].vicon_file
            if isinstance(v, ValueError):
                issues.append(SessionIssue(short_name(vf), "c3d", str(v)))
                continue
            missing = sorted(expected_markers - set(v.labels))
            if missing:
                issues.append(SessionIssue(short_name(vf), "POINT:LABELS",
                                           f"labels do not match the hand model: missing {', '.join(missing)}"))
            recordings[i] = dataclasses.replace(recordings[i], vicon=v)
    if issues:
        raise SessionError(issues)
    return Session(root=root, subject_id=sid, hand_length_m=float(hl), handedness=hand,
                   recordings=tuple(recordings), manifest=man)


_OUTSIDE = "must be a relative path inside the session folder (no absolute path, no '..')"
_TYPE_NAMES = {str: "a string", list: "a list", (int, float): "a number", int: "a whole number"}


def _show(value, limit: int = 40) -> str:
    """A value from the user's manifest, quoted and cut short for a message."""
    text = repr(value)
    return text if len(text) <= limit else text[:limit - 1] + "…"


def _unit_factor(spec, key: str, table: dict, issues: list[SessionIssue]):
    """``(factor, is_counts)``: SI value = raw × factor."""
    where = f"glove.units.{key}"
    if not isinstance(spec, dict) or not isinstance(spec.get("unit"), str):
        issues.append(SessionIssue("session.json", where, "required: {\"unit\": ...}"))
        return None
    unit = spec["unit"]
    if unit in table:
        return table[unit], False
    if unit == "counts":
        fs, fsu = spec.get("full_scale"), spec.get("full_scale_unit")
        if not isinstance(fs, (int, float)) or isinstance(fs, bool) or not 0 < fs < 1e9 or fsu not in table:
            issues.append(SessionIssue("session.json", where,
                                       f"counts need a positive full_scale and a full_scale_unit in {', '.join(table)}"))
            return None
        return fs * table[fsu] / 32768.0, True
    issues.append(SessionIssue("session.json", where, f"unknown unit {_show(unit)}; one of counts, {', '.join(table)}"))
    return None


def _table_header(path: Path) -> tuple[list, int | None]:
    """A glove table's column names, from its header (CSV) or footer (Parquet) alone, and its rows
    where the footer gives them (Parquet: :func:`~handbench.io.limits.parquet_rows`; a CSV's are
    counted once its columns are known to be right)."""
    if path.suffix.lower() == ".csv":
        import pandas as pd

        csv_header_columns(path)  # the header line bounded before pandas reads it (TableTooLarge)
        return list(pd.read_csv(path, nrows=0).columns), None
    if path.suffix.lower() == ".parquet":
        md = parquet_metadata(path)  # the footer bounded before it is parsed (TableTooLarge)
        schema = md.schema.to_arrow_schema()
        # a DataFrame's own index, stored as a column, is its index again when read (pandas' metadata)
        index = {c for c in (schema.pandas_metadata or {}).get("index_columns", []) if isinstance(c, str)}
        return [c for c in schema.names if c not in index], parquet_rows(md)
    raise ValueError("glove files must be .csv or .parquet")


def _read_table(path: Path):
    import pandas as pd

    if path.suffix.lower() == ".csv":
        return pd.read_csv(path, low_memory=False)
    if path.suffix.lower() == ".parquet":
        return pd.read_parquet(path)
    raise ValueError("glove files must be .csv or .parquet")


def _unreadable(path: Path, e: Exception) -> str:
    """Why a glove table could not be read, in the user's terms (no library text, no paths)."""
    import re

    kind = "CSV" if path.suffix.lower() == ".csv" else "Parquet" if path.suffix.lower() == ".parquet" else None
    if kind is None:
        return "glove files must be .csv or .parquet"
    line = re.search(r"line (\d+)", str(e))
    if kind == "CSV" and line:
        return f"not a readable CSV table (line {line.group(1)} does not fit the header's columns)"
    if isinstance(e, UnicodeDecodeError):
        return f"not a readable {kind} table (not UTF-8 text)"
    return f"not a readable {kind} table"


def _read_glove(path, gfile, sensors, mags, gr, ar, k, conv, issues, kind=None) -> GloveData | None:
    """``path``: the table (already confined to the session folder); ``gfile``: its name in
    messages; ``kind``: the recording's (a calibration recording must be nearly complete).  Rows
    are placed on the nominal time grid (:mod:`handbench.io.stream`): missing samples NaN (acc,
    mag) or bridged (gyro), duplicates dropped, all of it counted in ``GloveData.stream``."""
    import pandas as pd

    if not path.is_file():
        issues.append(SessionIssue(gfile, "file", "missing file"))
        return None
    try:
        names, rows = _table_header(path)
    except TableTooLarge as e:
        issues.append(SessionIssue(gfile, "file", str(e)))
        return None
    except Exception as e:  # pandas/pyarrow raise many types on a broken file
        issues.append(SessionIssue(gfile, "file", _unreadable(path, e)))
        return None
    n_before = len(issues)
    if any(not isinstance(c, str) for c in names):
        issues.append(SessionIssue(gfile, "columns", "column names must be text"))
        return None
    if len(set(names)) != len(names):
        issues.append(SessionIssue(gfile, "columns", "a column name appears twice"))
        return None
    cols = set(names)
    if "t_s" not in cols:
        issues.append(SessionIssue(gfile, "t_s", "missing timestamp column"))
        return None
    known = {"t_s"}
    for s in sensors:
        known |= {f"{s}_{q}{a}" for q in "ga" for a in "xyz"}
        if s in mags:
            known |= {f"{s}_m{a}" for a in "xyz"}
    extra = sorted(cols - known)
    if extra:
        heads = sorted({c.rsplit("_", 1)[0] for c in extra})
        shown = ", ".join(short_name(h)[:40] for h in heads[:8]) + (" …" if len(heads) > 8 else "")
        issues.append(SessionIssue(gfile, "columns", f"unknown sensor or column(s): {shown} "
                                                     f"(not in glove.sensors/magnetometers)"))
    miss = sorted(known - cols)
    if miss:
        issues.append(SessionIssue(gfile, "columns", f"missing column(s): {', '.join(miss[:12])}"
                                                     + (" …" if len(miss) > 12 else "")))
    if len(issues) > n_before:
        return None
    if rows is None:  # the header names exactly the columns wanted: now the size, then the values
        rows = line_count(path)
    why = too_many_values(rows, len(names))  # before the values are parsed (handbench.io.limits)
    if why:
        issues.append(SessionIssue(gfile, "file", why))
        return None
    try:
        df = _read_table(path)
    except Exception as e:
        issues.append(SessionIssue(gfile, "file", _unreadable(path, e)))
        return None
    if list(df.columns) != names:  # the body parsed to other columns than its header named
        issues.append(SessionIssue(gfile, "columns", "column names must be text" if any(
            not isinstance(c, str) for c in df.columns) else "the table's columns differ from its header's"))
        return None
    for c in names:  # numbers only: text, booleans, lists or dates in a column are the user's mistake
        col = df[c]
        if pd.api.types.is_bool_dtype(col) or not (pd.api.types.is_integer_dtype(col) or pd.api.types.is_float_dtype(col)):
            issues.append(SessionIssue(gfile, c, _not_numeric(col)))
        elif pd.api.types.is_float_dtype(col):
            inf = np.isinf(col.to_numpy(dtype=np.float64, na_value=np.nan))
            if inf.any():  # as the importer: a sample not recorded is empty or NaN, never ±inf (or 1e400)
                issues.append(SessionIssue(gfile, c, f"holds an infinite value at data row {int(np.argmax(inf)) + 1} "
                                                     f"({int(inf.sum())} in all): a sample the glove did not record is "
                                                     f"an empty cell or NaN"))
    if len(issues) > n_before:
        return None
    report = StreamReport()
    placed = place_on_grid(df["t_s"].to_numpy(dtype=np.float64), gr, report)
    if isinstance(placed, str):
        issues.append(SessionIssue(gfile, "t_s", placed))
        return None
    table = _float_columns(df, placed.rows)  # rows in time order, one column after another in memory
    colidx = {c: i for i, c in enumerate(df.columns)}
    int16 = {c for c in df.columns if str(df[c].dtype) in _INT16_DTYPES}  # integers within ±32768 by their type
    index = placed.index
    # acc/mag lie on every k-th grid instant; which ones (the phase) the rows say: the first
    # sensor's accelerometer decides, and the grid starts at one of its instants
    acc_at = np.isfinite(table[:, colidx[f"{sensors[0]}_ax"]]) if sensors else np.zeros(len(index), bool)
    shift = 0
    if acc_at.any():
        shift = int(np.bincount(index[acc_at] % k, minlength=k).argmax())
        if shift:
            keep = index >= shift
            table, index, acc_at = table[keep], index[keep] - shift, acc_at[keep]
    n = int(index[-1]) + 1 if index.size else 0
    if n < 2:
        issues.append(SessionIssue(gfile, "t_s", "fewer than two samples"))
        return None
    report.samples, report.missing_samples = n, n - int(index.size)
    rows_used = placed.rows[placed.index >= shift]  # the table rows behind ``index``
    t = placed.t0_s + (np.arange(n) + shift) * placed.spacing_s
    if report.max_jitter_ms < 1e-6:  # clean stamps: keep them exactly (the grid's arithmetic differs by 1e-14 s)
        t = np.interp(np.arange(n), index, df["t_s"].to_numpy(dtype=np.float64)[rows_used])
    present = np.zeros(n, bool)
    present[index] = True
    runs = missing_runs(present)
    report.gaps = len(runs)
    report.longest_gap_s = max((b - a for a, b in runs), default=0) * placed.spacing_s
    report.gap_intervals_s = [(round(float(t[a]), 4), round(float(t[b - 1] + placed.spacing_s), 4)) for a, b in runs[:50]]
    on_acc = index % k == 0
    s_count = len(sensors)
    m_count = -(-n // k)
    gyr = np.full((s_count, n, 3), np.nan)
    bridged = np.zeros((s_count, n), bool)
    acc = np.full((s_count, m_count, 3), np.nan)
    mag = np.full((s_count, m_count, 3), np.nan)
    acc_index = index[on_acc] // k
    (fg, cg), (fa, ca), (fm, cm) = conv["gyr"], conv["acc"], conv["mag"]
    calibration = kind in ("sensor_calibration", "magnetometer_calibration", "anatomical_calibration")
    for si, s in enumerate(sensors):
        for q, fac, counts in (("g", fg, cg), ("a", fa, ca), ("m", fm, cm)):
            if q == "m" and s not in mags:
                continue
            name = {"g": "gyr", "a": "acc", "m": "mag"}[q]
            names3 = [f"{s}_{q}{a}" for a in "xyz"]
            raw = table[:, [colidx[c] for c in names3]]
            if q != "g":  # values between the acc/mag instants: a few are a logger's glitch, many a wrong rate
                stray = _rows_any_finite(raw) & ~on_acc
                n_stray = int(np.count_nonzero(stray))
                if n_stray > max(1.0, 0.01 * np.count_nonzero(on_acc)):
                    issues.append(SessionIssue(gfile, f"{s}_{q}*", f"{name} values on rows between the {ar} Hz "
                                                                    f"samples (row {int(rows_used[np.flatnonzero(stray)[0]])}): "
                                                                    f"wrong rate?"))
                    continue
                report.stray_acc_rows += n_stray
            vals = raw if q == "g" else raw[on_acc]
            if counts and not int16.issuperset(names3) and _not_counts(vals[_rows_all_finite(vals)]):
                issues.append(SessionIssue(gfile, f"{s}_{q}*", f"unit mismatch: {name} declared as int16 counts "
                                                                f"but holds non-integer or out-of-range values"))
                continue
            if q == "g":
                if index.size == n:  # a row on every instant (``index`` is then 0 … n-1)
                    grid = vals * fac
                else:
                    grid = np.full((n, 3), np.nan)
                    grid[index] = vals * fac
                ok = _rows_all_finite(grid)
                if ok.sum() < 2:
                    issues.append(SessionIssue(gfile, f"{s}_g*", "the gyroscope has fewer than two samples"))
                    continue
                if not ok.all():  # bridged linearly: the filters integrate every instant
                    x = np.arange(n)
                    for a in range(3):
                        grid[~ok, a] = np.interp(x[~ok], x[ok], grid[ok, a])
                report.gyr_bridged[s] = int(np.count_nonzero(~ok))
                bridged[si] = ~ok
                longest = max((b - a for a, b in missing_runs(ok)), default=0) * placed.spacing_s
                if calibration and (report.gyr_bridged[s] > 0.1 * n or longest > 0.5):
                    issues.append(SessionIssue(gfile, f"{s}_g*", f"too little data for a calibration recording: "
                                                                  f"{100 * report.gyr_bridged[s] / n:.1f} % of the "
                                                                  f"gyroscope samples missing, the longest gap "
                                                                  f"{longest:.2f} s (at most 10 % and 0.5 s)"))
                    continue
                gyr[si] = grid
            else:
                out = acc if q == "a" else mag
                out[si, acc_index] = vals * fac
                partial = ~_rows_all_finite(out[si])
                out[si, partial] = np.nan  # a vector with an axis missing is missing
                missing = int(np.count_nonzero(partial))
                (report.acc_missing if q == "a" else report.mag_missing)[s] = missing
                if missing == m_count:
                    issues.append(SessionIssue(gfile, f"{s}_{q}*", f"no {name} sample at all"))
                    continue
        if not np.any(np.isfinite(acc[si])):
            continue
        norm = float(np.nanmedian(np.linalg.norm(acc[si], axis=1)))
        if not 0.6 * G <= norm <= 1.4 * G:
            issues.append(SessionIssue(gfile, f"{s}_a*", f"unit mismatch: median accelerometer norm is {norm:.3g} m/s² "
                                                          f"after conversion, expected ≈ {G} (check glove.units.acc)"))
        if np.all(np.isfinite(gyr[si])) and np.max(np.abs(gyr[si])) > 40.0:
            issues.append(SessionIssue(gfile, f"{s}_g*", f"unit mismatch: gyroscope reaches {np.max(np.abs(gyr[si])):.3g} "
                                                          f"rad/s after conversion — deg/s declared as rad/s? (check glove.units.gyr)"))
    if len(issues) > n_before:
        return None
    has = np.array([s in mags for s in sensors])
    return GloveData(sensors=tuple(sensors), t_s=t, gyr_rad_s=gyr, acc_m_s2=acc, mag_uT=mag, has_mag=has,
                     gyr_rate_hz=float(gr), acc_rate_hz=float(ar), stream=report,
                     gyr_bridged=bridged if bridged.any() else None)


#: column types whose values are int16 counts by construction (the unit check has nothing to find)
_INT16_DTYPES = {"int8", "int16", "uint8", "Int8", "Int16", "UInt8"}


def _float_columns(df, rows: np.ndarray) -> np.ndarray:
    """``df.to_numpy(float64, na_value=NaN)[rows]``, in Fortran order: each column's values
    contiguous, as the per-sensor reads below take them (three columns at a time)."""
    identity = rows.size == len(df) and bool(np.all(rows[1:] > rows[:-1])) and (rows.size == 0 or rows[0] == 0)
    out = np.empty((rows.size, df.shape[1]), order="F")
    for i, c in enumerate(df.columns):
        col = df[c].to_numpy(dtype=np.float64, na_value=np.nan)
        out[:, i] = col if identity else col[rows]
    return out


def _rows_all_finite(x: np.ndarray) -> np.ndarray:
    """``np.all(np.isfinite(x), axis=1)`` of an (n, 3) array, column by column (a reduction over
    a length-3 axis is several times slower)."""
    return np.isfinite(x[:, 0]) & np.isfinite(x[:, 1]) & np.isfinite(x[:, 2])


def _rows_any_finite(x: np.ndarray) -> np.ndarray:
    return np.isfinite(x[:, 0]) | np.isfinite(x[:, 1]) | np.isfinite(x[:, 2])


def _not_counts(v: np.ndarray) -> bool:
    """Whether finite values are not int16 counts (not integers, or beyond ±32768)."""
    return bool(np.any(v != np.round(v)) or np.any(np.abs(v) > 32768))


def _not_numeric(col) -> str:
    """Why a column is not a column of numbers, with the first offending value and its row."""
    import pandas as pd

    if pd.api.types.is_bool_dtype(col):
        return "holds true/false values, not numbers"
    if col.dtype == object or pd.api.types.is_string_dtype(col):
        def number(v) -> bool:
            if isinstance(v, bool) or not isinstance(v, (str, int, float)):
                return v is None
            try:
                float(v)
                return True
            except ValueError:
                return False

        row = next((i for i, v in enumerate(col.to_numpy()) if not number(v)), None)
        if row is not None:
            return f"holds a value that is not a number at row {row}: {_show(col.iloc[row], 30)}"
    return f"holds {col.dtype} values, not numbers"


def _read_events(events, where, glove: GloveData | None, kind, issues) -> tuple[Event, ...]:
    if not isinstance(events, list):
        issues.append(SessionIssue("session.json", where, "must be a list"))
        return ()
    if len(events) > MAX_EVENTS:
        issues.append(SessionIssue("session.json", where, f"{len(events)} events; at most {MAX_EVENTS} per recording"))
        return ()
    out = []
    n_before = len(issues)
    t0 = float(glove.t_s[0]) if glove is not None else -math.inf
    # an event may end at the instant after the last sample
    t1 = float(glove.t_s[-1]) + 1.0 / glove.gyr_rate_hz if glove is not None else math.inf
    slack = 0.5 / glove.gyr_rate_hz if glove is not None else 0.0  # the grid is fitted to jittered stamps
    for i, e in enumerate(events):
        w = f"{where}[{i}]"
        if len(issues) - n_before >= 20:
            issues.append(SessionIssue("session.json", where, "more problems in the events (the first 20 are listed)"))
            break
        if not isinstance(e, dict) or not isinstance(e.get("name"), str) or not 0 < len(e["name"]) <= MAX_ID_CHARS:
            issues.append(SessionIssue("session.json", w, f"an event needs a name (1–{MAX_ID_CHARS} characters), "
                                                          f"start_s and end_s"))
            continue
        a, b = e.get("start_s"), e.get("end_s")
        if not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in (a, b)) or not a < b:
            issues.append(SessionIssue("session.json", w, "start_s and end_s must be numbers with start_s < end_s"))
            continue
        if a < t0 - slack or b > t1 + slack:
            issues.append(SessionIssue("session.json", w, f"[{a}, {b}] s lies outside the recording ({t0:.3f}–{t1:.3f} s)"))
            continue
        label = e.get("label")
        if label is not None and (not isinstance(label, str) or len(label) > MAX_ID_CHARS):
            issues.append(SessionIssue("session.json", f"{w}.label", f"must be text of at most {MAX_ID_CHARS} characters"))
            continue
        if kind == "static_grasps" and e["name"] == "grasp" and label not in GRASPS:
            issues.append(SessionIssue("session.json", f"{w}.label", f"unknown grasp {label!r}; one of {', '.join(GRASPS)}"))
            continue
        trial = e.get("trial")
        if trial is not None and (not isinstance(trial, int) or isinstance(trial, bool)):
            issues.append(SessionIssue("session.json", f"{w}.trial", "must be a whole number"))
            continue
        out.append(Event(name=e["name"], start_s=float(a), end_s=float(b), label=label, trial=trial))
    return tuple(out)
