"""Inspection tours: what the visiting order and the IK branch choice each buy (issue 13).

Run: ``python -m benchmarks.tours [--families ...] [--seeds 0 .. 9] [--targets 8]
[--time 1.0] [--backends compiled fcl] [--variants ...] [--out benchmarks/results/tours.csv]``.

For every scene (family, seed, ``targets`` targets) four tours are planned side by side with
the same planner, time limit and seed, and every leg is timed with ruckig exactly as the
executor times it (exact mode, motor space, ``driver.time_parameterize``):

* ``baseline``: the targets in file order, each at the valid IK midpoint nearest the
  previous configuration (``order="given", strategy="nearest"``);
* ``order``: the order optimised, the baseline's configuration rule (``"optimise", "nearest"``);
* ``branch``: file order, configurations chosen over every range (``"given", "all-ranges"``);
* ``both``: the tour planner's default (``"optimise", "all-ranges"``).

One row per tour, units in the column names, the 1-minute load average beside each.
Scenes are generated without witness certification (``certify=False``: certifying 8
targets takes minutes per scene); targets the tours cannot plan are skipped and counted.
"""

from __future__ import annotations

import argparse
import csv
import os
import statistics
import time
from pathlib import Path

import numpy as np

VARIANTS = {"baseline": ("given", "nearest"), "order": ("optimise", "nearest"),
            "branch": ("given", "all-ranges"), "both": ("optimise", "all-ranges")}
COLUMNS = ["family", "seed", "variant", "backend", "order_mode", "strategy", "targets", "visited",
           "skipped", "ruckig_duration_s", "model_duration_s", "estimated_duration_s",
           "baseline_estimate_s", "planning_time_s", "ompl_time_s", "legs_planned",
           "length_rad", "load_1m", "order"]
DEFAULT_OUT = Path("benchmarks/results/tours.csv")


def ruckig_duration_s(result, limits) -> float:
    """Sum of the legs' exact-mode ruckig durations (the executor's timing, no dwell)."""
    from tentacle.driver import time_parameterize

    return float(sum(time_parameterize(leg.path, limits, mode="exact").duration_s
                     for leg in result.legs))


def scene_for(family: str, seed: int, n_targets: int, arm):
    from tentacle import env

    return env.generate(family, seed, arm=arm, targets=n_targets, certify=False)


def run(families, seeds, n_targets: int, time_limit_s: float, planner: str,
        backends=("compiled",), variants=tuple(VARIANTS), progress=True):
    """Yield one row dict per (scene, variant)."""
    from tentacle import env
    from tentacle.driver import JointLimits
    from tentacle.driver.ruckig_input import TimingSpace
    from tentacle.ik import Arm
    from tentacle.planner import MoveTimeModel, plan_tour

    arm = Arm()
    limits = JointLimits.from_servos(arm)
    model = MoveTimeModel.of(TimingSpace.of(limits, "motor"))  # as `tentacle tour` builds it
    for family in families:
        for seed in seeds:
            scene = scene_for(family, seed, n_targets, arm)
            for backend, variant in [(b, v) for b in backends for v in variants]:
                order, strategy = VARIANTS[variant]
                checker = env.CollisionChecker(scene, arm, backend=backend)
                t0 = time.perf_counter()
                r = plan_tour(scene, order=order, strategy=strategy, planner=planner,
                              time_limit_s=time_limit_s, rng=np.random.default_rng(seed),
                              arm=arm, checker=checker, time_model=model)
                row = {"family": family, "seed": seed, "variant": variant, "backend": backend,
                       "order_mode": order,
                       "strategy": strategy, "targets": len(scene.targets),
                       "visited": len(r.legs), "skipped": len(r.skipped),
                       "ruckig_duration_s": ruckig_duration_s(r, limits),
                       "model_duration_s": r.duration_s,
                       "estimated_duration_s": r.estimated_duration_s,
                       "baseline_estimate_s": r.baseline_duration_s,
                       "planning_time_s": r.planning_time_s, "ompl_time_s": r.ompl_time_s,
                       "legs_planned": r.legs_planned, "length_rad": r.length_rad,
                       "load_1m": os.getloadavg()[0], "order": " ".join(r.order)}
                if progress:
                    print(f"  {family:9s} {seed:2d} {backend:8s} {variant:8s} "
                          f"{len(r.legs)}/{len(scene.targets)} "
                          f"visited  {row['ruckig_duration_s']:7.2f} s motion  "
                          f"planned in {r.planning_time_s:6.2f} s  "
                          f"({time.perf_counter() - t0:.1f} s)", flush=True)
                yield row


def _median(xs):
    return statistics.median(xs) if xs else float("nan")


