"""Carved links, certified on their capsule covers, against the capsule model (issue 21).

Run: ``python -m benchmarks.carved_speed [--families shelf pipes cavity occluded clutter fold]
[--seeds 0 .. 19] [--strategy all-ranges] [--planner RRTConnect] [--time 0.5] [--fcl]
[--links DIR] [--out FILE.csv]``. One row per (family, seed, target, model) query: the
capsule model (compiled, certified) and the carved model (compiled on the covers, certified)
plan the same query with the same seed one after the other, so their time ratio survives
the machine's load. "fold" is a query set of this benchmark (:func:`fold_scene`): folded
poses in an empty scene, reachable by carved links where the capsules collide with each
other. ``--fcl`` adds the carved model on FCL's exact meshes (sampled edges, the
reference). The summary gives per family the solve counts, the problems only one model
solves (the paper carves so that links can pass close to each other), and the median ratio
of carved to capsule total time on the queries both solved (target: at most 1.5x); then each
link's cover: capsules and measured excess (at most 1 mm).
"""

from __future__ import annotations

import argparse
import os

import numpy as np

from tentacle.benchmarks.rows import write_csv

COLUMNS = ["family", "seed", "target", "strategy", "model", "backend", "edges", "planner",
           "status", "solved", "time_limit_s", "load_1min", "planning_time_s",
           "total_time_s", "state_checks", "motion_checks"]
FAMILIES = ("shelf", "pipes", "cavity", "occluded", "clutter", "fold")
MODELS = (("capsules", "compiled"), ("carved", "compiled"))
#: Targets of the "fold" query set per seed, and the joint-limit margin of their states.
FOLD_TARGETS = 4
FOLD_LIMIT_MARGIN_RAD = 0.05


def fold_states(seed: int, arm, links=None, n: int = FOLD_TARGETS) -> np.ndarray:
    """(n, 6) folded configurations: links two or more apart so close that the capsule
    model calls them colliding while the carved links (on their covers) are free, drawn
    uniformly within the limits (less ``FOLD_LIMIT_MARGIN_RAD``), deterministic in seed."""
    from tentacle import env

    rng = np.random.default_rng(seed)
    empty = env.Scene("fold")
    capsules = env.CollisionChecker(empty, arm)
    carved = env.CollisionChecker(empty, arm, model="carved", link_meshes=links)
    lim = arm.limits_array - FOLD_LIMIT_MARGIN_RAD
    found = []
    while sum(len(f) for f in found) < n:
        Q = rng.uniform(-lim, lim, size=(2000, 6))
        found.append(Q[carved.is_valid_many(Q) & ~capsules.is_valid_many(Q)])
    return np.concatenate(found)[:n]


def fold_scene(seed: int, arm, links=None, n_targets: int = FOLD_TARGETS):
    """The "fold" query set (benchmark only, not an ``env`` family): an empty scene whose
    targets are the tool poses of :func:`fold_states`, what the paper carves for. The
    capsule model may still reach a pose by another branch or range; the benchmark counts
    what each model solves."""
    from tentacle import env

    targets = []
    for q in fold_states(seed, arm, links, n_targets):
        p, d = arm.fk(q)
        targets.append(env.Target(f"fold{len(targets)}", tuple(p), tuple(d)))
    return env.Scene(f"fold-{seed:02d}", targets=tuple(targets))


def run_queries(families, seeds, strategy, planner_name, time_limit_s, models, links=None,
                progress=True):
    """Yield one row dict per (query, model)."""
    from tentacle import env, planner
    from tentacle.ik import Arm

    arm = Arm()
    settings = planner.PlanSettings(simplify=False)
    for family in families:
        for seed in seeds:
            scene = (fold_scene(seed, arm, links) if family == "fold"
                     else env.generate(family, seed, arm=arm))
            checkers = {(m, b): env.CollisionChecker(scene, arm, model=m, backend=b,
                                                     link_meshes=links if m == "carved" else None)
                        for m, b in models}
            for target in scene.targets:
                for (model, backend), checker in checkers.items():
                    r = planner.plan(scene, target.name, planner=planner_name, strategy=strategy,
                                     time_limit_s=time_limit_s, rng=np.random.default_rng(seed),
                                     arm=arm, checker=checker, settings=settings)
                    s = r.statistics
                    row = {"family": family, "seed": seed, "target": target.name,
                           "strategy": strategy, "model": model, "backend": backend,
                           "edges": "certified" if checker.certified else "sampled",
                           "planner": planner_name, "status": str(r.status),
                           "solved": int(r.solved), "time_limit_s": time_limit_s,
                           "load_1min": round(os.getloadavg()[0], 2),
                           "planning_time_s": s.planning_time_s, "total_time_s": s.total_time_s,
                           "state_checks": s.state_checks, "motion_checks": s.motion_checks}
                    if progress:
                        print(f"  {family:9s} {seed:2d} {target.name:16s} {model:8s} {backend:8s} "
                              f"{r.status!s:13s} {s.total_time_s * 1e3:8.1f} ms", flush=True)
                    yield row


