"""The cost of the ``opensense`` joint angles, and what solving fewer frames does to them.

    .venv/bin/python bench/opensense_cost.py [SESSION] [--filter madgwick] [--strides 1 2 4 8]

On each measured recording of a session (default: the bundled sample), one filter at the paper's
gains: the CPU time of the filter, of the anatomical method on its orientations (compiled, mean of
5 runs) and of OpenSense (IMUPlacer + IK, :mod:`handbench.export.opensense`) solving every
``stride``-th frame and interpolating between; and, for each stride > 1, how far its angles are
from the stride-1 ones (mean, 99th percentile and maximum over every sample and DoF).  The mean
bounds what the stride changes in any mean absolute error (|mean|a − t| − mean|b − t|| ≤
mean|a − b|).  CPU times of one run on a shared machine: compare the ratios.  Needs OpenSim.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from handbench.api.app import SAMPLE_SESSION
from handbench.export.collect import default_recordings
from handbench.export.opensense import opensense_joint_angles
from handbench.kinematics.joints import imu_joint_angles
from handbench.pipeline import Evaluator, make_params


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("session", nargs="?", default=str(SAMPLE_SESSION))
    ap.add_argument("--filter", default="madgwick")
    ap.add_argument("--strides", type=int, nargs="+", default=[1, 2, 4, 8])
    args = ap.parse_args()
    strides = sorted(set(args.strides) | {1})
    ev = Evaluator(args.session)
    params = make_params(args.filter)
    print(f"{ev.session.subject_id}, {args.filter} at the paper's gains; CPU s (ms per frame)")
    print(f"{'recording':<24}{'frames':>8}{'filter s':>10}{'anatomical s':>14}"
          + "".join(f"{'opensense/' + str(s) + ' s':>18}" for s in strides) + f"{'× anatomical':>14}")
    totals = np.zeros(3 + len(strides))
    diffs = {s: [] for s in strides if s > 1}
    for rid in default_recordings(ev.session):
        q, filter_cpu = ev.orientations(args.filter, params, rid)
        g = ev.glove(rid)
        names = ev.model.joint_names
        imu_joint_angles(q[:, :64], g.sensors, names, "anatomical", ev._rest)  # compiled before the clock
        t0 = time.thread_time()
        for _ in range(5):
            imu_joint_angles(q, g.sensors, names, "anatomical", ev._rest)
        anat = (time.thread_time() - t0) / 5
        got, cpu = {}, {}
        for s in strides:
            t0 = time.thread_time()
            got[s] = opensense_joint_angles(q, g.sensors, ev.model, g.t_s, rate_hz=g.gyr_rate_hz, stride=s)
            cpu[s] = time.thread_time() - t0
        for s in diffs:
            diffs[s].append(np.degrees(np.abs(got[s] - got[1])).ravel())
        n = g.t_s.shape[0]
        print(f"{rid:<24}{n:8d}{filter_cpu:10.3f}{anat:14.4f}"
              + "".join(f"{cpu[s]:10.2f} ({cpu[s] / n * 1e3:4.2f})" for s in strides) + f"{cpu[1] / anat:14.0f}")
        totals += [n, filter_cpu, anat, *[cpu[s] for s in strides]]
    n = totals[0]
    print(f"{'all':<24}{n:8.0f}{totals[1]:10.3f}{totals[2]:14.4f}"
          + "".join(f"{c:10.2f} ({c / n * 1e3:4.2f})" for c in totals[3:]) + f"{totals[3] / totals[2]:14.0f}")
    print("\nangles at a stride against stride 1 (°, every sample and DoF)")
    for s, d in diffs.items():
        d = np.concatenate(d)
        print(f"  stride {s}: mean {np.nanmean(d):.4f}, 99th percentile {np.nanpercentile(d, 99):.3f}, "
              f"max {np.nanmax(d):.2f}")


if __name__ == "__main__":
    main()
