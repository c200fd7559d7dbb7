"""The numpy C3D reader and writer (handbench.io.c3d_binary) held to ezc3d, the other
implementation: real files and files built here in every format read the same by both (labels,
rate, first frame, points bit for bit, the same NaNs); what the writer writes ezc3d reads back as
written; hostile files are a ValueError saying what is wrong, without a large allocation.

The files built here (``build``) are written by this module's own encoder — Intel, DEC and MIPS
byte orders, float and integer formats, analog samples between the frames — so that both
readers see the same bytes; ezc3d (MIT) parses them in the child process the reader falls back
to (``_spawn_ezc3d``), the old path of every C3D read."""

from __future__ import annotations

import struct
import tracemalloc
from pathlib import Path

import numpy as np
import pytest

from handbench.io import c3d as c3d_io
from handbench.io.c3d import read_c3d, read_c3d_many, write_c3d
from handbench.io.c3d_binary import C3DPoints, Unsupported, read_points

ROOT = Path(__file__).resolve().parents[1]
DATA = Path(__file__).parent / "data" / "c3d"
INTEL, DEC, MIPS = 84, 85, 86


def ezc3d_read(path):
    """The old path: ezc3d in a child process, its answer checked as before."""
    return c3d_io._ezc3d_answer(c3d_io._spawn_ezc3d(Path(path)), 60.0)


def same(a, b):
    assert isinstance(a, c3d_io.MarkerData) and isinstance(b, c3d_io.MarkerData), (a, b)
    assert a.labels == b.labels and a.rate_hz == b.rate_hz and a.first_frame == b.first_frame
    assert a.points_m.shape == b.points_m.shape
    np.testing.assert_array_equal(np.isnan(a.points_m), np.isnan(b.points_m))
    assert np.array_equal(a.points_m, b.points_m, equal_nan=True)  # bit for bit


# ---- an encoder of C3D files in the three processors' formats ---------------------------------------
class Enc:
    def __init__(self, processor):
        self.p = processor
        self.e = ">" if processor == MIPS else "<"

    def i16(self, *v):
        return struct.pack(f"{self.e}{len(v)}h", *v)

    def u16(self, *v):
        return struct.pack(f"{self.e}{len(v)}H", *v)

    def f32(self, values) -> bytes:
        a = np.asarray(values, dtype=np.float32).ravel()
        if self.p != DEC:
            return a.astype(self.e + "f4").tobytes()
        # IEEE → VAX F-float: the exponent 2 higher (1 on the top byte) unless 0, the 16-bit halves
        # swapped (the inverse of what ezc3d and the reader do)
        bits = a.view("<u4").astype(np.uint64)
        top = bits >> 24
        bits = np.where(top != 0, bits + (1 << 24), bits).astype(np.uint32)
        return ((bits >> 16) | (bits << 16)).astype("<u4").tobytes()


