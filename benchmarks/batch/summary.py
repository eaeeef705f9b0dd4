"""Summaries of benchmark rows: the flat CSV, a Markdown table and matplotlib plots (issue 6, section 2).

The table has one line per planner x strategy x family: runs, success rate with its Wilson
95 % interval, median and 90th-percentile time to a solution (``total_time_s``: IK, goal
selection, planning, simplification and the dense re-check, over solved runs) and median
simplified path length. Success counts over certified problems (targets whose scene stores a
witness path, issue 12) when the certified set is given; uncertified problems are listed apart.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

from tentacle.benchmarks.batch.trial import COLUMNS


#: Columns of :data:`COLUMNS` that are not text, by type (the rest are text).
BOOL_COLUMNS = ("solved", "overran", "correct_strict")
INT_COLUMNS = ("scene_seed", "repeat", "seed", "ik_level", "path_states_raw", "path_states",
               "goals_offered", "goals_valid", "collision_checks", "state_checks",
               "motion_checks", "goal_samples")
FLOAT_SUFFIXES = ("_s", "_rad", "_m")


def write_csv(rows: list[dict], path) -> Path:
    """One flat row per run, columns :data:`benchmarks.batch.trial.COLUMNS` (units in names);
    gzip-compressed when ``path`` ends in ``.gz`` (the archived results keep ``runs.csv.gz``)."""
    import gzip
    import io

    path = Path(path)
    buf = io.StringIO(newline="")
    w = csv.DictWriter(buf, fieldnames=list(COLUMNS), extrasaction="ignore")
    w.writeheader()
    for r in rows:
        w.writerow({k: _csv_value(r.get(k)) for k in COLUMNS})
    data = buf.getvalue().encode()
    if path.suffix == ".gz":
        with gzip.GzipFile(path, "wb", compresslevel=9, mtime=0) as f:
            f.write(data)
    else:
        path.write_bytes(data)
    return path


def read_csv(path) -> list[dict]:
    """Rows of a ``runs.csv`` (or ``runs.csv.gz``) typed as the batch made them: booleans,
    integers (-1 when empty), floats (NaN when empty) and text."""
    import gzip

    path = Path(path)
    opener = gzip.open if path.suffix == ".gz" else open
    with opener(path, "rt", newline="") as f:
        return [_typed(r) for r in csv.DictReader(f)]


def _typed(r: dict) -> dict:
    out = {}
    for k, v in r.items():
        if k in BOOL_COLUMNS:
            out[k] = v == "True"
        elif k in INT_COLUMNS:
            out[k] = int(v) if v not in ("", None) else -1
        elif k.endswith(FLOAT_SUFFIXES):
            out[k] = float(v) if v not in ("", None) else float("nan")
        else:
            out[k] = v if v is not None else ""
    return out


def _csv_value(v):
    if isinstance(v, float):
        return "" if not math.isfinite(v) else f"{v:.6g}"
    return v


def _num(rows, key) -> np.ndarray:
    vals = [r.get(key) for r in rows]
    return np.array([v for v in vals if isinstance(v, (int, float)) and not isinstance(v, bool)
                     and math.isfinite(v)], float)


#: Normal quantile of the two-sided 95 % interval.
Z95 = 1.959963984540054


def wilson_interval(k: int, n: int, z: float = Z95) -> tuple[float, float]:
    """Wilson score interval of a success rate ``k / n`` (NaNs when ``n`` is 0)."""
    if n <= 0:
        return float("nan"), float("nan")
    p = k / n
    den = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / den
    half = z / den * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    # The bounds are exactly 0 and 1 at k = 0 and k = n; rounding must not move them.
    lo = 0.0 if k == 0 else max(0.0, centre - half)
    hi = 1.0 if k == n else min(1.0, centre + half)
    return lo, hi


def problem_key(row: dict) -> tuple[str, str]:
    """A planning problem: (scene, target)."""
    return str(row["scene"]), str(row["target"])


def group_stats(rows: list[dict]) -> dict:
    """Statistics of a group of runs: n, success rate and its Wilson 95 % interval, time
    median/p90 (solved), length median."""
    solved = [r for r in rows if r.get("solved")]
    lo, hi = wilson_interval(len(solved), len(rows))
    t = _num(solved, "total_time_s")
    solve_t = _num(solved, "planning_time_s")
    length = _num(solved, "path_length_rad")
    dur = _num(solved, "trajectory_blended_s")
    return {
        "n": len(rows),
        "solved": len(solved),
        "success": len(solved) / len(rows) if rows else float("nan"),
        "success_low": lo,
        "success_high": hi,
        "time_median_s": float(np.median(t)) if len(t) else float("nan"),
        "time_p90_s": float(np.percentile(t, 90)) if len(t) else float("nan"),
        "solve_median_s": float(np.median(solve_t)) if len(solve_t) else float("nan"),
        "correct_strict": sum(bool(r.get("correct_strict")) for r in solved),
        "overran": sum(bool(r.get("overran")) for r in rows),
        "length_median_rad": float(np.median(length)) if len(length) else float("nan"),
        "blended_median_s": float(np.median(dur)) if len(dur) else float("nan"),
        "failed": sum(r.get("status") in ("error", "crash", "killed") for r in rows),
    }


def _ordered(values, order=None):
    vals = list(dict.fromkeys(values))
    if order:
        vals.sort(key=lambda v: order.index(v) if v in order else len(order))
    return vals


def _fmt(x, spec):
    return "–" if not (isinstance(x, (int, float)) and math.isfinite(x)) else format(x, spec)


def _rate(st) -> str:
    """``45 % [38-52]``: the success rate and its Wilson 95 % interval, in percent."""
    if not st["n"]:
        return "–"
    return (f"{100 * st['success']:.0f} % [{100 * st['success_low']:.0f}–"
            f"{100 * st['success_high']:.0f}]")


def split_certified(rows: list[dict], certified) -> tuple[list[dict], list[dict]]:
    """Rows of certified problems and the others (all certified when ``certified`` is None)."""
    if certified is None:
        return list(rows), []
    yes = [r for r in rows if problem_key(r) in certified]
    return yes, [r for r in rows if problem_key(r) not in certified]


def markdown_summary(rows: list[dict], title: str, planners=None, strategies=None,
                     families=None, certified=None) -> str:
    """The Markdown summary: per-family tables, then overall per planner x strategy.

    ``certified``: set of (scene, target) problems with a witness path; success is counted
    over their runs and the other problems are listed apart. None counts every run.
    """
    all_rows = list(rows)
    rows, other = split_certified(all_rows, certified)
    planners = _ordered((r["planner"] for r in rows), planners)
    strategies = _ordered((r["strategy"] for r in rows), strategies)
    families = _ordered((r["family"] for r in rows), families)
    head = ("| planner | strategy | runs | success [95 % CI] | correct_strict | overran "
            "| median solve time (s) | median time (s) | p90 time (s) "
            "| median path length (rad) | median blended duration (s) | failed |\n"
            "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    problems = sorted({problem_key(r) for r in all_rows})
    n_cert = len({problem_key(r) for r in rows})
    cert_line = (f"{n_cert} of {len(problems)} problems (scene, target) are certified "
                 "(a witness path is stored); success is counted over their runs only, and "
                 "the uncertified ones are listed at the end." if certified is not None else
                 "Certification not known: success is counted over every run.")
    out = [f"# {title}", "", cert_line,
           "Success rates are followed by their Wilson 95 % interval in brackets.", "",
           f"{len(rows)} runs counted. Times are `total_time_s` (IK, goal selection, planning, "
           "simplification, re-check) over solved runs, *solve time* OMPL's solve alone (the "
           "time to the first solution when optimising planners stop at it); "
           "*correct_strict* counts solved paths that pass the independent re-check (FCL "
           "back-end, every 0.002 rad) and must equal the solved count; *overran* counts runs "
           "whose solve exceeded its budget by more than 5 % + 10 ms (never counted as solved); "
           "path length is the simplified "
           "joint-space length; blended duration is the driver's blended trajectory. "
           "*failed* counts runs that raised, crashed or were killed.", ""]

    def table(sub):
        lines = [head]
        for p in planners:
            for s in strategies:
                g = [r for r in sub if r["planner"] == p and r["strategy"] == s]
                if not g:
                    continue
                st = group_stats(g)
                lines.append(
                    f"| {p} | {s} | {st['n']} | {_rate(st)} "
                    f"| {st['correct_strict']} of {st['solved']} | {st['overran']} "
                    f"| {_fmt(st['solve_median_s'], '.3f')} "
                    f"| {_fmt(st['time_median_s'], '.3f')} | {_fmt(st['time_p90_s'], '.3f')} "
                    f"| {_fmt(st['length_median_rad'], '.2f')} "
                    f"| {_fmt(st['blended_median_s'], '.2f')} | {st['failed']} |")
        return lines

    for fam in families:
        out += [f"## {fam}", "", *table([r for r in rows if r["family"] == fam]), ""]
    out += ["## all families", "", *table(rows), ""]
    out += ["## success rate by strategy and family (all planners)", "",
            "| strategy | " + " | ".join(families) + " | all |",
            "|---|" + "---:|" * (len(families) + 1)]
    for s in strategies:
        cells = []
        for fam in families + [None]:
            g = [r for r in rows if r["strategy"] == s and (fam is None or r["family"] == fam)]
            cells.append(_rate(group_stats(g)) if g else "–")
        out.append(f"| {s} | " + " | ".join(cells) + " |")
    out.append("")
    if certified is not None:
        out += uncertified_section(other, problems, {problem_key(r) for r in rows})
    rows = all_rows
    statuses = _ordered(r["status"] for r in rows)
    out += ["## statuses", "", "| status | runs |", "|---|---:|"]
    out += [f"| {s} | {sum(r['status'] == s for r in rows)} |" for s in statuses]
    return "\n".join(out) + "\n"


def uncertified_section(other: list[dict], problems, counted) -> list[str]:
    """Markdown lines listing the uncertified problems with their runs (not counted above)."""
    missing = [p for p in problems if p not in counted]
    out = [f"## uncertified problems ({len(missing)}, not counted above)", ""]
    if not missing:
        return out + ["None: every problem has a witness path.", ""]
    out += ["| scene | target | runs | solved |", "|---|---|---:|---:|"]
    for scene, target in missing:
        g = [r for r in other if problem_key(r) == (scene, target)]
        out.append(f"| {scene} | {target} | {len(g)} | {sum(bool(r.get('solved')) for r in g)} |")
    return out + [""]


def plot_success(rows: list[dict], path, planners=None, strategies=None, families=None) -> Path:
    """Grouped bars: success rate per family and strategy (Wilson 95 % whiskers), one panel
    per planner."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    planners = _ordered((r["planner"] for r in rows), planners)
    strategies = _ordered((r["strategy"] for r in rows), strategies)
    families = _ordered((r["family"] for r in rows), families)
    fig, axes = plt.subplots(len(planners), 1, figsize=(10, 2.6 * len(planners)),
                             sharex=True, squeeze=False)
    w = 0.8 / len(strategies)
    x = np.arange(len(families))
    for ax, p in zip(axes[:, 0], planners):
        for i, s in enumerate(strategies):
            vals, err = [], [[], []]
            for f in families:
                g = [r for r in rows if r["planner"] == p and r["strategy"] == s and r["family"] == f]
                st = group_stats(g)
                v = 100 * st["success"] if g else 0.0
                vals.append(v)
                err[0].append(v - 100 * st["success_low"] if g else 0.0)
                err[1].append(100 * st["success_high"] - v if g else 0.0)
            ax.bar(x + (i - (len(strategies) - 1) / 2) * w, vals, w, label=s, yerr=err,
                   error_kw={"elinewidth": 0.6, "capsize": 1.5})
        ax.set_ylabel("success (%)")
        ax.set_ylim(0, 105)
        ax.set_title(p, fontsize=10)
        ax.grid(axis="y", alpha=0.3)
    axes[-1, 0].set_xticks(x, families)
    axes[0, 0].legend(ncol=len(strategies), fontsize=8, loc="lower center",
                      bbox_to_anchor=(0.5, 1.12))
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)


