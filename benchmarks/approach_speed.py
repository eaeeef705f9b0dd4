"""The approach strategy against all-ranges, side by side on the same queries (issue 23).

Run: ``python -m benchmarks.approach_speed [--families cavity shelf ...] [--seeds 1000 1019]
[--time-limit 0.1 0.5] [--strategies all-ranges approach] [--out FILE.csv] [--quick]``.
First target of each generated scene (seeds from 1000: unseen by the tests and by
development), RRTConnect, default settings (simplifier on), one checker per scene shared by
both strategies, each query seeded with its scene seed so the strategies see the same draws.
One flat row per (family, seed, time limit, strategy); a summary per family follows.

``solve_s`` is the work of one plan after start-up: IK, goal selection, OMPL's solve and
the re-check (``simplification_time_s`` is its own column). Path durations are ruckig's at
the servo-derived motor limits (``driver.time_parameterize``, the approach timed as one
motion). ``line_error_mm`` and ``direction_error_deg`` are the approach's largest
errors by FK of its dense path (``path[approach_start_index:]`` densified at
:data:`LINE_CHECK_RES_RAD`) against the target's line, ``timed_line_error_mm`` and
``timed_direction_error_deg`` those of the blended trajectory sampled every
:data:`LINE_CHECK_DT_S` over the approach's time (what the servos are sent);
``approach_stops`` counts the inner samples where the approach stops at rest (its smooth
curve would leave the certified pieces there: ``driver.timing.APPROACH_CURVE_TOL_RAD``). ``--quick``: cavity and shelf, 3 seeds, 0.1 s (a smoke run, not the figures).
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

import numpy as np

from tentacle.benchmarks.rows import write_csv

COLUMNS = ["family", "seed", "target", "strategy", "time_limit_s", "status", "solved",
           "approach_status", "approach_m", "solve_s", "ik_time_s", "goal_time_s",
           "planning_time_s", "simplification_time_s", "validation_time_s", "goals_offered",
           "duration_exact_s", "duration_blended_s", "approach_duration_s", "line_error_mm",
           "direction_error_deg", "timed_line_error_mm", "timed_direction_error_deg", "approach_stops", "load_1min"]
FAMILIES = ("shelf", "pipes", "cavity", "occluded", "clutter")
STRATEGIES = ("all-ranges", "approach")
FIRST_UNSEEN_SEED = 1000
#: Joint resolution (radians) of the dense path whose FK measures the approach's line errors
#: (finer than the trace's own check, as in tests/planner/test_approach.py).
LINE_CHECK_RES_RAD = 2e-4
#: Sampling period (seconds) of the timed trajectory's line check.
LINE_CHECK_DT_S = 1e-3


def _durations(r, arm, checker) -> dict:
    """Exact, blended and approach-part (of exact) seconds of a solved plan, and the
    approach's line errors on the path and on the blended trajectory (empty without one)."""
    from tentacle import driver
    from tentacle.driver.limits import JointLimits

    limits = JointLimits.from_servos(arm)
    k = r.approach.start_index if r.approach is not None else None
    exact = driver.time_parameterize(r.path, limits, "exact", approach_start_index=k)
    blended = driver.time_parameterize(r.path, limits, "blended", is_valid_many=checker.is_valid_many,
                                       approach_start_index=k)
    out = {"duration_exact_s": exact.duration_s, "duration_blended_s": blended.duration_s,
           "approach_duration_s": exact.duration_s - float(exact.waypoint_times_s[k]) if k is not None else 0.0}
    if k is not None:
        out.update(line_errors(r, arm, blended, k))
        # inner samples where the approach stops (its smooth curve would leave the pieces)
        n = len(r.path) - 1 - k
        out["approach_stops"] = int(np.sum(np.all(exact.waypoint_velocities[-n:-1] == 0.0, axis=1)))
    return out


def line_errors(r, arm, trajectory, k: int) -> dict:
    """The approach's largest tip distance (mm) from the target's line and direction error
    (deg), by FK of the dense path from ``k`` and of ``trajectory`` sampled over its approach."""
    from tentacle.core.motion import densify
    from tentacle.planner.approach import line_errors as errors

    p, d = np.asarray(r.ik_result.position, float), np.asarray(r.ik_result.direction, float)
    dist, ang = errors(arm, densify(r.path[k:], LINE_CHECK_RES_RAD), p, d)
    t0 = float(trajectory.waypoint_times_s[k])
    q, _, _ = trajectory.sample(np.arange(t0, trajectory.duration_s + LINE_CHECK_DT_S, LINE_CHECK_DT_S))
    tdist, tang = errors(arm, q, p, d)
    return {"line_error_mm": float(dist.max()) * 1e3, "direction_error_deg": float(np.degrees(ang.max())),
            "timed_line_error_mm": float(tdist.max()) * 1e3,
            "timed_direction_error_deg": float(np.degrees(tang.max()))}


def run_queries(families, seeds, times, strategies, progress=True):
    """Yield one row dict per query (after one unrecorded warm-up plan per strategy)."""
    from tentacle import env, planner
    from tentacle.ik import Arm

    arm = Arm()
    warm = env.generate("clutter", 0, arm=arm)
    warm_checker = env.CollisionChecker(warm, arm)
    for strategy in strategies:  # start-up (numba loads, OMPL) is not part of the figures
        planner.plan(warm, warm.targets[0].name, strategy=strategy, time_limit_s=0.1,
                     rng=np.random.default_rng(0), arm=arm, checker=warm_checker)
    for family in families:
        for seed in seeds:
            scene = env.generate(family, seed, arm=arm)
            checker = env.CollisionChecker(scene, arm)
            target = scene.targets[0]
            for time_limit_s in times:
                for strategy in strategies:
                    r = planner.plan(scene, target.name, strategy=strategy, time_limit_s=time_limit_s,
                                     rng=np.random.default_rng(seed), arm=arm, checker=checker)
                    yield _row(r, family, seed, target.name, strategy, time_limit_s, arm, checker,
                               progress)