def summarise(rows, backend: str = "compiled") -> dict:
    """Per family and overall, for one backend: median ratio of each variant's ruckig
    duration to the baseline's, over the scenes where both visited every target; median
    planning times."""
    by_scene: dict[tuple, dict] = {}
    for r in rows:
        if r.get("backend", "compiled") == backend:
            by_scene.setdefault((r["family"], int(r["seed"])), {})[r["variant"]] = r
    out: dict = {}
    families = sorted({f for f, _ in by_scene})
    for fam in families + ["all"]:
        scenes = [v for (f, _), v in by_scene.items() if fam in ("all", f)]
        entry = {"scenes": len(scenes)}
        for variant in VARIANTS:
            ratios, times, complete = [], [], 0
            for v in scenes:
                if variant not in v:
                    continue
                r = v[variant]
                times.append(float(r["planning_time_s"]))
                complete += int(r["skipped"]) == 0
                if "baseline" not in v:
                    continue
                b = v["baseline"]
                full = int(r["skipped"]) == 0 and int(b["skipped"]) == 0
                if full and float(b["ruckig_duration_s"]) > 0:
                    ratios.append(float(r["ruckig_duration_s"]) / float(b["ruckig_duration_s"]))
            entry[variant] = {"ratio": _median(ratios), "compared": len(ratios),
                              "complete": complete, "planning_s": _median(times)}
        out[fam] = entry
    return out


def print_summary(summary) -> None:
    print(f"{'family':9s} {'scenes':>6s}  " + "  ".join(
        f"{v + ' ratio':>14s} {'plan s':>6s} {'full':>4s}" for v in VARIANTS))
    for fam, e in summary.items():
        cells = []
        for v in VARIANTS:
            s = e[v]
            cells.append(f"{s['ratio']:9.3f} (n={s['compared']:2d}) {s['planning_s']:6.2f} "
                         f"{s['complete']:4d}")
        print(f"{fam:9s} {e['scenes']:6d}  " + "  ".join(cells))


def markdown(summary) -> str:
    """The summary as a Markdown table (RESULTS.md)."""
    head = ("| family | scenes | order alone | branch alone | both (the tour) | both: full tours | "
            "planning s (baseline / both) |\n|---|---:|---:|---:|---:|---:|---:|")
    lines = [head]
    for fam, e in summary.items():
        cell = {v: f"{e[v]['ratio']:.3f} (n={e[v]['compared']})" for v in VARIANTS}
        lines.append(f"| {fam} | {e['scenes']} | {cell['order']} | {cell['branch']} | {cell['both']} | "
                     f"{e['both']['complete']} vs {e['baseline']['complete']} | "
                     f"{e['baseline']['planning_s']:.2f} / {e['both']['planning_s']:.2f} |")
    return "\n".join(lines)


def _write(rows, path: Path) -> None:
    from tentacle.core.files import atomic_open

    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_open(path, "w") as f:
        w = csv.DictWriter(f, fieldnames=COLUMNS)
        w.writeheader()
        w.writerows(rows)


def main(argv=None) -> int:
    from tentacle import env

    ap = argparse.ArgumentParser(prog="python -m benchmarks.tours", description=__doc__.split("\n")[0])
    ap.add_argument("--families", nargs="+", default=list(env.FAMILIES), choices=env.FAMILIES)
    ap.add_argument("--seeds", nargs="+", type=int, default=list(range(10)))
    ap.add_argument("--targets", type=int, default=8)
    ap.add_argument("--time", type=float, default=1.0, help="OMPL budget per leg (s)")
    ap.add_argument("--planner", default="RRTConnect")
    ap.add_argument("--backends", nargs="+", default=["compiled"], choices=("compiled", "fcl"),
                    help="collision checkers, side by side (fcl: the one before the compiled)")
    ap.add_argument("--variants", nargs="+", default=list(VARIANTS), choices=list(VARIANTS))
    ap.add_argument("--out", type=Path, default=DEFAULT_OUT)
    ap.add_argument("--report-only", action="store_true", help="summarise an existing CSV")
    ap.add_argument("--markdown", action="store_true", help="print the summary as Markdown")
    args = ap.parse_args(argv)
    if args.report_only:
        with open(args.out) as f:
            rows = list(csv.DictReader(f))
    else:
        print(f"load before: {os.getloadavg()}")
        rows = []
        for row in run(args.families, args.seeds, args.targets, args.time, args.planner,
                       args.backends, args.variants):
            rows.append(row)
            _write(rows, args.out)  # durable as it goes
        print(f"load after: {os.getloadavg()}")
    for backend in sorted({r.get("backend", "compiled") for r in rows}):
        print(f"backend {backend}:")
        summary = summarise(rows, backend)
        print(markdown(summary) if args.markdown else "", end="\n" if args.markdown else "")
        print_summary(summary)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
