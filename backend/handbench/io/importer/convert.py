"""A folder of a glove's recordings → a handbench session (``docs/bring-your-own-glove.md``).

The folder holds one recording per sub-folder (its files: one per sensor, or one wide file, and
optionally a C3D and ``events.csv``), or one recording per wide file at the top (``<id>.csv``
with ``<id>.c3d`` and ``<id>.events.csv`` beside it), or — files named by sensor only — one
recording.  Each file's rows are placed on the recording's time grid (:mod:`handbench.io.stream`:
jitter, drops and duplicates handled as the loader does), the sensors' files joined on one grid,
the values converted to SI and written as a session (Parquet, float64, SI units), which
:func:`handbench.io.session.load_session` then checks like any other.
"""

from __future__ import annotations

import math
import shutil
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from handbench.io.importer.detect import Proposal, _stem, propose, sensor_of_name
from handbench.io.importer.mapping import TIME_UNITS, ImporterError, ImportIssue, Mapping
from handbench.io.importer.tables import TABLE_SUFFIXES, Table, read_c3d_table, read_table
from handbench.io.session import RECORDING_KINDS
from handbench.io.stream import MAX_SPAN_PER_ROW, StreamReport, place_on_grid

__all__ = ["SourceRecording", "discover", "guess_kind", "import_folder", "list_files", "read_sources", "write_session"]

MAX_RECORDINGS = 64
MAX_FILES = 2000
_KIND_WORDS = (("sensor_calibration", ("sensorcal", "sensor_cal", "imucal", "statics", "sixpos", "6pos")),
               ("magnetometer_calibration", ("magcal", "mag_cal", "magnetometer", "mag")),
               ("anatomical_calibration", ("anat", "anatomical")),
               ("repeatability_flat", ("flat",)),
               ("repeatability_clenched", ("clench", "fist")),
               ("static_grasps", ("grasp",)),
               ("circular_pointing", ("point", "circular", "circle")))


@dataclass
class SourceRecording:
    """One recording's files, named relative to the source folder."""
    id: str
    tables: list[str] = field(default_factory=list)
    c3d: str | None = None
    events: str | None = None


def guess_kind(rec_id: str) -> str | None:
    """The recording kind a name says (``static_grasps``, ``S01_magcal``, ``anat-2``)."""
    low = rec_id.lower().replace("-", "_").replace(" ", "_")
    for kind in RECORDING_KINDS:
        if kind in low:
            return kind
    compact = low.replace("_", "")
    for kind, words in _KIND_WORDS:
        if any(w.replace("_", "") in compact for w in words):
            return kind
    return None


