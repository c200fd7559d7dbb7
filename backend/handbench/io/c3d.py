"""Read C3D marker data safely, write markers as C3D.

The points are read in this process by :mod:`handbench.io.c3d_binary` (numpy: a hostile file
cannot crash the interpreter, and costs no more memory than its size).  What that reader leaves
to ezc3d (MIT) — a file whose header and parameters disagree about a frame's layout, one
preceded by zero bytes — and the analog channels (:func:`read_c3d_analogs`) are parsed by ezc3d
in a child Python process, since ezc3d can crash the interpreter on a malformed file
(REFERENCES); a crash, a hang past ``timeout_s`` or a parse error becomes a ``ValueError``.
Points come back in metres, ``(n_frames, n_markers, 3)``, NaN where a marker was not seen;
labels lose any ``Subject:`` prefix.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from handbench.io.c3d_binary import Unsupported, read_points, write_points

__all__ = ["AnalogData", "MarkerData", "read_c3d", "read_c3d_analogs", "read_c3d_many", "write_c3d"]

_UNIT_TO_M = {"mm": 1e-3, "cm": 1e-2, "m": 1.0}


@dataclass(frozen=True)
class MarkerData:
    labels: tuple[str, ...]
    rate_hz: float
    points_m: np.ndarray  # (n_frames, n_markers, 3), NaN where missing
    first_frame: int = 0

    def index(self, label: str) -> int:
        return self.labels.index(label)


@dataclass(frozen=True)
class AnalogData:
    """A C3D file's analog channels, ``values`` (n_channels, n_samples) in the units of ``units``
    (ANALOG:SCALE, OFFSET and GEN_SCALE applied), at ``rate_hz``; ``point_labels`` and
    ``point_rate_hz``: the markers beside them (none: an empty tuple)."""
    labels: tuple[str, ...]
    descriptions: tuple[str, ...]
    units: tuple[str, ...]
    rate_hz: float
    values: np.ndarray
    point_labels: tuple[str, ...]
    point_rate_hz: float


def _text(s: str) -> str:
    """A C3D string parameter as text.  The format has no encoding: ezc3d hands on the bytes, and
    Python keeps bytes that are not UTF-8 as lone surrogates, which no JSON, HTML or file name can
    hold.  The bytes are read as UTF-8 where they are, else as Windows-1252 (what a Vicon or
    Qualisys PC writes an ``é`` or ``°`` in); a byte that is neither becomes U+FFFD."""
    raw = str(s).encode("utf-8", "surrogateescape")
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError:
        return raw.decode("cp1252", errors="replace")


def read_c3d_analogs(path: str | Path, *, timeout_s: float = 60.0) -> AnalogData:
    """The analog channels of one C3D file (parsed in a child process, like :func:`read_c3d`);
    ``ValueError`` saying what is wrong (the message names no path)."""
    path = Path(path)
    if not path.is_file():
        raise ValueError("no such file")
    out = _child_output(_spawn_ezc3d(path, "--analogs"), timeout_s)
    import io

    try:
        with np.load(io.BytesIO(out), allow_pickle=False) as z:
            meta = json.loads(str(z["meta"]))
            values = z["analogs"]
    except (OSError, KeyError, ValueError, EOFError) as e:
        raise ValueError("not a readable C3D file (the parser's answer was cut short)") from e
    rate = meta["rate"]
    n = values.shape[0] if values.ndim == 2 else 0
    if n == 0:
        raise ValueError("the file has no analog channels")
    if not (math.isfinite(rate) and 0 < rate <= 100_000):
        raise ValueError(f"ANALOG:RATE {rate!r} is not a sampling rate")
    labels = [_text(lbl).strip() for lbl in meta["labels"]]
    if len(labels) < n:
        raise ValueError(f"ANALOG:LABELS names {len(labels)} channels, the data hold {n}")
    pad = lambda xs: tuple((list(xs) + [""] * n)[:n])  # noqa: E731 — DESCRIPTIONS and UNITS are optional
    return AnalogData(labels=tuple(labels[:n]), descriptions=pad(_text(d).strip() for d in meta["descriptions"]),
                      units=pad(_text(u).strip() for u in meta["units"]), rate_hz=float(rate), values=values,
                      point_labels=tuple(_text(lbl).split(":")[-1].strip() for lbl in meta["point_labels"]),
                      point_rate_hz=float(meta["point_rate"]))


def read_c3d(path: str | Path, *, timeout_s: float = 60.0) -> MarkerData:
    """Read one C3D file (see the module docstring); ``ValueError`` naming the file on any problem."""
    out = read_c3d_many([path], timeout_s=timeout_s)[0]
    if isinstance(out, ValueError):
        raise ValueError(f"{path}: {out}")
    return out


def read_c3d_many(paths, *, timeout_s: float = 60.0) -> list[MarkerData | ValueError]:
    """Read several C3D files.  Returns, per path, the data or the ``ValueError`` describing why
    it could not be read (its message names no path: the caller knows which file it gave).  Files
    the numpy reader leaves to ezc3d are parsed each in its own child process, all at once."""
    paths = [Path(p) for p in paths]
    results: list[MarkerData | ValueError | None] = [None] * len(paths)
    procs = {}
    for i, path in enumerate(paths):
        if not path.is_file():
            results[i] = ValueError("no such file")
            continue
        try:
            raw = read_points(path)
        except Unsupported:
            procs[i] = _spawn_ezc3d(path)
            continue
        except ValueError as e:
            results[i] = e
            continue
        except OSError as e:
            results[i] = ValueError(f"the file cannot be read ({e.strerror or type(e).__name__})")
            continue
        try:
            results[i] = _marker_data(raw.labels, raw.rate_hz, raw.units, raw.points, raw.first_frame)
        except ValueError as e:
            results[i] = e
    for i, proc in procs.items():
        results[i] = _ezc3d_answer(proc, timeout_s)
    return results  # type: ignore[return-value]


def _spawn_ezc3d(path: Path, *flags: str) -> subprocess.Popen:
    """ezc3d's parse of ``path`` started in a child process (:mod:`handbench.io._c3d_worker`); it
    sends its arrays back through a pipe: nothing is written to disk, so a parent killed mid-parse
    leaves no temporary files behind."""
    return subprocess.Popen([sys.executable, "-m", "handbench.io._c3d_worker", *flags, str(path)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)


def _child_output(proc: subprocess.Popen, timeout_s: float) -> bytes:
    """What the child sent back; ``ValueError`` when it took longer than ``timeout_s``, crashed or
    failed (its last line of stderr said why)."""
    try:
        out, err = proc.communicate(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.communicate()
        raise ValueError(f"C3D parsing took longer than {timeout_s:.0f} s") from None
    if proc.returncode != 0 or not out:
        msg = (err.decode("utf-8", "replace").strip().splitlines() or ["the parser crashed"])[-1]
        if proc.returncode < 0:
            msg = f"the parser crashed (signal {-proc.returncode})"
        raise ValueError(f"not a readable C3D file ({msg})")
    return out


def _ezc3d_answer(proc: subprocess.Popen, timeout_s: float) -> MarkerData | ValueError:
    try:
        return _decode(_child_output(proc, timeout_s))
    except ValueError as e:
        return e


def _decode(raw: bytes) -> MarkerData:
    """The child's answer (ezc3d's parse) as :class:`MarkerData`."""
    import io

    try:
        with np.load(io.BytesIO(raw), allow_pickle=False) as z:
            meta = json.loads(str(z["meta"]))
            pts = z["points"]
    except (OSError, KeyError, ValueError, EOFError) as e:
        raise ValueError("not a readable C3D file (the parser's answer was cut short)") from e
    if meta["header_frames"] != pts.shape[0]:
        raise ValueError(f"truncated C3D file: the header announces {meta['header_frames']} frames, "
                         f"the file holds {pts.shape[0]}")
    return _marker_data(meta["labels"], meta["rate"], meta["units"], pts, int(meta["first_frame"]))


def _marker_data(labels, rate, units, pts: np.ndarray, first_frame: int) -> MarkerData:
    """The checks both readers' answers pass: a sampling rate, at least two frames of 3-D points,
    finite coordinates, one label per marker, a known unit (POINT:UNITS; none: mm)."""
    if not (isinstance(rate, (int, float)) and math.isfinite(rate) and 0 < rate <= 100_000):
        raise ValueError(f"POINT:RATE {rate!r} is not a sampling rate")
    if pts.ndim != 3 or pts.shape[0] < 2 or pts.shape[2] != 3:
        raise ValueError(f"fewer than two frames of 3-D points (shape {pts.shape})")
    if np.isinf(pts).any():
        raise ValueError("marker coordinates are infinite")
    labels = tuple(str(lbl).split(":")[-1].strip() for lbl in labels)
    if len(labels) != pts.shape[1]:
        raise ValueError(f"POINT:LABELS names {len(labels)} markers, the data hold {pts.shape[1]}")
    unit = str(units).strip().lower() or "mm"
    if unit not in _UNIT_TO_M:
        raise ValueError(f"unknown POINT:UNITS {str(units)[:20]!r}")
    pts *= _UNIT_TO_M[unit]  # the arrays are this reader's own
    return MarkerData(labels=labels, rate_hz=float(rate), points_m=pts, first_frame=first_frame)


def write_c3d(path: str | Path, labels: list[str], points_m: np.ndarray, rate_hz: float) -> None:
    """Write markers ``(n_frames, n_markers, 3)`` in metres (NaN = not seen) as a C3D file in mm
    (:func:`handbench.io.c3d_binary.write_points`: Intel, float, residual −1 for a point not seen),
    written to a temporary name and renamed."""
    write_points(path, list(labels), np.asarray(points_m, dtype=np.float64) * 1000.0, float(rate_hz))
