"""The batch benchmark end to end: local pool, Dask LocalCluster, OMPL's database, resume, faults."""

from __future__ import annotations

import csv
import json
import os
import sqlite3
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from tentacle.benchmarks.batch import ConfigError, load_config, parse_config, run_batch
from tentacle.benchmarks.batch.report import statistics_script, write_reports

TINY = {
    "name": "tiny",
    "seed": 3,
    "time_limit_s": 0.1,
    "targets": "first",
    "scenes": {"families": ["occluded", "pipes"], "seeds": [0]},
    "planners": ["RRTConnect", {"name": "PRM", "params": {"max_nearest_neighbors": 8}}],
    "strategies": ["nearest", "all-ranges"],
    "settings": {"stop_at_first_solution": True, "simplify_time_s": 0.02},
    "clearance_samples": 2,
    "timeout": {"factor": 2, "slack_s": 25},
}
N_TINY = 2 * 2 * 2  # scenes x planners x strategies


def tiny(tmp_path, **changes):
    data = json.loads(json.dumps(TINY))
    data.update(changes)
    path = tmp_path / "tiny.yaml"
    path.write_text(yaml.safe_dump(data))
    return load_config(path)


@pytest.fixture(scope="module")
def local_batch(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("local")
    config = tiny(tmp)
    out = tmp / "out"
    outcome = run_batch(config, out, workers=2)
    files = write_reports(config, outcome.rows, out)
    return config, out, outcome, files


def test_local_pool_runs_every_run_and_writes_every_output(local_batch):
    config, out, outcome, files = local_batch
    assert outcome.total == outcome.executed == N_TINY and outcome.skipped == 0
    assert outcome.failed == 0
    for name in ("runs.csv", "summary.md", "success.png", "times.png", "benchmark.db"):
        assert (out / name).is_file(), name
    rows = list(csv.DictReader(open(out / "runs.csv")))
    assert len(rows) == N_TINY
    assert {r["strategy"] for r in rows} == {"nearest", "all-ranges"}
    assert any(r["solved"] == "True" for r in rows)
    for r in rows:
        assert r["status"] in ("solved", "no_goal", "timeout", "invalid_path", "overran")
        # an overrun is never counted as solved
        assert not (r["overran"] == "True" and r["solved"] == "True")
        # every solved path passes the independent FCL re-check (issue 24.2)
        assert r["correct_strict"] == r["solved"], r["strict_reason"]
        if r["solved"] == "True":
            assert float(r["trajectory_exact_s"]) >= float(r["trajectory_blended_s"]) > 0
            assert float(r["clearance_min_m"]) >= 0
            assert float(r["path_length_rad"]) <= float(r["path_length_raw_rad"]) + 1e-9
    md = (out / "summary.md").read_text()
    assert "| RRTConnect | all-ranges |" in md and "## occluded" in md
    # The generated scenes are certified, so every problem counts.
    assert "2 of 2 problems (scene, target) are certified" in md


def test_runs_are_reproducible_from_their_seeds(local_batch, tmp_path):
    config, out, outcome, _ = local_batch
    from tentacle.benchmarks.batch.runner import expand, scene_dicts

    again = expand(config, scene_dicts(config, tmp_path))
    assert [r.run_id for r in again] == [r["run_id"] for r in outcome.rows]
    assert [r.seed for r in again] == [r["seed"] for r in outcome.rows]
    assert len({r.seed for r in again}) == len(again)


def test_ompl_script_ingests_the_logs(local_batch, tmp_path):
    """OMPL's own ompl_benchmark_statistics turns the logs into the Planner Arena database."""
    import subprocess

    config, out, outcome, _ = local_batch
    cmd = statistics_script()
    assert cmd is not None, "ompl_benchmark_statistics is installed by the ompl package"
    logs = sorted((out / "ompl").glob("*.log"))
    assert [p.stem for p in logs] == ["tiny-occluded", "tiny-pipes"]
    db = tmp_path / "b.db"
    subprocess.run([*cmd, "-d", str(db), *map(str, logs)], check=True, capture_output=True)
    con = sqlite3.connect(db)
    exps = con.execute("SELECT name, runcount, timelimit, seed, version, family "
                       "FROM experiments ORDER BY name").fetchall()
    assert exps == [("tiny-occluded", 1, 0.1, "3", "OMPL " + _ompl_version(), "occluded"),
                    ("tiny-pipes", 1, 0.1, "3", "OMPL " + _ompl_version(), "pipes")]
    names = {n for (n,) in con.execute("SELECT name FROM plannerConfigs")}
    assert names == {"geometric_RRTConnect[nearest]", "geometric_RRTConnect[all-ranges]",
                     "geometric_PRM[nearest,max_nearest_neighbors=8]",
                     "geometric_PRM[all-ranges,max_nearest_neighbors=8]"}
    cols = {c[1] for c in con.execute("PRAGMA table_info(runs)")}
    for c in ("time", "solved", "status", "simplification_time", "solution_length",
              "simplified_solution_length", "solution_clearance", "collision_checks",
              "ik_time", "goal_time", "goals_offered", "goals_valid", "ik_level",
              "trajectory_exact_duration", "trajectory_blended_duration", "scene", "target"):
        assert c in cols, c
    assert con.execute("SELECT COUNT(*) FROM runs").fetchone()[0] == N_TINY
    n_solved = sum(bool(r["solved"]) for r in outcome.rows)
    assert con.execute("SELECT SUM(solved) FROM runs").fetchone()[0] == n_solved
    enum = [d for (d,) in con.execute("SELECT description FROM enums WHERE name='status' "
                                      "ORDER BY value")]
    assert enum[0] == "Exact solution" and "Crash" in enum
    # the views Planner Arena reads were computed
    assert con.execute("SELECT COUNT(*) FROM bestPlannerConfigs").fetchone()[0] >= 1


def _ompl_version():
    from importlib.metadata import version

    return version("ompl")


def test_resume_skips_finished_runs(local_batch, tmp_path):
    import shutil

    config, out, outcome, _ = local_batch
    copy = tmp_path / "copy"
    shutil.copytree(out, copy)
    lines = (copy / "runs.jsonl").read_text().splitlines()
    # keep 5 rows and a torn sixth, as after a kill in the middle of a write
    (copy / "runs.jsonl").write_text("\n".join(lines[:5]) + "\n" + lines[5][:20])
    again = run_batch(config, copy, workers=1)
    assert again.skipped == 5 and again.executed == N_TINY - 5
    assert [r["run_id"] for r in again.rows] == [r["run_id"] for r in outcome.rows]
    done = run_batch(config, copy, workers=1)
    assert done.executed == 0 and done.skipped == N_TINY


def test_failing_runs_are_recorded_and_the_batch_goes_on(tmp_path, monkeypatch):
    """A crashed worker, a hung one and a run that raises each become a row."""
    # RRTConnect[nearest] segfaults its worker; PRM[nearest] hangs past the hard timeout;
    # PRM gets a parameter it does not have (every PRM run raises).
    monkeypatch.setenv("TENTACLE_BENCH_FAULT", "crash:RRTConnect[nearest]")
    config = tiny(tmp_path, scenes={"families": ["occluded"], "seeds": [0]},
                  planners=["RRTConnect", {"name": "PRM", "params": {"no_such_param": 1}}],
                  timeout={"factor": 1, "slack_s": 15})
    outcome = run_batch(config, tmp_path / "out", workers=1)
    by = {r["label"]: r for r in outcome.rows}
    assert len(by) == 4 and outcome.failed == 3
    crash = by["geometric_RRTConnect[nearest]"]
    assert crash["status"] == "crash" and "signal 11" in crash["reason"]
    assert by["geometric_RRTConnect[all-ranges]"]["status"] in ("solved", "timeout", "no_goal")
    err = by["geometric_PRM[nearest,no_such_param=1]"]
    assert err["status"] == "error" and "no_such_param" in err["reason"]
    # a hang is killed at the hard timeout
    monkeypatch.setenv("TENTACLE_BENCH_FAULT", "hang:RRTConnect[all-ranges]")
    config2 = tiny(tmp_path, seed=4, scenes={"families": ["occluded"], "seeds": [0]},
                   planners=["RRTConnect"], timeout={"factor": 1, "slack_s": 15})
    outcome2 = run_batch(config2, tmp_path / "out2", workers=1)
    by2 = {r["label"]: r for r in outcome2.rows}
    killed = by2["geometric_RRTConnect[all-ranges]"]
    assert killed["status"] == "killed" and "hard timeout" in killed["reason"]
    assert by2["geometric_RRTConnect[nearest]"]["status"] in ("solved", "timeout", "no_goal")
    # failures are in the OMPL log as unsolved runs with their status
    write_reports(config, outcome.rows, tmp_path / "out")
    con = sqlite3.connect(tmp_path / "out" / "benchmark.db")
    statuses = {s for (s,) in con.execute("SELECT status FROM runs")}
    assert {6, 5} <= statuses  # crash, error in the STATUSES enum


def test_dask_local_cluster(tmp_path):
    import distributed

    config = tiny(tmp_path, scenes={"families": ["occluded"], "seeds": [0, 1]},
                  planners=["RRTConnect"])
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None, silence_logs=50) as cluster:
        outcome = run_batch(config, tmp_path / "out", scheduler=cluster.scheduler_address)
    assert outcome.executed == outcome.total == 4 and outcome.failed == 0
    workers = {r["worker"] for r in outcome.rows}
    assert all(w for w in workers)
    files = write_reports(config, outcome.rows, tmp_path / "out")
    assert (tmp_path / "out" / "benchmark.db") in files


