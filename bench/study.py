"""A whole study in seconds: 8 simulated subjects, full protocol, simulated and then evaluated.

Issue #21's targets, on 2 cores: the 8-subject simulation ≤ 30 s, the study's evaluation —
calibration fitted (none is stored yet), the four algorithms (Madgwick, GN+CF, EKF, VQF), joint
angles, optical reference, synchronisation, Table II, the study statistics — ≤ 60 s.

Prints, in one sitting:

* **simulation** — wall seconds of ``simulate_study`` (what ``handbench simulate --subjects 8``
  runs: ``--workers`` processes), then one subject again in this process, step by step
  (the protocol's motion, the glove's readings, VICON's markers, writing the files);
* **evaluation** — wall seconds of ``run_study`` (what ``handbench report`` evaluates: one process
  per core), then one subject again in this process, step by step (reading the session, the
  calibration fit, each filter over the four evaluated recordings, the optical reference and
  the synchronisation, joint angles and Table II per filter) and the study statistics alone;
* the load average beside each figure (the machine is shared).

    .venv/bin/python bench/study.py [--subjects 8] [--workers 2] [--seed 0] [--keep DIR]

There is no outside peer for a whole study; the targets are the issue's, and the step-by-step
figures show where the time goes (their sum is one subject's share of the parallel run's work).
``--subjects 1`` or 2 skips the study's evaluation (its statistics need three subjects) and
prints the step-by-step tables only.

Measured here (2 cores): simulation 46.8 s (load 2.2; 83 CPU s in all processes) → 25.3 s
(load 1.1; 49.0 CPU s), evaluation 71.9 s (load 2.4; 133 CPU s) → 38.0 s (load 1.9; 71.4 CPU s)
— numpy's C3D reader and writer instead of ezc3d, delta-encoded Parquet, the glove tables
converted column by column, the synchronisation's IMU rates once per recording, workers that
import less and reuse freed memory.  One subject, CPU s: simulated 10.35 → 5.6, evaluated
13.8 → 6.9 (README, "Speed, measured").
"""
from __future__ import annotations

import argparse
import os
import resource
import shutil
import tempfile
import time
from pathlib import Path

FILTERS = ("madgwick", "gncf", "ekf", "vqf")
TARGET_SIMULATION_S = 30.0
TARGET_EVALUATION_S = 60.0


def load() -> str:
    return "load " + " ".join(f"{x:.2f}" for x in os.getloadavg())


def cpu_s() -> float:
    """CPU seconds (user + system) of this process and of its finished children (the workers)."""
    own, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + kids.ru_utime + kids.ru_stime


class Steps:
    """Wall and CPU seconds (this process and its finished children, e.g. an ezc3d parser) of named
    steps, in order."""

    def __init__(self):
        self.rows: list[tuple[str, float, float]] = []

    def __call__(self, name: str, fn, *args, **kw):
        t0, c0 = time.perf_counter(), cpu_s()
        out = fn(*args, **kw)
        self.rows.append((name, time.perf_counter() - t0, cpu_s() - c0))
        return out

    def show(self, title: str) -> None:
        total = sum(r[1] for r in self.rows)
        print(f"  {title}: {total:.2f} s, {sum(r[2] for r in self.rows):.2f} CPU s")
        for name, s, c in self.rows:
            print(f"    {name:<52} {s:7.2f} s {c:7.2f} CPU s  {100 * s / total:5.1f} %")


def simulation_steps(out: Path, seed: int) -> None:
    """Subject 1 of the study again, in this process, one step after the other."""
    import numpy as np

    from handbench.model.hand import load_hand_model
    from handbench.simulate import session as sim
    from handbench.simulate.protocol import build_protocol

    st = Steps()
    subject, rng = st("draw the subject", sim.draw_subject, 0, seed)
    model = load_hand_model(subject.hand_length_m)
    motions = st("protocol: joint angles and hand motion", build_protocol, model, rng=rng, protocol="full",
                 rate_hz=sim.GYR_RATE_HZ, style_deg=subject.style_deg, heading_rad=subject.heading_rad)
    n = sum(m.t_s.shape[0] for m in motions)

    def sensors():
        bias = None
        for m in motions:
            if m.joint_angles_rad is None:
                q_ws = sim.quat_mul(m.q_world_body[None], subject.frame_mount[:, None])
                p_ws = m.p_world_body_m[None] + sim.quat_rotate(m.q_world_body[None], subject.frame_position_m[:, None])
            else:
                q_hs, p_hs = model.sensor_poses(m.joint_angles_rad, subject.mount)
                q_ws = sim.quat_mul(m.q_world_body[None], np.swapaxes(q_hs, 0, 1))
                p_ws = m.p_world_body_m[None] + sim.quat_rotate(m.q_world_body[None], np.swapaxes(p_hs, 0, 1))
            field = sim.EARTH_FIELD_UT + sim._hammer_field(model, m, p_ws)
            ideal = sim.ideal_readings(q_ws, p_ws, sim.GYR_RATE_HZ, sim.DECIMATION, field)
            bias = sim.measure(ideal, subject.errors, sim.GYR_RATE_HZ, sim.DECIMATION, rng, bias_start=bias)["gyr_bias"][:, -1]

    st("glove: sensor poses, ideal and measured readings", sensors)

    def markers():
        for m in motions:
            if m.has_vicon:
                sim.simulate_markers(model, subject.mount, m.t_s, m.joint_angles_rad, m.q_world_body, m.p_world_body_m,
                                     subject.vicon, rng)

    st("VICON: markers", markers)
    total = st("the whole subject written (all of the above, then the files)", sim.write_subject, out, 0, seed, "full")
    st.rows[-1] = ("writing (whole subject − the steps above)", st.rows[-1][1] - sum(r[1] for r in st.rows[:-1]),
                   st.rows[-1][2] - sum(r[2] for r in st.rows[:-1]))
    st.show(f"one subject in this process ({n / sim.GYR_RATE_HZ / 60:.1f} min of recordings, {total.name})")