def discover(files: list[str], *, folder_name: str, sensor_files: dict[str, str], sensors) -> list[SourceRecording]:
    """The recordings in a folder given by its files' relative paths (see the module docstring)."""
    if len(files) > MAX_FILES:
        raise ImporterError([ImportIssue(folder_name, "", f"{len(files)} files; at most {MAX_FILES}")])
    top: list[str] = []
    sub: dict[str, list[str]] = {}
    for f in sorted(files):
        parts = f.split("/")
        if any(p.startswith(".") for p in parts) or parts[-1].lower().endswith(".json"):
            continue  # hidden files, the mapping itself
        if len(parts) == 1:
            top.append(f)
        elif len(parts) == 2:
            sub.setdefault(parts[0], []).append(f)
    recs: dict[str, SourceRecording] = {}

    def kind_of(name: str) -> str:
        low = name.lower()
        if low.endswith((".events.csv", "_events.csv")) or low.rsplit("/", 1)[-1] == "events.csv":
            return "events"
        if low.endswith(".c3d"):
            return "c3d"
        if low.endswith(TABLE_SUFFIXES):
            return "table"
        return "other"

    for folder, members in sub.items():
        r = SourceRecording(id=folder)
        for f in members:
            k = kind_of(f)
            if k == "table":
                r.tables.append(f)
            elif k == "events":
                r.events = f
            elif k == "c3d":
                if r.c3d:
                    raise ImporterError([ImportIssue(f, "", f"a second C3D file in {folder}/ (one per recording)")])
                r.c3d = f
        if r.tables or r.c3d:
            recs[folder] = r
    tables = [f for f in top if kind_of(f) == "table"]
    per_sensor = bool(tables) and all(_stem(f) in sensor_files or sensor_of_name(_stem(f), sensors) for f in tables)
    if per_sensor and not sub:
        r = SourceRecording(id=folder_name, tables=tables)
        r.events = next((f for f in top if kind_of(f) == "events"), None)
        c3ds = [f for f in top if kind_of(f) == "c3d"]
        if len(c3ds) > 1:
            raise ImporterError([ImportIssue(c3ds[1], "", "a second C3D file for one recording")])
        r.c3d = c3ds[0] if c3ds else None
        recs[folder_name] = r
    else:
        for f in top:
            k = kind_of(f)
            stem = f[:-len(".events.csv")] if f.lower().endswith(".events.csv") else (
                f[:-len("_events.csv")] if f.lower().endswith("_events.csv") else _stem(f))
            if k == "other":
                continue
            r = recs.setdefault(stem, SourceRecording(id=stem))
            if k == "table":
                if r.tables:
                    raise ImporterError([ImportIssue(f, "", f"a second table for recording {stem!r} "
                                                            f"(put a recording's per-sensor files in a folder)")])
                r.tables.append(f)
            elif k == "events":
                r.events = f
            else:
                r.c3d = f
        for rid in [rid for rid, r in recs.items() if not r.tables and not r.c3d]:
            raise ImporterError([ImportIssue(recs[rid].events or rid, "", "events without a recording of that name")])
    if not recs:
        raise ImporterError([ImportIssue(folder_name, "", "no recording found: no .csv, .tsv, .txt or .c3d file "
                                                          "(at the top or one folder down)")])
    if len(recs) > MAX_RECORDINGS:
        raise ImporterError([ImportIssue(folder_name, "", f"{len(recs)} recordings; at most {MAX_RECORDINGS}")])
    return list(recs.values())


def read_sources(root: Path, recs: list[SourceRecording], *, progress: Callable[[str], None] | None = None
                 ) -> dict[str, list[Table]]:
    """Every recording's tables (a C3D's analog channels among them when it has any)."""
    out: dict[str, list[Table]] = {}
    issues: list[ImportIssue] = []
    for r in recs:
        tabs = []
        for f in r.tables:
            try:
                tabs.append(read_table(root.joinpath(*f.split("/")), f))
            except ImporterError as e:
                issues += e.issues
        if r.c3d:
            try:
                tabs.append(read_c3d_table(root.joinpath(*r.c3d.split("/")), r.c3d))
            except ImporterError as e:
                if not (r.tables and any("no analog channels" in i.problem for i in e.issues)):
                    issues += e.issues
        out[r.id] = tabs
        if progress:
            progress(f"read {r.id}")
    if issues:
        raise ImporterError(issues)
    return out


@dataclass
class _Stream:
    rows: np.ndarray  # grid rows (gyro-rate samples) of each value
    values: np.ndarray  # (R, 3) SI
    file: str


def _rate(t: np.ndarray) -> float | None:
    """The stream's rate from its intervals near the median (jitter averages out, drops and duplicates are left out)."""
    dt = np.diff(np.sort(t[np.isfinite(t)]))
    pos = dt[dt > 0]
    if pos.size == 0:
        return None
    med = float(np.median(pos))
    near = dt[np.abs(dt - med) <= 0.4 * med]
    r = 1.0 / float(np.mean(near))
    return float(round(r)) if abs(r - round(r)) <= 0.005 * r else round(r, 3)


