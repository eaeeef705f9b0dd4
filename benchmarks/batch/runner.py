"""Run a benchmark batch on a local process pool or a Dask cluster, durably (issue 6, section 3).

Every run executes in a sandboxed worker process (:class:`Sandbox`) that is killed and
replaced when it crashes or overruns, so both backends record such runs as failures and
go on. Finished rows are appended to ``runs.jsonl`` (flushed and fsynced one by one);
running the same config again skips the run ids found there.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
import select
import shutil
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from tentacle.benchmarks.batch.config import BenchConfig, BenchError, SceneSpec
from tentacle.benchmarks.batch.trial import (
    STATUS_CRASH,
    STATUS_ERROR,
    STATUS_KILLED,
    Run,
    failure_row,
)
from tentacle.benchmarks.batch.worker import read_message, write_message

log = logging.getLogger(__name__)

RUNS_FILE = "runs.jsonl"
#: Version of how a run is driven, hashed into every run id: runs recorded by older
#: drivers (2: first-solution stop by cost threshold, overran, correct_strict) are another
#: configuration's, so a folder holding them is refused instead of silently resumed.
DRIVER_VERSION = 2
#: Seconds a fresh worker may take to import OMPL, numba kernels... and say it is ready.
WORKER_START_TIMEOUT_S = 180.0


# ---------------------------------------------------------------------------------------
# The batch: scenes and runs
# ---------------------------------------------------------------------------------------


def scene_dicts(config: BenchConfig, out_dir, save: bool = True) -> dict[str, dict]:
    """Every scene of the batch as an ``env.Scene.to_dict`` mapping, by scene key.

    Generated scenes are cached in ``out_dir/scenes/`` (or the config's ``scene_cache``) so a resumed batch (and anyone
    reading the results) sees exactly the scenes that were planned in. With ``save=False``
    nothing is written (the missing ones are generated in memory; :func:`save_scenes`
    writes them once the batch is known to go ahead).
    """
    from tentacle import env
    from tentacle import ik

    cache = config.scene_dir(out_dir)
    arm = ik.Arm()
    out: dict[str, dict] = {}
    for spec in config.scenes:
        if spec.file is not None:
            scene = env.Scene.load(spec.file)
        else:
            path = cache / f"{spec.key}.yaml"
            if path.is_file():
                scene = env.Scene.load(path)
            else:
                scene = env.generate(spec.family, spec.seed, arm=arm, **dict(spec.params))
        out[spec.key] = scene.to_dict()
    if save:
        save_scenes(config, out, out_dir)
    return out


def save_scenes(config: BenchConfig, scenes: dict[str, dict], out_dir) -> None:
    """Write the generated scenes that the scene cache does not hold yet."""
    from tentacle import env

    cache = config.scene_dir(out_dir)
    for spec in config.scenes:
        path = cache / f"{spec.key}.yaml"
        if spec.file is None and not path.is_file():
            cache.mkdir(parents=True, exist_ok=True)
            env.Scene.from_dict(scenes[spec.key], source=spec.key).save(path)


def _targets(config: BenchConfig, spec: SceneSpec, scene: dict) -> list[str]:
    names = [t["name"] for t in scene["targets"]]
    t = config.targets
    if t == "all":
        return names
    if t == "first":
        return names[:1]
    if isinstance(t, int):
        return names[:t]
    missing = [n for n in t if n not in names]
    if missing:
        raise ValueError(f"{config.source}: targets: scene {spec.key} has no target "
                         f"{missing}; it has {names}")
    return list(t)


def run_id_of(fields: dict) -> str:
    """A stable 16-hex-digit id of a run's defining fields."""
    text = json.dumps(fields, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def expand(config: BenchConfig, scenes: dict[str, dict]) -> list[Run]:
    """Every run of the batch, scene by scene (so a worker's scene cache stays warm)."""
    runs: list[Run] = []
    for spec in config.scenes:
        for target in _targets(config, spec, scenes[spec.key]):
            for p in config.planners:
                for strategy in config.strategies:
                    for rep in range(config.repeats):
                        fields = dict(
                            experiment=config.experiment_of(spec), family=spec.family,
                            scene=spec.key, scene_seed=spec.seed, target=target,
                            planner=p.name, planner_params=p.params, strategy=strategy,
                            repeat=rep, time_limit_s=config.time_limit_s,
                            settings=config.settings, model=config.model,
                            clearance_samples=config.clearance_samples,
                        )
                        rid = run_id_of({**fields, "master_seed": config.seed,
                                         "driver_version": DRIVER_VERSION})
                        # the run's own seed: the master seed and the run's identity
                        ss = np.random.SeedSequence([config.seed, int(rid, 16)])
                        seed = int(ss.generate_state(1, np.uint64)[0] >> np.uint64(1))
                        runs.append(Run(run_id=rid, seed=seed, **fields))
    return runs


# ---------------------------------------------------------------------------------------
# Durable rows
# ---------------------------------------------------------------------------------------


class RunStore:
    """``runs.jsonl`` in the output directory: one JSON row per finished run.

    Appends are flushed and fsynced, so a crash or Ctrl-C loses at most the run in flight;
    a torn last line (killed mid-write) is ignored when reading.
    """

    def __init__(self, out_dir):
        self.path = Path(out_dir) / RUNS_FILE
        self._lock = threading.Lock()

    def load(self) -> dict[str, dict]:
        """Rows by run id (a later row of the same id wins)."""
        rows: dict[str, dict] = {}
        if not self.path.is_file():
            return rows
        self._drop_torn_tail()
        with open(self.path) as f:
            for n, line in enumerate(f, 1):
                line = line.strip()
                if not line:
                    continue
                try:
                    row = json.loads(line)
                except json.JSONDecodeError:
                    log.warning("%s:%d: skipping a torn row", self.path, n)
                    continue
                rows[row["run_id"]] = row
        return rows

    def _drop_torn_tail(self) -> None:
        """Cut an unterminated last line (a write killed midway) so appends start clean."""
        with open(self.path, "rb+") as f:
            data = f.read()
            if data and not data.endswith(b"\n"):
                keep = data.rfind(b"\n") + 1
                log.warning("%s: dropping a torn last row (%d bytes)", self.path,
                            len(data) - keep)
                f.truncate(keep)

    def append(self, row: dict) -> None:
        line = json.dumps(row, default=_jsonable) + "\n"
        self.path.parent.mkdir(parents=True, exist_ok=True)
        with self._lock, open(self.path, "a") as f:
            f.write(line)
            f.flush()
            os.fsync(f.fileno())


def _jsonable(x):
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, np.ndarray):
        return x.tolist()
    return str(x)


