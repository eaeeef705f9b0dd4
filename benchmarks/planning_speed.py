"""Planning speed and success per scene family and goal strategy (issue 4, section 5).

Run: ``python -m benchmarks.planning_speed [--seeds 0 1 2 3 4] [--strategies nearest
all-ranges] [--planner RRTConnect] [--time 1.0] [--out FILE.csv] [--profile]``.
One row per (family, seed, target, strategy) query, default capsule model, simplification
off (planning time is OMPL's solve alone). ``--profile`` instead runs the queries under
cProfile and prints where the time goes (collision checker, FK, FCL, planner callbacks,
OMPL's C++).
"""

from __future__ import annotations

import argparse
import csv
import cProfile
import pstats
import time
from pathlib import Path

import numpy as np

COLUMNS = ["family", "seed", "target", "strategy", "planner", "level", "status", "solved",
           "time_limit_s", "planning_time_s", "ik_time_s", "goal_time_s", "total_time_s",
           "collision_checks", "state_checks", "motion_checks", "goals_offered",
           "goals_valid", "path_length_raw_rad", "path_states_raw"]


def run_queries(families, seeds, strategies, planner_name, time_limit_s, progress=True):
    """Yield one row dict per query."""
    import env
    import planner
    from ik import Arm

    arm = Arm()
    settings = planner.PlanSettings(simplify=False)
    for family in families:
        for seed in seeds:
            scene = env.generate(family, seed, arm=arm)
            checker = env.CollisionChecker(scene, arm)
            for target in scene.targets:
                for strategy in strategies:
                    r = planner.plan(scene, target.name, planner=planner_name,
                                     strategy=strategy, time_limit_s=time_limit_s,
                                     rng=np.random.default_rng(seed), arm=arm,
                                     checker=checker, settings=settings)
                    s = r.statistics
                    row = {"family": family, "seed": seed, "target": target.name,
                           "strategy": strategy, "planner": planner_name, "level": r.level,
                           "status": str(r.status), "solved": int(r.solved),
                           "time_limit_s": time_limit_s}
                    for k in COLUMNS[9:]:
                        row[k] = getattr(s, k)
                    if progress:
                        print(f"  {family:9s} {seed} {target.name:16s} {strategy:11s} "
                              f"{r.status!s:13s} {s.planning_time_s * 1e3:8.1f} ms", flush=True)
                    yield row


def summarise(rows) -> list[dict]:
    """Per (family, strategy): queries, solved, median planning time of all and of solved."""
    out = []
    keys = sorted({(r["family"], r["strategy"]) for r in rows})
    for fam, strat in keys:
        sel = [r for r in rows if r["family"] == fam and r["strategy"] == strat]
        t_all = np.array([r["planning_time_s"] for r in sel])
        t_ok = np.array([r["planning_time_s"] for r in sel if r["solved"]])
        out.append({"family": fam, "strategy": strat, "queries": len(sel),
                    "solved": int(sum(r["solved"] for r in sel)),
                    "median_planning_time_ms": float(np.median(t_all) * 1e3),
                    "median_solved_time_ms": float(np.median(t_ok) * 1e3) if len(t_ok) else float("nan"),
                    "no_goal": sum(r["status"] == "no_goal" for r in sel)})
    return out


def profile(families, seeds, strategies, planner_name, time_limit_s) -> None:
    """Where the planning time goes, from cProfile's cumulative times."""
    prof = cProfile.Profile()
    t0 = time.perf_counter()
    prof.enable()
    rows = list(run_queries(families, seeds, strategies, planner_name, time_limit_s, False))
    prof.disable()
    wall = time.perf_counter() - t0
    st = pstats.Stats(prof)
    cum = {}
    tot = {}
    for (file, line, name), (cc, nc, tt, ct, callers) in st.stats.items():
        cum[(file.split("/work/main/")[-1], name)] = cum.get((file, name), 0) + ct
        tot[(file.split("/work/main/")[-1], name)] = tot.get((file, name), 0) + tt

    def c(fragment, name):
        return sum(v for (f, n), v in cum.items() if fragment in f and n == name)

    plan_t = sum(r["planning_time_s"] for r in rows)
    motion = c("planner/ompl_setup.py", "checkMotion")
    valid = c("planner/ompl_setup.py", "_within") + c("planner/ompl_setup.py", "_valid")
    goal = c("planner/ompl_setup.py", "sampleGoal") + c("planner/ompl_setup.py", "distanceGoal")
    env_motion = c("env/collision.py", "check_motions")
    fk = c("env/links.py", "link_transforms")
    prefilter = c("env/collision.py", "_prefiltered")
    fcl_t = sum(v for (f, n), v in tot.items() if "collide" in n and "fcl" in (f + n).lower())
    fcl_t = fcl_t or c("env/collision.py", "_collide")
    py_cb = motion + valid + goal
    print(f"profiled {len(rows)} queries, wall {wall:.1f} s (under cProfile), "
          f"OMPL solve {plan_t:.2f} s")
    print(f"  Python callbacks from OMPL (checkMotion, isValid, goal sampling): "
          f"{py_cb:.2f} s = {100 * py_cb / plan_t:.0f}% of solve")
    print(f"    env check_motions inside them: {env_motion:.2f} s "
          f"({100 * env_motion / plan_t:.0f}%)")
    print(f"      link_transforms (FK of all links): {fk:.2f} s ({100 * fk / plan_t:.0f}%)")
    print(f"      broad-phase pre-filter (incl. its FK): {prefilter:.2f} s "
          f"({100 * prefilter / plan_t:.0f}%)")
    print(f"      FCL collide calls: {fcl_t:.2f} s ({100 * fcl_t / plan_t:.0f}%)")
    print(f"  OMPL C++ and the binding (solve minus callbacks): {plan_t - py_cb:.2f} s "
          f"({100 * (plan_t - py_cb) / plan_t:.0f}%)")
    n_mot = sum(r["motion_checks"] for r in rows)
    print(f"  {n_mot} edge checks: {1e3 * motion / max(n_mot, 1):.2f} ms per edge under "
          "cProfile")


def main(argv=None) -> int:
    import env

    ap = argparse.ArgumentParser(prog="python -m benchmarks.planning_speed")
    ap.add_argument("--families", nargs="+", default=list(env.FAMILIES))
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3, 4])
    ap.add_argument("--strategies", nargs="+", default=["nearest", "all-ranges"])
    ap.add_argument("--planner", default="RRTConnect")
    ap.add_argument("--time", type=float, default=1.0, help="time limit per query, seconds")
    ap.add_argument("--out", default="benchmarks/results/planning_speed.csv")
    ap.add_argument("--profile", action="store_true", help="profile instead of timing")
    args = ap.parse_args(argv)
    if args.profile:
        profile(args.families, args.seeds, args.strategies, args.planner, args.time)
        return 0
    rows = list(run_queries(args.families, args.seeds, args.strategies, args.planner,
                            args.time))
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    with out.open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=COLUMNS)
        w.writeheader()
        w.writerows(rows)
    print(f"{len(rows)} rows -> {out}")
    print(f"{'family':10s} {'strategy':11s} {'solved':>9s} {'no_goal':>7s} "
          f"{'median ms':>10s} {'median solved ms':>17s}")
    for s in summarise(rows):
        print(f"{s['family']:10s} {s['strategy']:11s} {s['solved']:>4d}/{s['queries']:<4d} "
              f"{s['no_goal']:>7d} {s['median_planning_time_ms']:>10.1f} "
              f"{s['median_solved_time_ms']:>17.1f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
