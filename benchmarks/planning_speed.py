"""Planning speed and success per scene family, goal strategy and collision backend
(issues 4 and 11).

Run: ``python -m benchmarks.planning_speed [--seeds 0 .. 19] [--strategies all-ranges]
[--backends compiled compiled-certify-only fcl] [--first-target] [--planner RRTConnect] [--time 0.5]
[--recheck motions|states] [--out FILE.csv] [--profile]``. One row per (family, seed,
target, strategy, backend) query, default capsule model, simplification off (planning
time is OMPL's solve alone); the backends plan the same queries with the same seeds one
after the other, so their ratio survives the machine's load (written beside each row).
``--profile`` instead runs the queries under cProfile and prints where the time goes.
``--as-meshes`` also plans every query in the scene's mesh twin (every primitive exported
as a trimesh mesh of the same shape and pose: boxes, icospheres, 48-sided cylinders,
capsules; :func:`as_meshes`) with each backend, as backend ``<name>-meshes``, right after
the primitives; the summary then gives per family the solve rates and the median ratio of
mesh to primitive total time on the queries both solved (issue 21: at most 1.5x).
"""

from __future__ import annotations

import argparse
import cProfile
import pstats
import time

import numpy as np

from tentacle.benchmarks.rows import write_csv

COLUMNS = ["family", "seed", "target", "strategy", "backend", "recheck", "planner", "level",
           "status", "solved", "time_limit_s", "load_1min", "planning_time_s", "ik_time_s",
           "goal_time_s", "validation_time_s", "total_time_s", "collision_checks", "state_checks",
           "motion_checks", "goals_offered", "goals_valid", "path_length_raw_rad",
           "path_states_raw"]
_STAT_COLUMNS = COLUMNS[COLUMNS.index("planning_time_s"):]


#: Subdivisions of the icospheres and sections of the cylinders of :func:`as_meshes`.
ICOSPHERE_SUBDIVISIONS = 3
CYLINDER_SECTIONS = 48


def as_meshes(scene):
    """``scene`` with every primitive replaced by a trimesh mesh of its shape and pose."""
    import trimesh

    from tentacle import env

    objs = []
    for o in scene.objects:
        if isinstance(o, env.Box):
            m = trimesh.creation.box(extents=o.size)
        elif isinstance(o, env.Sphere):
            m = trimesh.creation.icosphere(subdivisions=ICOSPHERE_SUBDIVISIONS, radius=o.radius)
        elif isinstance(o, env.Cylinder):
            m = trimesh.creation.cylinder(radius=o.radius, height=o.length,
                                          sections=CYLINDER_SECTIONS)
        elif isinstance(o, env.Capsule):
            m = trimesh.creation.capsule(height=o.length, radius=o.radius,
                                         count=[CYLINDER_SECTIONS, CYLINDER_SECTIONS])
        else:
            objs.append(o)
            continue
        objs.append(env.Mesh(o.name, o.position, o.rpy, file=f"{o.name}.stl",
                             vertices=np.asarray(m.vertices, float),
                             faces=np.asarray(m.faces, np.int64)))
    return scene.replace(objects=tuple(objs))


def run_queries(families, seeds, strategies, planner_name, time_limit_s, progress=True,
                backends=("compiled",), first_target=False, recheck="motions",
                meshes=False):
    """Yield one row dict per query (``meshes``: also in each scene's mesh twin)."""
    import os

    from tentacle import env
    from tentacle import planner
    from tentacle.ik import Arm

    arm = Arm()
    settings = planner.PlanSettings(simplify=False, recheck=recheck)
    for family in families:
        for seed in seeds:
            scene = env.generate(family, seed, arm=arm)
            checkers = {b: (scene, make_checker(scene, arm, b)) for b in backends}
            if meshes:
                twin = as_meshes(scene)
                checkers.update({f"{b}-meshes": (twin, make_checker(twin, arm, b))
                                 for b in backends})
            targets = scene.targets[:1] if first_target else scene.targets
            for target in targets:
                for strategy in strategies:
                    for backend, (sc, checker) in checkers.items():
                        r = planner.plan(sc, target.name, planner=planner_name,
                                         strategy=strategy, time_limit_s=time_limit_s,
                                         rng=np.random.default_rng(seed), arm=arm,
                                         checker=checker, settings=settings)
                        s = r.statistics
                        row = {"family": family, "seed": seed, "target": target.name,
                               "strategy": strategy, "backend": backend, "recheck": recheck,
                               "planner": planner_name, "level": r.level,
                               "status": str(r.status), "solved": int(r.solved),
                               "time_limit_s": time_limit_s,
                               "load_1min": round(os.getloadavg()[0], 2)}
                        for k in _STAT_COLUMNS:
                            row[k] = getattr(s, k)
                        if progress:
                            print(f"  {family:9s} {seed:2d} {target.name:16s} {strategy:11s} "
                                  f"{backend:21s} {r.status!s:13s} "
                                  f"{s.total_time_s * 1e3:8.1f} ms", flush=True)
                        yield row


