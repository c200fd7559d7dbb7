"""The compact wire form of angle traces: each array as base64 of its little-endian float32 bytes.

A trace of a 2-minute recording at 20 Hz with 20 + 16 DoFs is ≈ 0.3 MB this way instead of ≈ 1 MB
of JSON numbers, and decoding it in the browser is one ``new Float32Array(bytes.buffer)``.
float32 keeps 7 significant digits — 1e-5° on a 100° angle, far below what a plot shows.  NaN
(no optical reference at that instant) stays NaN.  Arrays are stored DoF-major (``shape`` =
``[dofs, samples]``), so one DoF's series is one contiguous slice.
"""

from __future__ import annotations

import base64

import numpy as np

from handbench.api.models import EncodedArray, Traces

__all__ = ["encode_array", "decode_array", "encode_traces"]


def encode_array(a: np.ndarray) -> EncodedArray:
    a = np.ascontiguousarray(np.asarray(a, dtype="<f4"))
    return EncodedArray(dtype="float32", shape=list(a.shape), data=base64.b64encode(a.tobytes()).decode("ascii"))


def decode_array(e: EncodedArray | dict) -> np.ndarray:
    """The inverse of :func:`encode_array` (for tests and Python clients)."""
    e = e if isinstance(e, EncodedArray) else EncodedArray(**e)
    return np.frombuffer(base64.b64decode(e.data), dtype="<f4").reshape(e.shape)


def encode_traces(doc: dict) -> Traces:
    """The :class:`Traces` of an :meth:`Evaluator.traces` document."""
    out = {"t0_s": doc["t0_s"], "rate_hz": doc["rate_hz"], "n": int(len(doc["t_s"])), "dofs": doc["dofs"],
           "imu_deg": encode_array(np.asarray(doc["imu_deg"]).T)}
    if "optical_deg" in doc:
        out.update(optical_dofs=doc["optical_dofs"], optical_deg=encode_array(np.asarray(doc["optical_deg"]).T),
                   vicon_offset_s=doc["vicon_offset_s"], vicon_drift=doc["vicon_drift"])
    return Traces(**out)


def json_safe(obj):
    """``obj`` with every non-finite float (NaN, ±inf: JSON has none) as None, numpy scalars as
    Python numbers — for figure dicts built with numpy (a missing subject's value is a gap):
    :func:`handbench.jsonio.strict`."""
    from handbench.jsonio import strict

    return strict(obj)
