"""The hand-chain fusion against every per-sensor filter, on simulated subjects' truth (issue #30).

    .venv/bin/python bench/chain.py [--subjects 3] [--seed 100] [--realism paper] [--recording static_grasps]

Simulates full-protocol subjects (seeds from ``--seed``: pick ones nobody tuned on), runs every
filter at its default gains, computes the joint angles with the default (anatomical) method and
prints, against the simulator's *true* joint angles (all 20 DoFs): the mean absolute error per
DoF group (finger flexion, abduction, thumb) and overall, the worst DoF's mean error, the worst
momentary excursion after the first 5 s, and each filter's CPU time on the recording beside the
EKF's.  The static grasps of the base simulator hold a hammer whose head is a magnetic dipole
(0.02 A·m², 10 cm palmar) near the fingers: the strong disturbance of the issue's third target.
Not a test: the numbers depend on the simulator's profile.  Not printed: the floor (the true
sensor orientations through the same calibration and joint-angle method).
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import numpy as np

from handbench.filters import registry
from handbench.pipeline import Evaluator, make_params
from handbench.simulate.realism import Realism
from handbench.simulate.session import write_subject
from handbench.simulate.truth import load_truth

GROUPS = {"finger flexion": lambda n: n[0] in "IMRL" and not n.endswith("_abd"),
          "abduction": lambda n: n[0] in "IMRL" and n.endswith("_abd"),
          "thumb": lambda n: n[0] == "T"}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--subjects", type=int, default=3)
    ap.add_argument("--seed", type=int, default=100)
    ap.add_argument("--realism", choices=["ideal", "paper"], default="paper")
    ap.add_argument("--recording", default="static_grasps")
    ap.add_argument("--filters", nargs="+", default=list(registry()))
    ap.add_argument("--set", nargs="*", default=[], metavar="FILTER.GAIN=VALUE", help="gains other than the defaults")
    args = ap.parse_args()
    over: dict[str, dict[str, float]] = {}
    for item in args.set:
        key, _, value = item.partition("=")
        f, _, g = key.partition(".")
        over.setdefault(f, {})[g] = float(value)
    rows = {f: {"groups": {g: [] for g in GROUPS}, "all": [], "per_dof": [], "excursion": [], "cpu": []}
            for f in args.filters}
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(args.subjects):
            root = write_subject(Path(tmp), i, args.seed, "full", realism=Realism.named(args.realism))
            ev = Evaluator(root)
            names = ev.model.joint_names
            truth = load_truth(root / "truth" / f"{args.recording}.npz")
            t = ev.glove(args.recording).t_s
            true = truth["joint_angles_rad"]
            late = t - t[0] > 5.0
            for f in args.filters:
                a = ev.imu_angles(f, make_params(f, over.get(f)), args.recording)
                e = np.degrees(np.abs(np.angle(np.exp(1j * (a - true)))))  # wrapped to ±180°
                r = rows[f]
                for g, pick in GROUPS.items():
                    r["groups"][g].append(float(np.nanmean(e[:, [j for j, n in enumerate(names) if pick(n)]])))
                r["all"].append(float(np.nanmean(e)))
                r["per_dof"].append(np.nanmean(e, axis=0))
                r["excursion"].append(float(np.nanmax(e[late])))
                r["cpu"].append(ev.orientations(f, make_params(f, over.get(f)), args.recording)[1])
            print(f"subject {i + 1}/{args.subjects} done", flush=True)
    print(f"\n{args.recording}, {args.subjects} full-protocol subjects from seed {args.seed}, realism {args.realism}: "
          f"mean |IMU − true| (°), all 20 DoFs, anatomical joint angles")
    head = ["filter", *GROUPS, "all DoFs", "worst DoF", "worst DoF's name", "excursion >5 s", "CPU s", "× EKF"]
    print("".join(f"{h:>18}" for h in head))
    ekf_cpu = np.mean(rows["ekf"]["cpu"]) if "ekf" in rows else np.nan
    for f, r in rows.items():
        per_dof = np.mean(r["per_dof"], axis=0)
        worst = int(np.nanargmax(per_dof))
        cells = [f, *(f"{np.mean(r['groups'][g]):.2f}" for g in GROUPS), f"{np.mean(r['all']):.2f}",
                 f"{per_dof[worst]:.2f}", names[worst], f"{max(r['excursion']):.1f}", f"{np.mean(r['cpu']):.3f}",
                 f"{np.mean(r['cpu']) / ekf_cpu:.2f}"]
        print("".join(f"{c:>18}" for c in cells))


if __name__ == "__main__":
    main()
