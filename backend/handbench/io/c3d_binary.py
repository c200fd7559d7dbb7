"""C3D's binary layout in numpy: the 3-D points of a file read, markers written.

The layout is the one of the C3D User Guide (Motion Lab Systems, c3d.org): a 512-byte header;
a parameter section of 512-byte blocks, one record per group and per parameter; then the data —
per frame, four words per 3-D point (x, y, z and a word whose sign marks the point not seen;
its bytes hold the residual and the camera mask), then the frame's analog samples.  A word is an
int16 multiplied by POINT:SCALE (integer format) or a float32 (POINT:SCALE negative), in the
byte order of the processor named in the parameter section's fourth byte: 84 Intel
(little-endian), 85 DEC (little-endian integers, VAX F-floats), 86 MIPS (big-endian).

:func:`read_points` reads in this process, with numpy: it cannot crash the interpreter, and every
count and pointer in the file is checked against the file's size before it is used, so a hostile
file costs no more memory than its own size.  What it reads the same as ezc3d (tests/test_c3d.py
holds the two readers to each other on real and simulated files): labels (LABELS, LABELS2, …),
POINT:RATE, POINT:UNITS, the first frame, and the points — float and integer formats, the three
processors (ezc3d itself refuses MIPS files), analog samples between the frames skipped, a point
whose fourth word is negative (or whose coordinates are all zero) NaN.  It leaves to ezc3d
(:class:`Unsupported`) a file whose header and parameters disagree about the layout of a frame
(POINT:USED against the header's point count, ANALOG:USED × ANALOG:RATE / POINT:RATE against its
analog words per frame) or whose header is preceded by zero bytes: ezc3d's own rules for those
cases apply.  A malformed file is a ``ValueError`` with a sentence saying what is wrong.

:func:`write_points` writes markers as ezc3d's reader and other C3D readers expect them: Intel,
float format, ``POINT:SCALE`` −1, the fourth word 0.0 for a point seen, and for a point not seen
coordinates 0 and the fourth word −1.0 (the value Vicon and Qualisys write, and ezc3d's writer
for an invalid point).
"""

from __future__ import annotations

import math
import os
import struct
from dataclasses import dataclass
from pathlib import Path

import numpy as np

__all__ = ["C3DPoints", "Unsupported", "read_points", "write_points"]

BLOCK = 512
_INTEL, _DEC, _MIPS = 84, 85, 86
_PROCESSOR_NAMES = {_INTEL: "Intel", _DEC: "DEC", _MIPS: "MIPS"}


class Unsupported(Exception):
    """A file :func:`read_points` leaves to ezc3d (the reason in the message); not a verdict on
    the file."""


@dataclass(frozen=True)
class C3DPoints:
    """The 3-D points of a C3D file as stored: ``points`` (n_frames, n_points, 3) float64 in
    ``units`` (POINT:UNITS, ``""`` when absent), NaN where not seen; ``labels`` as written
    (trailing spaces dropped); ``first_frame`` 0-based (the header's first frame − 1, as ezc3d
    gives it); ``rate_hz`` POINT:RATE (the header's rate when the parameter is absent or 0)."""
    labels: tuple[str, ...]
    rate_hz: float
    units: str
    first_frame: int
    points: np.ndarray


def _bad(reason: str) -> ValueError:
    return ValueError(f"not a readable C3D file ({reason})")


# ---- numbers in the three processors' formats ------------------------------------------------------
def _dec_to_ieee_bits(raw: np.ndarray) -> np.ndarray:
    """VAX F-floats (as little-endian uint32 words) → IEEE float32 bit patterns.  The 16-bit
    halves are swapped; the exponent is 2 more than IEEE's for the same value (bias 128 and a
    hidden bit of ½), taken off as 1 from the top byte unless that byte is 0 — the same bytes
    ezc3d makes of a DEC float."""
    raw = raw.astype(np.uint32, copy=False)
    swapped = (raw >> np.uint32(16)) | (raw << np.uint32(16))
    top = swapped >> np.uint32(24)
    return swapped - np.where(top != 0, np.uint32(1 << 24), np.uint32(0))