# ---------------------------------------------------------------------------------------
# The sandbox: one worker process, killed and replaced on a crash or overrun
# ---------------------------------------------------------------------------------------


class Sandbox:
    """A worker process (``python -m benchmarks.batch.worker``) that runs one run at a time.

    A run that takes longer than its hard timeout has its process killed (status
    ``killed``); a process that dies mid-run gives status ``crash`` with its exit code and
    the tail of its stderr. The next run starts a fresh process.
    """

    def __init__(self):
        self.proc: subprocess.Popen | None = None
        self.worker = ""
        self._stderr = None

    def _start(self) -> None:
        self._stderr = tempfile.TemporaryFile()
        env = dict(os.environ)
        env.setdefault("OMP_NUM_THREADS", "1")  # one run per core; no nested BLAS threads
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "tentacle.benchmarks.batch.worker"], stdin=subprocess.PIPE,
            stdout=subprocess.PIPE, stderr=self._stderr, env=env,
            start_new_session=True)  # Ctrl-C in the terminal reaches the parent only
        msg = self._receive(WORKER_START_TIMEOUT_S)
        if not (isinstance(msg, tuple) and msg[0] == "ready"):
            reason = self._death_reason("the worker did not start")
            self._kill()
            raise RuntimeError(reason)
        self.worker = msg[1]

    def _receive(self, timeout_s: float):
        """The next message, "timeout", or None if the process closed its pipe."""
        fd = self.proc.stdout.fileno()
        ready, _, _ = select.select([fd], [], [], max(0.0, timeout_s))
        if not ready:
            return "timeout"
        try:
            return read_message(self.proc.stdout)
        except Exception:  # noqa: BLE001 - a torn message is a dead worker
            return None

    def _stderr_tail(self, n: int = 300) -> str:
        if self._stderr is None:
            return ""
        try:
            self._stderr.seek(0, os.SEEK_END)
            size = self._stderr.tell()
            self._stderr.seek(max(0, size - n))
            return " ".join(self._stderr.read().decode(errors="replace").split())
        except OSError:
            return ""

    def _death_reason(self, what: str) -> str:
        code = self.proc.poll() if self.proc else None
        if code is None and self.proc is not None:
            try:
                code = self.proc.wait(timeout=5)
            except subprocess.TimeoutExpired:
                code = None
        sig = f" (signal {-code})" if code is not None and code < 0 else ""
        tail = self._stderr_tail()
        return f"{what}: worker exited with code {code}{sig}" + (f"; stderr: {tail}" if tail else "")

    def _kill(self) -> None:
        if self.proc is not None and self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait()
        self.proc = None
        if self._stderr is not None:
            self._stderr.close()
            self._stderr = None

    def run(self, run: Run, scene_dict: dict, timeout_s: float) -> dict:
        """Execute ``run`` in the worker process and return its row (never raises)."""
        t0 = time.perf_counter()
        try:
            if self.proc is None or self.proc.poll() is not None:
                self._kill()
                self._start()
            t0 = time.perf_counter()
            write_message(self.proc.stdin, ("run", run, scene_dict))
        except (OSError, RuntimeError) as exc:
            self._kill()
            return failure_row(run, STATUS_CRASH, f"worker unavailable: {exc}",
                               time.perf_counter() - t0, self.worker)
        msg = self._receive(timeout_s)
        wall = time.perf_counter() - t0
        if msg == "timeout":
            self._kill()
            return failure_row(run, STATUS_KILLED,
                               f"killed after {wall:.1f} s (hard timeout {timeout_s:g} s)",
                               wall, self.worker)
        if msg is None or msg[0] != "row":
            reason = self._death_reason("crashed")
            self._kill()
            return failure_row(run, STATUS_CRASH, reason, wall, self.worker)
        return msg[1]

    def close(self) -> None:
        """Stop the worker (politely, then by force)."""
        if self.proc is not None and self.proc.poll() is None:
            try:
                write_message(self.proc.stdin, ("stop",))
                self.proc.stdin.close()
                self.proc.wait(timeout=5)
            except (OSError, subprocess.TimeoutExpired):
                pass
        self._kill()


