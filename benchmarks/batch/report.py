"""Every output of a batch from its rows: CSV, OMPL logs and their database, summary, plots."""

from __future__ import annotations

import logging
import shutil
import subprocess
import sys
from pathlib import Path

from tentacle.benchmarks.batch import ompl_log, summary
from tentacle.benchmarks.batch.config import BenchConfig

log = logging.getLogger(__name__)


def statistics_script() -> list[str] | None:
    """The command of OMPL's ``ompl_benchmark_statistics`` (installed by the ompl package)."""
    exe = Path(sys.executable).with_name("ompl_benchmark_statistics")
    if exe.is_file():
        return [str(exe)]
    found = shutil.which("ompl_benchmark_statistics")
    if found:
        return [found]
    try:
        import importlib.util

        spec = importlib.util.find_spec("ompl")
    except (ImportError, ValueError):
        spec = None
    if spec and spec.origin:
        script = Path(spec.origin).with_name("ompl_benchmark_statistics.py")
        if script.is_file():
            return [sys.executable, str(script)]
    return None


def make_database(logs: list[Path], db: Path) -> Path:
    """Run OMPL's script on the logs, (re)creating the SQLite database ``db``.

    Raises
    ------
    RuntimeError
        If the script is not found or fails (its output is in the message).
    """
    cmd = statistics_script()
    if cmd is None:
        raise RuntimeError("ompl_benchmark_statistics not found (is the ompl package installed?)")
    proc = subprocess.run([*cmd, "-d", str(db), *map(str, logs)], capture_output=True,
                          text=True)
    if proc.returncode != 0:
        raise RuntimeError(f"ompl_benchmark_statistics failed: {proc.stderr.strip()[-500:]}")
    return db


def csv_name(config: BenchConfig) -> str:
    """``runs.csv``, or ``runs.csv.gz`` for an archived config."""
    return "runs.csv.gz" if config.archive else "runs.csv"


def write_reports(config: BenchConfig, rows: list[dict], out_dir, database: bool = True) -> list[Path]:
    """Write runs.csv (runs.csv.gz if archived), ompl/<experiment>.log, benchmark.db,
    summary.md and the plots.

    Returns
    -------
    list of Path, the files written.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    rows = list(rows)
    files = [summary.write_csv(rows, out / csv_name(config))]
    experiments = list(dict.fromkeys(r["experiment"] for r in rows))
    common = {}
    for p in config.planners:
        for s in config.strategies:
            params = "".join(f",{k}={v}" for k, v in p.params)
            common[f"geometric_{p.name}[{s}{params}]"] = (
                [f"strategy VARCHAR(32) = {s}"]
                + [f"{k} = {v}" for k, v in p.params]
                + [f"{k} = {v}" for k, v in config.settings])
    logs = []
    for exp in experiments:
        sub = [r for r in rows if r["experiment"] == exp]
        total = sum(r.get("run_wall_time_s") or 0.0 for r in sub
                    if isinstance(r.get("run_wall_time_s"), float)
                    and r["run_wall_time_s"] == r["run_wall_time_s"])
        families = sorted({r["family"] for r in sub})
        props = {"family": ("VARCHAR(64)", ",".join(families)),
                 "config": ("VARCHAR(128)", config.name),
                 "targets": ("VARCHAR(64)", str(config.targets)),
                 "repeats": ("INTEGER", str(config.repeats))}
        logs.append(ompl_log.write_log(
            out / "ompl" / f"{exp}.log", exp, sub, setup=config.text or config.name,
            seed=config.seed, time_limit_s=config.time_limit_s, total_time_s=total,
            planner_settings=common, properties=props))
    files += logs
    if database and logs:
        try:
            files.append(make_database(logs, out / "benchmark.db"))
        except RuntimeError as exc:
            log.warning("no database: %s", exc)
    planners = [p.name for p in config.planners]
    strategies = list(config.strategies)
    families = list(dict.fromkeys(s.family for s in config.scenes))
    certified = certified_problems(config, out)
    md = summary.markdown_summary(rows, f"Benchmark {config.name}", planners, strategies,
                                  families, certified=certified)
    solved_any = any(r.get("solved") for r in rows)
    if rows and not solved_any:
        md += "\nNothing solved: no run found a path, so there is no time plot.\n"
    (out / "summary.md").write_text(md)
    files.append(out / "summary.md")
    counted, _ = summary.split_certified(rows, certified)
    if counted:
        files.append(summary.plot_success(counted, out / "success.png", planners, strategies,
                                          families))
    if solved_any:
        files.append(summary.plot_times(counted or rows, out / "times.png", planners, strategies))
    else:
        log.warning("nothing solved: no time plot")
        (out / "times.png").unlink(missing_ok=True)
    return files


def certified_problems(config: BenchConfig, out: Path) -> set[tuple[str, str]]:
    """(scene key, target) problems whose scene stores a witness path for the target.

    Scenes are read from the batch's scene cache (``out/scenes``) or their own files; a
    scene that cannot be read counts as uncertified (with a warning).
    """
    from tentacle import env

    found = set()
    for spec in config.scenes:
        path = Path(spec.file) if spec.file is not None else config.scene_dir(out) / f"{spec.key}.yaml"
        try:
            scene = env.Scene.load(path)
        except env.SceneError as exc:
            log.warning("scene %s unreadable, its problems count as uncertified: %s",
                        spec.key, exc)
            continue
        found |= {(spec.key, t.name) for t in scene.targets if t.witness is not None}
    return found
