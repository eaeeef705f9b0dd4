"""IK speed and quality: analytic (batched, single, degraded) against numeric least squares.

Run: ``python -m benchmarks.ik_speed [--quick] [--out benchmarks/results/ik_speed.csv]``.
One core (the kernel is single-threaded). Writes one flat row per measurement (units in
the column names) and prints a table. Degraded poses are solved by both degradation
methods (``"events"``, ``"scan"``), interleaved on the same poses; the first-call times of
a fresh process are measured for this tree and for the tree of ``--baseline-commit``.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from tentacle.benchmarks import baseline
from tentacle import ik
from tentacle.ik import kernel
from tentacle.ik.degrade import METHODS
from tentacle.ik.numeric import solve_numeric
from tentacle.ik.selfcollision import planar_self_collision_free
from tentacle.ik.solve import kernel_params

ARM = ik.Arm()
ROOT = Path(__file__).resolve().parent.parent
#: The last commit before the exact degradation search (issue 14): "today's code".
BASELINE_COMMIT = "6577968"


def reachable_poses(n: int, rng: np.random.Generator):
    """FK of random valid configurations: poses with at least one solution."""
    lim = np.array(ARM.limits)
    Q = rng.uniform(-lim, lim, (int(n * 1.6), 6))
    Q = Q[planar_self_collision_free(ARM, Q)][:n]
    return ARM.fk(Q)


def degraded_poses(n_per_level: int, rng: np.random.Generator):
    """Random workspace poses that the IK degrades, grouped by level."""
    out = {4: [], 3: [], 2: []}
    while min(len(v) for v in out.values()) < n_per_level:
        p = rng.uniform(-0.3, 0.3, 3)
        d = rng.normal(size=3)
        d /= np.linalg.norm(d)
        lvl = ik.solve(ARM, p, d).level
        if lvl in out and len(out[lvl]) < n_per_level:
            out[lvl].append((p, d))
    return out


def timeit(fn, *args):
    t = time.perf_counter()
    r = fn(*args)
    return time.perf_counter() - t, r


def coverage(res, numeric_solutions, p, d) -> float:
    """Fraction of the analytic ranges that contain at least one numeric solution."""
    if not res.ranges:
        return float("nan")
    h = np.array(res.ranges[0]._ctx.d[:2])
    h = h / np.linalg.norm(h) if np.linalg.norm(h) > 1e-12 else p[:2] / np.linalg.norm(p[:2])
    hit = set()
    for q in numeric_solutions:
        psi = q[0] + q[1] + q[2]
        u = np.array([np.cos(psi), np.sin(psi)])
        br = (1 if u @ h > 0 else -1, 1 if q[1] > 0 else -1, 1 if q[4] > 0 else -1)
        s = float((ARM.joint_points(q)[4, :2] - p[:2]) @ u)
        for i, r in enumerate(res.ranges):
            if r.branch == br and r.s_min - 1e-7 <= s <= r.s_max + 1e-7:
                hit.add(i)
    return len(hit) / len(res.ranges)


def startup_times() -> dict:
    """Cold (empty numba cache: compile) and warm (cached) start-up of a first solve."""
    code = ("import time; t=time.perf_counter(); from tentacle import ik; "
            "ik.solve(ik.Arm(), [0.12, 0.1, 0.08], [0, 0, 1]); "
            "ik.solve(ik.Arm(), [0.0, 0.0, 0.5], [1, 0, 0]); "
            "print(time.perf_counter() - t)")
    out = {}
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache)
        for label in ("cold", "warm"):
            r = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                               text=True, check=True)
            out[label] = float(r.stdout.strip().splitlines()[-1])
    return out


_FIRST_CALLS = """
import json, sys, time
t0 = time.perf_counter()
{import_ik}
t1 = time.perf_counter()
arm = ik.Arm()
ik.solve(arm, [0.12, 0.1, 0.08], [0, 0, 1])
t2 = time.perf_counter()
poses = json.loads(sys.argv[1])
out = {{"import_s": t1 - t0, "first_level5_s": t2 - t1}}
for name, (p, d) in poses.items():
    t = time.perf_counter()
    ik.solve(arm, p, d)
    out["first_" + name + "_s"] = time.perf_counter() - t