def test_cli_runs_a_config_and_rejects_a_bad_one(tmp_path, capsys):
    from tentacle.cli import main

    data = dict(TINY, scenes={"families": ["occluded"], "seeds": [0]}, planners=["RRTConnect"],
                strategies=["all-ranges"])
    cfg = tmp_path / "c.yaml"
    cfg.write_text(yaml.safe_dump(data))
    assert main(["bench", str(cfg), "-o", str(tmp_path / "o"), "--no-progress", "-j", "1"]) == 0
    assert (tmp_path / "o" / "summary.md").is_file()
    assert main(["bench", str(cfg), "-o", str(tmp_path / "o"), "--report-only", "--no-db"]) == 0
    assert "1 of 1 runs" in capsys.readouterr().out
    cfg.write_text(yaml.safe_dump(dict(data, strategies=["nearest", "closest"])))
    assert main(["bench", str(cfg), "-o", str(tmp_path / "o")]) == 1
    assert "strategies[1]" in capsys.readouterr().err


@pytest.mark.parametrize("change, key", [
    ({"planners": ["RRTConnect", "RRTSpeedy"]}, "planners[1].name"),
    ({"planners": [{"name": "PRM", "parms": {}}]}, "planners[0].parms"),
    ({"planners": [{"name": "PRM", "params": {"k": [1]}}]}, "planners[0].params.k"),
    ({"strategies": ["nearest", "closest"]}, "strategies[1]"),
    ({"scenes": {"families": ["shelf", "kitchen"]}}, "scenes.families[1]"),
    ({"scenes": {"families": ["shelf"], "seeds": [0, -1]}}, "scenes.seeds[1]"),
    ({"scenes": {"families": ["shelf"], "seeds": {"begin": 0}}}, "scenes.seeds.begin"),
    ({"scenes": {"families": ["shelf"], "params": {"pipes": {}}}}, "scenes.params.pipes"),
    ({"scenes": {"files": ["missing.yaml"]}}, "scenes.files[0]"),
    ({"scenes": {"famlies": ["shelf"]}}, "scenes.famlies"),
    ({"time_limit_s": 0}, "time_limit_s"),
    ({"time_limit_s": "fast"}, "time_limit_s"),
    ({"repeats": 0}, "repeats"),
    ({"seed": 1.5}, "seed"),
    ({"targets": "some"}, "targets"),
    ({"settings": {"simplfy": True}}, "settings.simplfy"),
    ({"settings": {"time_limit_s": 1}}, "settings.time_limit_s"),
    ({"settings": {"range_batch": 0}}, "settings"),
    ({"timeout": {"factor": 0.5}}, "timeout.factor"),
    ({"experiment_per": "scene"}, "experiment_per"),
    ({"model": "spheres"}, "model"),
    ({"colour": "red"}, "colour"),
    ({"archive": "yes"}, "archive"),
    ({"scene_cache": 3}, "scene_cache"),
])
def test_bad_config_entries_name_the_key(change, key):
    data = dict(TINY, **change)
    with pytest.raises(ConfigError) as exc:
        parse_config(data, source="bad.yaml")
    assert f"bad.yaml: {key}:" in str(exc.value)