def _times(t: Table, mapping: Mapping) -> tuple[np.ndarray, str] | ImportIssue:
    """Each row's time in seconds and what clock it is."""
    n = len(t.data)
    if t.c3d_rate_hz:
        return np.arange(n) / t.c3d_rate_hz, "c3d"
    if mapping.time.column:
        if mapping.time.column not in t.columns:
            return ImportIssue(t.name, mapping.time.column, "no such time column in this file (the mapping's time.column)")
        return t.column(mapping.time.column) * TIME_UNITS[mapping.time.unit], "column"
    if not mapping.time.rate_hz:
        return ImportIssue(t.name, "", "no time column and no rate: give time.column or time.rate_hz")
    return np.arange(n) / mapping.time.rate_hz, "rate"


def _assign(found: dict, t: Table, c, sensor: str, issues: list[ImportIssue]) -> None:
    slot = found.setdefault((sensor, c.quantity), {"table": t, "axes": {}})
    if slot["table"] is not t:
        issues.append(ImportIssue(t.name, c.column, f"{c.quantity} of {sensor} is in {slot['table'].name} too"))
    elif c.axis in slot["axes"]:
        issues.append(ImportIssue(t.name, c.column, f"{c.quantity} {c.axis} of {sensor} is mapped twice "
                                                    f"(also {slot['axes'][c.axis].column})"))
    else:
        slot["axes"][c.axis] = c


def _recording_streams(rid: str, tabs: list[Table], mapping: Mapping, sensors, issues: list[ImportIssue]):
    """``{(sensor, quantity): (table, times, (3,) columns, SI factors, offsets)}`` for one recording."""
    found: dict[tuple[str, str], dict] = {}
    by_column: dict[str, list] = {}
    for c in mapping.columns:
        by_column.setdefault(c.column, []).append(c)
    exact = {"".join(ch for ch in sen.lower() if ch.isalnum()): sen for sen in sensors}
    for t in tabs:
        stem = _stem(t.name)
        # a file the mapping names, or one named by a sensor and nothing else (H_IM.csv, h-im.tsv)
        file_sensor = mapping.sensor_files.get(stem) or (exact.get("".join(ch for ch in stem.lower() if ch.isalnum()))
                                                         if t.c3d_rate_hz is None else None)
        for name in t.columns:
            cands = by_column.get(name, [])
            if file_sensor is not None:  # a sensor's own file: its entry, else the one for every sensor's file
                c = next((c for c in cands if c.sensor == file_sensor), None) or next(
                    (c for c in cands if c.sensor is None), None)
                chosen = [c] if c else []
            else:
                chosen = [c for c in cands if c.sensor is not None]
            for c in chosen:
                _assign(found, t, c, c.sensor or file_sensor, issues)
    for (sensor, q), slot in found.items():
        missing = [a for a in "xyz" if a not in slot["axes"]]
        if missing:
            issues.append(ImportIssue(slot["table"].name, "", f"{q} of {sensor}: no column mapped to axis "
                                                              f"{', '.join(missing)}"))
    have = sorted({s for s, _ in found}, key=list(sensors).index)
    for s in have:
        for q in ("gyr", "acc"):
            if (s, q) not in found:
                issues.append(ImportIssue(rid, "", f"sensor {s}: no {'gyroscope' if q == 'gyr' else 'accelerometer'} "
                                                   f"columns mapped"))
    if not found:
        issues.append(ImportIssue(rid, "", "no column of this recording is mapped to a sensor"))
    return found, have