def plot_times(rows: list[dict], path, planners=None, strategies=None) -> Path:
    """Box plots of the time to a solution (solved runs, log scale) per strategy and planner."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    planners = _ordered((r["planner"] for r in rows), planners)
    strategies = _ordered((r["strategy"] for r in rows), strategies)
    fig, axes = plt.subplots(1, len(planners), figsize=(4.2 * len(planners), 4),
                             sharey=True, squeeze=False)
    for ax, p in zip(axes[0], planners):
        data = [_num([r for r in rows if r["planner"] == p and r["strategy"] == s
                      and r.get("solved")], "total_time_s") for s in strategies]
        ax.set_xticks(range(1, len(strategies) + 1), strategies, rotation=35, ha="right",
                      fontsize=8)
        if not any(len(d) for d in data):  # a log axis of no data cannot be drawn
            ax.text(0.5, 0.5, "nothing solved", ha="center", va="center",
                    transform=ax.transAxes)
            ax.set_xlim(0.5, len(strategies) + 0.5)
        else:
            data = [d if len(d) else np.array([np.nan]) for d in data]
            ax.boxplot(data, positions=range(1, len(strategies) + 1), whis=(10, 90),
                       showfliers=True, flierprops={"markersize": 2})
            ax.set_yscale("log")
        ax.set_title(p, fontsize=10)
        ax.grid(axis="y", alpha=0.3)
    axes[0, 0].set_ylabel("time to a solution, total_time_s (s)")
    fig.suptitle("time distributions of solved runs (whiskers p10-p90)", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)