class _SandboxPool:
    """One sandbox per thread of the calling pool (threads only wait on pipes)."""

    def __init__(self):
        self._local = threading.local()
        self._all: list[Sandbox] = []
        self._lock = threading.Lock()

    def get(self) -> Sandbox:
        sb = getattr(self._local, "sandbox", None)
        if sb is None:
            sb = self._local.sandbox = Sandbox()
            with self._lock:
                self._all.append(sb)
        return sb

    def close(self) -> None:
        with self._lock:
            for sb in self._all:
                sb.close()
            self._all.clear()


# One pool per Dask worker process, made on the first run it is given.
_DASK_SANDBOXES = _SandboxPool()


def _dask_execute(run: Run, scene_dict: dict, timeout_s: float) -> dict:
    """The task a Dask worker runs: the run in a sandbox process of that worker."""
    return _DASK_SANDBOXES.get().run(run, scene_dict, timeout_s)


def _close_dask_sandboxes() -> None:
    """Run on every Dask worker at the end of a batch: stop its sandbox processes."""
    _DASK_SANDBOXES.close()


# ---------------------------------------------------------------------------------------
# The batch
# ---------------------------------------------------------------------------------------


@dataclass(frozen=True)
class BatchOutcome:
    """What a call of :func:`run_batch` did.

    Attributes
    ----------
    total : int
        Runs in the batch.
    skipped : int
        Runs already in ``runs.jsonl`` (resumed).
    executed : int
        Runs executed by this call.
    failed : int
        Of those, runs recorded as error, crash or killed.
    wall_time_s : float, seconds
    rows : tuple of dict
        Every row of the batch (old and new), in batch order.
    """

    total: int
    skipped: int
    executed: int
    failed: int
    wall_time_s: float
    rows: tuple