#: Backends by name: the compiled checker, the same without its rejection samples before
#: certifying an edge (the rule before them), and the FCL checker.
BACKENDS = ("compiled", "compiled-certify-only", "fcl")


def make_checker(scene, arm, backend: str):
    """The collision checker a backend name of :data:`BACKENDS` stands for."""
    from tentacle import env

    if backend == "compiled-certify-only":
        return env.CollisionChecker(scene, arm, backend="compiled", precheck_rad=0.0)
    return env.CollisionChecker(scene, arm, backend=backend)


def summarise(rows) -> list[dict]:
    """Per (family, strategy, backend): queries, solved, median planning and total time,
    and the median ratios of total and of planning times against the fcl backend on the
    queries both solved."""
    out = []
    keys = sorted({(r["family"], r["strategy"], r["backend"]) for r in rows})
    by_query = {(r["family"], r["seed"], r["target"], r["strategy"], r["backend"]): r
                for r in rows}
    for fam, strat, backend in keys:
        sel = [r for r in rows
               if (r["family"], r["strategy"], r["backend"]) == (fam, strat, backend)]
        t_plan = np.array([r["planning_time_s"] for r in sel])
        t_total = np.array([r["total_time_s"] for r in sel])
        t_ok = np.array([r["total_time_s"] for r in sel if r["solved"]])
        ratios = []
        plan_ratios = []
        for r in sel:
            base = by_query.get((fam, r["seed"], r["target"], strat, "fcl"))
            if base is not None and r["solved"] and base["solved"]:
                ratios.append(base["total_time_s"] / r["total_time_s"])
                plan_ratios.append(base["planning_time_s"] / r["planning_time_s"])
        out.append({"family": fam, "strategy": strat, "backend": backend, "queries": len(sel),
                    "solved": int(sum(r["solved"] for r in sel)),
                    "median_planning_time_ms": float(np.median(t_plan) * 1e3),
                    "median_total_time_ms": float(np.median(t_total) * 1e3),
                    "median_solved_total_ms": (float(np.median(t_ok) * 1e3) if len(t_ok)
                                               else float("nan")),
                    "speedup_vs_fcl": float(np.median(ratios)) if ratios else float("nan"),
                    "planning_speedup_vs_fcl": (float(np.median(plan_ratios)) if plan_ratios
                                                else float("nan")),
                    "both_solved": len(ratios),
                    "no_goal": sum(r["status"] == "no_goal" for r in sel)})
    return out


