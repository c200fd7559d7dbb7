"""Truth files of simulated recordings (``truth/<recording>.npz``).

Long smooth series (joint angles, the body's pose) are stored as int32 first differences on a
fixed grid (``1e-7`` rad, ``1e-7`` for quaternion components, ``1e-7`` m): exact to that grid,
and an order of magnitude smaller once compressed than raw float64.  Everything else is stored
as is.  :func:`load_truth` returns plain float64 arrays either way.
"""

from __future__ import annotations

import zipfile
from pathlib import Path

import numpy as np

__all__ = ["save_truth", "load_truth", "GRID"]

GRID = 1e-7
_TAG = "__delta_int32"


def save_truth(path: str | Path, arrays: dict[str, np.ndarray], *, packed: tuple[str, ...] = ()) -> None:
    out = {}
    for k, v in arrays.items():
        v = np.asarray(v)
        if k in packed:
            q = np.round(v / GRID).astype(np.int64)
            d = np.diff(q, axis=0, prepend=np.zeros((1,) + q.shape[1:], np.int64))
            if np.abs(d).max(initial=0) >= 2**31:
                raise ValueError(f"{k}: step too large for the truth grid")
            out[k + _TAG] = d.astype(np.int32)
        else:
            out[k] = v
    path = Path(path)
    tmp = path.with_name(path.stem + ".partial.npz")
    # an ordinary .npz (np.load reads it), deflated at level 1: 4× faster than savez_compressed
    with zipfile.ZipFile(tmp, "w", compression=zipfile.ZIP_DEFLATED, compresslevel=1) as z:
        for k, v in out.items():
            with z.open(k + ".npy", "w", force_zip64=True) as f:
                np.lib.format.write_array(f, np.asanyarray(v), allow_pickle=False)
    tmp.replace(path)


def load_truth(path: str | Path) -> dict[str, np.ndarray]:
    with np.load(path, allow_pickle=False) as z:
        out = {}
        for k in z.files:
            if k.endswith(_TAG):
                out[k[: -len(_TAG)]] = np.cumsum(z[k].astype(np.int64), axis=0) * GRID
            else:
                out[k] = z[k]
    return out
