"""The joint-angle methods against the simulator's truth (issue #16.5): which one is more accurate?

    .venv/bin/python bench/joint_methods.py [--subjects 2] [--seed 0] [--protocol full] [--realism ideal]

Simulates subjects, runs every filter at the paper's gains, computes the IMU joint angles with
each method (``anatomical``, ``relative``, ``paper``, and ``opensense`` when OpenSim is installed)
and prints the mean absolute error against the *true* joint angles (not the optical reference) of
the fingers' flexion, the thumb's flexion and every abduction (the paper's method gives none) per
recording, filter and method, averaged over the subjects.  The default method should be the row
with the smallest numbers.  Then the cost of the joint angles per recording: the CPU time of
``opensense`` (placement + IK) against the anatomical method's on the same orientations, and the
filter's own, in the same run.  ``--methods`` picks some.  Not a test: the numbers depend on the
simulator's profile.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from handbench import pipeline
from handbench.export.opensense import PLACEMENTS
from handbench.kinematics.joints import METHODS, imu_joint_angles, method_problem
from handbench.pipeline import Evaluator, make_params
from handbench.simulate.realism import Realism
from handbench.simulate.session import write_subject
from handbench.simulate.truth import load_truth

FILTERS = ("ekf", "gncf", "madgwick", "vqf")
RECORDINGS = ("static_grasps", "circular_pointing")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--subjects", type=int, default=2)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--protocol", choices=["full", "short"], default="full")
    ap.add_argument("--realism", choices=["ideal", "paper"], default="ideal", help="the simulator's profile")
    ap.add_argument("--methods", nargs="+", choices=list(METHODS), default=None,
                    help="methods to compare (default: every one that can run here)")
    ap.add_argument("--placement", choices=PLACEMENTS, default=PLACEMENTS[0], help="OpenSense's placement")
    ap.add_argument("--stride", type=int, default=1,
                    help="OpenSense solves every STRIDE-th frame and interpolates (bench/opensense_cost.py measures "
                         "the effect; it bounds the change of a mean absolute error)")
    args = ap.parse_args()
    pipeline.OPENSENSE_STRIDE = args.stride
    methods = tuple(args.methods or [m for m in METHODS if method_problem(m) is None])
    for m in methods:
        if method_problem(m):
            ap.error(method_problem(m))
    extra = {"realism": Realism.named(args.realism)}
    groups = {"finger flexion": lambda n: n[0] in "IMRL" and not n.endswith("_abd"),
              "thumb flexion": lambda n: n[0] == "T" and not n.endswith("_abd"),
              "abduction": lambda n: n.endswith("_abd")}
    err = {(g, rid, f, m): [] for g in groups for rid in RECORDINGS for f in FILTERS for m in methods}
    cost = {(rid, f): [] for rid in RECORDINGS for f in FILTERS}
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(args.subjects):
            root = write_subject(Path(tmp), i, args.seed, args.protocol, **extra)
            for m in methods:
                ev = Evaluator(root, method=m)
                ev.opensense_placement = args.placement
                names = ev.model.joint_names
                for rid in RECORDINGS:
                    truth = load_truth(root / "truth" / f"{rid}.npz")["joint_angles_rad"]
                    for f in FILTERS:
                        a = ev.imu_angles(f, make_params(f), rid)
                        if m == "opensense":  # the cost, beside the anatomical method's on the same orientations
                            key = (f, make_params(f), rid)
                            q, filter_cpu = ev.orientations(*key)
                            g = ev.glove(rid)
                            imu_joint_angles(q[:, :64], g.sensors, names, "anatomical", ev._rest)  # compiled
                            t0 = time.thread_time()
                            for _ in range(5):
                                imu_joint_angles(q, g.sensors, names, "anatomical", ev._rest)
                            cost[rid, f].append((g.t_s.shape[0], filter_cpu, (time.thread_time() - t0) / 5,
                                                 ev.joint_cpu_s[key]))
                        for g, pick in groups.items():
                            cols = [j for j, n in enumerate(names) if pick(n)]
                            e = np.abs(a[:, cols] - truth[:, cols])
                            err[g, rid, f, m].append(float(np.degrees(np.nanmean(e))) if np.isfinite(e).any()
                                                     else float("nan"))
            print(f"subject {i + 1}/{args.subjects} done", flush=True)
    print(f"\nmean |IMU − true| (°), {args.subjects} subjects, {args.protocol} protocol, realism {args.realism}"
          + (f", OpenSense placement {args.placement}, stride {args.stride}" if "opensense" in methods else ""))
    for g in groups:
        for rid in RECORDINGS:
            print(f"\n{g + ', ' + rid:<38}" + "".join(f"{f:>10}" for f in FILTERS))
            for m in methods:
                print(f"  {m:<36}" + "".join(f"{np.mean(err[g, rid, f, m]):10.2f}" for f in FILTERS))
            best = {f: min(methods, key=lambda m, f=f: np.nan_to_num(np.mean(err[g, rid, f, m]), nan=np.inf))
                    for f in FILTERS}
            print(f"  {'best':<36}" + "".join(f"{best[f]:>10}" for f in FILTERS))
    if any(cost.values()):
        print(f"\nCPU time of the joint angles per recording (mean over the subjects; the filter's own beside; "
              f"OpenSense at stride {args.stride})")
        print(f"{'recording, filter':<30}{'frames':>8}{'filter s':>10}{'anatomical ms':>15}{'opensense s':>13}"
              f"{'ms/frame':>10}{'× anatomical':>14}{'× filter':>10}")
        for (rid, f), rows in cost.items():
            n, fc, an, os_ = np.mean(np.array(rows), axis=0)
            print(f"{rid + ', ' + f:<30}{n:8.0f}{fc:10.2f}{an * 1e3:15.2f}{os_:13.2f}{os_ / n * 1e3:10.2f}"
                  f"{os_ / an:14.0f}{os_ / fc:10.1f}")


if __name__ == "__main__":
    main()
