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
from pathlib import Path

import numpy as np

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
from tentacle import ik
t1 = time.perf_counter()
arm = ik.Arm()
ik.solve(arm, [0.12, 0.1, 0.08], [0, 0, 1])
t2 = time.perf_counter()
poses = json.loads(sys.argv[1])
out = {"import_s": t1 - t0, "first_level5_s": t2 - t1}
for name, (p, d) in poses.items():
    t = time.perf_counter()
    ik.solve(arm, p, d)
    out["first_" + name + "_s"] = time.perf_counter() - t
print(json.dumps(out))
"""


def first_call_times(tree: Path, poses: dict, repeats: int = 3) -> dict:
    """Median over fresh processes (numba cache warm, in a private directory) of the import
    and the first solve at each level, running the ``ik`` package of ``tree``."""
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache, PYTHONPATH=str(tree))
        runs = []
        for k in range(repeats + 1):  # the first run fills the cache (compiles)
            r = subprocess.run([sys.executable, "-c", _FIRST_CALLS, json.dumps(poses)],
                               env=env, cwd=tree, capture_output=True, text=True, check=True)
            if k:
                runs.append(json.loads(r.stdout.strip().splitlines()[-1]))
    return {key: float(np.median([r[key] for r in runs])) for key in runs[0]}


def baseline_tree(commit: str, dest: Path) -> Path:
    """The ik and core packages of ``commit``, unpacked into dest (git archive)."""
    data = subprocess.run(["git", "-C", str(ROOT), "archive", commit, "ik", "core"],
                          capture_output=True, check=True).stdout
    subprocess.run(["tar", "-x", "-C", str(dest)], input=data, check=True)
    return dest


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


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="small sizes (a smoke run)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default="benchmarks/results/ik_speed.csv")
    ap.add_argument("--n-degraded", type=int, default=200, help="poses per degraded level")
    ap.add_argument("--baseline-commit", default=BASELINE_COMMIT,
                    help="commit whose ik package the first-call times are compared with")
    args = ap.parse_args(argv)
    rng = np.random.default_rng(args.seed)
    n_batch = 2000 if args.quick else 50000
    n_single = 300 if args.quick else 3000
    n_deg = 5 if args.quick else args.n_degraded
    n_num = 10 if args.quick else 100
    n_count = 5000 if args.quick else 100000
    rows = []

    L, M, scale = kernel_params(ARM)
    P, D = reachable_poses(n_batch, rng)
    ik.solve_many(ARM, P[:10], D[:10])  # compile / load the cache outside the timing

    # batched: the compiled kernel alone, and solve_many with its result objects
    Pn = np.ascontiguousarray(P / scale)
    Dc = np.ascontiguousarray(D)
    out = np.empty((len(P), kernel.MAX_SOLUTIONS, kernel.RANGE_FIELDS))
    qout = np.empty((len(P), kernel.MAX_SOLUTIONS, 6))
    counts = np.empty(len(P), dtype=np.int64)
    dt, _ = timeit(kernel.solve_batch, L, M, Pn, Dc, out, qout, counts)
    rows.append(dict(method="analytic kernel (batch)", n_poses=len(P), time_total_s=dt,
                     poses_per_s=len(P) / dt, median_us=np.nan, p90_us=np.nan, p99_us=np.nan,
                     cpu_median_us=np.nan, cpu_p99_us=np.nan,
                     success_rate=float(np.mean(counts > 0)), coverage=1.0))
    dt, res_many = timeit(ik.solve_many, ARM, P, D)
    rows.append(dict(method="analytic solve_many", n_poses=len(P), time_total_s=dt,
                     poses_per_s=len(P) / dt, median_us=np.nan, p90_us=np.nan, p99_us=np.nan,
                     cpu_median_us=np.nan, cpu_p99_us=np.nan,
                     success_rate=float(np.mean([r.level == 5 for r in res_many])),
                     coverage=1.0))

    # single calls
    lat = []
    for i in range(n_single):
        t = time.perf_counter()
        ik.solve(ARM, P[i], D[i])
        lat.append(time.perf_counter() - t)
    lat = np.array(lat) * 1e6
    rows.append(dict(method="analytic solve (single)", n_poses=n_single,
                     time_total_s=lat.sum() / 1e6, poses_per_s=n_single / (lat.sum() / 1e6),
                     median_us=np.median(lat), p90_us=np.percentile(lat, 90),
                     p99_us=np.percentile(lat, 99), cpu_median_us=np.nan, cpu_p99_us=np.nan,
                     success_rate=1.0, coverage=1.0))

    # degraded solves, per level, both methods on the same poses
    deg = degraded_poses(n_deg, rng)
    for p, d in deg[3][:3]:  # load both methods' cached kernels outside the timing
        for m in METHODS:
            ik.solve(ARM, p, d, degrade_method=m)
    rows += degraded_rows(deg)

    # numeric baseline on the same reachable poses
    for starts in (1, 8, 32):
        lat, ok, cov = [], [], []
        nrng = np.random.default_rng(args.seed + starts)
        for i in range(n_num if starts < 32 else max(3, n_num // 4)):
            t = time.perf_counter()
            num = solve_numeric(ARM, P[i], D[i], rng=nrng, starts=starts)
            lat.append(time.perf_counter() - t)
            ok.append(num.solutions.shape[0] > 0)
            cov.append(coverage(res_many[i], num.solutions, P[i], D[i]))
        lat = np.array(lat) * 1e6
        rows.append(dict(method=f"numeric least_squares K={starts}", n_poses=len(lat),
                         time_total_s=lat.sum() / 1e6, poses_per_s=len(lat) / (lat.sum() / 1e6),
                         median_us=np.median(lat), p90_us=np.percentile(lat, 90),
                         p99_us=np.percentile(lat, 99), cpu_median_us=np.nan,
                         cpu_p99_us=np.nan, success_rate=float(np.mean(ok)),
                         coverage=float(np.nanmean(cov))))

    # the largest number of ranges of one pose
    Pc, Dc2 = reachable_poses(n_count, rng)
    Pcn = np.ascontiguousarray(Pc / scale)
    out = np.empty((len(Pc), kernel.MAX_SOLUTIONS, kernel.RANGE_FIELDS))
    qout = np.empty((len(Pc), kernel.MAX_SOLUTIONS, 6))
    counts = np.empty(len(Pc), dtype=np.int64)
    kernel.solve_batch(L, M, Pcn, np.ascontiguousarray(Dc2), out, qout, counts)
    hist = np.bincount(counts)

    st = startup_times()
    first_poses = {f"level{lvl}": (deg[lvl][0][0].tolist(), deg[lvl][0][1].tolist())
                   for lvl in (4, 3, 2)}
    with tempfile.TemporaryDirectory() as tmp:
        first = {"this tree": first_call_times(ROOT, first_poses),
                 f"baseline {args.baseline_commit}":
                 first_call_times(baseline_tree(args.baseline_commit, Path(tmp)), first_poses)}

    path = Path(args.out)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp")
    with tmp.open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    tmp.replace(path)

    print(f"{'method':42s} {'poses':>7s} {'poses/s':>10s} {'median us':>10s} {'p90 us':>10s}"
          f" {'p99 us':>10s} {'cpu p50':>8s} {'cpu p99':>8s} {'success':>8s} {'coverage':>8s}")
    for r in rows:
        print(f"{r['method']:42s} {r['n_poses']:7d} {r['poses_per_s']:10.0f} "
              f"{r['median_us']:10.1f} {r['p90_us']:10.1f} {r['p99_us']:10.1f} "
              f"{r['cpu_median_us']:8.1f} {r['cpu_p99_us']:8.1f} "
              f"{r['success_rate']:8.3f} {r['coverage']:8.3f}")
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
    for tree, t in first.items():
        print(f"first calls, fresh process, warm cache ({tree}): "
              + ", ".join(f"{k} {v:.3f} s" for k, v in t.items()))
    print(f"largest number of ranges over {len(Pc)} reachable poses: {int(counts.max())}; "
          f"histogram {hist.tolist()}")
    print(f"start-up incl. first level-5 and level-2 solve: cold (compile) {st['cold']:.1f} s, "
          f"warm (cache) {st['warm']:.2f} s")
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