def _row(r, family, seed, target, strategy, time_limit_s, arm, checker, progress) -> dict:
    s = r.statistics
    a = r.approach
    row = {"family": family, "seed": seed, "target": target, "strategy": strategy,
           "time_limit_s": time_limit_s, "status": str(r.status), "solved": int(r.solved),
           "approach_status": "" if a is None else a.status,
           "approach_m": "" if a is None else a.length_m,
           "solve_s": s.ik_time_s + s.goal_time_s + s.planning_time_s + s.validation_time_s,
           "ik_time_s": s.ik_time_s, "goal_time_s": s.goal_time_s,
           "planning_time_s": s.planning_time_s, "simplification_time_s": s.simplification_time_s,
           "validation_time_s": s.validation_time_s, "goals_offered": s.goals_offered,
           "load_1min": round(os.getloadavg()[0], 2)}
    row.update({c: "" for c in COLUMNS if c not in row})
    if r.solved:
        row.update(_durations(r, arm, checker))
    if progress:
        print(f"  {family:9s} {seed:5d} {strategy:11s} {time_limit_s:4g} s {r.status!s:13s} "
              f"solve {row['solve_s'] * 1e3:7.1f} ms {row['approach_status']}", flush=True)
    return row


def summary(rows) -> list[str]:
    """Per family, time limit and strategy: solved k/n [Wilson 95 %], median solve ms (solved
    queries), median exact and blended durations, the approach's extra exact duration against
    all-ranges on the queries both solved, and the approach's worst line errors (path and
    timed trajectory)."""
    from tentacle.benchmarks.batch.summary import wilson_interval

    lines = [f"{'family':9s} {'limit s':>7s} {'strategy':11s} {'solved':>7s} {'95% interval':>14s} "
             f"{'solve ms':>9s} {'exact s':>8s} {'blended s':>9s} {'extra s':>8s} "
             f"{'line mm':>8s} {'dir deg':>8s} {'timed mm':>8s} {'timed deg':>9s}"]
    keys = sorted({(r["family"], r["time_limit_s"]) for r in rows}, key=lambda k: (FAMILIES.index(k[0])
                  if k[0] in FAMILIES else 99, k[1]))
    for family, limit in keys:
        group = [r for r in rows if r["family"] == family and r["time_limit_s"] == limit]
        base = {r["seed"]: r for r in group if r["strategy"] == "all-ranges" and r["solved"]}
        for strategy in dict.fromkeys(r["strategy"] for r in group):
            g = [r for r in group if r["strategy"] == strategy]
            lines.append(_summary_line(family, limit, strategy, g, base, wilson_interval))
    return lines


def _stat(rows, key, how) -> float:
    v = [float(r[key]) for r in rows if r[key] != ""]
    return float(how(v)) if v else float("nan")


def _summary_line(family, limit, strategy, g, base, wilson_interval) -> str:
    ok = [r for r in g if r["solved"]]
    lo, hi = wilson_interval(len(ok), len(g))
    extra = [r["duration_exact_s"] - base[r["seed"]]["duration_exact_s"] for r in ok if r["seed"] in base]
    return (f"{family:9s} {limit:7g} {strategy:11s} {len(ok):3d}/{len(g):<3d} "
            f"[{lo * 100:5.1f}, {hi * 100:5.1f}] {_stat(ok, 'solve_s', np.median) * 1e3:9.1f} "
            f"{_stat(ok, 'duration_exact_s', np.median):8.2f} {_stat(ok, 'duration_blended_s', np.median):9.2f} "
            f"{(float(np.median(extra)) if extra else float('nan')):8.2f} "
            f"{_stat(ok, 'line_error_mm', max):8.3f} {_stat(ok, 'direction_error_deg', max):8.3f} "
            f"{_stat(ok, 'timed_line_error_mm', max):8.3f} {_stat(ok, 'timed_direction_error_deg', max):9.3f}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.approach_speed", description=__doc__.split("\n")[0])
    ap.add_argument("--families", nargs="+", default=list(FAMILIES), choices=FAMILIES)
    ap.add_argument("--seeds", nargs=2, type=int, default=[FIRST_UNSEEN_SEED, FIRST_UNSEEN_SEED + 19],
                    metavar=("FIRST", "LAST"), help="scene seeds FIRST..LAST inclusive")
    ap.add_argument("--time-limit", "--times", dest="times", nargs="+", type=float, default=[0.1, 0.5],
                    metavar="SECONDS", help="OMPL budgets (seconds), each run for every query")
    ap.add_argument("--strategies", nargs="+", default=list(STRATEGIES))
    ap.add_argument("--out", type=Path, default=Path("benchmarks/results/approach_speed.csv"),
                    help="CSV of one row per query")
    ap.add_argument("--quick", action="store_true", help="cavity and shelf, 3 seeds, 0.1 s (smoke)")
    args = ap.parse_args(argv)
    if args.quick:
        args.families, args.seeds, args.times = ["cavity", "shelf"], [FIRST_UNSEEN_SEED, FIRST_UNSEEN_SEED + 2], [0.1]
    seeds = range(args.seeds[0], args.seeds[1] + 1)
    rows = list(run_queries(args.families, seeds, args.times, args.strategies))
    write_csv(args.out, rows, COLUMNS)
    print("\n".join(summary(rows)))
    print(f"{len(rows)} rows -> {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