def build(points_mm, labels, *, processor=INTEL, scale=-1.0, rate=100.0, first_frame=1, unseen=None,
          analog=None, analog_rate=None, units="mm", header=None) -> bytes:
    """A C3D file: ``points_mm`` (n, p, 3); ``unseen`` (n, p) marks points whose fourth word is
    negative; ``analog`` (n, per_frame, channels) samples written after each frame's points."""
    enc = Enc(processor)
    pts = np.asarray(points_mm, dtype=np.float64)
    n, p = pts.shape[:2]
    unseen = np.zeros((n, p), bool) if unseen is None else unseen
    per_frame, channels = (analog.shape[1], analog.shape[2]) if analog is not None else (0, 0)

    def rec(name, gid, body):
        k = name.encode()
        return struct.pack("bb", len(k), gid) + k + enc.u16(2 + len(body)) + body

    def par(name, gid, kind, dims, data):
        return rec(name, gid, struct.pack("bB", kind, len(dims)) + bytes(dims) + data + b"\0")

    def strings(name, gid, values):
        w = max([len(v) for v in values] + [1])
        return par(name, gid, -1, [w, len(values)], b"".join(v.encode().ljust(w) for v in values))

    def body(data_block):
        chunks = [labels[i:i + 255] for i in range(0, len(labels), 255)]
        out = rec("POINT", -1, b"\0") + par("USED", 1, 2, [], enc.i16(p))
        for k, chunk in enumerate(chunks):
            out += strings("LABELS" + (str(k + 1) if k else ""), 1, chunk)
        out += (strings("UNITS", 1, [units]) + par("SCALE", 1, 4, [], enc.f32([scale]))
                + par("RATE", 1, 4, [], enc.f32([rate])) + par("DATA_START", 1, 2, [], enc.i16(data_block))
                + par("FRAMES", 1, 2, [], enc.u16(n)))
        out += rec("ANALOG", -2, b"\0") + par("USED", 2, 2, [], enc.i16(channels))
        if channels:
            out += (strings("LABELS", 2, [f"A{i}" for i in range(channels)])
                    + par("RATE", 2, 4, [], enc.f32([analog_rate or rate * per_frame]))
                    + par("SCALE", 2, 4, [channels], enc.f32([1.0] * channels))
                    + par("OFFSET", 2, 2, [channels], enc.i16(*[0] * channels))
                    + par("GEN_SCALE", 2, 4, [], enc.f32([1.0])))
        return out

    n_blocks = -(-(4 + len(body(0)) + 1) // 512)
    data_block = 2 + n_blocks
    section = (bytes([1, 0x50, n_blocks, processor]) + body(data_block)).ljust(n_blocks * 512, b"\0")
    h = dict(points=p, analog_words=per_frame * channels, first=first_frame, last=first_frame + n - 1,
             scale=scale, data_block=data_block, per_frame=per_frame, rate=rate) | (header or {})
    head = (bytes([2, 0x50]) + enc.u16(h["points"], h["analog_words"], h["first"], h["last"], 0)
            + enc.f32([h["scale"]]) + enc.u16(h["data_block"], h["per_frame"]) + enc.f32([h["rate"]])).ljust(512, b"\0")
    frames = []
    for i in range(n):
        if scale < 0:
            cells = np.zeros((p, 4), np.float32)
            cells[:, :3] = pts[i]
            cells[unseen[i]] = (0, 0, 0, -1.0)
            cells[~unseen[i], 3] = 0.25  # a residual
            frame = enc.f32(cells)
            if channels:
                frame += enc.f32(analog[i])
        else:
            cells = np.zeros((p, 4), np.int64)
            cells[:, :3] = np.round(pts[i] / scale)
            cells[:, 3] = 0x0203  # residual byte 2, camera mask 3
            cells[unseen[i]] = (0, 0, 0, -1)
            frame = enc.i16(*cells.ravel().tolist())
            if channels:
                frame += enc.i16(*np.asarray(analog[i]).astype(int).ravel().tolist())
        frames.append(frame)
    data = b"".join(frames)
    return head + section + data + bytes(-len(data) % 512)


def markers(n=30, p=4, seed=0, integer_scale=None):
    rng = np.random.default_rng(seed)
    pts = rng.normal(0, 300, size=(n, p, 3))
    if integer_scale:  # on the integer grid, so that both readers' answers are known exactly
        pts = np.round(pts / integer_scale) * integer_scale
    unseen = rng.random((n, p)) < 0.15
    unseen[:, 0] = False  # a marker always seen…
    unseen[3:6, :] = True  # … and frames where none is
    return pts, unseen


def known(pts, unseen, scale):
    """What a reader must return, in metres."""
    if scale < 0:
        out = pts.astype(np.float32).astype(np.float64)
    else:
        out = np.round(pts / scale) * float(np.float32(scale))
    out[unseen] = np.nan
    return out * 1e-3


# ---- real files ----------------------------------------------------------------------------------------
@pytest.mark.parametrize("path", [DATA / "ezc3d_Vicon.c3d", ROOT / "sample_data/simulated/S01/vicon/circular_pointing.c3d",
                                  ROOT / "sample_data/simulated/S01/vicon/static_grasps.c3d"],
                         ids=["vicon-nexus", "simulated-pointing", "simulated-grasps"])
def test_real_files_read_the_same_as_ezc3d_reads_them(path):
    """A Vicon Nexus file (51 markers, 38 analog channels × 20 samples between the frames, scale
    −0.01) and the sample session's files (written by ezc3d: NaN coordinates, residual 0)."""
    ours = read_c3d(path)
    same(ours, ezc3d_read(path))
    assert np.isnan(ours.points_m).any() and not np.isnan(ours.points_m).all()


def test_a_truncated_real_file_is_refused_by_both_readers_alike():
    """The Optotrak file's header announces 1149 frames; 29 are in the file."""
    path = DATA / "ezc3d_Optotrak.c3d"
    with pytest.raises(ValueError) as e:
        read_points(path)
    assert str(e.value) == str(ezc3d_read(path)) == \
        "truncated C3D file: the header announces 1149 frames, the file holds 29"


# ---- every format, built here --------------------------------------------------------------------------
@pytest.mark.parametrize("processor", [INTEL, DEC])
@pytest.mark.parametrize("scale", [-1.0, 0.05], ids=["float", "integer"])
@pytest.mark.parametrize("with_analog", [False, True], ids=["points", "analog"])
def test_formats_read_the_same_by_both_readers_and_as_written(tmp_path, processor, scale, with_analog):
    pts, unseen = markers(integer_scale=scale if scale > 0 else None)
    analog = np.arange(30 * 3 * 2).reshape(30, 3, 2) % 97 - 40 if with_analog else None
    path = tmp_path / "f.c3d"
    path.write_bytes(build(pts, ["Sub:M1", "M2", "M3", "M4"], processor=processor, scale=scale, first_frame=11,
                           unseen=unseen, analog=analog, rate=120.0))
    ours = read_c3d(path)
    same(ours, ezc3d_read(path))
    assert ours.labels == ("M1", "M2", "M3", "M4") and ours.rate_hz == 120.0 and ours.first_frame == 10
    assert np.array_equal(ours.points_m, known(pts, unseen, scale), equal_nan=True)


@pytest.mark.parametrize("scale", [-1.0, 0.05], ids=["float", "integer"])
def test_mips_files_which_ezc3d_refuses_read_as_their_intel_twin(tmp_path, scale):
    pts, unseen = markers(integer_scale=scale if scale > 0 else None, seed=1)
    analog = np.arange(30 * 2 * 3).reshape(30, 2, 3) % 50 - 9
    for proc in (INTEL, MIPS):
        (tmp_path / f"{proc}.c3d").write_bytes(build(pts, ["a", "b", "c", "d"], processor=proc, scale=scale,
                                                      unseen=unseen, analog=analog))
    mips = read_c3d(tmp_path / f"{MIPS}.c3d")
    same(mips, read_c3d(tmp_path / f"{INTEL}.c3d"))
    same(mips, ezc3d_read(tmp_path / f"{INTEL}.c3d"))
    assert np.array_equal(mips.points_m, known(pts, unseen, scale), equal_nan=True)
    assert "MIPS" in str(ezc3d_read(tmp_path / f"{MIPS}.c3d"))


def test_more_than_255_markers_take_their_labels_from_labels2(tmp_path):
    labels = [f"M{i}" for i in range(300)]
    pts, unseen = markers(n=5, p=300, seed=2)
    path = tmp_path / "many.c3d"
    path.write_bytes(build(pts, labels, unseen=unseen))
    ours = read_c3d(path)
    same(ours, ezc3d_read(path))
    assert ours.labels == tuple(labels)


def test_a_file_whose_parameters_and_header_disagree_is_left_to_ezc3d(tmp_path):
    """ANALOG:USED × ANALOG:RATE / POINT:RATE says 2 × 2 analog words per frame, the header 0:
    ezc3d trusts the parameters (right here), and so does the reader, by handing it over."""
    pts, unseen = markers(n=8, seed=3)
    path = tmp_path / "odd.c3d"
    path.write_bytes(build(pts, ["a", "b", "c", "d"], unseen=unseen, analog=np.ones((8, 2, 2)),
                           header={"analog_words": 0, "per_frame": 0}))
    with pytest.raises(Unsupported, match="disagree"):
        read_points(path)
    ours = read_c3d(path)
    same(ours, ezc3d_read(path))
    assert np.array_equal(ours.points_m, known(pts, unseen, -1.0), equal_nan=True)


# ---- the writer ----------------------------------------------------------------------------------------
def test_what_write_c3d_writes_both_readers_read_back_as_written(tmp_path):
    import ezc3d

    rng = np.random.default_rng(4)
    pts = rng.normal(0, 0.4, size=(400, 7, 3))
    pts[rng.random((400, 7)) < 0.2] = np.nan
    pts[-3:] = np.nan  # trailing frames with no marker seen are kept
    labels = ["T1:WRIST", "a", "b", "c", "d", "e", "f"]
    write_c3d(tmp_path / "w.c3d", labels, pts, 250.0)
    ours = read_c3d(tmp_path / "w.c3d")
    same(ours, ezc3d_read(tmp_path / "w.c3d"))
    # what ezc3d makes of it in this process: the float32 millimetres written, NaN where not seen
    c = ezc3d.c3d(str(tmp_path / "w.c3d"))
    mm = np.transpose(np.asarray(c["data"]["points"])[:3], (2, 1, 0))
    assert np.array_equal(mm, (pts * 1000.0).astype(np.float32).astype(np.float64), equal_nan=True)
    assert (c["header"]["points"]["first_frame"], c["parameters"]["POINT"]["RATE"]["value"][0]) == (0, 250.0)
    assert list(c["parameters"]["POINT"]["LABELS"]["value"]) == labels
    # the fourth word: 0.0 seen, −1.0 not seen (Vicon's value): ezc3d's residual 0 and −1
    res = np.asarray(c["data"]["meta_points"]["residuals"])[0].T
    seen = ~np.isnan(pts[..., 0])
    assert set(np.unique(res[seen])) == {0.0} and set(np.unique(res[~seen])) == {-1.0}
    assert ours.labels[0] == "WRIST" and ours.points_m.shape == (400, 7, 3)


def test_write_c3d_keeps_the_points_ezc3d_wrote_before(tmp_path):
    """The simulator's markers written by ezc3d (how write_c3d wrote them before) and by
    write_c3d read back the same, bit for bit."""
    import ezc3d

    from handbench.model import load_hand_model
    from handbench.simulate.session import draw_subject
    from handbench.simulate.vicon import simulate_markers

    model = load_hand_model(0.19)
    subject, rng = draw_subject(0, 7)
    t = np.arange(600) / 200.0
    angles = np.tile(np.radians(np.linspace(0, 40, 20)), (600, 1)) * np.sin(t)[:, None]
    q = np.tile([1.0, 0.0, 0.0, 0.0], (600, 1))
    pts = simulate_markers(model, subject.mount, t, angles, q, np.zeros((600, 3)), subject.vicon, rng)[0]
    assert np.isnan(pts).any()
    c = ezc3d.c3d()
    c["parameters"]["POINT"]["RATE"]["value"] = [subject.vicon.rate_hz]
    c["parameters"]["POINT"]["LABELS"]["value"] = list(model.marker_names)
    c["parameters"]["POINT"]["UNITS"]["value"] = ["mm"]
    data = np.ones((4, pts.shape[1], pts.shape[0]))
    data[:3] = np.transpose(pts * 1000.0, (2, 1, 0))
    c["data"]["points"] = data
    c.write(str(tmp_path / "old.c3d"))
    write_c3d(tmp_path / "new.c3d", list(model.marker_names), pts, subject.vicon.rate_hz)
    same(read_c3d(tmp_path / "new.c3d"), read_c3d(tmp_path / "old.c3d"))
    same(read_c3d(tmp_path / "new.c3d"), ezc3d_read(tmp_path / "old.c3d"))


def test_more_than_65535_frames_are_written_and_read_whole(tmp_path):
    """The header's frame words stop at 65535; POINT:LONG_FRAMES and TRIAL:ACTUAL_END_FIELD say
    70000.  ezc3d reads such a file to its end: the same 70000 frames."""
    import ezc3d

    pts = np.random.default_rng(5).normal(size=(70_000, 2, 3))
    pts[123, 1] = np.nan
    write_c3d(tmp_path / "long.c3d", ["a", "b"], pts, 100.0)
    ours = read_c3d(tmp_path / "long.c3d")
    assert ours.points_m.shape == (70_000, 2, 3) and np.isnan(ours.points_m[123, 1]).all()
    c = ezc3d.c3d(str(tmp_path / "long.c3d"))
    mm = np.transpose(np.asarray(c["data"]["points"])[:3], (2, 1, 0))
    assert np.array_equal(mm * 1e-3, ours.points_m, equal_nan=True)


def test_write_c3d_refuses_what_c3d_cannot_hold(tmp_path):
    with pytest.raises(ValueError, match="1 labels for 2 points"):
        write_c3d(tmp_path / "x.c3d", ["a"], np.zeros((5, 2, 3)), 100.0)
    with pytest.raises(ValueError, match="not a sampling rate"):
        write_c3d(tmp_path / "x.c3d", ["a"], np.zeros((5, 1, 3)), 0.0)
    assert not list(tmp_path.iterdir())  # nothing left behind


# ---- hostile files ---------------------------------------------------------------------------------------
@pytest.fixture
def good(tmp_path):
    pts, unseen = markers(n=40, seed=6)
    return build(pts, ["a", "b", "c", "d"], unseen=unseen, analog=np.ones((40, 2, 3)))


def patched(data: bytes, at: int, fmt: str, *values) -> bytes:
    b = bytearray(data)
    struct.pack_into(fmt, b, at, *values)
    return bytes(b)


def param_at(data: bytes, group: str, name: str) -> int:
    """Offset (in the file) of a parameter record's data."""
    start = (data[0] - 1) * 512
    key = bytes([len(name)]) + b"\x01" + name.encode() if group == "POINT" else None
    i = data.index(key, start)
    n_dims = data[i + 2 + len(name) + 3]
    return i + 2 + len(name) + 4 + n_dims


HOSTILE = {
    "shorter than the header": (lambda d: d[:300], "300 bytes, shorter than the 512-byte header"),
    "not a C3D key": (lambda d: patched(d, 1, "B", 0x51), "the header's second byte is 81, not 80"),
    "parameters past the end": (lambda d: patched(d, 0, "B", 200), "parameter block 200, outside the file"),
    "wrong processor byte": (lambda d: patched(d, 512 + 3, "B", 90), "processor type 90"),
    "a parameter past the end": (lambda d: d[:600], "past the end of the file"),
    "negative POINT:USED": (lambda d: patched(d, param_at(d, "POINT", "USED"), "<h", -4), "POINT:USED is negative"),
    "no frames": (lambda d: patched(d, 6, "<HH", 9, 3), "the header's frames run from 9 to 3: none"),
    "data at block 0": (lambda d: patched(d, 16, "<H", 0), "the data at block 0"),
    # a frame: 4 points × 4 words + 2 × 3 analog words, of 4 bytes
    "truncated": (lambda d: d[:(struct.unpack_from("<H", d, 16)[0] - 1) * 512 + 88 * 31 + 44],
                  "truncated C3D file: the header announces 40 frames, the file holds 31"),
    "header frame count huge": (lambda d: patched(d, 8, "<H", 65000),
                                "truncated C3D file: the header announces 65000 frames, the file holds 40"),
    "frame words at 65535": (lambda d: patched(d, 8, "<H", 65535),  # POINT:FRAMES (40) says no more
                             "truncated C3D file: the header announces 65535 frames, the file holds 40"),
    "labels count mismatch": (lambda d: patched(patched(d, 2, "<H", 5), param_at(d, "POINT", "USED"), "<h", 5)
                              + bytes(1024),  # a fifth point in every frame: the file holds them
                              "POINT:LABELS names 4 markers, the data hold 5"),
    "rate not a number": (lambda d: patched(d, param_at(d, "POINT", "RATE"), "<f", float("nan")),
                          "POINT:RATE nan is not a sampling rate"),
}


@pytest.mark.parametrize("case", list(HOSTILE))
def test_hostile_files_are_a_value_error_saying_what_is_wrong(tmp_path, good, case):
    make, message = HOSTILE[case]
    path = tmp_path / "h.c3d"
    path.write_bytes(make(good))
    read_c3d_many([path])  # once before measuring: a first import or child process of this process is not the file's
    tracemalloc.start()
    try:
        out = read_c3d_many([path])[0]
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert isinstance(out, ValueError) and message in str(out), (case, out)
    assert peak < 2_000_000, peak  # the file is ≈ 10 kB; nothing sized by a hostile count


def test_random_byte_flips_give_points_a_value_error_or_a_hand_over_never_another_exception(good, tmp_path):
    rng = np.random.default_rng(7)
    path = tmp_path / "f.c3d"
    outcomes = {"read": 0, "ValueError": 0, "Unsupported": 0}
    header_and_parameters = 512 + 512 * good[512 + 2]
    for k in range(1500):
        b = bytearray(good)
        for _ in range(1 + k % 3):
            at = int(rng.integers(header_and_parameters)) if k % 4 else int(rng.integers(len(b)))
            b[at] ^= 1 << int(rng.integers(8))
        path.write_bytes(bytes(b))
        try:
            out = read_points(path)
            assert isinstance(out, C3DPoints) and out.points.ndim == 3
            outcomes["read"] += 1
        except ValueError:
            outcomes["ValueError"] += 1
        except Unsupported:
            outcomes["Unsupported"] += 1
    assert all(outcomes.values()), outcomes
