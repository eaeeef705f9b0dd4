"""Inspecting the example parts: the coverage tour against one view per region (issue 25).

Run: ``python -m benchmarks.inspection [--parts elbow box-holes torus scanned] [--seeds 0 1 2]
[--time 1.0] [--coverage 0.95] [--out benchmarks/results/inspection.csv] [--markdown]``.

For every example part (examples/parts/, camera defaults: 60 degree cone, 0.02-0.08 m,
60 degree incidence, 5 mm spacing) and seed, two tours are planned with the same samples,
planner, time limit and seed:

* ``cover``: ``planner.plan_inspection`` (the lazy greedy cover, strategy approach);
* ``baseline``: one view per surface region along its normal at mid standoff, the reachable
  ones, in region order (``selection="baseline"``, ``order="given"``, strategy approach);
* ``matched``: the cover asked for the baseline's coverage (the views and tour duration the
  cover needs to see as much as the baseline does: "for the same coverage").

Coverage is of the coverable samples (what any reachable candidate view sees); the tour
duration is every leg timed with ruckig as the executor times it (exact mode, motor
limits); ``certified`` says every leg's edges were certified. One row per tour, units in
the column names, the 1-minute load average beside each.
"""

from __future__ import annotations

import argparse
import csv
import os
import statistics
from pathlib import Path

import numpy as np

PARTS_DIR = Path(__file__).resolve().parents[1] / "examples" / "parts"
PARTS = ("elbow", "box-holes", "torus", "scanned")
VARIANTS = ("cover", "baseline", "matched")
COLUMNS = ["part", "seed", "variant", "samples", "coverable", "covered", "coverage_fraction",
           "views", "views_skipped", "ruckig_duration_s", "planning_time_s", "certified",
           "load_1m"]
DEFAULT_OUT = Path("benchmarks/results/inspection.csv")


def run(parts, seeds, time_limit_s: float, coverage: float, planner_name: str = "RRTConnect"):
    """Yield one row dict per (part, seed, variant)."""
    from tentacle import env, planner
    from tentacle.driver import JointLimits, time_parameterize
    from tentacle.driver.ruckig_input import TimingSpace
    from tentacle.ik import Arm

    arm = Arm()
    limits = JointLimits.from_servos(arm)
    # the executor's motor-space model, as `tentacle inspect` builds it (commands/tour.py's
    # time_model: the CLI layer is above benchmarks)
    model = planner.MoveTimeModel.of(TimingSpace.of(limits, "motor"))
    for part in parts:
        scene = env.Scene.load(PARTS_DIR / f"{part}.yaml")
        checker = env.CollisionChecker(scene, arm)
        for seed in seeds:
            wanted = {"cover": coverage, "baseline": coverage}
            for variant in VARIANTS:
                r = planner.plan_inspection(
                    scene, "part", planner.Camera(), coverage=wanted[variant],
                    planner=planner_name, time_limit_s=time_limit_s,
                    rng=np.random.default_rng(seed), arm=arm, checker=checker, time_model=model,
                    selection="baseline" if variant == "baseline" else "cover")
                if variant == "baseline":
                    wanted["matched"] = min(1.0, max(r.fraction, 1e-6))
                tour, c = r.tour, r.coverage
                yield {"part": part, "seed": seed, "variant": variant,
                       "samples": c.samples, "coverable": c.coverable, "covered": c.covered,
                       "coverage_fraction": round(r.fraction, 4), "views": len(tour.legs),
                       "views_skipped": len(tour.skipped),
                       "ruckig_duration_s": round(float(sum(
                           time_parameterize(leg.path, limits, mode="exact").duration_s
                           for leg in tour.legs)), 3),
                       "planning_time_s": round(r.planning_time_s, 3),
                       "certified": tour.edges == "certified",
                       "load_1m": round(os.getloadavg()[0], 2)}


def summarise(rows) -> list[dict]:
    """Per part: the medians of each variant side by side, and the matched cover's ratios to
    the baseline (the same coverage)."""
    out = []
    for part in dict.fromkeys(r["part"] for r in rows):
        med = {}
        for sel in VARIANTS:
            rs = [r for r in rows if r["part"] == part and r["variant"] == sel]
            med[sel] = {k: statistics.median(float(r[k]) for r in rs)
                        for k in ("coverage_fraction", "views", "ruckig_duration_s",
                                  "planning_time_s")}
        c, b = med["matched"], med["baseline"]
        cells = {f"{sel}_{k}": v for sel in VARIANTS for k, v in med[sel].items()}
        out.append({"part": part, **cells,
                    "views_ratio": c["views"] / b["views"] if b["views"] else float("nan"),
                    "duration_ratio": (c["ruckig_duration_s"] / b["ruckig_duration_s"]
                                       if b["ruckig_duration_s"] else float("nan"))})
    return out


def markdown(summary) -> str:
    lines = ["| part | cover: coverage, views, tour s, planning s | baseline: coverage, views, "
             "tour s, planning s | cover at the baseline's coverage: views, tour s (x baseline) |",
             "|---|---|---|---|"]
    for s in summary:
        lines.append(
            f"| {s['part']} | {_cells(s, 'cover')} | {_cells(s, 'baseline')} | "
            f"{s['matched_views']:.0f} ({s['views_ratio']:.2f}x), "
            f"{s['matched_ruckig_duration_s']:.1f} ({s['duration_ratio']:.2f}x) |")
    return "\n".join(lines)


def _cells(s: dict, v: str) -> str:
    return (f"{100 * s[f'{v}_coverage_fraction']:.1f}%, {s[f'{v}_views']:.0f}, "
            f"{s[f'{v}_ruckig_duration_s']:.1f}, {s[f'{v}_planning_time_s']:.1f}")


def _write(rows, path: Path) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=COLUMNS)
        w.writeheader()
        w.writerows(rows)


def _read(path: Path) -> list[dict]:
    with path.open() as f:
        return list(csv.DictReader(f))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.inspection",
                                 description=__doc__.split("\n")[0])
    ap.add_argument("--parts", nargs="+", default=list(PARTS), choices=PARTS)
    ap.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    ap.add_argument("--time", type=float, default=1.0, help="OMPL budget per leg (s)")
    ap.add_argument("--coverage", type=float, default=0.95)
    ap.add_argument("--out", type=Path, default=DEFAULT_OUT)
    ap.add_argument("--report-only", action="store_true", help="summarise an existing CSV")
    ap.add_argument("--markdown", action="store_true", help="print the summary as Markdown")
    args = ap.parse_args(argv)
    if args.report_only:
        rows = _read(args.out)
    else:
        rows = []
        for row in run(args.parts, args.seeds, args.time, args.coverage):
            rows.append(row)
            print(", ".join(f"{k}={row[k]}" for k in COLUMNS), flush=True)
        _write(rows, args.out)
        print(f"rows -> {args.out}")
    print(markdown(summarise(rows)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
