"""Fused kernels: a filter and the joint-angle decomposition in one compiled pass (the live-tuning
path), above both :mod:`handbench.filters` and :mod:`handbench.kinematics`, which know nothing of
each other.  A filter names its fused kernel in its registry entry (``FilterSpec.streamed``)."""


def filter_then_angles(run, p, params, pairs):
    """The joint angles of a whole filter run, decomposed afterwards — what a fused kernel gives
    (the same bits), for recordings with more sensors than one kernel run takes
    (:data:`handbench.filters._lanes.MAX_SENSORS`), which the batch filters run in turns."""
    import numpy as np

    rate = 1.0 / p.dt
    q = run(p, None, None, rate_hz=rate, acc_rate_hz=rate / p.k, params=params).quat_wxyz
    out = pairs.empty(q.shape[1])
    if pairs.prox.size:
        pairs.compute(np.ascontiguousarray(q.transpose(0, 2, 1)), out)
    return pairs.angles(out)