Progress = Callable[[dict], None]


#: What to do with an output folder holding runs that are not this configuration's.
EXISTING = ("refuse", "resume", "force")
#: Seconds to reach a Dask scheduler before giving up (the whole check stays under 5 s).
SCHEDULER_CONNECT_TIMEOUT_S = 2.5
#: The outputs of write_reports, removed by ``existing="force"`` with runs.jsonl.
REPORT_OUTPUTS = ("runs.csv", "runs.csv.gz", "benchmark.db", "summary.md", "success.png", "times.png")


def run_batch(config: BenchConfig, out_dir, workers: int | None = None,
              scheduler: str | None = None, progress: Progress | None = None,
              on_start: Callable[[int, int], None] | None = None,
              existing: str = "refuse") -> BatchOutcome:
    """Execute every run of ``config`` not yet in ``out_dir/runs.jsonl``.

    Nothing is written before the batch is known to go ahead: the scheduler is reached
    first, then the scenes are generated in memory and the folder's runs compared with
    this configuration's.

    Parameters
    ----------
    config : BenchConfig
    out_dir : path
        Output directory (scenes, runs.jsonl).
    workers : int, optional
        Local worker processes; default every core. Ignored with ``scheduler``.
    scheduler : str, optional
        Address of a Dask scheduler (``tcp://HOST:8786``); default the local pool.
    progress : callable(row), optional
        Called in the calling thread after each finished run.
    on_start : callable(total, to_run), optional
        Called once the batch is known, before the first run.
    existing : "refuse", "resume" or "force"
        When ``runs.jsonl`` holds runs that are not this configuration's (another config,
        budget or seed): refuse (``BenchError``), keep them and add this configuration's
        runs (resume), or delete them and the reports first (force). This
        configuration's own finished runs are always skipped.

    Returns
    -------
    BatchOutcome

    Raises
    ------
    BenchError
        The scheduler cannot be reached, or the folder holds another configuration's
        runs and ``existing`` is "refuse".
    """
    if existing not in EXISTING:
        raise ValueError(f"existing must be one of {EXISTING}, got {existing!r}")
    t0 = time.perf_counter()
    out_dir = Path(out_dir)
    client = connect(scheduler) if scheduler else None
    try:
        scenes = scene_dicts(config, out_dir, save=False)
        runs = expand(config, scenes)
        store = RunStore(out_dir)
        done = _existing_runs(store, runs, out_dir, existing)
        save_scenes(config, scenes, out_dir)
        return _execute(config, runs, scenes, store, done, t0, workers, client, progress,
                        on_start)
    finally:
        if client is not None:
            client.close()


def connect(scheduler: str):
    """A ``distributed.Client`` of the scheduler, or ``BenchError`` within a few seconds."""
    from distributed import Client

    try:
        return Client(scheduler, timeout=SCHEDULER_CONNECT_TIMEOUT_S)
    except (OSError, TimeoutError, ValueError, TypeError) as exc:
        raise BenchError(f"cannot reach the Dask scheduler at {scheduler!r} within "
                         f"{SCHEDULER_CONNECT_TIMEOUT_S:g} s: "
                         f"{type(exc).__name__}: {exc}".splitlines()[0]) from None


def foreign_runs(done: dict[str, dict], runs: list[Run]) -> list[dict]:
    """Rows of ``done`` that are not runs of the batch ``runs``."""
    ids = {r.run_id for r in runs}
    return [row for rid, row in done.items() if rid not in ids]


def _existing_runs(store: RunStore, runs: list[Run], out_dir: Path, existing: str) -> dict:
    """The finished rows to keep, after applying ``existing`` to foreign ones."""
    done = store.load()
    other = foreign_runs(done, runs)
    if not other:
        return done
    if existing == "refuse":
        first = other[0]
        raise BenchError(
            f"{out_dir} holds {len(other)} runs of another configuration (e.g. "
            f"{first.get('experiment')}, {first.get('time_limit_s')} s); use --resume to "
            "keep them and add this one's, --force to delete them, or another --out")
    if existing == "force":
        log.warning("%s: deleting %d finished runs (%d of another configuration) and the "
                    "reports", out_dir, len(done), len(other))
        store.path.unlink()
        for name in REPORT_OUTPUTS:
            (out_dir / name).unlink(missing_ok=True)
        shutil.rmtree(out_dir / "ompl", ignore_errors=True)
        return {}
    return done


