"""Success and time of planning with a clearance margin, per scene family (issue 21 item 6).

Run: ``python -m benchmarks.clearance_sweep [--families ...] [--seeds 0 .. 19]
[--clearances 0 0.0001 0.001 0.002 0.005] [--first-target] [--time 1.0] [--out FILE.csv]``.
One row per (family, seed, target, clearance) query with ``plan()``'s default settings
(the CLI's), the capsule model and the compiled checker; every margin plans the same query
with the same seed one after the other, so their comparison survives the machine's load.
``min_clearance_m`` is the certified least clearance of the returned path
(``env.path_clearance``, true link shapes); ``near_1mm`` counts paths within 1 mm of contact.
"""

from __future__ import annotations

import argparse
import os

import numpy as np

from tentacle.benchmarks.rows import write_csv

COLUMNS = ["family", "seed", "target", "clearance_m", "status", "solved", "time_limit_s",
           "load_1min", "planning_time_s", "total_time_s", "path_length_rad",
           "min_clearance_m"]
CLEARANCES_M = (0.0, 0.0001, 0.001, 0.002, 0.005)
#: A path whose least clearance is below this (m) counts as coming close to contact.
NEAR_M = 0.001


def run_queries(families, seeds, clearances, time_limit_s, first_target=False, progress=True):
    """Yield one row dict per query."""
    from tentacle import env, planner
    from tentacle.ik import Arm

    arm = Arm()
    for family in families:
        for seed in seeds:
            scene = env.generate(family, seed, arm=arm)
            exact = env.CollisionChecker(scene, arm)
            checkers = {c: env.CollisionChecker(scene, arm, clearance_m=c) for c in clearances}
            for target in scene.targets[:1] if first_target else scene.targets:
                for c, checker in checkers.items():
                    settings = planner.PlanSettings(clearance_m=c)
                    r = planner.plan(scene, target.name, time_limit_s=time_limit_s,
                                     rng=np.random.default_rng(seed), arm=arm, checker=checker,
                                     settings=settings)
                    s = r.statistics
                    row = {"family": family, "seed": seed, "target": target.name,
                           "clearance_m": c, "status": str(r.status), "solved": int(r.solved),
                           "time_limit_s": time_limit_s,
                           "load_1min": round(os.getloadavg()[0], 2),
                           "planning_time_s": s.planning_time_s, "total_time_s": s.total_time_s,
                           "path_length_rad": s.path_length_rad if r.solved else float("nan"),
                           "min_clearance_m": (env.path_clearance(r.path, exact)
                                               if r.solved else float("nan"))}
                    if progress:
                        print(f"  {family:9s} {seed:2d} {target.name:16s} {c * 1e3:4.1f} mm "
                              f"{r.status!s:13s} {s.total_time_s * 1e3:8.1f} ms "
                              f"min clearance {row['min_clearance_m'] * 1e3:6.2f} mm", flush=True)
                    yield row


def summarise(rows) -> list[dict]:
    """Per family (and over all) and clearance: solved, median times, close paths."""
    out = []
    families = sorted({r["family"] for r in rows}) + ["all"]
    for fam in families:
        for c in sorted({r["clearance_m"] for r in rows}):
            sel = [r for r in rows if r["clearance_m"] == c and fam in ("all", r["family"])]
            ok = [r for r in sel if r["solved"]]
            med = (lambda k, rs: float(np.median([r[k] for r in rs])) if rs else float("nan"))
            out.append({"family": fam, "clearance_m": c, "queries": len(sel), "solved": len(ok),
                        "median_planning_ms": 1e3 * med("planning_time_s", sel),
                        "median_total_ms": 1e3 * med("total_time_s", sel),
                        "median_min_clearance_mm": 1e3 * med("min_clearance_m", ok),
                        "near_1mm": sum(r["min_clearance_m"] < NEAR_M for r in ok)})
    return out


def main(argv=None) -> int:
    from tentacle import env

    ap = argparse.ArgumentParser(prog="python -m benchmarks.clearance_sweep")
    ap.add_argument("--families", nargs="+", default=list(env.FAMILIES))
    ap.add_argument("--seeds", type=int, nargs="+", default=list(range(20)))
    ap.add_argument("--clearances", type=float, nargs="+", default=list(CLEARANCES_M),
                    help="margins in metres")
    ap.add_argument("--first-target", action="store_true", help="only each scene's first target")
    ap.add_argument("--time", type=float, default=1.0, help="time limit per query, seconds")
    ap.add_argument("--out", default="benchmarks/results/clearance_sweep.csv")
    args = ap.parse_args(argv)
    print(f"load average at start: {' '.join(f'{v:.2f}' for v in os.getloadavg())}")
    rows = list(run_queries(args.families, args.seeds, args.clearances, args.time,
                            args.first_target))
    out = write_csv(args.out, rows, COLUMNS)
    print(f"{len(rows)} rows -> {out}")
    print(f"{'family':10s} {'margin mm':>9s} {'solved':>9s} {'med plan ms':>11s} "
          f"{'med total ms':>12s} {'med min clr mm':>14s} {'<1 mm':>6s}")
    for s in summarise(rows):
        print(f"{s['family']:10s} {s['clearance_m'] * 1e3:>9.1f} "
              f"{s['solved']:>4d}/{s['queries']:<4d} {s['median_planning_ms']:>11.1f} "
              f"{s['median_total_ms']:>12.1f} {s['median_min_clearance_mm']:>14.2f} "
              f"{s['near_1mm']:>6d}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