def test_missing_required_keys_and_bad_yaml(tmp_path):
    for k in ("scenes", "planners", "strategies"):
        data = {kk: v for kk, v in TINY.items() if kk != k}
        with pytest.raises(ConfigError, match=f"{k}: missing"):
            parse_config(data)
    p = tmp_path / "x.yaml"
    p.write_text("planners: [RRTConnect\n")
    with pytest.raises(ConfigError, match="not valid YAML"):
        load_config(p)
    with pytest.raises(ConfigError, match="cannot read"):
        load_config(tmp_path / "nope.yaml")


def test_shipped_configs_parse():
    from pathlib import Path

    root = Path(__file__).resolve().parents[2] / "benchmarks" / "configs"
    from tentacle import planner

    head = load_config(root / "headline.yaml")
    # every registered strategy, "approach" included once it is registered
    assert len(head.scenes) == 100 and head.strategies == tuple(planner.STRATEGIES)
    assert head.archive and head.scene_cache == "benchmarks/results/headline-scenes"
    # the one kept set of scenes holds every scene of the headline
    kept = {p.stem for p in (root.parent / "results" / "headline-scenes").glob("*.yaml")}
    assert kept == {s.key for s in head.scenes}
    assert {p.name for p in head.planners} >= {"RRTConnect", "BITstar", "PRM"}
    load_config(root / "smoke.yaml")


