"""Read C3D marker data safely: ezc3d parses in a separate process with a timeout.

ezc3d (MIT) can crash the interpreter on a malformed file (REFERENCES), so the parse runs in a
child Python process; a crash, a hang past ``timeout_s`` or a parse error becomes a
``ValueError`` naming the file.  Points come back in metres, ``(n_frames, n_markers, 3)``, NaN
where a marker was not seen; labels lose any ``Subject:`` prefix.
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

__all__ = ["MarkerData", "read_c3d", "write_c3d"]

_UNIT_TO_M = {"mm": 1e-3, "cm": 1e-2, "m": 1.0}


@dataclass(frozen=True)
class MarkerData:
    labels: tuple[str, ...]
    rate_hz: float
    points_m: np.ndarray  # (n_frames, n_markers, 3), NaN where missing
    first_frame: int = 0

    def index(self, label: str) -> int:
        return self.labels.index(label)


def read_c3d(path: str | Path, *, timeout_s: float = 60.0) -> MarkerData:
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"{path}: no such file")
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "points.npz"
        try:
            proc = subprocess.run([sys.executable, "-m", "handbench.io._c3d_worker", str(path), str(out)],
                                  capture_output=True, text=True, timeout=timeout_s)
        except subprocess.TimeoutExpired:
            raise ValueError(f"{path}: C3D parsing took longer than {timeout_s:.0f} s") from None
        if proc.returncode != 0 or not out.exists():
            msg = (proc.stderr.strip().splitlines() or ["the parser crashed"])[-1]
            if proc.returncode < 0:
                msg = f"the parser crashed (signal {-proc.returncode})"
            raise ValueError(f"{path}: not a readable C3D file ({msg})")
        with np.load(out, allow_pickle=False) as z:
            meta = json.loads(str(z["meta"]))
            pts = z["points"]
    if meta["header_frames"] != pts.shape[0]:
        raise ValueError(f"{path}: truncated C3D file: the header announces {meta['header_frames']} frames, "
                         f"the file holds {pts.shape[0]}")
    labels = tuple(lbl.split(":")[-1].strip() for lbl in meta["labels"])
    unit = meta["units"].strip().lower() or "mm"
    if unit not in _UNIT_TO_M:
        raise ValueError(f"{path}: unknown POINT:UNITS {meta['units']!r}")
    return MarkerData(labels=labels, rate_hz=float(meta["rate"]), points_m=pts * _UNIT_TO_M[unit],
                      first_frame=int(meta["first_frame"]))


def write_c3d(path: str | Path, labels: list[str], points_m: np.ndarray, rate_hz: float) -> None:
    """Write markers ``(n_frames, n_markers, 3)`` in metres (NaN = not seen) as a real C3D file (mm)."""
    import ezc3d

    pts = np.asarray(points_m, dtype=np.float64)
    c = ezc3d.c3d()
    c["parameters"]["POINT"]["RATE"]["value"] = [float(rate_hz)]
    c["parameters"]["POINT"]["LABELS"]["value"] = list(labels)
    c["parameters"]["POINT"]["UNITS"]["value"] = ["mm"]
    data = np.ones((4, pts.shape[1], pts.shape[0]))
    data[:3] = np.transpose(pts * 1000.0, (2, 1, 0))
    c["data"]["points"] = data
    path = Path(path)
    tmp = path.with_name(path.stem + ".partial.c3d")  # ezc3d wants the .c3d suffix
    c.write(str(tmp))
    tmp.replace(path)
