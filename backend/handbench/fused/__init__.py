"""Fused kernels: a filter and the joint-angle decomposition in one compiled pass (the live-tuning
path), above both :mod:`handbench.filters` and :mod:`handbench.kinematics`, which know nothing of
each other.  A filter names its fused kernel in its registry entry (``FilterSpec.streamed``)."""


def filter_then_angles(run, p, params, pairs, at=None):
    """The joint angles of a whole filter run, decomposed afterwards — what a fused kernel gives
    (the same bits), for recordings with more sensors than one kernel run takes
    (:data:`handbench.filters._lanes.MAX_SENSORS`), which the batch filters run in turns; with
    ``at``, at those samples only."""
    import numpy as np

    rate = 1.0 / p.dt
    q = run(p, None, None, rate_hz=rate, acc_rate_hz=rate / p.k, params=params).quat_wxyz
    qs = np.ascontiguousarray(q.transpose(0, 2, 1) if at is None else q[:, at].transpose(0, 2, 1))
    out = pairs.empty(qs.shape[2])
    if pairs.prox.size:
        pairs.compute(qs, out)
    return pairs.angles(out)


def two_threads(part, p, params, pairs, at=None):
    """The streamed joint angles on both cores, as ``(steps, join)`` for
    :func:`handbench.runner.run_job`'s ``split`` (used when one call has the machine): first each
    thread runs a filter on half the lanes (``part``, a filter's ``streamed_part`` kernel, on
    :func:`~handbench.filters._lanes.lane_parts`) into one component-major buffer, then each
    decomposes half the joint pairs; ``join`` gives the angles ``(N, n_joints)`` — with ``at``
    (increasing sample indices), at those samples only, ``(len(at), n_joints)``.  The same
    arithmetic as the fused kernel, so the same bits (tested).  None when the lanes do not cut.

    The orientations go to memory here (14.5 MB for the glove's 126 s recording), which the fused
    kernel avoids; with two cores the halves still take ≈ 0.55× its time.  The buffer is kept with
    the inputs: ``run_job`` splits one call at a time."""
    import numpy as np

    from handbench.filters._lanes import lane_parts, sample_blocks

    parts = lane_parts(p)
    if parts is None or not pairs.prox.size:
        return None
    at, starts = sample_blocks(p.gyr.shape[1], at)
    s, m = p.gyr.shape[0], at.shape[0]
    q = p.derived(("two_threads_q", m), lambda: np.empty((s, 4, m)))
    halves = pairs.halves()
    held = {}

    def filtered(i):
        if i == 0:  # the angles' array, made while the other thread already filters
            out = held["out"] = np.empty((pairs.n_joints + 1, m))
            out[pairs.unwritten_rows()] = np.nan
        part(p, params, parts[i], at, starts, q)

    def decomposed(i):
        halves[i].compute(q, held["out"])

    return (filtered, decomposed), lambda _: pairs.angles(held["out"])


def in_turn(split):
    """A ``(steps, join)`` split (:func:`two_threads`) run in this thread, half after half — to
    compile or load its kernels; None passes."""
    if split is None:
        return None
    steps, join = split
    for step in steps:
        step(0)
        step(1)
    return join([])