# ---------------------------------------------------------------------------------------
# Summary and report: Wilson intervals, certified problems, nothing solved (issue 12, 16)
# ---------------------------------------------------------------------------------------

def _row(scene, target, solved, planner="RRTConnect", strategy="nearest", family="pipes"):
    return {"experiment": f"x-{family}", "family": family, "scene": scene, "target": target,
            "planner": planner, "strategy": strategy, "solved": solved,
            "status": "solved" if solved else "timeout",
            "total_time_s": 0.2 if solved else float("nan"), "path_length_rad": 1.0,
            "trajectory_blended_s": 2.0}


def test_wilson_interval_against_reference_values():
    from tentacle.benchmarks.batch.summary import wilson_interval

    # Reference values (Wilson 1927; e.g. statsmodels proportion_confint(method="wilson")).
    lo, hi = wilson_interval(8, 10)
    assert abs(lo - 0.4901625) < 1e-6 and abs(hi - 0.9433178) < 1e-6
    lo, hi = wilson_interval(0, 20)
    assert lo == 0.0 and abs(hi - 0.1611251) < 1e-6
    lo, hi = wilson_interval(20, 20)
    assert abs(lo - 0.8388749) < 1e-6 and hi == 1.0
    assert all(x != x for x in wilson_interval(0, 0))


def test_wilson_interval_covers_its_rate():
    from hypothesis import given, strategies as st

    from tentacle.benchmarks.batch.summary import wilson_interval

    @given(st.integers(1, 5000), st.data())
    def check(n, data):
        k = data.draw(st.integers(0, n))
        lo, hi = wilson_interval(k, n)
        assert 0.0 <= lo <= k / n <= hi <= 1.0
        # Symmetry: failures mirror successes.
        lo2, hi2 = wilson_interval(n - k, n)
        assert abs(lo - (1 - hi2)) < 1e-12 and abs(hi - (1 - lo2)) < 1e-12

    check()