def _convert_recording(rid: str, tabs: list[Table], mapping: Mapping, sensors, issues: list[ImportIssue]):
    n_before = len(issues)
    found, have = _recording_streams(rid, tabs, mapping, sensors, issues)
    if len(issues) > n_before:
        return None
    times: dict[str, tuple[np.ndarray, str]] = {}
    for t in {id(s["table"]): s["table"] for s in found.values()}.values():
        r = _times(t, mapping)
        if isinstance(r, ImportIssue):
            issues.append(r)
        else:
            times[t.name] = r
    if len(issues) > n_before:
        return None
    clocks = {c for _, c in times.values()}
    if "c3d" in clocks and len(clocks) > 1:
        issues.append(ImportIssue(rid, "", "the recording's sensors come from a C3D and from text files: "
                                           "their clocks cannot be joined"))
        return None
    if clocks == {"rate"} and len({len(tabs_t.data) for tabs_t in tabs if tabs_t.name in times}) > 1:
        lengths = ", ".join(f"{t.name}: {len(t.data)}" for t in tabs if t.name in times)
        issues.append(ImportIssue(rid, "", f"the files have different numbers of rows ({lengths}) and no time column: "
                                           f"they cannot be aligned (give a time column)"))
        return None
    streams = {}
    for (s, q), slot in found.items():
        t = slot["table"]
        cols = [slot["axes"][a] for a in "xyz"]
        raw = np.column_stack([t.column(c.column) for c in cols])
        values = (raw - np.array([c.offset for c in cols])) * np.array([c.factor() for c in cols])
        present = np.all(np.isfinite(values), axis=1) & np.isfinite(times[t.name][0])
        streams[(s, q)] = (t, values, present)
    # the rates: the mapping's, else measured on the gyroscope's and accelerometer's rows
    def measured(q: str) -> float | None:
        rates = [_rate(times[t.name][0][p]) for (s, qq), (t, _, p) in streams.items() if qq == q]
        rates = [r for r in rates if r]
        return float(np.median(rates)) if rates else None

    gr = mapping.gyr_rate_hz or measured("gyr")
    ar = mapping.acc_rate_hz or measured("acc")
    if not gr or not ar:
        issues.append(ImportIssue(rid, "", "cannot tell the sampling rate (every row has the same time?)"))
        return None
    k = round(gr / ar)
    if k < 1 or abs(gr / ar - k) > 0.02 * k:
        issues.append(ImportIssue(rid, "", f"the gyroscope's rate ({gr:g} Hz) is not a whole multiple of the "
                                           f"accelerometer's ({ar:g} Hz)"))
        return None
    ar = gr / k
    placements = {}
    for (s, q), (t, _values, present) in streams.items():
        rate = gr if q == "gyr" else ar
        rows = np.flatnonzero(present)
        rep = StreamReport()
        p = place_on_grid(times[t.name][0][rows], rate, rep)
        if isinstance(p, str):
            issues.append(ImportIssue(t.name, mapping.time.column or "rows", f"{q} of {s}: {p}"))
            continue
        placements[(s, q)] = (rows[p.rows], p)
    if len(issues) > n_before:
        return None
    if not _clocks_overlap(rid, placements, streams, gr, k, mapping, issues):
        return None
    t_min = min(p.t0_s for _, p in placements.values())
    ref = min((p for (s, q), (_, p) in placements.items() if q == "acc"), key=lambda p: p.t0_s)
    t0 = ref.t0_s - math.ceil((ref.t0_s - t_min) * ar - 0.25) / ar  # on the accelerometer's grid, at or before every sample
    gyr_spacing = max((p for (s, q), (_, p) in placements.items() if q == "gyr"), key=lambda p: p.n).spacing_s
    if clocks <= {"rate", "c3d"}:  # rows at a nominal rate: the grid is exact, not fitted
        gyr_spacing, t0 = 1.0 / gr, round(t0 * gr) / gr
    out_rows: dict[tuple[str, str], tuple[np.ndarray, np.ndarray]] = {}
    for (s, q), (rows, p) in placements.items():
        vals = streams[(s, q)][1][rows]
        if q == "gyr":
            grid = int(round((p.t0_s - t0) / gyr_spacing)) + p.index
        else:
            grid = k * (int(round((p.t0_s - t0) * ar)) + p.index)
        keep = grid >= 0
        out_rows[(s, q)] = (grid[keep], vals[keep])
    n = max(int(r.max()) + 1 for r, _ in out_rows.values() if r.size)
    if n > _most_grid_samples(placements, k):  # _clocks_overlap bounds it; a grid is never made past that
        issues.append(ImportIssue(rid, "", f"the sensors' rows would span {n:,} gyroscope samples: their clocks "
                                           f"cannot be joined"))
        return None
    m = -(-n // k)
    S = len(have)
    gyr = np.full((S, n, 3), np.nan)
    acc = np.full((S, m, 3), np.nan)
    mag = np.full((S, m, 3), np.nan)
    for (s, q), (grid, vals) in out_rows.items():
        si = have.index(s)
        if q == "gyr":
            gyr[si, grid] = vals
        else:
            (acc if q == "acc" else mag)[si, grid // k] = vals
    mags = [s for s in have if (s, "mag") in out_rows]
    written = np.zeros(n, bool)
    written |= np.any(np.isfinite(gyr[:, :, 0]), axis=0)
    acc_any = np.any(np.isfinite(acc[:, :, 0]), axis=0)
    written[np.flatnonzero(acc_any) * k] = True
    t_s = t0 + np.arange(n) * gyr_spacing
    c3d_clock = clocks == {"c3d"}
    return {"sensors": have, "magnetometers": mags, "gyr_rate_hz": gr, "acc_rate_hz": ar, "k": k, "t_s": t_s,
            "gyr": gyr, "acc": acc, "mag": mag, "written": np.flatnonzero(written), "c3d_clock": c3d_clock}


def _most_grid_samples(placements: dict, k: int) -> int:
    """The longest a recording's joined grid may be (gyroscope samples): as many times its longest
    stream as one stream's timestamps may span its rows (:data:`~handbench.io.stream.MAX_SPAN_PER_ROW`)."""
    longest = max(p.n * (1 if q == "gyr" else k) for (_, q), (_, p) in placements.items())
    return int(MAX_SPAN_PER_ROW * longest) + 10 + k


def _clocks_overlap(rid: str, placements: dict, streams: dict, gr: float, k: int, mapping: Mapping,
                    issues: list[ImportIssue]) -> bool:
    """Whether the streams' time spans join on one grid no longer than :func:`_most_grid_samples`.
    Each stream is checked against its own rows when it is placed; a stream on another clock (a
    file's time column shifted by hours) passes that but would make the joined grid — allocated as
    sensors × samples × 3 — as long as the shift: it is refused here, from the spans alone, before
    anything is allocated, naming the streams that do not overlap the others."""
    spans = {key: (p.t0_s, p.t0_s + (p.n - 1) * p.spacing_s) for key, (_, p) in placements.items()}
    lo = min(a for a, _ in spans.values())
    hi = max(b for _, b in spans.values())
    if (hi - lo) * gr <= _most_grid_samples(placements, k):
        return True
    mid_a = float(np.median([a for a, _ in spans.values()]))
    mid_b = float(np.median([b for _, b in spans.values()]))
    far = [key for key, (a, b) in spans.items() if b < mid_a or a > mid_b] or [
        min(spans, key=lambda key: spans[key][0]), max(spans, key=lambda key: spans[key][1])]
    for s, q in far:
        a, b = spans[(s, q)]
        issues.append(ImportIssue(streams[(s, q)][0].name, mapping.time.column or "rows",
                                  f"{q} of {s}: its timestamps ({a:.6g} to {b:.6g} s) do not overlap the other "
                                  f"sensors' ({mid_a:.6g} to {mid_b:.6g} s): joined, the recording would span "
                                  f"{(hi - lo):.3g} s for {max(p.n for _, p in placements.values()):,} rows — "
                                  f"this file's clock is not the others' (check its time column)"))
    return False


def _read_events(root: Path, name: str, issues: list[ImportIssue]) -> list[dict]:
    """``name,start_s,end_s[,label,trial]`` rows, in the recording's clock (seconds)."""
    import csv

    path = root.joinpath(*name.split("/"))
    if path.stat().st_size > 4 * 1024 * 1024:
        issues.append(ImportIssue(name, "", "an events file may have at most 4 MiB"))
        return []
    try:
        text = path.read_text(encoding="utf-8-sig")
    except UnicodeDecodeError:
        issues.append(ImportIssue(name, "", "not UTF-8 text"))
        return []
    if not text.strip():
        return []  # an empty file: no events
    first_line = text.splitlines()[0]
    delim = "\t" if "\t" in first_line else ";" if ";" in first_line else ","
    reader = csv.DictReader(text.splitlines(), delimiter=delim)
    if not reader.fieldnames or not {"name", "start_s", "end_s"} <= {f.strip() for f in reader.fieldnames}:
        issues.append(ImportIssue(name, "", "needs the columns name, start_s, end_s (label and trial optional)"))
        return []
    out = []
    for i, row in enumerate(reader):
        row = {(k or "").strip(): (v or "").strip() for k, v in row.items()}
        try:
            e = {"name": row["name"], "start_s": float(row["start_s"]), "end_s": float(row["end_s"])}
            if row.get("label"):
                e["label"] = row["label"]
            if row.get("trial"):
                e["trial"] = int(row["trial"])
        except ValueError:
            issues.append(ImportIssue(name, f"row {i + 1}", "start_s and end_s must be numbers, trial a whole number"))
            break
        if not all(math.isfinite(e[k]) for k in ("start_s", "end_s")):
            issues.append(ImportIssue(name, f"row {i + 1}", "start_s and end_s must be finite"))
            break
        out.append(e)
        if len(out) > 10_000:
            issues.append(ImportIssue(name, "", "more than 10,000 events"))
            break
    return out


def write_session(root: Path, recs: list[SourceRecording], tables: dict[str, list[Table]], mapping: Mapping,
                  out: Path, *, subject: str, hand_length_m: float, kinds: dict[str, str] | None = None,
                  progress: Callable[[str], None] | None = None) -> Path:
    """Convert and write the session into ``out`` (created; must not exist or be empty).  Raises
    :class:`ImporterError` with every problem; nothing is left in ``out`` then."""
    from handbench.io.c3d import read_c3d
    from handbench.io.session_write import write_glove_table, write_manifest
    from handbench.model.hand import load_hand_model

    issues: list[ImportIssue] = []
    if not (isinstance(hand_length_m, (int, float)) and 0.10 <= hand_length_m <= 0.30):
        issues.append(ImportIssue("subject", "hand_length_m", f"{hand_length_m!r} m is not a human hand length "
                                                              f"(0.10–0.30 m, wrist crease to middle fingertip)"))
    if not isinstance(subject, str) or not 0 < len(subject) <= 128 or any(ord(c) < 32 for c in subject):
        issues.append(ImportIssue("subject", "id", "1–128 characters without control characters"))
    model = load_hand_model()
    sensors = model.sensor_names
    issues += _unused_mapping(recs, tables, mapping, kinds or {})
    kinds = {**mapping.kinds, **(kinds or {})}
    for r in recs:
        kind = kinds.get(r.id) or guess_kind(r.id)
        if kind is None:
            issues.append(ImportIssue(r.id, "kind", f"which kind of recording? (give it: one of {', '.join(RECORDING_KINDS)})"))
        elif kind not in RECORDING_KINDS:
            issues.append(ImportIssue(r.id, "kind", f"unknown kind {kind!r}; one of {', '.join(RECORDING_KINDS)}"))
        kinds[r.id] = kind
    if issues:
        raise ImporterError(issues)
    recs = sorted(recs, key=lambda r: (RECORDING_KINDS.index(kinds[r.id]), r.id))  # the protocol's order
    converted = {}
    for r in recs:
        converted[r.id] = _convert_recording(r.id, tables[r.id], mapping, sensors, issues)
        if progress:
            progress(f"converted {r.id}")
    if issues:
        raise ImporterError(issues)
    first = converted[recs[0].id]
    for r in recs[1:]:
        c = converted[r.id]
        for key in ("sensors", "magnetometers"):
            if c[key] != first[key]:
                issues.append(ImportIssue(r.id, "", f"{key}: {', '.join(c[key]) or 'none'}, but {recs[0].id} has "
                                                    f"{', '.join(first[key]) or 'none'} (every recording needs the same)"))
        for key in ("gyr_rate_hz", "acc_rate_hz"):
            if abs(c[key] - first[key]) > 0.01 * first[key]:
                issues.append(ImportIssue(r.id, "", f"sampled at {c[key]:g} Hz ({key}), {recs[0].id} at {first[key]:g} Hz"))
    events = {r.id: _read_events(root, r.events, issues) if r.events else [] for r in recs}
    vicon_ok: dict[str, bool] = {}
    for r in recs:
        if r.c3d:
            try:
                md = read_c3d(root.joinpath(*r.c3d.split("/")))
                vicon_ok[r.id] = set(model.marker_names) <= set(md.labels)
            except ValueError:
                vicon_ok[r.id] = False
    if issues:
        raise ImporterError(issues)
    out = Path(out)
    if out.exists() and (not out.is_dir() or any(out.iterdir())):
        raise ImporterError([ImportIssue(str(out), "", "the output folder exists and is not empty")])
    created = not out.exists()
    try:
        (out / "glove").mkdir(parents=True, exist_ok=True)
        man_recs = []
        for r in recs:
            c = converted[r.id]
            fname = f"glove/{_safe(r.id)}.parquet"
            write_glove_table(out / fname, c["t_s"], c["sensors"], c["magnetometers"], c["gyr"], c["acc"], c["mag"],
                              c["k"], written_rows=c["written"])
            entry = {"id": r.id, "kind": kinds[r.id], "glove": fname, "events": events[r.id]}
            if vicon_ok.get(r.id):
                (out / "vicon").mkdir(exist_ok=True)
                vname = f"vicon/{_safe(r.id)}.c3d"
                shutil.copyfile(root.joinpath(*r.c3d.split("/")), out / vname)
                entry["vicon"] = vname
                if c["c3d_clock"]:  # the IMU channels and the markers of one C3D share its clock
                    entry["vicon_sync"] = {"offset_s": float(-c["t_s"][0]), "drift": 0.0}
            man_recs.append(entry)
            if progress:
                progress(f"wrote {r.id}")
        manifest = {"format": "handbench-session", "version": 1,
                    "subject": {"id": subject, "hand_length_m": float(hand_length_m), "handedness": "right"},
                    "glove": {"sensors": first["sensors"], "magnetometers": first["magnetometers"],
                              "gyr_rate_hz": first["gyr_rate_hz"], "acc_rate_hz": first["acc_rate_hz"],
                              "units": {"gyr": {"unit": "rad/s"}, "acc": {"unit": "m/s^2"}, "mag": {"unit": "uT"}}},
                    "recordings": man_recs,
                    "provenance": {"generator": "handbench import", "mapping": mapping.to_json(),
                                   "sources": {r.id: [*r.tables, *([r.c3d] if r.c3d else []),
                                                      *([r.events] if r.events else [])] for r in recs}}}
        write_manifest(out / "session.json", manifest)
    except BaseException:
        if created:
            shutil.rmtree(out, ignore_errors=True)
        raise
    return out


def _unused_mapping(recs: list[SourceRecording], tables: dict[str, list[Table]], mapping: Mapping,
                    kinds: dict[str, str]) -> list[ImportIssue]:
    """What the mapping (or the given kinds) names that the folder does not have: a column no file
    holds, a recording or a sensor file that is not there — said, not ignored (a typo would
    otherwise drop a sensor's data in silence)."""
    out = []
    have = {c for tabs in tables.values() for t in tabs for c in t.columns}
    for c in mapping.columns:
        if c.column not in have:
            out.append(ImportIssue("mapping", c.column, f"no file has this column (the mapping maps it to "
                                                        f"{c.quantity} {c.axis}{' of ' + c.sensor if c.sensor else ''})"))
    ids = {r.id for r in recs}
    for rid in {**mapping.kinds, **kinds}:
        if rid not in ids:
            out.append(ImportIssue("mapping", "kinds", f"no recording {rid[:60]!r} in the folder (it has "
                                                       f"{', '.join(sorted(ids))[:200]})"))
    stems = {_stem(t.name) for tabs in tables.values() for t in tabs}
    for stem in mapping.sensor_files:
        if stem not in stems:
            out.append(ImportIssue("mapping", "sensor_files", f"no file named {stem[:60]!r} in the folder"))
    return out


def _safe(rec_id: str) -> str:
    import re

    name = re.sub(r"[^A-Za-z0-9._-]+", "_", rec_id).strip("._") or "recording"
    return name[:100]


def list_files(src: str | Path) -> list[str]:
    """The files at the top of ``src`` and one folder down (relative, ``/``-separated); symlinks
    are not followed (a link out of the folder is not read)."""
    src = Path(src)
    if not src.is_dir():
        raise ImporterError([ImportIssue(str(src), "", "no such folder")])
    out = []
    for p in sorted(src.iterdir()):
        if p.is_symlink():
            continue
        if p.is_file():
            out.append(p.name)
        elif p.is_dir():
            out += [f"{p.name}/{q.name}" for q in sorted(p.iterdir()) if q.is_file() and not q.is_symlink()]
        if len(out) > MAX_FILES:
            raise ImporterError([ImportIssue(src.name, "", f"more than {MAX_FILES} files")])
    return out


def import_folder(src: str | Path, out: str | Path, *, mapping: Mapping | None = None, detect: bool = False,
                  subject: str | None = None, hand_length_m: float, kinds: dict[str, str] | None = None,
                  progress: Callable[[str], None] | None = None) -> tuple[Path, Mapping, Proposal | None]:
    """The whole import of a folder: discover its recordings, read them, take ``mapping`` (or with
    ``detect``, propose one — from ``mapping`` where given — and refuse when anything is left
    open), write the session into ``out``."""
    from handbench.model.hand import load_hand_model

    src = Path(src)
    sensors = load_hand_model().sensor_names
    files = list_files(src)
    recs = discover(files, folder_name=src.name, sensor_files=mapping.sensor_files if mapping else {}, sensors=sensors)
    tables = read_sources(src, recs, progress=progress)
    proposal = None
    if detect or mapping is None:
        proposal = propose(tables, sensors, base=mapping)
        if proposal.open:
            raise ImporterError([ImportIssue(*_split_open(o)) for o in proposal.open])
        mapping = proposal.mapping
    out_path = write_session(src, recs, tables, mapping, Path(out), subject=subject or src.name,
                             hand_length_m=hand_length_m, kinds=kinds, progress=progress)
    kinds_used = {r.id: ({**mapping.kinds, **(kinds or {})}.get(r.id) or guess_kind(r.id)) for r in recs}
    mapping = Mapping(columns=mapping.columns, time=mapping.time, sensor_files=mapping.sensor_files,
                      gyr_rate_hz=mapping.gyr_rate_hz, acc_rate_hz=mapping.acc_rate_hz, kinds=kinds_used)
    return out_path, mapping, proposal


def _split_open(text: str) -> tuple[str, str, str]:
    parts = text.split(": ", 2)
    return (parts[0], parts[1], parts[2]) if len(parts) == 3 else (parts[0], "", ": ".join(parts[1:]))
