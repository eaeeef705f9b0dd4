"""Benchmark rows written as ``ompl::tools::Benchmark`` log files (issue 6, section 2).

The layout follows ``Benchmark::saveResultsToStream`` and is checked against the parser
of OMPL's own ``ompl_benchmark_statistics`` (``ompl/_benchmark_statistics.py``), which
turns the logs into the SQLite database Planner Arena reads. One log per experiment;
the planner of a block is ``geometric_<Planner>[<strategy>]``.
"""

from __future__ import annotations

import datetime as _dt
import math
import platform
import socket
from pathlib import Path

from tentacle.benchmarks.batch.trial import STATUSES

#: (property name as OMPL writes it, SQL type, row column). OMPL's own names first
#: ("time", "solved", "simplification time", "solution length", ...), so Planner Arena
#: plots them without configuration; the rest are this toolkit's measurements, units in
#: the names where OMPL's convention (seconds, radians here for lengths) is not enough.
RUN_PROPERTIES = (
    ("time", "REAL", "planning_time_s"),
    ("solved", "BOOLEAN", "solved"),
    ("status", "ENUM", "status"),
    ("correct solution strict", "BOOLEAN", "correct_strict"),
    ("overran", "BOOLEAN", "overran"),
    ("simplification time", "REAL", "simplification_time_s"),
    ("solution length", "REAL", "path_length_raw_rad"),
    ("simplified solution length", "REAL", "path_length_rad"),
    ("solution clearance", "REAL", "clearance_min_m"),
    ("solution states", "INTEGER", "path_states"),
    ("collision checks", "INTEGER", "collision_checks"),
    ("state checks", "INTEGER", "state_checks"),
    ("motion checks", "INTEGER", "motion_checks"),
    ("goal samples", "INTEGER", "goal_samples"),
    ("ik time", "REAL", "ik_time_s"),
    ("goal time", "REAL", "goal_time_s"),
    ("total time", "REAL", "total_time_s"),
    ("ik level", "INTEGER", "ik_level"),
    ("goals offered", "INTEGER", "goals_offered"),
    ("goals valid", "INTEGER", "goals_valid"),
    ("trajectory exact duration", "REAL", "trajectory_exact_s"),
    ("trajectory blended duration", "REAL", "trajectory_blended_s"),
    ("scene", "VARCHAR(128)", "scene"),
    ("target", "VARCHAR(128)", "target"),
    ("seed", "INTEGER", "seed"),
    ("repeat", "INTEGER", "repeat"),
)

#: Human-readable status names of the enum, in STATUSES order.
STATUS_TEXT = {
    "solved": "Exact solution", "invalid_start": "Invalid start", "no_goal": "No goal",
    "timeout": "Timeout", "invalid_path": "Invalid path", "error": "Error",
    "crash": "Crash", "killed": "Killed (hard timeout)",
    "overran": "Overran the time limit",
}


def ompl_version() -> str:
    try:
        from importlib.metadata import version

        return version("ompl")
    except Exception:  # noqa: BLE001 - a missing version is not worth failing for
        return "0.0.0"


def _cpuinfo() -> str:
    try:
        lines = Path("/proc/cpuinfo").read_text().splitlines()
    except OSError:
        return platform.processor() or platform.machine()
    models = [ln.split(":", 1)[1].strip() for ln in lines if ln.startswith("model name")]
    return f"{len(models)} x {models[0]}" if models else platform.machine()


def _value(v, sql_type: str) -> str:
    """One run value as the parser wants it: no '; ' inside, 'nan' for missing."""
    if sql_type == "ENUM":
        return str(STATUSES.index(v)) if v in STATUSES else "nan"
    if sql_type == "BOOLEAN":
        return "1" if v else "0"
    if v is None:
        return "nan"
    if isinstance(v, float):
        return "nan" if not math.isfinite(v) else repr(v)
    if sql_type == "INTEGER":
        return "nan" if (isinstance(v, int) and v < 0) else str(int(v))
    return str(v).replace(";", ",").replace("\n", " ") or "nan"


def write_log(path, experiment: str, rows: list[dict], setup: str, seed: int,
              time_limit_s: float, total_time_s: float, planner_settings: dict[str, list],
              properties: dict[str, tuple[str, str]] | None = None,
              date: _dt.datetime | None = None) -> Path:
    """Write one OMPL benchmark log.

    Parameters
    ----------
    path : path of the ``.log`` file
    experiment : str, the experiment name (no newline)
    rows : list of dict, the runs of this experiment (any planners)
    setup : str, free text of the experiment setup (the config)
    seed : int, master seed
    time_limit_s : float, seconds per run
    total_time_s : float, seconds spent collecting the data
    planner_settings : dict label -> list of "name = value" lines (common properties)
    properties : dict name -> (SQL type, value), experiment properties
    date : datetime of the start, default now

    Returns
    -------
    Path of the file written.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    labels = sorted({r["label"] for r in rows})
    by_label = {lab: [r for r in rows if r["label"] == lab] for lab in labels}
    run_count = max((len(v) for v in by_label.values()), default=0)
    date = date or _dt.datetime.now()
    props = properties or {}
    out = [f"OMPL version {ompl_version()}", f"Experiment {experiment}",
           f"{len(props)} experiment properties"]
    out += [f"{k} {t} = {v}" for k, (t, v) in props.items()]
    out += [f"Running on {socket.gethostname()}",
            f"Starting at {date.strftime('%Y-%m-%d %H:%M:%S')}",
            "<<<|", setup.rstrip("\n"), "|>>>", "<<<|", _cpuinfo(), "|>>>",
            f"{seed} is the random seed",
            f"{time_limit_s!r} seconds per run",
            "0 MB per run",  # no memory limit is enforced
            f"{run_count} runs per planner",
            f"{total_time_s!r} seconds spent to collect the data",
            "1 enum type",
            "status|" + "|".join(STATUS_TEXT[s] for s in STATUSES),
            f"{len(labels)} planners"]
    for lab in labels:
        common = planner_settings.get(lab, [])
        out += [lab, f"{len(common)} common properties", *common,
                f"{len(RUN_PROPERTIES)} properties for each run"]
        out += [f"{name} {t}" for name, t, _ in RUN_PROPERTIES]
        runs = by_label[lab]
        out.append(f"{len(runs)} runs")
        for r in runs:
            out.append("".join(_value(r.get(col), t) + "; " for _, t, col in RUN_PROPERTIES))
        out.append(".")
    path.write_text("\n".join(out) + "\n")
    return path
