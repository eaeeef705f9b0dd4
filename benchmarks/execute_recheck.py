"""What the executor's re-check against the scene costs (issue 16), per scene family.

For one generated scene of each family a target is planned, the path is timed (exact and
blended) at 100 Hz, and the whole timed motion is re-checked with
``driver.check_collisions`` (the swept motion between every two control samples, what
``tentacle execute`` does before anything moves). The baseline is what the executor did
before: nothing; and, for scale, checking only the waypoints. One row per (family, mode):

    python -m benchmarks.execute_recheck [--out benchmarks/results/execute_recheck.csv]
"""

from __future__ import annotations

import argparse
import csv
import os
import time

import numpy as np

from tentacle import driver
from tentacle import env
from tentacle import ik
from tentacle import planner

FAMILIES = ("shelf", "pipes", "cavity", "occluded", "clutter")
REPEATS = 3


def _plan(scene):
    for t in scene.targets:
        res = planner.plan(scene, t.name, time_limit_s=2.0, rng=np.random.default_rng(1))
        if res.solved:
            return res
    return None


def _best_s(f) -> float:
    best = float("inf")
    for _ in range(REPEATS):
        t0 = time.perf_counter()
        f()
        best = min(best, time.perf_counter() - t0)
    return best


def rows():
    arm = ik.Arm()
    limits = driver.JointLimits.from_servos(arm)
    for family in FAMILIES:
        scene = env.generate(family, 1)
        res = _plan(scene)
        if res is None:
            continue
        checker = env.CollisionChecker(scene, arm)
        for mode in ("exact", "blended"):
            traj = driver.time_parameterize(res.path, limits, mode, 100.0, is_valid_many=checker.is_valid_many)
            n = len(traj.times_s)
            swept = _best_s(lambda: driver.check_collisions(traj, checker, 0.01))
            points = _best_s(lambda: checker.is_valid_many(traj.waypoints))
            yield {"family": family, "mode": mode, "waypoints": len(traj.waypoints), "control_samples": n,
                   "motion_duration_s": round(traj.duration_s, 3), "recheck_s": round(swept, 4),
                   "recheck_per_sample_us": round(1e6 * swept / n, 1),
                   "recheck_fraction_of_motion": round(swept / traj.duration_s, 4),
                   "waypoints_only_s": round(points, 5), "load_1min": round(os.getloadavg()[0], 2)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="benchmarks/results/execute_recheck.csv")
    args = ap.parse_args()
    out = list(rows())
    with open(args.out, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(out[0]))
        w.writeheader()
        w.writerows(out)
    for r in out:
        print(r)


if __name__ == "__main__":
    main()
