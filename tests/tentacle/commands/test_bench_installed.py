"""``tentacle bench`` from a plain (not editable) ``pip install .``, run outside the checkout,
on the local pool and on a real Dask cluster (``dask scheduler`` and ``dask worker`` as
separate processes on 127.0.0.1).

The virtualenv gets its dependencies from the running environment (a ``.pth`` file naming
its site-packages) and the project by ``pip install --no-deps`` from a copy of the checkout:
the project itself is built and installed for real, only the download of numpy, OMPL,
numba... is spared. No PYTHONPATH reaches any process started here.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import site
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[3]
PACKAGES = ("core", "ik", "env", "planner", "driver", "tentacle", "benchmarks")
#: Bound of every step (seconds): pip, the warm-up (a compile if a kernel is not cached), a small batch.
STEP_TIMEOUT_S = 900
#: What a run may end as when it did not crash (the trial's own statuses).
OWN_REASONS = {"solved", "no_goal", "timeout", "invalid_path", "invalid_start", "overran"}

CONFIG = {
    "name": "installed",
    "seed": 5,
    "time_limit_s": 0.3,
    "targets": "first",
    "scenes": {"families": ["occluded", "pipes"], "seeds": [0]},
    "planners": ["RRTConnect"],
    "strategies": ["nearest", "all-ranges"],
    "settings": {"stop_at_first_solution": True, "simplify_time_s": 0.02},
    "clearance_samples": 2,
    # generous: the numba cache of a fresh install is warmed up front, but the machine is shared
    "timeout": {"factor": 4, "slack_s": 240},
}


def _clean_env() -> dict:
    # no NUMBA_CACHE_DIR either: the installed copy keeps its cache in its own __pycache__
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "NUMBA_CACHE_DIR")}
    env["PYTHONNOUSERSITE"] = "1"
    return env


def _copy_warm_cache(purelib: Path) -> int:
    """Warm the checkout's numba cache (``tentacle warmup``) and copy it into the install.

    The cache is keyed on the sources' contents (``core.jitcache``), which the install has
    byte for byte, so its kernels load instead of compiling (minutes on a shared machine).
    """
    subprocess.run([sys.executable, "-c", "from tentacle.cli import main; raise SystemExit(main(['warmup']))"],
                   check=True, capture_output=True, timeout=STEP_TIMEOUT_S)
    from tentacle.core import jitcache

    n = 0
    for pkg in ("ik", "env"):
        src = jitcache.cache_dir_of(ROOT / pkg / "__init__.py")
        dst = purelib / "tentacle" / pkg / "__pycache__"
        dst.mkdir(exist_ok=True)
        for f in src.glob("*.nb[ic]"):
            shutil.copy2(f, dst / f.name)
            n += 1
    return n


def _run(cmd, cwd, **kw) -> subprocess.CompletedProcess:
    r = subprocess.run([str(c) for c in cmd], cwd=cwd, env=_clean_env(), capture_output=True,
                       text=True, timeout=STEP_TIMEOUT_S, **kw)
    assert r.returncode == 0, f"{cmd} failed ({r.returncode}):\n{r.stdout[-3000:]}\n{r.stderr[-3000:]}"
    return r


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    """(python, tentacle, a working folder outside the checkout) of a fresh install."""
    tmp = tmp_path_factory.mktemp("installed")
    src = tmp / "src"
    src.mkdir()
    for f in ("pyproject.toml", "README.md"):
        shutil.copy2(ROOT / f, src / f)
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc", "results")
    for p in PACKAGES:
        shutil.copytree(ROOT / p, src / p, ignore=ignore)
    venv = tmp / "venv"
    _run([sys.executable, "-m", "venv", "--without-pip", venv], cwd=tmp)
    py = venv / "bin" / "python"
    purelib = Path(_run([py, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                        cwd=tmp).stdout.strip())
    # the running environment's packages serve as the dependencies (and pip, setuptools)
    # (every site-packages on sys.path: a venv may itself reach its packages through a .pth)
    dirs = dict.fromkeys(site.getsitepackages() + [p for p in sys.path if p.endswith("site-packages")])
    (purelib / "zz-dependencies.pth").write_text("\n".join(dirs) + "\n")
    # pip builds the wheel in its own isolated environment, with the build backend from PyPI
    _run([py, "-m", "pip", "install", "-q", "--no-deps", src], cwd=tmp)
    work = tmp / "elsewhere"
    work.mkdir()
    where = json.loads(_run([py, "-c", "import json, tentacle.benchmarks.batch, tentacle, tentacle.core; "
                             "print(json.dumps([tentacle.benchmarks.batch.__file__, tentacle.__file__, "
                             "tentacle.core.__file__]))"],
                            cwd=work).stdout)
    for f in where:  # the installed copy, not the checkout nor an editable finder
        assert Path(f).is_relative_to(purelib), where
    assert _copy_warm_cache(purelib) > 0
    warm = _run([venv / "bin" / "tentacle", "warmup"], cwd=work)
    from tentacle.commands.warmup import STEPS

    assert warm.stdout.count("loaded from the cache") == len(STEPS), warm.stdout  # reused, not compiled
    assert "compiling" not in warm.stderr, warm.stderr
    cfg = work / "small.yaml"
    cfg.write_text(yaml.safe_dump(CONFIG))
    return py, venv / "bin" / "tentacle", work, cfg


def _rows(out: Path) -> list[dict]:
    return [json.loads(line) for line in (out / "runs.jsonl").read_text().splitlines() if line]


def _assert_every_run_ran(out: Path, n: int) -> list[dict]:
    rows = _rows(out)
    assert len(rows) == n
    for r in rows:
        assert r["status"] in OWN_REASONS, (r["status"], r.get("error"))
    assert any(r["status"] == "solved" for r in rows)
    for name in ("runs.csv", "summary.md"):
        assert (out / name).is_file(), name
    return rows


def test_bench_from_a_plain_install_outside_the_checkout(installed):
    py, tentacle, work, cfg = installed
    out = work / "local"
    r = _run([tentacle, "bench", cfg, "-o", out, "--no-progress", "-j", "1", "--no-db"], cwd=work)
    assert "ran 4 runs" in r.stderr and "0 failed" in r.stderr, r.stderr
    _assert_every_run_ran(out, 4)
    # the module form runs the same command, without the CLI
    out2 = work / "module"
    _run([py, "-m", "tentacle.benchmarks.batch", cfg, "-o", out2, "--no-progress", "-j", "1", "--no-db"],
         cwd=work)
    _assert_every_run_ran(out2, 4)


def _start(cmd, work, log):
    return subprocess.Popen([str(c) for c in cmd], cwd=work, env=_clean_env(),
                            stdout=log, stderr=subprocess.STDOUT, start_new_session=True)


def _stop(proc) -> None:
    """Stop a process started by ``_start`` and everything it started (its own session)."""
    try:
        os.killpg(proc.pid, signal.SIGTERM)
        proc.wait(timeout=30)
    except ProcessLookupError:
        pass
    except subprocess.TimeoutExpired:
        pass
    try:
        os.killpg(proc.pid, signal.SIGKILL)  # whatever of the group is left
    except ProcessLookupError:
        pass
    proc.wait(timeout=30)


def test_bench_on_a_real_dask_scheduler_and_worker(installed):
    py, tentacle, work, cfg = installed
    info = work / "scheduler.json"
    logs = [open(work / f"{n}.log", "w") for n in ("scheduler", "worker")]
    procs = []
    try:
        procs.append(_start([py, "-m", "dask", "scheduler", "--host", "127.0.0.1", "--port", "0",
                             "--no-dashboard", "--scheduler-file", info], work, logs[0]))
        deadline = time.monotonic() + 120
        while not info.exists() and time.monotonic() < deadline and procs[0].poll() is None:
            time.sleep(0.5)
        assert info.exists(), (work / "scheduler.log").read_text()
        time.sleep(0.5)  # the file is written whole, but give the scheduler a moment
        address = json.loads(info.read_text())["address"]
        assert address.startswith("tcp://127.0.0.1:")
        procs.append(_start([py, "-m", "dask", "worker", address, "--nworkers", "2",
                             "--nthreads", "1", "--no-dashboard", "--host", "127.0.0.1"],
                            work, logs[1]))
        out = work / "dask"
        r = _run([tentacle, "bench", cfg, "-o", out, "--scheduler", address, "--no-progress",
                  "--no-db"], cwd=work)
        assert "ran 4 runs" in r.stderr and "0 failed" in r.stderr, r.stderr
        rows = _assert_every_run_ran(out, 4)
        assert all(r["worker"] for r in rows)
    finally:
        for p in reversed(procs):
            _stop(p)
        for f in logs:
            f.close()
    assert all(p.poll() is not None for p in procs)