class _Numbers:
    """Reads ints and floats of one processor's format out of a bytes object."""

    def __init__(self, processor: int):
        self.processor = processor
        self.end = ">" if processor == _MIPS else "<"

    def int16(self, buf: bytes, at: int, n: int = 1) -> np.ndarray:
        return np.frombuffer(buf, dtype=self.end + "i2", count=n, offset=at).astype(np.int64)

    def uint16(self, buf: bytes, at: int) -> int:
        return struct.unpack_from(self.end + "H", buf, at)[0]

    def int8(self, buf: bytes, at: int, n: int = 1) -> np.ndarray:
        return np.frombuffer(buf, dtype="i1", count=n, offset=at).astype(np.int64)

    def float32(self, buf: bytes, at: int, n: int = 1) -> np.ndarray:
        if self.processor == _DEC:
            bits = _dec_to_ieee_bits(np.frombuffer(buf, dtype="<u4", count=n, offset=at))
            return bits.view("<f4").astype(np.float64)
        return np.frombuffer(buf, dtype=self.end + "f4", count=n, offset=at).astype(np.float64)


# ---- the parameter section ---------------------------------------------------------------------------
def _text(raw: bytes) -> str:
    """A string parameter's bytes as ezc3d gives them: NUL bytes dropped, trailing spaces cut;
    UTF-8, or Latin-1 where the bytes are not UTF-8."""
    raw = raw.replace(b"\0", b"")
    try:
        s = raw.decode("utf-8")
    except UnicodeDecodeError:
        s = raw.decode("latin-1")
    return s.rstrip(" ")


def _parameters(buf: bytes, num: _Numbers, end: str = "the end of the file") -> dict[str, dict[str, object]]:
    """``{GROUP: {PARAMETER: value}}`` of the parameter section ``buf`` (from its 4-byte header
    on; ``end`` says what cut it).  Values: a list of str (char), a numpy array (byte, int16,
    float32), flattened.  Records are followed by their offsets; each must lie inside ``buf``."""
    size = len(buf)
    groups: dict[int, str] = {}
    params: dict[int, dict[str, object]] = {}
    pos = 4
    while pos < size:
        n_chars = num.int8(buf, pos)[0]
        if n_chars == 0:
            break
        if pos + 2 > size:
            raise _bad(f"the parameter section runs past {end}")
        gid = int(num.int8(buf, pos + 1)[0])
        n = abs(int(n_chars))
        name_at = pos + 2
        if name_at + n + 2 > size:
            raise _bad(f"the parameter section runs past {end}")
        name = buf[name_at:name_at + n].decode("latin-1").upper()
        off_at = name_at + n
        offset = num.uint16(buf, off_at)
        where = f"{'group' if gid < 0 else 'parameter'} {name!r}"
        if gid < 0:
            groups[-gid] = name
        elif gid > 0:
            at = off_at + 2
            if at + 2 > size:
                raise _bad(f"{where} runs past {end}")
            kind = int(num.int8(buf, at)[0])
            n_dims = buf[at + 1]
            if kind not in (-1, 1, 2, 4):
                raise _bad(f"{where} has data type {kind} (-1, 1, 2 or 4 expected)")
            if n_dims > 7:
                raise _bad(f"{where} has {n_dims} dimensions (at most 7)")
            if at + 2 + n_dims > size:
                raise _bad(f"{where} runs past {end}")
            dims = list(buf[at + 2:at + 2 + n_dims])
            count = math.prod(dims) if dims else 1
            data_at = at + 2 + n_dims
            if data_at + count * abs(kind) > size:
                raise _bad(f"{where} holds {count} values, past {end}")
            if kind == -1:
                raw = buf[data_at:data_at + count]
                # char: the first dimension is the strings' length, the others count them
                width = dims[0] if dims else 1
                value: object = [_text(raw[i:i + width]) for i in range(0, count, width)] if width else \
                    [""] * (math.prod(dims[1:]) if len(dims) > 1 else 0)
            elif kind == 1:
                value = num.int8(buf, data_at, count)
            elif kind == 2:
                value = num.int16(buf, data_at, count)
            else:
                value = num.float32(buf, data_at, count)
            params.setdefault(gid, {})[name] = value
        if offset == 0:
            break
        pos = off_at + offset  # past this record's name: the loop always moves on
    return {groups[g]: p for g, p in params.items() if g in groups}


def _scalar(group: dict, name: str, unsigned16: bool = False):
    """The first value of a numeric parameter (None when absent or empty); an int16 read as
    unsigned when ``unsigned16`` (frame counts of 32768–65535 are written as negative int16)."""
    v = group.get(name)
    if not isinstance(v, np.ndarray) or v.size == 0:
        return None
    x = v[0]
    if unsigned16 and v.dtype.kind == "i" and x < 0:
        return int(x) & 0xFFFF
    return x.item()