def _execute(config, runs, scenes, store, done, t0, workers, client, progress,
             on_start) -> BatchOutcome:
    todo = [r for r in runs if r.run_id not in done]
    log.info("batch %s: %d runs, %d already done, %d to run", config.name, len(runs),
             len(runs) - len(todo), len(todo))
    if on_start is not None:
        on_start(len(runs), len(todo))
    failed = 0

    def record(row: dict) -> None:
        nonlocal failed
        store.append(row)
        done[row["run_id"]] = row
        failed += row["status"] in (STATUS_ERROR, STATUS_CRASH, STATUS_KILLED)
        if progress is not None:
            progress(row)

    if todo:
        if client is not None:
            _run_dask(config, todo, scenes, client, record)
        else:
            _run_local(config, todo, scenes, workers or os.cpu_count() or 1, record)
    rows = tuple(done[r.run_id] for r in runs if r.run_id in done)
    return BatchOutcome(total=len(runs), skipped=len(runs) - len(todo), executed=len(todo),
                        failed=failed, wall_time_s=time.perf_counter() - t0, rows=rows)


def _run_local(config, todo, scenes, workers: int, record) -> None:
    from concurrent.futures import FIRST_COMPLETED, ThreadPoolExecutor, wait

    pool = _SandboxPool()
    timeout = config.hard_timeout_s
    workers = max(1, min(workers, len(todo)))
    ex = ThreadPoolExecutor(max_workers=workers, thread_name_prefix="bench")
    pending = set()
    it = iter(todo)
    try:
        # keep only a few runs queued so Ctrl-C stops quickly and nothing is half-submitted
        for run in it:
            pending.add(ex.submit(lambda r=run: pool.get().run(r, scenes[r.scene], timeout)))
            if len(pending) >= 2 * workers:
                break
        while pending:
            finished, pending = wait(pending, return_when=FIRST_COMPLETED)
            for f in finished:
                record(f.result())
                nxt = next(it, None)
                if nxt is not None:
                    pending.add(ex.submit(
                        lambda r=nxt: pool.get().run(r, scenes[r.scene], timeout)))
    finally:
        for f in pending:
            f.cancel()
        pool.close()  # kills workers still running, so the threads return promptly
        ex.shutdown(wait=True, cancel_futures=True)


def _run_dask(config, todo, scenes, client, record) -> None:
    """The runs on the Dask cluster of ``client`` (the caller owns and closes it)."""
    from distributed import as_completed

    timeout = config.hard_timeout_s
    # a list of one: scattering a dict would scatter its values under its own keys
    scattered = {k: client.scatter([v], broadcast=True)[0] for k, v in scenes.items()
                 if any(r.scene == k for r in todo)}
    by_key = {}
    futures = []
    for r in todo:
        f = client.submit(_dask_execute, r, scattered[r.scene], timeout, pure=False,
                          key=f"bench-{r.run_id}-{time.time_ns()}")
        by_key[f.key] = r
        futures.append(f)
    try:
        for f in as_completed(futures):
            r = by_key[f.key]
            if f.status == "finished":
                record(f.result())
            else:  # the Dask worker itself died or the task raised
                try:
                    exc = f.exception()
                except Exception as e:  # noqa: BLE001
                    exc = e
                record(failure_row(r, STATUS_CRASH, f"dask task failed: "
                                   f"{type(exc).__name__}: {exc}".splitlines()[0]))
            f.release()
    finally:
        client.cancel([f for f in futures if not f.done()])
        try:  # stop the sandbox processes held by the Dask workers
            client.run(_close_dask_sandboxes)
        except Exception:  # noqa: BLE001 - best effort on a cluster going away
            log.debug("could not close the workers' sandboxes", exc_info=True)