def summarise(rows, a=("capsules", "compiled"), b=("carved", "compiled")) -> list[dict]:
    """Per family: solve counts of models a and b, queries only one solved, and the median
    ratio of b's to a's total time where both solved."""
    out = []
    for family in dict.fromkeys(r["family"] for r in rows):
        by = {}
        for r in rows:
            if r["family"] == family:
                by.setdefault((r["seed"], r["target"]), {})[(r["model"], r["backend"])] = r
        pairs = [q for q in by.values() if a in q and b in q]
        both = [q for q in pairs if q[a]["solved"] and q[b]["solved"]]
        ratios = [q[b]["total_time_s"] / max(q[a]["total_time_s"], 1e-9) for q in both]
        out.append({"family": family, "queries": len(pairs),
                    f"solved_{a[0]}": sum(q[a]["solved"] for q in pairs),
                    f"solved_{b[0]}": sum(q[b]["solved"] for q in pairs),
                    f"only_{b[0]}": sum(q[b]["solved"] and not q[a]["solved"] for q in pairs),
                    f"only_{a[0]}": sum(q[a]["solved"] and not q[b]["solved"] for q in pairs),
                    "median_time_ratio": float(np.median(ratios)) if ratios else float("nan")})
    return out


def cover_table(links=None) -> list[dict]:
    """Each carved link's cover: capsules and measured excess (m)."""
    from tentacle import env
    from tentacle.ik import Arm

    checker = env.CollisionChecker(env.Scene("empty"), Arm(), model="carved", link_meshes=links)
    return [{"link": c.name, "capsules": len(c.radii), "excess_m": c.excess_m}
            for c in checker.links.cover]


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m benchmarks.carved_speed", description=__doc__)
    p.add_argument("--families", nargs="+", default=list(FAMILIES))
    p.add_argument("--seeds", nargs="+", type=int, default=list(range(20)))
    p.add_argument("--strategy", default="all-ranges")
    p.add_argument("--planner", default="RRTConnect")
    p.add_argument("--time", type=float, default=0.5, help="time limit per query, seconds")
    p.add_argument("--fcl", action="store_true", help="also the carved model on FCL (sampled)")
    p.add_argument("--links", help="carved links folder (tentacle carve --out); default: "
                   "carved now with the defaults")
    p.add_argument("--out", default="benchmarks/results/carved_speed.csv")
    args = p.parse_args(argv)
    models = MODELS + ((("carved", "fcl"),) if args.fcl else ())
    print("cover of each carved link:")
    for row in cover_table(args.links):
        print(f"  {row['link']}: {row['capsules']:3d} capsules, excess {row['excess_m'] * 1e3:.3f} mm")
    rows = list(run_queries(args.families, args.seeds, args.strategy, args.planner, args.time,
                            models, args.links))
    out = write_csv(args.out, rows, COLUMNS)
    print(f"wrote {len(rows)} rows to {out}")
    print(f"{'family':9s} {'queries':>7s} {'capsules':>8s} {'carved':>7s} {'only carved':>11s} "
          f"{'only caps':>9s} {'carved/caps time':>16s}")
    for s in summarise(rows):
        print(f"{s['family']:9s} {s['queries']:7d} {s['solved_capsules']:8d} {s['solved_carved']:7d} "
              f"{s['only_carved']:11d} {s['only_capsules']:9d} {s['median_time_ratio']:16.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