def _strings_of(group: dict, name: str) -> list[str]:
    v = group.get(name)
    return v if isinstance(v, list) else []  # absent, or (in a malformed file) numbers


def _labels(point: dict, n: int) -> list[str]:
    labels = _strings_of(point, "LABELS")
    k = 2
    while len(labels) < n and f"LABELS{k}" in point:  # more than 255 markers
        labels = labels + _strings_of(point, f"LABELS{k}")
        k += 1
    return labels


# ---- reading -----------------------------------------------------------------------------------------
def read_points(path: str | Path) -> C3DPoints:
    """The 3-D points of one C3D file (see the module docstring).  ``ValueError`` saying what is
    wrong with a malformed file (it names no path); :class:`Unsupported` for what is left to
    ezc3d."""
    with open(path, "rb") as f:
        size = os.fstat(f.fileno()).st_size
        if size < BLOCK:
            raise _bad(f"{size} bytes, shorter than the 512-byte header")
        head = f.read(BLOCK)
        if head[1] != 0x50:
            if head[0] == 0:
                raise Unsupported("the file begins with zero bytes, not a C3D header")
            raise _bad(f"the header's second byte is {head[1]}, not 80 (0x50)")
        pstart = (head[0] - 1) * BLOCK
        if head[0] == 0 or pstart + 4 > size:
            raise _bad(f"the header points to parameter block {head[0]}, outside the file")
        f.seek(pstart)
        # the parameter section whole: at most 255 blocks (its block count is one byte)
        pbuf = f.read(min(size - pstart, 255 * BLOCK))
    end = "the end of the file" if size - pstart <= 255 * BLOCK else "the parameter section's 255 blocks"
    processor = pbuf[3]
    if processor not in _PROCESSOR_NAMES:
        raise _bad(f"the parameter section names processor type {processor}; 84 (Intel), 85 (DEC) "
                   "or 86 (MIPS) expected")
    num = _Numbers(processor)
    h16 = num.int16(head, 0, 256)
    n_points_header = int(h16[1]) & 0xFFFF
    analog_words_header = int(h16[2]) & 0xFFFF
    first = num.uint16(head, 6)
    last = num.uint16(head, 8)
    scale_header = float(num.float32(head, 12)[0])
    data_block = num.uint16(head, 16)
    rate_header = float(num.float32(head, 20)[0])

    params = _parameters(pbuf, num, end)
    point = params.get("POINT", {})
    analog = params.get("ANALOG", {})
    used = _scalar(point, "USED")
    if used is not None and used < 0:
        raise _bad(f"POINT:USED is negative ({used})")
    n_points = n_points_header if used is None else int(used)
    if n_points != n_points_header:
        raise Unsupported(f"POINT:USED ({n_points}) and the header ({n_points_header} points) disagree")
    scale = _scalar(point, "SCALE")
    scale = scale_header if scale is None else float(scale)
    if not math.isfinite(scale):
        raise _bad(f"POINT:SCALE is {scale}")
    is_float = scale < 0
    word = 4 if is_float else 2
    rate = _scalar(point, "RATE")
    rate = rate_header if rate is None or rate == 0 else float(rate)
    if not (math.isfinite(rate) and 0 < rate <= 100_000):
        raise ValueError(f"POINT:RATE {rate!r} is not a sampling rate")
    a_used, a_rate = _scalar(analog, "USED"), _scalar(analog, "RATE")
    if a_used is not None and a_used < 0:
        raise _bad(f"ANALOG:USED is negative ({a_used})")
    if a_used is not None and (a_used or analog_words_header):
        per_frame = int(a_rate / rate) if a_rate and rate and math.isfinite(a_rate / rate) else 0
        if int(a_used) * per_frame != analog_words_header:
            raise Unsupported(f"ANALOG:USED × ANALOG:RATE / POINT:RATE ({a_used} × {per_frame}) and the header "
                              f"({analog_words_header} analog words per frame) disagree")

    announced = last - first + 1
    if last == 0xFFFF:  # the 16-bit word is full: a longer file says how long in its parameters
        # in this order: POINT:LONG_FRAMES (Vicon), TRIAL's first and last frame (two words
        # each, the low one first), POINT:FRAMES written as a float
        trial = params.get("TRIAL", {})
        start, end = trial.get("ACTUAL_START_FIELD"), trial.get("ACTUAL_END_FIELD")
        longer = [_scalar(point, "LONG_FRAMES")]
        if isinstance(start, np.ndarray) and isinstance(end, np.ndarray) and start.size >= 2 and end.size >= 2:
            s, e = ((int(v[0]) & 0xFFFF) + ((int(v[1]) & 0xFFFF) << 16) for v in (start, end))
            longer.append(e - s + 1)
        longer.append(_scalar(point, "FRAMES", unsigned16=True))
        longer = [int(x) for x in longer if x is not None and math.isfinite(x) and x > announced]
        if longer:
            announced = longer[0]
    if announced < 1:
        raise _bad(f"the header's frames run from {first} to {last}: none")

    data_at = (data_block - 1) * BLOCK
    if data_block == 0:
        raise _bad("the header puts the data at block 0")
    frame_words = 4 * n_points + analog_words_header
    frame_bytes = frame_words * word
    held = announced if frame_bytes == 0 else max(0, size - data_at) // frame_bytes
    if held < announced:
        raise ValueError(f"truncated C3D file: the header announces {announced} frames, the file holds {held}")

    labels = _labels(point, n_points)
    units = (_strings_of(point, "UNITS") or [""])[0]
    if n_points == 0:
        pts = np.zeros((announced, 0, 3))
    else:
        dtype = np.dtype(num.end + ("f4" if is_float else "i2"))
        if processor == _DEC and is_float:
            dtype = np.dtype("<u4")
        with open(path, "rb") as f:
            block = np.fromfile(f, dtype=dtype, count=announced * frame_words, offset=data_at)
        if block.size != announced * frame_words:  # the file shrank since its size was taken
            raise ValueError(f"truncated C3D file: the header announces {announced} frames, the file holds "
                             f"{block.size // max(frame_words, 1)}")
        cells = block.reshape(announced, frame_words)[:, :4 * n_points].reshape(announced, n_points, 4)
        if is_float:
            if processor == _DEC:
                cells = _dec_to_ieee_bits(cells).view("<f4")
            pts = cells[..., :3].astype(np.float64)
            unseen = np.signbit(cells[..., 3])  # ezc3d: the word's residual half negative
        else:
            pts = cells[..., :3].astype(np.float64) * float(np.float32(scale))
            unseen = cells[..., 3] < 0
        # zeros also mark a point missing in many writers (three comparisons: np.all over a
        # length-3 axis is several times slower)
        unseen |= (pts[..., 0] == 0.0) & (pts[..., 1] == 0.0) & (pts[..., 2] == 0.0)
        pts[unseen] = np.nan
    return C3DPoints(labels=tuple(labels), rate_hz=float(rate), units=str(units), first_frame=max(first - 1, 0),
                     points=pts)