def test_summary_counts_certified_problems_only():
    from tentacle.benchmarks.batch.summary import markdown_summary

    rows = ([_row("pipes-00", "a", True)] * 3 + [_row("pipes-00", "a", False)]
            + [_row("pipes-00", "b", False)] * 4)
    md = markdown_summary(rows, "t", certified={("pipes-00", "a")})
    assert "1 of 2 problems (scene, target) are certified" in md
    # 3 of the 4 certified runs: 75 %, Wilson [30-95].
    assert "| RRTConnect | nearest | 4 | 75 % [30–95] |" in md
    assert "## uncertified problems (1, not counted above)" in md
    assert "| pipes-00 | b | 4 | 0 |" in md
    everything = markdown_summary(rows, "t")
    assert "| RRTConnect | nearest | 8 | 38 % [14–69] |" in everything


def test_report_with_nothing_solved(local_batch, tmp_path):
    """No solved run: summary says so, no time plot, no crash (issue 16)."""
    import shutil

    config, out, outcome, _ = local_batch
    rows = [dict(r, solved=False, status="timeout") for r in outcome.rows]
    o = tmp_path / "o"
    shutil.copytree(out / "scenes", o / "scenes")
    files = write_reports(config, rows, o, database=False)
    md = (o / "summary.md").read_text()
    assert "Nothing solved" in md and "| RRTConnect | nearest | 2 | 0 % [0–66] |" in md
    assert not (o / "times.png").exists() and (o / "success.png") in files


def test_time_plot_with_a_planner_that_solved_nothing(tmp_path):
    from tentacle.benchmarks.batch.summary import plot_times

    rows = [_row("s", "t", True, "RRTConnect"), _row("s", "t", False, "PRM")]
    path = plot_times(rows, tmp_path / "t.png", ["RRTConnect", "PRM"], ["nearest"])
    assert path.stat().st_size > 1000


# ---------------------------------------------------------------------------------------
# Planner Arena (issue 24.3): the schema it reads, and the package itself when installed
# ---------------------------------------------------------------------------------------

def _expected_configs(config) -> set[str]:
    return {f"{p.name}[{s}" + "".join(f",{k}={v}" for k, v in p.params) + "]"
            for p in config.planners for s in config.strategies}


def test_database_has_the_schema_planner_arena_reads(local_batch):
    """What plannerarena.database.load_database needs, checked without the package: its
    tables and columns, every strategy a planner configuration, every family an experiment."""
    config, out, outcome, _ = local_batch
    con = sqlite3.connect(out / "benchmark.db")
    tables = {n for (n,) in con.execute("SELECT name FROM sqlite_master WHERE type='table'")}
    assert {"experiments", "plannerConfigs", "enums", "runs", "progress"} <= tables
    exp_cols = [c[1] for c in con.execute("PRAGMA table_info(experiments)")]
    # load_database drops these by name and takes the columns after the twelfth as the
    # experiments' parameters (the family is how its plots split the data)
    assert exp_cols[:12] == ["id", "name", "totaltime", "timelimit", "memorylimit", "runcount",
                             "version", "hostname", "cpuinfo", "date", "seed", "setup"]
    assert "family" in exp_cols[12:]
    assert [c[1] for c in con.execute("PRAGMA table_info(plannerConfigs)")] == ["id", "name", "settings"]
    assert [c[1] for c in con.execute("PRAGMA table_info(runs)")][:3] == ["id", "experimentid", "plannerid"]
    names = {n.removeprefix("geometric_") for (n,) in con.execute("SELECT name FROM plannerConfigs")}
    assert names == _expected_configs(config)
    experiments = {n for (n,) in con.execute("SELECT name FROM experiments")}
    assert experiments == {f"{config.name}-{s.family}" for s in config.scenes}
    runs_cols = {c[1] for c in con.execute("PRAGMA table_info(runs)")}
    assert {"correct_solution_strict", "overran", "state_checks", "motion_checks"} <= runs_cols
    n_strict = sum(bool(r["correct_strict"]) for r in outcome.rows)
    assert con.execute("SELECT SUM(correct_solution_strict) FROM runs").fetchone()[0] == n_strict


