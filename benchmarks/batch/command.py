"""The ``tentacle bench`` command's arguments and body, here so that ``python -m benchmarks.batch``
runs the same thing without importing the CLI (issue 6)."""

from __future__ import annotations

import sys

# Sane upper bounds of the options (the config's own are in benchmarks.batch.config).
MAX_TIME_LIMIT_S = 3600.0
MAX_WORKERS = 256

DESCRIPTION = (
    "Run every (scene, target, planner, strategy, repeat) of a benchmark "
    "config on a local process pool or a Dask cluster. Finished runs are appended to "
    "OUT/runs.jsonl as they complete and skipped when the command is run again; then "
    "OUT gets runs.csv, OMPL benchmark logs (ompl/*.log), their SQLite database "
    "(benchmark.db, by OMPL's ompl_benchmark_statistics), summary.md and PNG plots.")


def add_arguments(p) -> None:
    """The command line of ``tentacle bench`` on the argparse parser ``p``."""
    p.add_argument("config", help="benchmark config YAML (see benchmarks/configs/)")
    p.add_argument("-o", "--out", help="output directory (default: the config's output, "
                   "else bench-NAME)")
    p.add_argument("-j", "--workers", type=int, default=None,
                   help="local worker processes (default: every core)")
    p.add_argument("--scheduler", metavar="tcp://HOST:8786",
                   help="run on this Dask distributed scheduler instead of the local pool")
    p.add_argument("--time-limit", type=float, metavar="S", help="override time_limit_s")
    p.add_argument("--repeats", type=int, help="override repeats")
    p.add_argument("--seeds", type=int, metavar="N",
                   help="use only the first N seeds of each family (a quick look)")
    p.add_argument("--report-only", action="store_true",
                   help="do not run anything; rebuild the outputs from OUT/runs.jsonl")
    again = p.add_mutually_exclusive_group()
    again.add_argument("--resume", action="store_true",
                       help="OUT holds another configuration's runs: keep them and add "
                       "this one's (this configuration's own runs are always resumed)")
    again.add_argument("--force", action="store_true",
                       help="OUT holds another configuration's runs: delete every run and "
                       "report in OUT first (its scenes are kept)")
    p.add_argument("--no-db", action="store_true",
                   help="do not run ompl_benchmark_statistics on the logs")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def _check_arguments(args) -> None:
    """Every option in range before the config is read or anything runs."""
    import math
    from pathlib import Path

    from tentacle.benchmarks.batch.config import MAX_REPEATS, ConfigError

    if args.time_limit is not None and not (math.isfinite(args.time_limit) and 0 < args.time_limit <= MAX_TIME_LIMIT_S):
        raise ConfigError(f"--time-limit must be in (0, {MAX_TIME_LIMIT_S:g}] s, got {args.time_limit}")
    for name, hi in (("repeats", MAX_REPEATS), ("seeds", MAX_REPEATS), ("workers", MAX_WORKERS)):
        v = getattr(args, name)
        if v is not None and not 1 <= v <= hi:
            raise ConfigError(f"--{name} must be in 1..{hi}, got {v}")
    if args.out is not None:
        out = Path(args.out)
        if out.exists() and not out.is_dir():
            raise ConfigError(f"--out {args.out!r} exists and is not a folder")
        if not out.exists() and not out.resolve().parent.is_dir():
            raise ConfigError(f"--out {args.out!r}: its parent folder does not exist")


def _overridden(config, args):
    import dataclasses

    changes = {}
    if args.time_limit is not None:
        changes["time_limit_s"] = float(args.time_limit)
    if args.repeats is not None:
        changes["repeats"] = args.repeats
    if args.seeds is not None:
        keep = {}
        for s in config.scenes:
            keep.setdefault(s.family, [])
            if s.file is not None or len(keep[s.family]) < args.seeds:
                keep[s.family].append(s)
        changes["scenes"] = tuple(s for v in keep.values() for s in v)
    return dataclasses.replace(config, **changes) if changes else config