# ---- writing -----------------------------------------------------------------------------------------
def _record(name: str, gid: int, body: bytes) -> bytes:
    """One group (``gid`` < 0) or parameter record, its offset word pointing just past it."""
    key = name.encode("ascii")
    return struct.pack("<bb", len(key), gid) + key + struct.pack("<H", 2 + len(body)) + body


def _param(name: str, gid: int, kind: int, dims: list[int], data: bytes) -> bytes:
    return _record(name, gid, struct.pack("<bB", kind, len(dims)) + bytes(dims) + data + b"\0")  # no description


def _group(name: str, gid: int) -> bytes:
    return _record(name, -gid, b"\0")


def _strings(name: str, gid: int, values: list[str]) -> bytes:
    enc = [v.encode("utf-8") for v in values]
    width = max((len(v) for v in enc), default=0)
    if width > 255 or len(enc) > 255:
        raise ValueError(f"C3D parameter {name}: at most 255 strings of at most 255 bytes each")
    return _param(name, gid, -1, [width, len(enc)], b"".join(v.ljust(width) for v in enc))


def _int16(name: str, gid: int, value: int) -> bytes:
    return _param(name, gid, 2, [], struct.pack("<H", value))  # 32768–65535 as their unsigned bits


def _float(name: str, gid: int, value: float) -> bytes:
    return _param(name, gid, 4, [], struct.pack("<f", value))


