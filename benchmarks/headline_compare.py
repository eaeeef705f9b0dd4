"""Tables of the two-budget headline (issue 12): success over certified problems at 0.1 s and
0.5 s, with Wilson 95 % intervals, per planner x strategy and per strategy x family.

    python -m tentacle.benchmarks.headline_compare benchmarks/results/headline-0.1s \
        benchmarks/results/headline-0.5s > /tmp/tables.md

Each folder's rows come from runs.csv or runs.csv.gz; its scenes (whose witness paths
certify the problems) from FOLDER/scenes, else the shared benchmarks/results/headline-scenes.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from tentacle.benchmarks.batch.summary import read_csv, wilson_interval

FAMILIES = ("shelf", "pipes", "cavity", "occluded", "clutter")
#: The one set of headline scenes kept in the repository (the configs' ``scene_cache``).
SHARED_SCENES = Path(__file__).resolve().parent / "results" / "headline-scenes"


def _rows(out: Path) -> list[dict]:
    from tentacle import env

    csv_path = out / "runs.csv" if (out / "runs.csv").is_file() else out / "runs.csv.gz"
    rows = read_csv(csv_path)
    scenes = out / "scenes" if (out / "scenes").is_dir() else SHARED_SCENES
    cert = set()
    for p in sorted(scenes.glob("*.yaml")):
        s = env.Scene.load(p)
        cert |= {(p.stem, t.name) for t in s.targets if t.witness is not None}
    for r in rows:
        r["certified"] = (r["scene"], r["target"]) in cert
        r["ok"] = bool(r["solved"])
    return rows


def _rate(g) -> str:
    if not g:
        return "–"
    k = sum(r["ok"] for r in g)
    lo, hi = wilson_interval(k, len(g))
    return f"{100 * k / len(g):.0f} [{100 * lo:.0f}–{100 * hi:.0f}]"


def _median(g, key) -> str:
    v = [float(r[key]) for r in g if r["ok"] and np.isfinite(r[key])]
    return f"{np.median(v):.3f}" if v else "–"


def _strict(g) -> str:
    """``k of n``: solved runs whose path passed the strict re-check (``?`` for rows of
    drivers before it existed)."""
    solved = [r for r in g if r["ok"]]
    if solved and "correct_strict" not in solved[0]:
        return "?"
    return f"{sum(bool(r['correct_strict']) for r in solved)} of {len(solved)}"


def main(argv) -> None:
    budgets = [Path(a) for a in argv]
    data = {b: [r for r in _rows(b) if r["certified"]] for b in budgets}
    allr = {b: _rows(b) for b in budgets}
    names = [b.name for b in budgets]
    for b in budgets:
        probs = {(r["scene"], r["target"]) for r in allr[b]}
        cert = {(r["scene"], r["target"]) for r in data[b]}
        print(f"{b.name}: {len(allr[b])} runs, {len(probs)} problems, {len(cert)} certified, "
              f"statuses " + ", ".join(f"{s} {sum(r['status'] == s for r in allr[b])}"
                                       for s in sorted({r['status'] for r in allr[b]})))
    print()
    planners = list(dict.fromkeys(r["planner"] for r in data[budgets[0]]))
    strategies = list(dict.fromkeys(r["strategy"] for r in data[budgets[0]]))
    print("| planner | strategy | " + " | ".join(f"success % [95 % CI] at {n}" for n in names)
          + " | " + " | ".join(f"no_goal at {n}" for n in names)
          + " | " + " | ".join(f"median time (s) at {n}" for n in names)
          + " | " + " | ".join(f"correct_strict of solved at {n}" for n in names) + " |")
    print("|---|---|" + "---:|" * (4 * len(names)))
    for p in planners:
        for s in strategies:
            gs = [[r for r in data[b] if r["planner"] == p and r["strategy"] == s] for b in budgets]
            print(f"| {p} | {s} | " + " | ".join(_rate(g) for g in gs) + " | "
                  + " | ".join(str(sum(r["status"] == "no_goal" for r in g)) for g in gs) + " | "
                  + " | ".join(_median(g, "total_time_s") for g in gs) + " | "
                  + " | ".join(_strict(g) for g in gs) + " |")
    for b in budgets:
        print(f"\nSuccess % [95 % CI] by strategy and family, all planners, {b.name}:\n")
        print("| strategy | " + " | ".join(FAMILIES) + " | all |")
        print("|---|" + "---:|" * (len(FAMILIES) + 1))
        for s in strategies:
            cells = [_rate([r for r in data[b] if r["strategy"] == s and r["family"] == f])
                     for f in FAMILIES]
            cells.append(_rate([r for r in data[b] if r["strategy"] == s]))
            print(f"| {s} | " + " | ".join(cells) + " |")
        print("\nBy planner and family (all strategies):\n")
        print("| planner | " + " | ".join(FAMILIES) + " | all |")
        print("|---|" + "---:|" * (len(FAMILIES) + 1))
        for p in planners:
            cells = [_rate([r for r in data[b] if r["planner"] == p and r["family"] == f])
                     for f in FAMILIES]
            cells.append(_rate([r for r in data[b] if r["planner"] == p]))
            print(f"| {p} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main(sys.argv[1:])