print(json.dumps(out))
"""


def first_call_times(tree: Path, poses: dict, repeats: int = 3) -> dict:
    """Median over fresh processes (numba cache warm, in a private directory) of the import
    and the first solve at each level, running the ``ik`` package of ``tree`` (the child runs
    in ``tree``, see :mod:`benchmarks.baseline`)."""
    code = _FIRST_CALLS.format(import_ik=baseline.ik_import(tree))
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache)
        runs = []
        for k in range(repeats + 1):  # the first run fills the cache (compiles)
            r = subprocess.run([sys.executable, "-c", code, json.dumps(poses)],
                               env=env, cwd=tree, capture_output=True, text=True, check=True)
            if k:
                runs.append(json.loads(r.stdout.strip().splitlines()[-1]))
    return {key: float(np.median([r[key] for r in runs])) for key in runs[0]}


def degraded_rows(deg: dict) -> list[dict]:
    """Both degradation methods on the same poses, interleaved (the same load for both)."""
    rows = []
    pooled = {m: ([], []) for m in METHODS}
    for lvl, poses in deg.items():
        lat = {m: ([], []) for m in METHODS}  # wall, CPU of this thread (immune to contention)
        for p, d in poses:
            for m in METHODS:
                t, c = time.perf_counter(), time.thread_time()
                r = ik.solve(ARM, p, d, degrade_method=m)
                lat[m][1].append(time.thread_time() - c)
                lat[m][0].append(time.perf_counter() - t)
                if m == "events":
                    assert r.level == lvl
        for m in METHODS:
            pooled[m][0].extend(lat[m][0])
            pooled[m][1].extend(lat[m][1])
            rows.append(_latency_row(f"analytic degraded level {lvl} ({m})", *lat[m]))
    for m in METHODS:
        rows.append(_latency_row(f"analytic degraded all levels ({m})", *pooled[m]))
    return rows


def _latency_row(method: str, lat_s, cpu_s=None) -> dict:
    lat = np.array(lat_s) * 1e6
    cpu = np.array(lat_s if cpu_s is None else cpu_s) * 1e6
    return dict(method=method, n_poses=len(lat), time_total_s=lat.sum() / 1e6,
                poses_per_s=len(lat) / (lat.sum() / 1e6), median_us=np.median(lat),
                p90_us=np.percentile(lat, 90), p99_us=np.percentile(lat, 99),
                cpu_median_us=np.median(cpu) if cpu_s is not None else np.nan,
                cpu_p99_us=np.percentile(cpu, 99) if cpu_s is not None else np.nan,
                success_rate=1.0, coverage=np.nan)


@dataclass(frozen=True)
class Sizes:
    """How many poses each part of the benchmark uses (``--quick``: a smoke run)."""

    batch: int
    single: int
    degraded: int  # per level
    numeric: int
    count: int  # poses whose number of ranges is counted

    @classmethod
    def of(cls, args) -> "Sizes":
        if args.quick:
            return cls(batch=2000, single=300, degraded=5, numeric=10, count=5000)
        return cls(batch=50000, single=3000, degraded=args.n_degraded, numeric=100, count=100000)


def _parse(argv):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="small sizes (a smoke run)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default="benchmarks/results/ik_speed.csv")
    ap.add_argument("--n-degraded", type=int, default=200, help="poses per degraded level")
    ap.add_argument("--baseline-commit", default=BASELINE_COMMIT,
                    help="commit whose ik package the first-call times are compared with")
    return ap.parse_args(argv)


def _row(method: str, n: int, total_s: float, success: float, coverage_: float, lat_us=None) -> dict:
    """One flat row; latency percentiles only for per-pose timings (``lat_us``)."""
    pct = (dict(median_us=np.median(lat_us), p90_us=np.percentile(lat_us, 90),
                p99_us=np.percentile(lat_us, 99)) if lat_us is not None
           else dict(median_us=np.nan, p90_us=np.nan, p99_us=np.nan))
    return dict(method=method, n_poses=n, time_total_s=total_s, poses_per_s=n / total_s, **pct,
                cpu_median_us=np.nan, cpu_p99_us=np.nan, success_rate=success, coverage=coverage_)


def _kernel_out(n: int):
    """The kernel's output buffers for ``n`` poses."""
    return (np.empty((n, kernel.MAX_SOLUTIONS, kernel.RANGE_FIELDS)),
            np.empty((n, kernel.MAX_SOLUTIONS, 6)), np.empty(n, dtype=np.int64))


def batch_rows(P, D) -> tuple[list[dict], list]:
    """The compiled kernel alone, and solve_many with its result objects (and those results)."""
    L, M, scale = kernel_params(ARM)
    ik.solve_many(ARM, P[:10], D[:10])  # compile / load the cache outside the timing
    out, qout, counts = _kernel_out(len(P))
    dt, _ = timeit(kernel.solve_batch, L, M, np.ascontiguousarray(P / scale), np.ascontiguousarray(D),
                   out, qout, counts)
    rows = [_row("analytic kernel (batch)", len(P), dt, float(np.mean(counts > 0)), 1.0)]
    dt, res_many = timeit(ik.solve_many, ARM, P, D)
    rows.append(_row("analytic solve_many", len(P), dt,
                     float(np.mean([r.level == 5 for r in res_many])), 1.0))
    return rows, res_many


def single_row(P, D, n: int) -> dict:
    lat = []
    for i in range(n):
        t = time.perf_counter()
        ik.solve(ARM, P[i], D[i])
        lat.append(time.perf_counter() - t)
    lat = np.array(lat) * 1e6
    return _row("analytic solve (single)", n, lat.sum() / 1e6, 1.0, 1.0, lat)


