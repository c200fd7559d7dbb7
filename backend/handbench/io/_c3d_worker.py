"""Child process of :func:`handbench.io.c3d.read_c3d`: parse one C3D file with ezc3d, write the
arrays as npz to stdout."""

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
        sys.exit(main(sys.argv[1]))
    except Exception as e:  # reported to the parent as one line
        print(f"{type(e).__name__}: {e}", file=sys.stderr)
        sys.exit(1)