def evaluation_steps(root: Path) -> None:
    """One subject's evaluation again, in this process (its calibration fitted anew)."""
    from handbench.calibration.stored import session_calibration
    from handbench.filters import make_params
    from handbench.io.session import load_session
    from handbench.pipeline import Evaluator

    st = Steps()
    session = st("read the session (glove tables, C3D markers)", load_session, root)
    st("fit the calibration", session_calibration, session, refit=True)
    ev = Evaluator(root)  # reads the session again and the calibration just stored (not timed)
    needed = [r.id for r in ev.session.recordings
              if r.kind in ("repeatability_flat", "repeatability_clenched", "static_grasps", "circular_pointing")]
    st("calibrated glove data of the evaluated recordings", lambda: [ev.prepared(r) for r in needed])
    for name in FILTERS:
        params = make_params(name)
        st(f"{name}: the filter over {len(needed)} recordings",
           lambda name=name, params=params: [ev.orientations(name, params, r) for r in needed])
    st("optical reference and synchronisation",
       lambda: [ev.sync(r) for r in needed if ev.session.recording(r).vicon is not None])
    for name in FILTERS:
        st(f"{name}: joint angles and Table II", ev.metrics, name, make_params(name))
    st.show(f"one subject's evaluation in this process ({root.name})")


def warm_up(folder: Path) -> None:
    """One full-protocol subject simulated and evaluated here: the kernels the timed runs use are
    compiled once (after an edit of the numerical core) and on disk, so that no timing below, and
    no worker, pays for compiling them (each worker still loads them: that is part of its time)."""
    from handbench.pipeline import Evaluator
    from handbench.simulate.session import write_subject

    Evaluator(write_subject(folder, 0, 99, "full")).evaluate(FILTERS, {}, traces=False)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--subjects", type=int, default=8)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--keep", metavar="DIR", help="simulate into DIR (emptied first) and keep it")
    ap.add_argument("--no-steps", action="store_true", help="only the two totals")
    args = ap.parse_args()

    from handbench.executor import LocalExecutor
    from handbench.simulate.session import simulate_study
    from handbench.study import run_study

    tmp = None
    if args.keep:
        out = Path(args.keep)
        shutil.rmtree(out, ignore_errors=True)
    else:
        tmp = tempfile.TemporaryDirectory()
        out = Path(tmp.name) / "study"
    print(f"{args.subjects} subjects, full protocol, seed {args.seed}, {args.workers} processes; {os.cpu_count()} cores; "
          f"{load()}")
    try:
        t0 = time.perf_counter()
        with tempfile.TemporaryDirectory() as w:
            warm_up(Path(w))
        print(f"warm-up (every kernel compiled, or loaded from numba's cache, before the timings): "
              f"{time.perf_counter() - t0:.1f} s; {load()}")
        t0, c0 = time.perf_counter(), cpu_s()
        paths = simulate_study(out, args.subjects, args.seed, "full", workers=args.workers)
        sim_s = time.perf_counter() - t0
        print(f"simulation: {sim_s:.1f} s (target ≤ {TARGET_SIMULATION_S:.0f} s: "
              f"{'met' if sim_s <= TARGET_SIMULATION_S else 'NOT met'}), {cpu_s() - c0:.1f} CPU s in all processes; "
              f"{load()}")
        result = None
        if args.subjects < 3:  # the study's statistics need three; the per-step tables do not
            print(f"evaluation of the study: skipped (a study needs ≥ 3 subjects, {args.subjects} simulated)")
        else:
            t0, c0 = time.perf_counter(), cpu_s()
            ex = LocalExecutor(args.workers)
            try:
                result = run_study(paths, filters=FILTERS, executor=ex)
            finally:
                ex.close()
            ev_s = time.perf_counter() - t0
            assert not result["excluded"], result["excluded"]
            print(f"evaluation: {ev_s:.1f} s (target ≤ {TARGET_EVALUATION_S:.0f} s: "
                  f"{'met' if ev_s <= TARGET_EVALUATION_S else 'NOT met'}), {cpu_s() - c0:.1f} CPU s in all processes; "
                  f"{len(result['subjects'])} subjects, {len(FILTERS)} algorithms; {load()}")
        if not args.no_steps and result is not None:
            import numpy as np

            from handbench.metrics.table_ii import TABLE_II_FIELDS
            from handbench.stats.study import study_statistics, study_two_way

            tables = {f: np.array([[r["algorithms"][a]["table_ii"][f] for a in FILTERS] for r in result["per_subject"]])
                      for f in TABLE_II_FIELDS}
            st = Steps()
            st("one-way statistics of every Table II metric", study_statistics, tables, list(FILTERS))
            st("two-way ANOVAs", study_two_way, result["per_subject"], list(FILTERS))
            st.show("the study statistics alone")
        if not args.no_steps:
            with tempfile.TemporaryDirectory() as one:
                simulation_steps(Path(one), args.seed)
            evaluation_steps(paths[0])
            print(load())
    finally:
        if tmp is not None:
            tmp.cleanup()


if __name__ == "__main__":
    main()