def numeric_rows(P, D, res_many, n: int, seed: int) -> list[dict]:
    """The numeric least-squares baseline on the same reachable poses, 1, 8 and 32 starts."""
    rows = []
    for starts in (1, 8, 32):
        lat, ok, cov = [], [], []
        nrng = np.random.default_rng(seed + starts)
        for i in range(n if starts < 32 else max(3, n // 4)):
            t = time.perf_counter()
            num = solve_numeric(ARM, P[i], D[i], rng=nrng, starts=starts)
            lat.append(time.perf_counter() - t)
            ok.append(num.solutions.shape[0] > 0)
            cov.append(coverage(res_many[i], num.solutions, P[i], D[i]))
        lat = np.array(lat) * 1e6
        rows.append(_row(f"numeric least_squares K={starts}", len(lat), lat.sum() / 1e6,
                         float(np.mean(ok)), float(np.nanmean(cov)), lat))
    return rows


def range_counts(n: int, rng) -> np.ndarray:
    """(n,) the number of ranges of each of ``n`` random reachable poses."""
    L, M, scale = kernel_params(ARM)
    P, D = reachable_poses(n, rng)
    out, qout, counts = _kernel_out(len(P))
    kernel.solve_batch(L, M, np.ascontiguousarray(P / scale), np.ascontiguousarray(D), out, qout, counts)
    return counts


def first_calls(deg: dict, commit: str) -> dict:
    """First-call times of this tree and of ``commit``'s, on one degraded pose per level."""
    poses = {f"level{lvl}": (deg[lvl][0][0].tolist(), deg[lvl][0][1].tolist()) for lvl in (4, 3, 2)}
    with tempfile.TemporaryDirectory() as tmp:
        old = baseline.unpack(commit, Path(tmp), paths=("ik", "core", "tentacle"))
        return {"this tree": first_call_times(ROOT, poses),
                f"baseline {commit}": first_call_times(old, poses)}


def write_rows(rows: list[dict], path: Path) -> None:
    """The rows as CSV, written whole or not at all."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp")
    with tmp.open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    tmp.replace(path)


def print_table(rows: list[dict]) -> None:
    print(f"{'method':42s} {'poses':>7s} {'poses/s':>10s} {'median us':>10s} {'p90 us':>10s}"
          f" {'p99 us':>10s} {'cpu p50':>8s} {'cpu p99':>8s} {'success':>8s} {'coverage':>8s}")
    for r in rows:
        print(f"{r['method']:42s} {r['n_poses']:7d} {r['poses_per_s']:10.0f} "
              f"{r['median_us']:10.1f} {r['p90_us']:10.1f} {r['p99_us']:10.1f} "
              f"{r['cpu_median_us']:8.1f} {r['cpu_p99_us']:8.1f} "
              f"{r['success_rate']:8.3f} {r['coverage']:8.3f}")


def print_ratios(rows: list[dict]) -> None:
    """The scan against the events search, per level."""
    by = {r["method"]: r for r in rows}
    for lvl in (4, 3, 2):
        ev, sc = (by[f"analytic degraded level {lvl} ({m})"] for m in ("events", "scan"))
        print(f"level {lvl}: scan / events median {sc['median_us'] / ev['median_us']:.1f}x, "
              f"p99 {sc['p99_us'] / ev['p99_us']:.1f}x, CPU median "
              f"{sc['cpu_median_us'] / ev['cpu_median_us']:.1f}x, CPU p99 "
              f"{sc['cpu_p99_us'] / ev['cpu_p99_us']:.1f}x")
    old3 = by["analytic degraded level 3 (scan)"]["median_us"]
    for lvl in (4, 3):
        new = by[f"analytic degraded level {lvl} (events)"]["median_us"]
        print(f"scan level 3 / events level {lvl} median: {old3 / new:.1f}x")


def print_start(first: dict, counts: np.ndarray, st: dict) -> None:
    for tree, t in first.items():
        print(f"first calls, fresh process, warm cache ({tree}): "
              + ", ".join(f"{k} {v:.3f} s" for k, v in t.items()))
    print(f"largest number of ranges over {len(counts)} reachable poses: {int(counts.max())}; "
          f"histogram {np.bincount(counts).tolist()}")
    print(f"start-up incl. first level-5 and level-2 solve: cold (compile) {st['cold']:.1f} s, "
          f"warm (cache) {st['warm']:.2f} s")


def main(argv=None) -> int:
    args = _parse(argv)
    rng = np.random.default_rng(args.seed)
    n = Sizes.of(args)
    P, D = reachable_poses(n.batch, rng)
    rows, res_many = batch_rows(P, D)
    rows.append(single_row(P, D, n.single))
    deg = degraded_poses(n.degraded, rng)
    for p, d in deg[3][:3]:  # load both methods' cached kernels outside the timing
        for m in METHODS:
            ik.solve(ARM, p, d, degrade_method=m)
    rows += degraded_rows(deg)
    rows += numeric_rows(P, D, res_many, n.numeric, args.seed)
    counts = range_counts(n.count, rng)
    st = startup_times()
    first = first_calls(deg, args.baseline_commit)
    write_rows(rows, Path(args.out))
    print_table(rows)
    print_ratios(rows)
    print_start(first, counts, st)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
