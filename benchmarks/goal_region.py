"""How planners that cannot sample a goal region should get it, and why BIT* and PRM fail
cavity (issue 24, item 1): one flat row per plan with what the planner did.

BIT*, PRM, PRM*, FMT and Informed RRT* cannot use the Python goal region (see
``planner.ompl_setup``): the region is offered to them as ``materialised_per_range``
fixed goal states per IK range. This runs them with 1, 2, 8 (the default) and 32 states per
range, next to RRTConnect and AORRTC with the region itself, on the first targets of the
headline scenes, and records per run the time to the first solution (OMPL's solve, the
planners stop at their first path), the states sampled (OMPL's state checks) and the edges
checked (motion checks)::

    python -m tentacle.benchmarks.goal_region --seeds 2            # quick look
    python -m tentacle.benchmarks.goal_region --seeds 10 --time-limit 0.5 \\
        --out benchmarks/results/goal_region.csv                    # the reported figures
"""

from __future__ import annotations

import argparse
import csv
import logging
import sys
from pathlib import Path

import numpy as np

log = logging.getLogger(__name__)

SCENES = Path(__file__).resolve().parent / "results" / "headline-scenes"
FAMILIES = ("shelf", "pipes", "cavity", "occluded", "clutter")
FIXED = ("BITstar", "PRM")  # planners given fixed goal states
REGION = ("RRTConnect", "AORRTC")  # planners given the region (the reference)
PER_RANGE = (1, 2, 8, 32)
COLUMNS = ("family", "scene", "target", "planner", "goal_offer", "per_range", "time_limit_s",
           "solved", "overran", "status", "planning_time_s", "goal_time_s", "total_time_s",
           "goals_offered", "state_checks", "motion_checks", "goal_samples")


def trial(scene, key, target, checker, arm, name, per_range, time_limit_s, seed) -> dict:
    """One plan; its row (``per_range`` 0 for a planner given the region)."""
    from tentacle import planner
    from tentacle.planner.ompl_setup import overran

    settings = planner.PlanSettings(stop_at_first_solution=True,
                                    materialised_per_range=max(1, per_range))
    res = planner.plan(scene, target, planner=name, strategy="all-ranges",
                       time_limit_s=time_limit_s, rng=np.random.default_rng(seed), arm=arm,
                       checker=checker, settings=settings)
    s = res.statistics
    late = overran(s.planning_time_s, time_limit_s)
    return {"family": key.split("-")[0], "scene": key, "target": target, "planner": name,
            "goal_offer": "region" if per_range == 0 else "fixed states",
            "per_range": per_range, "time_limit_s": time_limit_s,
            "solved": bool(res.solved) and not late, "overran": late, "status": str(res.status),
            "planning_time_s": s.planning_time_s, "goal_time_s": s.goal_time_s,
            "total_time_s": s.total_time_s, "goals_offered": s.goals_offered,
            "state_checks": s.state_checks, "motion_checks": s.motion_checks,
            "goal_samples": s.goal_samples}


def scene_rows(key: str, time_limit_s: float, arm, seed: int) -> list[dict]:
    """Every planner and offer on the first target of the scene ``key``."""
    from tentacle import env

    scene = env.Scene.load(SCENES / f"{key}.yaml")
    checker = env.CollisionChecker(scene, arm)
    target = scene.targets[0].name
    jobs = [(n, 0) for n in REGION] + [(n, k) for n in FIXED for k in PER_RANGE]
    return [trial(scene, key, target, checker, arm, n, k, time_limit_s, seed) for n, k in jobs]


def table(rows: list[dict]) -> str:
    """Markdown: solved, median time to first solution, median states and edges per group."""
    out = ["| family | planner | goal offer | solved | median solve (s) | median states sampled "
           "| median edges checked | overran |", "|---|---|---|---:|---:|---:|---:|---:|"]
    groups = dict.fromkeys((r["family"], r["planner"], r["per_range"]) for r in rows)
    for fam, name, k in groups:
        g = [r for r in rows if (r["family"], r["planner"], r["per_range"]) == (fam, name, k)]
        ok = [r for r in g if r["solved"]]
        med = (lambda key, sub: f"{np.median([r[key] for r in sub]):.3g}" if sub else "–")
        offer = "region" if k == 0 else f"{k} per range"
        out.append(f"| {fam} | {name} | {offer} | {len(ok)}/{len(g)} | {med('planning_time_s', ok)} "
                   f"| {med('state_checks', g)} | {med('motion_checks', g)} "
                   f"| {sum(r['overran'] for r in g)} |")
    return "\n".join(out)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--seeds", type=int, default=2, help="scenes per family (first N seeds)")
    p.add_argument("--families", default=",".join(FAMILIES))
    p.add_argument("--time-limit", type=float, default=0.5, help="solve budget, s")
    p.add_argument("--out", type=Path, default=Path("/tmp/goal_region.csv"))
    args = p.parse_args(argv)
    from tentacle import ik

    arm = ik.Arm()
    rows = []
    for fam in args.families.split(","):
        for seed in range(args.seeds):
            rows += scene_rows(f"{fam}-{seed:02d}", args.time_limit, arm, seed)
    with args.out.open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(COLUMNS))
        w.writeheader()
        w.writerows(rows)
    print(table(rows))
    print(f"\n{len(rows)} rows -> {args.out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