def _parameter_section(labels: list[str], units: str, rate_hz: float, n_frames: int, data_block: int,
                       software: str) -> bytes:
    """The parameter section (whole blocks) of a file of markers only."""
    long = n_frames > 0xFFFF
    chunks = [labels[i:i + 255] for i in range(0, len(labels), 255)] or [[]]
    recs = [_group("POINT", 1), _int16("USED", 1, len(labels))]
    for k, chunk in enumerate(chunks):  # more than 255 markers: LABELS2, LABELS3, …
        suffix = "" if k == 0 else str(k + 1)
        recs += [_strings(f"LABELS{suffix}", 1, chunk), _strings(f"DESCRIPTIONS{suffix}", 1, [""] * len(chunk))]
    recs += [_strings("UNITS", 1, [units]), _float("SCALE", 1, -1.0), _float("RATE", 1, rate_hz),
             _int16("DATA_START", 1, data_block), _int16("FRAMES", 1, min(n_frames, 0xFFFF))]
    if long:
        recs.append(_float("LONG_FRAMES", 1, float(n_frames)))
    recs += [_group("ANALOG", 2), _int16("USED", 2, 0), _strings("LABELS", 2, []), _strings("DESCRIPTIONS", 2, []),
             _float("GEN_SCALE", 2, 1.0), _param("SCALE", 2, 4, [0], b""), _param("OFFSET", 2, 2, [0], b""),
             _strings("UNITS", 2, []), _float("RATE", 2, 0.0),
             _group("FORCE_PLATFORM", 3), _int16("USED", 3, 0)]
    if long:  # the frame range as two words each, low word first
        words = lambda v: struct.pack("<HH", v & 0xFFFF, v >> 16)  # noqa: E731
        recs += [_group("TRIAL", 4), _param("ACTUAL_START_FIELD", 4, 2, [2], words(1)),
                 _param("ACTUAL_END_FIELD", 4, 2, [2], words(n_frames))]
    recs += [_group("MANUFACTURER", 5), _strings("COMPANY", 5, ["handbench"]), _strings("SOFTWARE", 5, [software])]
    body = b"".join(recs)
    n_blocks = -(-(4 + len(body) + 1) // BLOCK)  # and at least one zero byte after the last record: the end
    return (bytes([1, 0x50, n_blocks, _INTEL]) + body).ljust(n_blocks * BLOCK, b"\0")


def write_points(path: str | Path, labels: list[str], points: np.ndarray, rate_hz: float, *,
                 units: str = "mm", software: str = "handbench") -> None:
    """Write ``points`` (n_frames, n_points, 3) in ``units`` as a C3D file (see the module
    docstring), through a temporary file renamed over ``path``.  A point with a NaN coordinate is
    a point not seen (C3D marks whole points).  Up to 65535 frames the header's frame words and
    POINT:FRAMES hold the count; beyond, they say 65535 and POINT:LONG_FRAMES (float) and
    TRIAL:ACTUAL_START_FIELD / ACTUAL_END_FIELD (two words each) hold it, as Vicon Nexus writes
    them — :func:`read_points` reads them; ezc3d reads the first 65535 frames only (and writes no
    more than that into the header either)."""
    pts = np.asarray(points, dtype=np.float64)
    if pts.ndim != 3 or pts.shape[2] != 3:
        raise ValueError(f"points must be (n_frames, n_points, 3), got {pts.shape}")
    n_frames, n_points = pts.shape[:2]
    labels = [str(lbl) for lbl in labels]
    if n_points != len(labels):
        raise ValueError(f"{len(labels)} labels for {n_points} points")
    if n_frames < 1 or n_points > 32767:
        raise ValueError(f"a C3D file holds at least one frame and at most 32767 points, not {n_frames} "
                         f"and {n_points}")
    if not (math.isfinite(rate_hz) and rate_hz > 0):
        raise ValueError(f"rate {rate_hz!r} is not a sampling rate")
    # the data start right after the parameters, whose length does not depend on where that is
    data_block = 2 + len(_parameter_section(labels, units, float(rate_hz), n_frames, 0, software)) // BLOCK
    section = _parameter_section(labels, units, float(rate_hz), n_frames, data_block, software)
    header = bytearray(BLOCK)
    struct.pack_into("<BBHHHHHfHHf", header, 0, 2, 0x50, n_points, 0, 1, min(n_frames, 0xFFFF), 0, -1.0,
                     data_block, 0, float(rate_hz))
    struct.pack_into("<H", header, 298, 0x3039)  # the key for 4-character event labels

    cells = np.zeros((n_frames, n_points, 4), dtype="<f4")
    cells[..., :3] = pts
    cells[np.isnan(pts).any(axis=-1)] = (0.0, 0.0, 0.0, -1.0)
    path = Path(path)
    tmp = path.with_name(path.name + ".partial")
    try:
        with open(tmp, "wb") as f:
            f.write(header)
            f.write(section)
            cells.tofile(f)
            if n_frames <= 0xFFFF:  # the last block filled up; a longer file ends with its last frame, since
                f.write(bytes(-cells.nbytes % BLOCK))  # ezc3d reads one to its end (padding: frames of zeros)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
