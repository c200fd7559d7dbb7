"""The :class:`Evaluator` of a session: the one place that chains handbench's steps — calibration
(:mod:`handbench.calibration.stored`) → filters (the registry, run by :mod:`handbench.runner`) →
joint angles (:mod:`handbench.kinematics.joints`, or a fused kernel) → optical reference
(:mod:`handbench.optical.reference`) → synchronisation (:mod:`handbench.metrics.sync`) → Table II
metrics (:mod:`handbench.metrics.paper`) — caching every intermediate result so that new gains
recompute only what they change.  Orchestration and caches only: each step is a function of its
own room.  A study over many sessions is :mod:`handbench.study`; the BROAD benchmark is
:mod:`handbench.benchmarks.broad`.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from dataclasses import asdict
from functools import cached_property
from pathlib import Path

from handbench.calibration.stored import calibrated_glove, session_calibration
from handbench.filters import PAPER_FILTERS, SYNC_REFERENCE, make_params
from handbench.filters.registry import spec
from handbench.metrics.table_ii import TABLE_II_FIELDS
from handbench.provenance import data_origin, finite_or_none, input_hash
from handbench.requirements import processing_problems, run_problems
from handbench.runner import Cancelled, compiled_once, run_job

__all__ = ["Evaluator", "ALGORITHMS", "Cancelled", "make_params"]

# ---------------------------------------------------------------------------------------------
# Evaluation of a session (paper §II.E–III): filters → joint angles → optical reference → metrics
# ---------------------------------------------------------------------------------------------

ALGORITHMS = PAPER_FILTERS  # evaluated by default: the paper's three
_SYNC_FILTER = SYNC_REFERENCE  # the synchronisation uses one fixed reference filter at the paper's gains
_SYNC_METHOD = "relative"  # through the relative decomposition (Evaluator._sync_angles)
_MAX_BRIDGE_S = 0.1  # a longer gyro gap leaves its DoFs unmeasured (NaN) there
_DRIFT_MIN_S = 180.0  # shortest VICON recording on which the clock drift is measured
_TUNE_KEEP = 8  # tuned (filter, gains, recording) results kept in memory
#: OpenSense's IK solves every this many glove samples and interpolates between (docs/science.md:
#: the measured effect on the angles and the cost)
OPENSENSE_STRIDE = 1


class Evaluator:
    """Evaluates one session and keeps every intermediate result, so that changing one filter's
    gains recomputes only that filter's orientations, angles and metrics.

    ``method``: the IMU joint angles' method (:data:`handbench.kinematics.joints.METHODS`):
    ``"anatomical"`` (the fingers' flexion from the segments' tilts, the rest from the relative
    rotation), ``"relative"`` (every DoF from the relative rotation), ``"paper"`` (difference of
    roll angles) or ``"opensense"`` (OpenSim's IMU placement and inverse kinematics on the hand
    model, :mod:`handbench.export.opensense`; needs the ``opensim`` extra — without it the
    constructor raises a ``ValueError`` saying how to install it).  With ``"opensense"`` the joint
    angles cost far more than the filters (docs/science.md: measured), and the live retune path
    recomputes them too: a retuned recording takes that long, with the same answer as a run."""

    def __init__(self, session_path: str | Path, *, method: str = "anatomical", progress=None):
        from collections import OrderedDict

        from handbench.io.session import load_session
        from handbench.kinematics.joints import METHODS, method_problem
        from handbench.model.hand import load_hand_model

        if method not in METHODS:
            raise ValueError(f"method must be one of {', '.join(METHODS)}, got {method!r}")
        problem = method_problem(method)
        if problem:
            raise ValueError(problem)
        self.method = method
        self.session = load_session(session_path)
        g = self.session.recordings[0].glove
        problems = processing_problems([r.kind for r in self.session.recordings], g.sensors,
                                       [s for s, m in zip(g.sensors, g.has_mag) if m])
        if problems:
            raise ValueError(f"session {self.session.subject_id} cannot be processed: {'; '.join(problems)}")
        self.model = load_hand_model(self.session.hand_length_m)
        self.calibration = session_calibration(self.session, progress=progress)
        self._progress = progress
        self._glove: dict = {}
        self._orient: dict = {}
        self._angles: dict = {}
        self._optical: dict = {}
        self._sync: dict = {}  # recording → its Sync (the VICON clock)
        self._sync_angle_cache: dict = {}  # recording → the flexion its clock is found from
        self._baseline = None
        self._grids: dict = {}
        self._pairs: dict = {}  # recording → its JointPairs
        self._blind_cache: dict = {}  # recording → where its DoFs are not measured (sensor gaps)
        self._inputs: dict = {}  # recording → its filter inputs, checked (filters.prepare_inputs)
        self._tuned: OrderedDict = OrderedDict()  # retune() answers kept (key → answer), oldest first
        self._tuned_lock = threading.Lock()
        self._first_use: dict[str, threading.Lock] = {}  # per recording: its tune inputs made once (:meth:`retune`)
        self.joint_cpu_s: dict = {}  # (filter, params, recording) → CPU time (s) of its joint angles
        #: OpenSense's placement (:data:`handbench.export.opensense.PLACEMENTS`; bench/joint_methods.py compares them)
        self.opensense_placement = "anatomical"

    # ---- cached steps -------------------------------------------------------------------
    def glove(self, rec_id: str):
        if rec_id not in self._glove:
            self._glove[rec_id] = calibrated_glove(self.session, rec_id, self.calibration)
        return self._glove[rec_id]

    def prepared(self, rec_id: str):
        """The recording's filter inputs, checked once (:func:`handbench.filters._common.prepare_inputs`)
        and run at every gain; initial orientations from the flat hand at the start."""
        from handbench.filters._common import prepare_inputs
        from handbench.kinematics.joints import aligned_initial_orientations, heading_references

        found = self._inputs.get(rec_id)
        if found is None:
            g = self.glove(rec_id)
            q0 = aligned_initial_orientations(g.acc_m_s2[:, 0], g.mag_uT[:, 0], heading_references(g.sensors, g.has_mag))
            found = self._inputs.setdefault(rec_id, prepare_inputs(g.gyr_rad_s, g.acc_m_s2, g.mag_uT, rate_hz=g.gyr_rate_hz,
                                                                   acc_rate_hz=g.acc_rate_hz, q0=q0))
        return found

    def _warm(self, what: str, rec_id: str, run) -> None:
        """Compile (or load) a kernel once per process, on a short piece of a recording, so that no
        timing and no waiting request pays for it: ``run(prepared inputs)``."""
        from handbench.filters._common import prepare_inputs

        def compile_it():
            g, p = self.glove(rec_id), self.prepared(rec_id)
            run(prepare_inputs(g.gyr_rad_s[:, :8], g.acc_m_s2[:, :8 // p.k], g.mag_uT[:, :8 // p.k], rate_hz=g.gyr_rate_hz,
                               acc_rate_hz=g.acc_rate_hz, q0=p.q0))

        compiled_once(what, compile_it)

    _run = staticmethod(run_job)  # here, or on the shared filter pool (handbench.runner)

    def orientations(self, filter_name: str, params, rec_id: str, *, pooled: bool = False, cancelled=None):
        """Segment→earth quaternions ``(S, N, 4)`` and the filter's CPU time (s) on this recording.

        ``pooled`` and ``cancelled``: see :meth:`_run` (the sensors are split in two halves)."""
        import time

        import numpy as np

        key = (filter_name, params, rec_id)
        found = self._orient.get(key)  # one read: another thread may evict the entry meanwhile
        if found is None:
            g = self.glove(rec_id)
            fs = spec(filter_name)
            # a filter of the whole hand gets the sensors' names and all of them at once
            extra = {"sensors": g.sensors} if fs.whole_hand else {}
            fn = fs.run
            inputs = self.prepared(rec_id)
            self._warm(filter_name, rec_id, lambda p: fn(p, None, None, rate_hz=g.gyr_rate_hz,
                                                         acc_rate_hz=g.acc_rate_hz, params=params, **extra))

            def run(sel=slice(None)):
                t0 = time.thread_time()  # CPU time of this thread: filters may run side by side
                out = fn(inputs.sensors(sel), None, None, rate_hz=g.gyr_rate_hz, acc_rate_hz=g.acc_rate_hz,
                         params=params, **extra)
                return out.quat_wxyz, time.thread_time() - t0

            def join(parts):  # component-major: a filter giving a view of (S, 4, N) is copied, not transposed
                q = np.concatenate([p[0].transpose(0, 2, 1) for p in parts]).transpose(0, 2, 1)
                return q, sum(p[1] for p in parts)

            half = len(g.sensors) // 2
            found = self._run(run, pooled=pooled, cancelled=cancelled, what=f"{filter_name} on {rec_id}",
                              split=None if fs.whole_hand else (
                                  lambda i: run(slice(0, half) if i == 0 else slice(half, None)), join))
            self._orient[key] = found
        return found

    def prefetch(self, jobs) -> None:
        """Run ``(filter, params, recording)`` orientation jobs on two threads (the compiled
        kernels release the GIL); results land in the cache."""
        from concurrent.futures import ThreadPoolExecutor

        todo = [j for j in jobs if j not in self._orient]
        for rid in {j[2] for j in todo}:
            self.glove(rid)  # calibrate each recording once, before the threads start
        with ThreadPoolExecutor(max_workers=2) as ex:
            list(ex.map(lambda j: self.orientations(*j), todo))

    @cached_property
    def _rest(self) -> dict:
        """Each sensor's segment rest rotation in its proximal segment's frame, where it is not the
        identity (the thumb metacarpal's in the hand model)."""
        m = self.model
        return {s: m.segment_rest[m.sensor_segment[i]] for i, s in enumerate(m.sensor_names)
                if abs(m.segment_rest[m.sensor_segment[i]][0]) < 1.0 - 1e-12}

    def _joint_pairs(self, rec_id: str):
        """The anatomical decomposition's segment pairs for the recording's sensors (kept)."""
        from handbench.kinematics.joints import JointPairs

        found = self._pairs.get(rec_id)
        if found is None:
            found = self._pairs.setdefault(rec_id, JointPairs.of(self.glove(rec_id).sensors, self.model.joint_names,
                                                                 self._rest, method=self.method))
        return found

    def imu_angles(self, filter_name: str, params, rec_id: str, *, pooled: bool = False, cancelled=None):
        """Joint angles ``(N, DoFs)`` (rad) of one filter run.  A filter with a streamed form
        (:mod:`handbench.fused.madgwick_angles`) whose orientations are not at hand gives them without
        its orientations; ``pooled`` and ``cancelled``: see :meth:`_run`."""

        from handbench.kinematics.joints import DECOMPOSITIONS, OPENSIM_METHODS, imu_joint_angles
        key = (filter_name, params, rec_id)
        found = self._angles.get(key)
        if found is None:
            streamed = spec(filter_name).streamed_kernel() if self.method in DECOMPOSITIONS else None
            if self.method in OPENSIM_METHODS:
                found = self._blinded(rec_id, self._opensense(key, pooled=pooled, cancelled=cancelled))
            elif streamed is not None and key not in self._orient:
                found = self._streamed_angles(filter_name, params, rec_id, None, pooled=pooled, cancelled=cancelled)
            else:
                q, _ = self.orientations(filter_name, params, rec_id, pooled=pooled, cancelled=cancelled)
                found = self._blinded(rec_id, imu_joint_angles(q, self.glove(rec_id).sensors, self.model.joint_names,
                                                               self.method, self._rest))
            self._angles[key] = found
        return found

    def _blinded(self, rec_id: str, angles, at=None):
        """``angles`` (at the samples ``at``, or all) with NaN where a DoF's sensor was silent for a
        while (:meth:`_blind`): it is not measured there."""
        import numpy as np

        blind = self._blind(rec_id)
        return angles if blind is None else np.where(blind if at is None else blind[at], np.nan, angles)

    def _streamed_angles(self, filter_name: str, params, rec_id: str, at, *, pooled: bool, cancelled):
        """A filter's joint angles through its streamed form — at the samples ``at`` only, given
        (:meth:`_tune_samples`): ``(len(at), DoFs)`` — blind DoFs NaN (:meth:`_blind`)."""
        from handbench.fused import in_turn, two_threads

        streamed = spec(filter_name).streamed_kernel()
        pairs = self._joint_pairs(rec_id)
        self._warm(f"{filter_name}:streamed", rec_id, lambda p: streamed(p, params, pairs))
        inputs = self.prepared(rec_id)
        split = None
        part = spec(filter_name).streamed_part_kernel() if pooled else None
        if part is not None:  # both cores when the call finds them idle (one slider)
            self._warm(f"{filter_name}:streamed_part", rec_id, lambda p: in_turn(two_threads(part, p, params, pairs)))
            split = two_threads(part, inputs, params, pairs, at)
        return self._blinded(rec_id, self._run(lambda: streamed(inputs, params, pairs, at), pooled=pooled,
                                               cancelled=cancelled, what=f"{filter_name} on {rec_id}", split=split), at)

    def _opensense(self, key, *, pooled: bool, cancelled):
        """One filter run's joint angles by OpenSense (:mod:`handbench.export.opensense`), at
        :data:`OPENSENSE_STRIDE`; its CPU time goes to :attr:`joint_cpu_s`."""
        import time

        from handbench.export.opensense import opensense_joint_angles

        filter_name, params, rec_id = key
        q, _ = self.orientations(filter_name, params, rec_id, pooled=pooled, cancelled=cancelled)
        g = self.glove(rec_id)
        t0 = time.thread_time()
        found = opensense_joint_angles(q, g.sensors, self.model, g.t_s, rate_hz=g.gyr_rate_hz, stride=OPENSENSE_STRIDE,
                                       placement=self.opensense_placement, cancelled=cancelled)
        self.joint_cpu_s[key] = time.thread_time() - t0
        return found

    def _blind(self, rec_id: str):
        """``(N, DoFs)`` True where a DoF's proximal or distal sensor is in a gyro gap longer than
        ``_MAX_BRIDGE_S`` (bridged linearly for the filters, whose orientation there is the gyro's
        guess), or None when the recording has none."""
        if rec_id not in self._blind_cache:
            from handbench.kinematics.joints import unmeasured_dofs

            g = self.session.recording(rec_id).glove
            self._blind_cache[rec_id] = None if g.gyr_bridged is None else \
                unmeasured_dofs(g.gyr_bridged, g.sensors, self.model.joint_names, int(round(_MAX_BRIDGE_S * g.gyr_rate_hz)))
        return self._blind_cache[rec_id]

    def optical(self, rec_id: str):
        """``(t_vicon_s, angles (F, 16) raw, visible (F, 16) bool)`` with the paper's preprocessing
        (:func:`handbench.optical.reference.optical_reference`)."""
        from handbench.optical.reference import optical_reference

        if rec_id not in self._optical:
            rec = self.session.recording(rec_id)
            if rec.vicon is None:
                raise ValueError(f"recording {rec_id} has no VICON data")
            self._optical[rec_id] = optical_reference(rec.vicon, rec.kind)
        return self._optical[rec_id]

    def clock(self, rec_id: str) -> tuple[float, float]:
        """``(offset, drift)`` of the recording's VICON clock (:meth:`sync`)."""
        s = self.sync(rec_id)
        return s.offset_s, s.drift

    def _sync_angles(self, rec_id: str):
        """The flexion the clock is found from: Madgwick at the paper's gains through the relative
        decomposition, whatever the evaluation's method — the clock belongs to the recording, not to
        a choice of joint angles.  (Relative, because its lag error was the smallest in simulation:
        on four full-protocol subjects offset ≤ 4.2 ms and drift ≤ 15 ppm off, where the anatomical
        method's earlier posture-dependent heading correction gave up to 16.6 ms.)"""
        import numpy as np

        from handbench.kinematics.joints import JointPairs
        params = make_params(_SYNC_FILTER)
        if self.method == _SYNC_METHOD:
            return self.imu_angles(_SYNC_FILTER, params, rec_id)
        found = self._sync_angle_cache.get(rec_id)
        if found is None:
            pairs = JointPairs.of(self.glove(rec_id).sensors, self.model.joint_names, self._rest, method=_SYNC_METHOD)
            found = spec(_SYNC_FILTER).streamed_kernel()(self.prepared(rec_id), params, pairs)
            blind = self._blind(rec_id)
            if blind is not None:
                found = np.where(blind, np.nan, found)
            self._sync_angle_cache[rec_id] = found
        return found

    def sync(self, rec_id: str):
        """The recording's VICON clock (:class:`~handbench.metrics.sync.Sync`): frame ``j`` lies at
        glove time ``offset + j / (rate (1 + drift))``, found by cross-correlating the finger flexion
        angles of the glove (Madgwick, paper gains) and of VICON — or as the manifest gives it
        (``vicon_sync``).  The drift is measured on the longest VICON recording (one clock) and used
        for all — when that recording lasts at least ``_DRIFT_MIN_S``: on a shorter one the lag noise
        (a few ms) would swamp it, and it is taken as zero.  ``ValueError`` naming the recording when
        it cannot be synchronised."""
        from handbench.metrics.sync import Sync, synchronise
        from handbench.optical.angles import OPTICAL_DOFS

        if rec_id not in self._sync:
            given = self.session.recording(rec_id).vicon_sync
            if given is not None:
                self._sync[rec_id] = Sync(offset_s=given["offset_s"], drift=given["drift"], correlation=float("nan"),
                                            sharpness=float("nan"), source="manifest")
                return self._sync[rec_id]
            names = self.model.joint_names
            dofs = [d for d in OPTICAL_DOFS if not d.endswith("_abd")]

            def signals(rid):
                imu = self._sync_angles(rid)[:, [names.index(d) for d in dofs]]
                t_v, ang, _ = self.optical(rid)
                return imu, self.glove(rid).t_s, ang[:, [OPTICAL_DOFS.index(d) for d in dofs]], 1.0 / (t_v[1] - t_v[0])

            longest = max((r for r in self.session.recordings if r.vicon is not None and r.vicon_sync is None),
                          key=lambda r: r.vicon.points_m.shape[0])
            if longest.id not in self._sync:
                long_enough = longest.vicon.points_m.shape[0] / longest.vicon.rate_hz >= _DRIFT_MIN_S
                self._sync[longest.id] = synchronise(*signals(longest.id), drift=None if long_enough else 0.0,
                                                       what=f"recording {longest.id}")
            if rec_id != longest.id:
                self._sync[rec_id] = synchronise(*signals(rec_id), drift=self._sync[longest.id].drift,
                                                   what=f"recording {rec_id}")
        return self._sync[rec_id]

    def vicon_glove_times(self, rec_id: str):
        t_v, _, _ = self.optical(rec_id)
        off, drift = self.clock(rec_id)
        return off + t_v / (1.0 + drift)

    def optical_on_glove_time(self, rec_id: str):
        """Optical angles with the flat-hand baseline removed, and their glove times."""
        _, ang, vis = self.optical(rec_id)
        return self.vicon_glove_times(rec_id), ang - self.baseline(), vis

    def baseline(self):
        """Optical angles of the flat hand (the static-grasp recording's flat phases): zero."""
        from handbench.metrics.paper import flat_baseline

        if self._baseline is None:
            recs = self.session.by_kind("static_grasps")
            if not recs:
                raise ValueError("the session has no static_grasps recording: no flat-hand optical baseline")
            rec = recs[0]
            _, ang, _ = self.optical(rec.id)
            self._baseline = flat_baseline(self.vicon_glove_times(rec.id), ang,
                                           [(e.start_s, e.end_s) for e in rec.events if e.name == "flat"])
        return self._baseline

    # ---- metrics -----------------------------------------------------------------------------
    def metrics(self, filter_name: str, params) -> dict:
        """Table II values (degrees, seconds) and the per-DoF / per-trial detail for one filter."""
        import numpy as np

        out: dict = {}
        cpu = []
        for kind in ("repeatability_flat", "repeatability_clenched"):
            rec = self.session.by_kind(kind)[0]
            out.update(self.recording_metrics(filter_name, params, rec.id))
            cpu.append(self.orientations(filter_name, params, rec.id)[1])
        out["cpu_time_s"] = float(np.mean(cpu))
        out.update(self.recording_metrics(filter_name, params, self.session.by_kind("static_grasps")[0].id))
        out.update(self.recording_metrics(filter_name, params, self.session.by_kind("circular_pointing")[0].id))
        return out

    def recording_metrics(self, filter_name: str, params, rec_id: str) -> dict:
        """The metrics one recording contributes (by its kind: :func:`handbench.metrics.paper.recording_metrics`)."""
        return self._metrics_of(rec_id, self.glove(rec_id).t_s, self.imu_angles(filter_name, params, rec_id))

    def _metrics_of(self, rec_id: str, t_glove, imu) -> dict:
        """:meth:`recording_metrics` of joint angles ``imu`` at glove times ``t_glove`` — all of the
        recording's samples, or those :meth:`_tune_samples` keeps (the same numbers)."""
        from handbench.metrics.paper import recording_metrics

        rec = self.session.recording(rec_id)
        return recording_metrics(rec.kind, self.model.joint_names, t_glove, imu, rec.events, self._metric_optical(rec_id))

    def _metric_optical(self, rec_id: str):
        """The optical reference the recording's metrics compare with (``(t on the glove's clock,
        angles, DoFs)``), or None for a kind without one."""
        from handbench.optical.angles import OPTICAL_DOFS

        if self.session.recording(rec_id).kind not in ("static_grasps", "circular_pointing"):
            return None
        t_o, opt, _ = self.optical_on_glove_time(rec_id)
        return t_o, opt, list(OPTICAL_DOFS)

    def _tune_samples(self, rec_id: str, rate_hz: float = 20.0):
        """``(at, lo)``: the glove samples a tune call reads — those the recording's metrics read
        (:func:`handbench.metrics.paper.metric_samples`) and the two around each instant of the
        traces' grid — and the grid's positions among them (for :func:`lerp_columns`).  Kept per
        recording."""
        import numpy as np

        from handbench.metrics.paper import metric_samples

        key = ("tune", rec_id, float(rate_hz))
        if key not in self._grids:
            rec = self.session.recording(rec_id)
            t_g = self.glove(rec_id).t_s
            optical = self._metric_optical(rec_id)
            need = metric_samples(rec.kind, t_g, rec.events, None if optical is None else optical[0])
            _, lo, _, _ = self._trace_grid(rec_id, rate_hz)
            need[lo] = True
            need[lo + 1] = True
            at = np.flatnonzero(need)
            self._grids[key] = (at, np.searchsorted(at, lo))
        return self._grids[key]

    def retune(self, filter_name: str, overrides: dict[str, object], rec_id: str, *, cancelled=None) -> dict:
        """The live-slider path: one filter with new gains on one recording — its traces and the
        metrics that recording gives.  Everything else comes from the caches.  With a streamed
        form the joint angles are computed only at the samples the metrics and the traces read
        (:meth:`_tune_samples`: the same numbers as from all of them, tested) and not kept; they are
        one job on the shared pool (split over both its threads when it is idle), the metrics and
        traces another, so concurrent calls are served in their order, two at a time, instead of
        all contending for the interpreter at once.  ``cancelled``: see :meth:`_run`."""
        from handbench.kinematics.joints import DECOMPOSITIONS

        params = make_params(filter_name, overrides)
        key = (filter_name, params, rec_id)
        with self._tuned_lock:
            found = self._tuned.get(key)
            if found is not None:  # the slider is back at gains it had a moment ago
                self._tuned.move_to_end(key)
                return found

        if cancelled is not None and cancelled():  # before any work: the client has gone already
            raise Cancelled(f"{filter_name} on {rec_id}: given up before it ran")
        if self.method in DECOMPOSITIONS and spec(filter_name).streamed is not None and key not in self._angles:
            # the angles at the samples the call reads (about half of them), on the pool (on both
            # of its threads when it is idle: one slider); then the metrics and traces from them.
            # The recording's inputs (calibrated glove, optical reference, clock, samples) are made
            # by the first call; calls arriving meanwhile wait for them instead of each making them
            # again (dozens at once, after an upload, took 8–11× as long as one)
            with self._tuned_lock:
                first = self._first_use.setdefault(rec_id, threading.Lock())
            with first:
                if cancelled is not None and cancelled():
                    raise Cancelled(f"{filter_name} on {rec_id}: given up before it ran")
                at, lo = self._tune_samples(rec_id)  # (and the traces' grid)
                self.prepared(rec_id)
                self._joint_pairs(rec_id)
            imu = self._streamed_angles(filter_name, params, rec_id, at, pooled=True, cancelled=cancelled)
            t_at = self.glove(rec_id).t_s[at]

            def result() -> dict:
                return {"params": asdict(params), "metrics": self._metrics_of(rec_id, t_at, imu),
                        "traces": self._traces_of(rec_id, imu, lo, 20.0)}

            out = self._run(result, pooled=True, cancelled=cancelled, what=f"{filter_name} on {rec_id}")
        else:
            self.imu_angles(filter_name, params, rec_id, pooled=True, cancelled=cancelled)
            out = {"params": asdict(params), "metrics": self.recording_metrics(filter_name, params, rec_id),
                   "traces": self.traces(filter_name, params, rec_id)}
        # a slider makes many gains: keep the last few answers (and what the ones without a streamed
        # form computed), so memory stays bounded (≈ 0.5 MB an answer, ≈ 15 MB orientations)
        with self._tuned_lock:  # tune calls run side by side (one thread per request)
            self._tuned[key] = out
            self._tuned.move_to_end(key)
            while len(self._tuned) > _TUNE_KEEP:
                old, _ = self._tuned.popitem(last=False)
                if old[1] != make_params(old[0]):  # the paper's gains stay: evaluate() uses them
                    self._orient.pop(old, None)
                    self._angles.pop(old, None)
                    self.joint_cpu_s.pop(old, None)
        return out

    def forget(self, filter_name: str, params, rec_id: str) -> None:
        """Drop one filter run's orientations and angles (a gain sweep keeps memory flat); the
        paper's gains stay, as evaluate() and the synchronisation use them."""
        with self._tuned_lock:
            self._tuned.pop((filter_name, params, rec_id), None)
        if params != make_params(filter_name):
            self._orient.pop((filter_name, params, rec_id), None)
            self._angles.pop((filter_name, params, rec_id), None)
            self.joint_cpu_s.pop((filter_name, params, rec_id), None)

    def traces(self, filter_name: str, params, rec_id: str, *, rate_hz: float = 20.0) -> dict:
        """IMU and optical joint angles (deg) of one recording on a common glove-time grid
        ``t0_s + i / rate_hz``: arrays ``imu_deg`` (T, DoFs) and, with VICON, ``optical_deg``
        (T, optical DoFs; NaN outside the VICON recording or where markers were hidden).
        Linear interpolation; the grid and the optical part do not depend on the filter and are
        kept per recording."""
        _, lo, _, _ = self._trace_grid(rec_id, rate_hz)
        return self._traces_of(rec_id, self.imu_angles(filter_name, params, rec_id), lo, rate_hz)

    def _traces_of(self, rec_id: str, imu, lo, rate_hz: float) -> dict:
        """:meth:`traces` of joint angles ``imu`` (all samples, or those :meth:`_tune_samples`
        keeps), ``lo`` the grid's positions among them."""
        import numpy as np

        from handbench.kinematics.resample import lerp_columns

        t, _, w, optical = self._trace_grid(rec_id, rate_hz)
        doc = {"t0_s": float(t[0]), "rate_hz": float(rate_hz), "t_s": t, "dofs": list(self.model.joint_names),
               "imu_deg": lerp_columns(imu.T, lo, w, scale=180.0 / np.pi).T}  # the angles' own layout (a view)
        doc.update(optical)
        return doc

    def _trace_grid(self, rec_id: str, rate_hz: float):
        """``(t, lo, w, optical)``: the grid, each instant's glove sample ``lo`` and weight ``w``
        of sample ``lo + 1``, and the optical fields of :meth:`traces`."""
        import numpy as np

        from handbench.optical.angles import OPTICAL_DOFS

        key = (rec_id, float(rate_hz))
        if key not in self._grids:
            t_g = self.glove(rec_id).t_s
            t = np.arange(t_g[0], t_g[-1], 1.0 / rate_hz)
            lo = np.clip(np.searchsorted(t_g, t, side="right") - 1, 0, t_g.shape[0] - 2)
            w = (t - t_g[lo]) / (t_g[lo + 1] - t_g[lo])
            optical: dict = {}
            if self.session.recording(rec_id).vicon is not None:
                t_o, opt, _ = self.optical_on_glove_time(rec_id)
                optical["optical_dofs"] = list(OPTICAL_DOFS)
                optical["optical_deg"] = np.degrees(np.column_stack(
                    [np.interp(t, t_o, opt[:, j], left=np.nan, right=np.nan) for j in range(opt.shape[1])]))
                optical["vicon_offset_s"], optical["vicon_drift"] = self.clock(rec_id)
                optical["optical_deg"].flags.writeable = False  # shared by every traces() document
            self._grids[key] = (t, lo, w, optical)
        return self._grids[key]

    def evaluate(self, filters=ALGORITHMS, overrides: dict[str, dict] | None = None, *, traces: bool = True,
                 progress: Callable[[str], None] | None = None) -> dict:
        """Every metric per algorithm, the angle traces and the provenance.  ``progress`` is called
        with each filter's name when its metrics are done (default: the constructor's)."""
        progress = progress or self._progress
        from handbench import __version__

        overrides = overrides or {}
        problems = run_problems((r.kind, r.vicon is not None) for r in self.session.recordings)
        if problems:
            raise ValueError(f"session {self.session.subject_id} has no Table II: {'; '.join(problems)}")
        unknown = sorted(set(overrides) - set(filters))
        if unknown:
            raise ValueError(f"gains are given for filter(s) {', '.join(unknown)}, which are not evaluated")
        result = {"session": self.session.subject_id, "method": self.method, "hand_length_m": self.session.hand_length_m,
                  "algorithms": {}, "traces": {}}
        h = input_hash(self.session)
        chosen = {name: make_params(name, overrides.get(name)) for name in filters}
        needed = [r.id for r in self.session.recordings
                  if r.kind in ("repeatability_flat", "repeatability_clenched", "static_grasps", "circular_pointing")]
        jobs = [(n, p, rid) for n, p in chosen.items() for rid in needed]
        if self.method == _SYNC_METHOD:
            jobs += [(_SYNC_FILTER, make_params(_SYNC_FILTER), rid) for rid in needed]
        # longest first, so the two threads finish together
        jobs.sort(key=lambda j: -self.session.recording(j[2]).glove.t_s.shape[0] * spec(j[0]).cost)
        self.prefetch(jobs)
        for name, params in chosen.items():
            m = self.metrics(name, params)
            result["algorithms"][name] = {"params": asdict(params), "metrics": m,
                                          "table_ii": {k: m[k] for k in TABLE_II_FIELDS}}
            if traces:
                result["traces"][name] = {r.id: {**_as_lists(self.traces(name, params, r.id)), "kind": r.kind}
                                          for r in self.session.recordings
                                          if r.kind in ("static_grasps", "circular_pointing")}
            if progress:
                progress(name)
        result["sync"] = {rid: {"offset_s": x.offset_s, "drift": x.drift, "correlation": finite_or_none(x.correlation),
                                "sharpness": finite_or_none(x.sharpness), "confidence": x.confidence,
                                "source": x.source, "note": x.note} for rid, x in self._sync.items()}
        result["provenance"] = {"software": f"handbench {__version__}", "input_sha256": h.hexdigest(),
                                "data": data_origin(self.session.manifest),
                                "calibration_sha256": self.calibration.provenance["input_sha256"],
                                "joint_angles": self.method,
                                "sync_reference": f"{_SYNC_FILTER} (paper gains, {_SYNC_METHOD} decomposition)"}
        return result


def _as_lists(doc: dict) -> dict:
    """A traces document with its arrays as (JSON-ready) lists."""
    return {k: v.tolist() if hasattr(v, "tolist") else v for k, v in doc.items()}