def summarise_meshes(rows) -> list[dict]:
    """Per family and backend (and ``"all"``): queries solved as primitives and as meshes,
    and the median of the per-query ratio of mesh to primitive total time on the queries
    both solved."""
    by = {(r["family"], r["seed"], r["target"], r["strategy"], r["backend"]): r for r in rows}
    bases = sorted({r["backend"] for r in rows if not r["backend"].endswith("-meshes")})
    out = []
    for base in bases:
        ratios: dict = {}
        solved: dict = {}
        for r in rows:
            if r["backend"] != base:
                continue
            m = by.get((r["family"], r["seed"], r["target"], r["strategy"], base + "-meshes"))
            if m is None:
                continue
            for fam in (r["family"], "all"):
                solved.setdefault(fam, [0, 0, 0])
                solved[fam][0] += r["solved"]
                solved[fam][1] += m["solved"]
                solved[fam][2] += 1
                if r["solved"] and m["solved"]:
                    ratios.setdefault(fam, []).append(m["total_time_s"] / r["total_time_s"])
        for fam, (sp, sm, n) in solved.items():
            rs = ratios.get(fam, [])
            out.append({"family": fam, "backend": base, "queries": n, "solved_primitives": sp,
                        "solved_meshes": sm, "both_solved": len(rs),
                        "median_mesh_over_primitive": (float(np.median(rs)) if rs
                                                       else float("nan"))})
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
    env_motion = c("env/collision.py", "check_motion") + c("env/collision.py", "motion_is_valid")
    kernel = c("env/fastcheck.py", "edge_kernel") + c("env/fastcheck.py", "edge_valid_kernel")
    py_cb = motion + valid + goal
    print(f"profiled {len(rows)} queries, wall {wall:.1f} s (under cProfile), "
          f"OMPL solve {plan_t:.2f} s")
    print(f"  Python callbacks from OMPL (checkMotion, isValid, goal sampling): "
          f"{py_cb:.2f} s = {100 * py_cb / plan_t:.0f}% of solve")
    print(f"    env check_motion / motion_is_valid inside them: {env_motion:.2f} s "
          f"({100 * env_motion / plan_t:.0f}%)")
    print(f"      the compiled edge kernel: {kernel:.2f} s ({100 * kernel / plan_t:.0f}%)")
    print(f"  OMPL C++ and the binding (solve minus callbacks): {plan_t - py_cb:.2f} s "
          f"({100 * (plan_t - py_cb) / plan_t:.0f}%)")
    n_mot = sum(r["motion_checks"] for r in rows)
    print(f"  {n_mot} edge checks: {1e3 * motion / max(n_mot, 1):.3f} ms per edge under "
          "cProfile")


def main(argv=None) -> int:
    from tentacle import env

    ap = argparse.ArgumentParser(prog="python -m benchmarks.planning_speed")
    ap.add_argument("--families", nargs="+", default=list(env.FAMILIES))
    ap.add_argument("--seeds", type=int, nargs="+", default=list(range(20)))
    ap.add_argument("--strategies", nargs="+", default=["all-ranges"])
    ap.add_argument("--backends", nargs="+", default=["compiled", "fcl"], choices=BACKENDS)
    ap.add_argument("--first-target", action="store_true", help="only each scene's first target")
    ap.add_argument("--planner", default="RRTConnect")
    ap.add_argument("--time", type=float, default=0.5, help="time limit per query, seconds")
    ap.add_argument("--out", default="benchmarks/results/planning_speed.csv")
    ap.add_argument("--recheck", default="motions", choices=["motions", "states"],
                    help="plan()'s re-check of the returned path (PlanSettings.recheck)")
    ap.add_argument("--profile", action="store_true", help="profile instead of timing")
    ap.add_argument("--as-meshes", action="store_true",
                    help="also plan each query with every primitive exported as a mesh")
    args = ap.parse_args(argv)
    if args.profile:
        profile(args.families, args.seeds, args.strategies, args.planner, args.time)
        return 0
    rows = list(run_queries(args.families, args.seeds, args.strategies, args.planner,
                            args.time, backends=args.backends, first_target=args.first_target,
                            recheck=args.recheck, meshes=args.as_meshes))
    out = write_csv(args.out, rows, COLUMNS)
    print(f"{len(rows)} rows -> {out}")
    print(f"{'family':10s} {'strategy':11s} {'backend':21s} {'solved':>9s} {'no_goal':>7s} "
          f"{'med plan ms':>11s} {'med total ms':>12s} {'x total':>8s} {'x plan':>7s} "
          f"{'both':>5s}")
    for s in summarise(rows):
        print(f"{s['family']:10s} {s['strategy']:11s} {s['backend']:21s} "
              f"{s['solved']:>4d}/{s['queries']:<4d} {s['no_goal']:>7d} "
              f"{s['median_planning_time_ms']:>11.1f} {s['median_total_time_ms']:>12.1f} "
              f"{s['speedup_vs_fcl']:>8.1f} {s['planning_speedup_vs_fcl']:>7.1f} "
              f"{s['both_solved']:>5d}")
    if args.as_meshes:
        print(f"{'family':10s} {'backend':21s} {'solved prim':>11s} {'solved mesh':>11s} "
              f"{'median mesh/prim':>16s} {'both':>5s}")
        for s in summarise_meshes(rows):
            print(f"{s['family']:10s} {s['backend']:21s} "
                  f"{s['solved_primitives']:>5d}/{s['queries']:<5d} "
                  f"{s['solved_meshes']:>5d}/{s['queries']:<5d} "
                  f"{s['median_mesh_over_primitive']:>16.2f} {s['both_solved']:>5d}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
