"""Child process of :func:`handbench.io.c3d.read_c3d` (and, with ``--analogs``,
:func:`handbench.io.c3d.read_c3d_analogs`): parse one C3D file with ezc3d, write the arrays as npz
to stdout."""

import io
import json
import os
import struct
import sys

import numpy as np


def header_frames(src: str) -> int:
    """Frame count the C3D header announces (words 4 and 5), read from the raw bytes: ezc3d
    silently shortens it to what the file holds."""
    with open(src, "rb") as f:
        head = f.read(512)
        f.seek((head[0] - 1) * 512)
        par = f.read(4)
    big = len(par) == 4 and par[3] - 83 == 3  # processor type 3: MIPS, big-endian
    first, last = struct.unpack(">HH" if big else "<HH", head[6:10])
    return last - first + 1


def analogs(src: str) -> int:
    """The analog channels (physical units: ezc3d applies ANALOG:SCALE, OFFSET and GEN_SCALE) with
    their LABELS, DESCRIPTIONS and UNITS, and the point labels (to tell whether markers are there)."""
    import ezc3d

    c = ezc3d.c3d(src)
    an = np.asarray(c["data"]["analogs"], dtype=np.float64)
    an = an[0] if an.ndim == 3 else np.zeros((0, 0))
    par = c["parameters"].get("ANALOG", {})

    def values(key):
        out = list(par[key]["value"]) if key in par else []
        for extra in (f"{key}2", f"{key}3"):  # more than 255 channels
            if extra in par:
                out += list(par[extra]["value"])
        return [str(v) for v in out]

    rate = par["RATE"]["value"][0] if "RATE" in par and len(par["RATE"]["value"]) else 0.0
    pts = c["parameters"]["POINT"]
    doc = {"labels": values("LABELS"), "descriptions": values("DESCRIPTIONS"), "units": values("UNITS"),
           "rate": float(rate), "point_labels": [str(v) for v in pts["LABELS"]["value"]] if "LABELS" in pts else [],
           "point_rate": float(pts["RATE"]["value"][0]) if "RATE" in pts and len(pts["RATE"]["value"]) else 0.0,
           "point_frames": int(np.asarray(c["data"]["points"]).shape[-1])}
    buf = io.BytesIO()
    np.savez(buf, analogs=an, meta=json.dumps(doc))
    with os.fdopen(_ANSWER, "wb") as f:
        f.write(buf.getvalue())
    return 0


def main(src: str) -> int:
    import ezc3d

    c = ezc3d.c3d(src)
    pts = np.asarray(c["data"]["points"], dtype=np.float64)[:3]  # (3, n_markers, n_frames)
    points = np.transpose(pts, (2, 1, 0)).copy()
    meta = c["data"].get("meta_points", {})
    res = np.asarray(meta.get("residuals", np.zeros((1,) + points.shape[1::-1])))
    if res.size:
        bad = np.transpose(res[0], (1, 0)) < 0  # negative residual: not seen
        points[bad] = np.nan
    points[np.all(points == 0.0, axis=-1)] = np.nan  # zeros also mark missing in many writers
    par = c["parameters"]["POINT"]
    units = par["UNITS"]["value"][0] if "UNITS" in par and par["UNITS"]["value"] else "mm"
    doc = {"labels": list(par["LABELS"]["value"]), "rate": float(par["RATE"]["value"][0]),
           "units": units, "first_frame": int(c["header"]["points"]["first_frame"]),
           "header_frames": header_frames(src)}
    if len(doc["labels"]) < points.shape[1]:  # LABELS2 etc. for more than 255 markers
        for k in ("LABELS2", "LABELS3"):
            if k in par:
                doc["labels"] += list(par[k]["value"])
    buf = io.BytesIO()
    np.savez(buf, points=points, meta=json.dumps(doc))
    with os.fdopen(_ANSWER, "wb") as f:
        f.write(buf.getvalue())
    return 0


if __name__ == "__main__":
    # the answer goes to the real stdout; anything the parser prints goes to stderr instead
    _ANSWER = os.dup(1)
    os.dup2(2, 1)
    try:
        sys.exit(analogs(sys.argv[2]) if sys.argv[1] == "--analogs" else main(sys.argv[1]))
    except Exception as e:  # reported to the parent as one line
        print(f"{type(e).__name__}: {e}", file=sys.stderr)
        sys.exit(1)
