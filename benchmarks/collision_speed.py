"""Speed of the collision checker against the naive one-collide-per-pair way (issue 3, section 5).

Run: ``python -m benchmarks.collision_speed [--seeds 0 1 2] [--out FILE.csv]``. Scenes are
the clutter family with 50 objects. One row per (seed, model, query, checker) trial:
states/s of ``is_valid_many`` on random configurations and motions/s of ``check_motions``
on random short motions, both checkers on the same inputs, best of ``--repeats`` timings.
"""

from __future__ import annotations

import argparse
import csv
import time
from pathlib import Path

import numpy as np


def _best_time(fn, repeats: int) -> float:
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def main(argv=None) -> int:
    import env
    from ik import Arm

    ap = argparse.ArgumentParser(prog="python -m benchmarks.collision_speed")
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    ap.add_argument("--objects", type=int, default=50)
    ap.add_argument("--states", type=int, default=4000, help="states per fast trial")
    ap.add_argument("--motions", type=int, default=400, help="motions per fast trial")
    ap.add_argument("--naive-fraction", type=float, default=0.25,
                    help="the naive checker gets this share of the inputs (it is slow)")
    ap.add_argument("--resolution", type=float, default=0.01, help="motion resolution, rad")
    ap.add_argument("--motion-span", type=float, default=0.3,
                    help="std of each joint's motion, rad")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--models", nargs="+", default=["capsules", "carved"])
    ap.add_argument("--out", default="benchmarks/results/collision_speed.csv")
    args = ap.parse_args(argv)

    arm = Arm()
    lim = arm.limits_array
    rows = []
    for seed in args.seeds:
        scene = env.generate("clutter", seed, arm=arm, n_objects=args.objects)
        rng = np.random.default_rng(1000 + seed)
        Q = rng.uniform(-lim, lim, size=(args.states, 6))
        Q0 = rng.uniform(-lim, lim, size=(args.motions, 6))
        Q1 = np.clip(Q0 + rng.normal(scale=args.motion_span, size=Q0.shape), -lim, lim)
        n_s = max(1, int(args.states * args.naive_fraction))
        n_m = max(1, int(args.motions * args.naive_fraction))
        for model in args.models:
            fast = env.CollisionChecker(scene, arm, model=model)
            naive = env.NaiveChecker(scene, arm, model=model)
            fast.is_valid_many(Q[:8])  # compile / load the numba kernels outside the timing
            res = {}
            for name, chk, ns, nm in (("fast", fast, len(Q), len(Q0)), ("naive", naive, n_s, n_m)):
                chk.reset_stats()
                t_s = _best_time(lambda: chk.is_valid_many(Q[:ns]), args.repeats)
                calls_s = chk.stats.fcl_calls / args.repeats
                valid = chk.is_valid_many(Q[:ns])
                chk.reset_stats()
                t_m = _best_time(lambda: chk.check_motions(Q0[:nm], Q1[:nm], args.resolution),
                                 args.repeats)
                st = chk.stats
                frac = chk.check_motions(Q0[:nm], Q1[:nm], args.resolution)
                res[name] = dict(states=ns, t_s=t_s, calls_s=calls_s, valid=valid.mean(),
                                 motions=nm, t_m=t_m, calls_m=st.fcl_calls / args.repeats,
                                 samples=st.states_checked / args.repeats,
                                 motion_valid=np.isnan(frac).mean())
            for name in ("fast", "naive"):
                r = res[name]
                for query, n, t, calls, vf in (("is_valid_many", r["states"], r["t_s"], r["calls_s"], r["valid"]),
                                               ("check_motions", r["motions"], r["t_m"], r["calls_m"], r["motion_valid"])):
                    rate = n / t
                    base = (res["naive"]["states"] / res["naive"]["t_s"] if query == "is_valid_many"
                            else res["naive"]["motions"] / res["naive"]["t_m"])
                    rows.append({
                        "family": "clutter", "seed": seed, "n_objects": len(scene.objects),
                        "model": model, "query": query, "checker": name, "n_queries": n,
                        "best_time_s": round(t, 6), "rate_per_s": round(rate, 1),
                        "speedup_vs_naive": round(rate / base, 2),
                        "fcl_calls_per_query": round(calls / n, 3),
                        "valid_fraction": round(float(vf), 3),
                        "resolution_rad": args.resolution,
                    })
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    with out.open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    cols = ["seed", "n_objects", "model", "query", "checker", "rate_per_s", "speedup_vs_naive",
            "fcl_calls_per_query", "valid_fraction"]
    print(" ".join(f"{c:>19}" for c in cols))
    for r in rows:
        print(" ".join(f"{str(r[c]):>19}" for c in cols))
    print(f"wrote {len(rows)} rows to {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