def run(args) -> int:
    from pathlib import Path

    from tentacle.benchmarks.batch import load_config, run_batch

    _check_arguments(args)
    config = _overridden(load_config(args.config), args)
    out = Path(args.out or config.output or f"bench-{config.name}")
    if args.report_only:
        rows = _reported_rows(config, out)
    else:
        bar = None
        solved = 0

        def on_start(total, todo):
            nonlocal bar
            print(f"tentacle bench: {config.name}: {total} runs, {total - todo} already done, "
                  f"{todo} to run -> {out}", file=sys.stderr)
            if not args.no_progress and todo:
                from tqdm import tqdm

                bar = tqdm(total=todo, unit="run", dynamic_ncols=True, smoothing=0.05)

        def progress(row):
            nonlocal solved
            solved += bool(row["solved"])
            if bar is not None:
                bar.update(1)
                bar.set_postfix(solved=solved, refresh=False)

        try:
            existing = "resume" if args.resume else "force" if args.force else "refuse"
            outcome = run_batch(config, out, workers=args.workers, scheduler=args.scheduler,
                                progress=progress, on_start=on_start, existing=existing)
        finally:
            if bar is not None:
                bar.close()
        rows = list(outcome.rows)
        print(f"tentacle bench: ran {outcome.executed} runs in {outcome.wall_time_s:.0f} s "
              f"({solved} solved, {outcome.failed} failed: error/crash/killed); "
              f"{outcome.skipped} resumed", file=sys.stderr)
    from tentacle.benchmarks.batch.report import write_reports

    files = write_reports(config, rows, out, database=not args.no_db)
    for f in files:
        print(f)
    return 0


def _reported_rows(config, out) -> list[dict]:
    """This configuration's finished rows in ``out`` (from runs.jsonl, else runs.csv or
    runs.csv.gz); ``BenchError`` when there are none. Nothing is written: missing scenes
    are generated in memory only."""
    from pathlib import Path

    from tentacle.benchmarks.batch.config import BenchError
    from tentacle.benchmarks.batch.runner import RUNS_FILE, RunStore, expand, scene_dicts
    from tentacle.benchmarks.batch.summary import read_csv

    out = Path(out)
    sources = [out / RUNS_FILE, out / "runs.csv", out / "runs.csv.gz"]
    source = next((p for p in sources if p.is_file()), None)
    if source is None:
        raise BenchError(f"--report-only: {out} holds no runs (no {', '.join(p.name for p in sources)})")
    if source.name == RUNS_FILE:
        done = RunStore(out).load()
    else:
        done = {r["run_id"]: r for r in read_csv(source)}
    runs = expand(config, scene_dicts(config, out, save=False))
    rows = [done[r.run_id] for r in runs if r.run_id in done]
    if not rows and source.name != RUNS_FILE:
        rows = _matched_by_identity(runs, done.values(), source)
    if not rows:
        raise BenchError(f"--report-only: none of the {len(done)} runs in {source} is a "
                         f"run of {config.name} as configured ({len(runs)} runs)")
    print(f"tentacle bench: {len(rows)} of {len(runs)} runs found in {source}")
    return rows


def _identity(experiment, scene, target, label, repeat, time_limit_s) -> tuple:
    return (str(experiment), str(scene), str(target), str(label), int(repeat),
            round(float(time_limit_s), 9))


def _matched_by_identity(runs, rows, source) -> list[dict]:
    """Rows of a kept CSV written by an earlier driver version (other run ids), matched to
    the runs by what the CSV records of them: experiment, scene, target, label, repeat and
    time limit."""
    import logging

    by_id = {_identity(r["experiment"], r["scene"], r["target"], r["label"], r["repeat"],
                       r["time_limit_s"]): r for r in rows}
    found = [by_id[k] for k in (_identity(r.experiment, r.scene, r.target, r.label, r.repeat,
                                          r.time_limit_s) for r in runs) if k in by_id]
    if found:
        logging.getLogger(__name__).warning(
            "%s: rows of an earlier driver version, matched to %d runs by scene, target, "
            "planner, strategy, repeat and time limit", source, len(found))
    return found


def main(argv: list[str] | None = None) -> int:
    """``python -m benchmarks.batch``: the same command line and exit codes as ``tentacle bench``."""
    from tentacle.core.cli import ArgumentParser, run_command

    p = ArgumentParser(prog="python -m benchmarks.batch", description=DESCRIPTION)
    p.add_argument("-v", "--verbose", action="store_true", help="log at INFO level")
    add_arguments(p)
    try:
        args = p.parse_args(argv)
    except SystemExit as exc:  # --help (0) or a usage error (1)
        return int(exc.code or 0)
    return run_command(p.prog, run, args, verbose=args.verbose)