#: What the test asks of ``plannerarena.database.load_database``, run in the interpreter
#: that has the package (its own venv: it pins its own dependencies).
_ARENA_PROBE = """
import json, sys
from plannerarena.database import load_database
data = load_database(sys.argv[1])
print(json.dumps({
    "problem_names": sorted(data["problem_names"]),
    "planners": sorted(set(data["planner_configs"]["planner"].cast(str).to_list())),
    "runs": data["runs"].height,
    "attributes": list(data["attributes"]),
    "parameters": list(data["parameters"]),
}))
"""


def _arena_python() -> str:
    """The interpreter with plannerarena: ``TENTACLE_ARENA_PYTHON`` (``make test`` sets it to
    its ``.venv-arena``: there the test must run, never skip), else this one if it has the
    package, else the test is skipped (a plain ``pytest`` without the arena venv)."""
    arena = os.environ.get("TENTACLE_ARENA_PYTHON")
    if arena:
        assert Path(arena).is_file(), f"TENTACLE_ARENA_PYTHON={arena} does not exist"
        return arena
    pytest.importorskip("plannerarena.database")  # optional: its own venv
    return sys.executable


def test_planner_arena_loads_a_fresh_database(local_batch):
    config, out, outcome, _ = local_batch
    r = subprocess.run([_arena_python(), "-c", _ARENA_PROBE, str(out / "benchmark.db")],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    data = json.loads(r.stdout.strip().splitlines()[-1])
    assert data["problem_names"] == sorted({f"{config.name}-{s.family}" for s in config.scenes})
    assert set(data["planners"]) == _expected_configs(config)
    assert data["runs"] == N_TINY
    assert "correct solution strict" in data["attributes"] and "family" in data["parameters"]


# ---------------------------------------------------------------------------------------
# Papercuts (issue 24.5)
# ---------------------------------------------------------------------------------------

def _cli(args, capsys):
    from tentacle.cli import main

    code = main(["bench", *map(str, args)])
    return code, capsys.readouterr()


def test_an_unreachable_scheduler_fails_at_once_and_writes_nothing(tmp_path, capsys):
    cfg = tmp_path / "c.yaml"
    cfg.write_text(yaml.safe_dump(TINY))
    out = tmp_path / "out"
    code, cap = _cli([cfg, "-o", out, "--scheduler", "tcp://127.0.0.1:9", "--no-progress"], capsys)
    assert code == 1
    assert "tcp://127.0.0.1:9" in cap.err and len(cap.err.strip().splitlines()) == 1
    assert not out.exists()


def test_report_only_without_runs_is_an_error(tmp_path, capsys):
    cfg = tmp_path / "c.yaml"
    cfg.write_text(yaml.safe_dump(TINY))
    out = tmp_path / "nothing"
    code, cap = _cli([cfg, "-o", out, "--report-only"], capsys)
    assert code == 1 and "holds no runs" in cap.err and len(cap.err.strip().splitlines()) == 1
    assert not out.exists()
    out.mkdir()
    (out / "runs.jsonl").write_text("")
    code, cap = _cli([cfg, "-o", out, "--report-only"], capsys)
    assert code == 1 and "none of the 0 runs" in cap.err
    assert sorted(p.name for p in out.iterdir()) == ["runs.jsonl"]


def test_a_folder_of_another_configuration_is_refused(local_batch, tmp_path, capsys):
    import shutil

    config, out, outcome, _ = local_batch
    copy = tmp_path / "copy"
    shutil.copytree(out, copy)
    before = {p.name: p.stat().st_mtime_ns for p in copy.rglob("*")}
    cfg = tmp_path / "c.yaml"
    cfg.write_text(yaml.safe_dump(TINY))
    code, cap = _cli([cfg, "-o", copy, "--time-limit", "0.15", "--no-progress"], capsys)
    assert code == 1 and "another configuration" in cap.err and "--force" in cap.err
    assert {p.name: p.stat().st_mtime_ns for p in copy.rglob("*")} == before


def test_resume_keeps_and_force_deletes_another_configurations_runs(local_batch, tmp_path):
    import shutil

    from tentacle.benchmarks.batch import BenchError
    from tentacle.benchmarks.batch.runner import RunStore, _existing_runs, expand, scene_dicts

    config, out, outcome, _ = local_batch
    copy = tmp_path / "copy"
    shutil.copytree(out, copy)
    other = tiny(tmp_path, time_limit_s=0.15)
    runs = expand(other, scene_dicts(other, copy, save=False))
    store = RunStore(copy)
    with pytest.raises(BenchError, match="8 runs of another configuration"):
        _existing_runs(store, runs, copy, "refuse")
    assert len(_existing_runs(store, runs, copy, "resume")) == N_TINY
    assert _existing_runs(store, runs, copy, "force") == {}
    assert not store.path.exists() and not (copy / "runs.csv").exists()
    assert not (copy / "ompl").exists() and (copy / "scenes").is_dir()
    # this configuration's own runs are never foreign
    own = expand(config, scene_dicts(config, out, save=False))
    assert len(_existing_runs(RunStore(out), own, out, "refuse")) == N_TINY


def test_runs_csv_round_trips_and_regenerates_the_reports(local_batch, tmp_path, capsys):
    """runs.csv.gz (what benchmarks/results keeps) gives back the rows, and --report-only
    rebuilds the OMPL logs and the database from it alone."""
    import math
    import shutil

    from tentacle.benchmarks.batch.summary import read_csv, write_csv

    config, out, outcome, _ = local_batch
    path = write_csv(outcome.rows, tmp_path / "runs.csv.gz")
    back = read_csv(path)
    assert len(back) == N_TINY
    for a, b in zip(outcome.rows, back):
        for k in ("run_id", "status", "solved", "correct_strict", "overran", "ik_level",
                  "motion_checks", "repeat", "seed"):
            assert a[k] == b[k], k
        for k in ("planning_time_s", "path_length_rad", "clearance_min_m"):
            assert (math.isnan(a[k]) and math.isnan(b[k])) or b[k] == pytest.approx(a[k], rel=1e-5)
    kept = tmp_path / "kept"
    kept.mkdir()
    shutil.copy(path, kept / "runs.csv.gz")
    shutil.copytree(out / "scenes", kept / "scenes")
    cfg = tmp_path / "c.yaml"
    cfg.write_text(yaml.safe_dump(TINY))
    code, cap = _cli([cfg, "-o", kept, "--report-only"], capsys)
    assert code == 0 and f"{N_TINY} of {N_TINY} runs" in cap.out
    con = sqlite3.connect(kept / "benchmark.db")
    assert con.execute("SELECT COUNT(*) FROM runs").fetchone()[0] == N_TINY


def test_an_archived_config_keeps_runs_csv_gz_and_a_shared_scene_cache(local_batch, tmp_path):
    import dataclasses

    from tentacle.benchmarks.batch.runner import save_scenes, scene_dicts
    from tentacle.benchmarks.batch.summary import read_csv

    config, out, outcome, _ = local_batch
    shared = tmp_path / "shared-scenes"
    archived = dataclasses.replace(config, archive=True, scene_cache=str(shared))
    scenes = scene_dicts(config, out, save=False)
    save_scenes(archived, scenes, tmp_path / "anywhere")
    assert sorted(p.stem for p in shared.glob("*.yaml")) == sorted(scenes)
    assert not (tmp_path / "anywhere").exists()
    assert scene_dicts(archived, tmp_path / "elsewhere", save=False) == scenes
    dest = tmp_path / "kept"
    files = write_reports(archived, outcome.rows, dest, database=False)
    assert dest / "runs.csv.gz" in files and not (dest / "runs.csv").exists()
    assert len(read_csv(dest / "runs.csv.gz")) == N_TINY
    # certification is read from the shared cache: every problem counts
    assert "2 of 2 problems (scene, target) are certified" in (dest / "summary.md").read_text()
