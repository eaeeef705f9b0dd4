"""Tracking speed and quality: cycle compute time at 200 Hz (degraded solves included) and the
tool position error at level 5 under a synthetic hand (issue 8 part 4).

Run as ``python -m benchmarks.tracking_speed [--out DIR] [--seeds N] [--duration S]
[--methods events,scan] [--baseline-commit C]``. Every trial runs once per degradation method
(``TrackSettings.degrade_method``), interleaved. Writes ``tracking_speed.csv``: one flat row
per trial (method x scene x motion x seed), units in the column names;
``tracking_cycles.csv``: every cycle's level and compute times; and ``tracking_levels.csv``:
pooled per-level percentiles per method and, with ``--baseline-commit``, for that commit's
own code (unpacked with git archive and run in a subprocess, its tracking loop unchanged).
"""

from __future__ import annotations

import argparse
import csv
import logging
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from tentacle import env
from tentacle import ik
from tentacle.benchmarks import baseline
from tentacle.driver import HandMotionSettings, JointLimits, TrackSettings, synthetic_hand_motion, track

ROOT = Path(__file__).resolve().parent.parent
SCENE = ROOT / "examples" / "scenes" / "cavity-01.yaml"
TARGET = "back-0"
MOTIONS = {
    # tremor and drift only: what the servos face while the user holds still
    "tremor": HandMotionSettings(moves_per_s=0.0),
    # the default hand: drift, tremor and occasional 2-6 cm moves
    "hand": HandMotionSettings(),
    # a restless hand: frequent 5-12 cm moves that leave the reach (degraded solves)
    "restless": HandMotionSettings(moves_per_s=0.5, move_m=(0.05, 0.12)),
}


def free_copy(scene: env.Scene) -> env.Scene:
    """The same target and base without obstacles (isolates the servo limits)."""
    return env.Scene(name=scene.name + "-free", base_position=scene.base_position,
                     base_rpy=scene.base_rpy, targets=scene.targets)


def _pct(x, q) -> float:
    x = np.asarray(x, dtype=float)
    return float(np.percentile(x, q)) if x.size else math.nan


def trackable_amplitudes(limits: JointLimits, f_hz: float) -> dict:
    """Largest joint sinusoid amplitude (rad) at f_hz each rate limit allows (joint 1)."""
    w = 2.0 * math.pi * f_hz
    return {
        "velocity": limits.velocity_rad_s[0] / w,
        "acceleration": limits.acceleration_rad_s2[0] / w ** 2,
        "jerk": limits.jerk_rad_s3[0] / w ** 3,
    }


def level_rows(code: str, cycles) -> list[dict]:
    """Pooled per-level percentiles of (level, wall ms, CPU ms) rows, and over all cycles."""
    a = np.asarray(cycles, dtype=float).reshape(-1, 3)
    rows = []
    for name, sel in [(f"level {v}", a[:, 0] == v) for v in (5, 4, 3, 2, 0)] + [("all", None)]:
        b = a if sel is None else a[sel]
        if not len(b):
            continue
        rows.append({"code": code, "cycles": name, "n": len(b),
                     "cpu_p50_ms": _pct(b[:, 2], 50), "cpu_p90_ms": _pct(b[:, 2], 90),
                     "cpu_p99_ms": _pct(b[:, 2], 99), "wall_p50_ms": _pct(b[:, 1], 50),
                     "wall_p99_ms": _pct(b[:, 1], 99),
                     "wall_over_5ms_pct": 100.0 * float(np.mean(b[:, 1] > 5.0))})
    return rows


def baseline_cycles(commit: str, args) -> list:
    """Run ``commit``'s own tracking benchmark (same trials) and return its cycle rows.

    The child runs in the unpacked tree (see :mod:`benchmarks.baseline`), so it imports that
    commit's packages, whichever layout it has.
    """
    with tempfile.TemporaryDirectory() as tmp:
        tree = baseline.unpack(commit, Path(tmp) / "tree")
        env = dict(os.environ, NUMBA_CACHE_DIR=str(Path(tmp) / "cache"))
        subprocess.run([sys.executable, "-m", "benchmarks.tracking_speed", "--out",
                        str(Path(tmp) / "out"), "--seeds", str(args.seeds), "--duration",
                        str(args.duration), "--rate", str(args.rate)],
                       cwd=tree, env=env, check=True, stdout=subprocess.DEVNULL)
        with (Path(tmp) / "out" / "tracking_cycles.csv").open() as f:
            return [(int(r["level"]), float(r["cycle_compute_ms"]), float(r["cycle_cpu_ms"]))
                    for r in csv.DictReader(f)]


def print_levels(rows: list[dict]) -> None:
    print(f"{'code':22s} {'cycles':8s} {'n':>7s} {'cpu p50':>8s} {'cpu p90':>8s} {'cpu p99':>8s}"
          f" {'wall p50':>9s} {'wall p99':>9s} {'wall>5ms':>9s}")
    for r in rows:
        print(f"{r['code']:22s} {r['cycles']:8s} {r['n']:7d} {r['cpu_p50_ms']:8.2f} "
              f"{r['cpu_p90_ms']:8.2f} {r['cpu_p99_ms']:8.2f} {r['wall_p50_ms']:9.2f} "
              f"{r['wall_p99_ms']:9.2f} {r['wall_over_5ms_pct']:8.2f}%")


def _parse(argv):
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--out", default=str(Path(__file__).resolve().parent / "results"))
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--duration", type=float, default=10.0)
    ap.add_argument("--rate", type=float, default=200.0)
    ap.add_argument("--methods", default="events,scan",
                    help="degradation methods to run, comma-separated (events, scan)")
    ap.add_argument("--baseline-commit", default=None,
                    help="also run this commit's own code on the same trials (e.g. 6577968)")
    return ap.parse_args(argv)


def warm_up(scene: env.Scene, methods: list[str]) -> None:
    """Load each method's compiled kernels (numba's cache) outside the timed trials."""
    for m in methods:
        track(scene, TARGET, synthetic_hand_motion(scene.T_world_base, 0.5, np.random.default_rng(99),
                                                   MOTIONS["restless"]),
              settings=TrackSettings(degrade_method=m))


def trial_row(r, wall_s: float, limits: JointLimits, key: dict, rate_hz: float) -> tuple[dict, np.ndarray]:
    """One flat row of a tracking run, and its (level, wall ms, CPU ms) cycle rows."""
    rec = r.records[1:]  # the first cycle includes one-off set-up (ranges, checker)
    lev = rec["level"]
    c = rec["cycle_compute_s"] * 1e3
    u = rec["cycle_cpu_s"] * 1e3
    e5 = rec["position_error_m"][lev == 5] * 1e3
    d5 = np.degrees(rec["direction_error_rad"][lev == 5])
    s = r.summary
    row = {
        **key, "rate_hz": rate_hz, "duration_s": s.duration_s, "n_cycles": s.n_cycles,
        "wall_s": round(wall_s, 3),
        **{f"time_level{L}_s": s.time_at_level_s[L] for L in (5, 4, 3, 2, 0)},
        "cycle_p50_ms": _pct(c, 50), "cycle_p99_ms": _pct(c, 99), "cycle_max_ms": float(c.max()),
        "cycle_cpu_p50_ms": _pct(u, 50), "cycle_cpu_p99_ms": _pct(u, 99),
        "cycle_degraded_p50_ms": _pct(c[lev != 5], 50),
        "cycle_degraded_p99_ms": _pct(c[lev != 5], 99),
        "cycle_degraded_cpu_p99_ms": _pct(u[lev != 5], 99),
        "n_degraded_cycles": int(np.sum(lev != 5)),
        "pos_err_l5_p50_mm": _pct(e5, 50), "pos_err_l5_p90_mm": _pct(e5, 90),
        "pos_err_l5_p99_mm": _pct(e5, 99),
        "dir_err_l5_p50_deg": _pct(d5, 50), "dir_err_l5_p99_deg": _pct(d5, 99),
        "branch_switches": s.branch_switches,
        "unforced_branch_switches": s.unforced_branch_switches,
        "n_collision_rejected": s.n_collision_rejected, "n_held": s.n_held,
        "qd_max_rad_s": float(np.abs(rec["qd"]).max()),
        "qd_at_limit_fraction": float(np.mean(np.any(
            np.abs(rec["qd"]) > 0.99 * np.array(limits.velocity_rad_s), axis=1))),
    }
    return row, np.stack([lev, c, u], axis=1)


def print_trial(row: dict) -> None:
    print(f"{row['method']:6s} {row['scene']:15s} {row['motion']:8s} seed {row['seed']}: "
          f"L5 {row['time_level5_s']:5.2f} s, "
          f"cycle p50 {row['cycle_p50_ms']:.2f} p99 {row['cycle_p99_ms']:.2f} ms "
          f"(cpu p99 {row['cycle_cpu_p99_ms']:.2f}), degraded p99 {row['cycle_degraded_p99_ms']:.2f} ms "
          f"(n {row['n_degraded_cycles']}), err L5 p50 {row['pos_err_l5_p50_mm']:.2f} "
          f"p99 {row['pos_err_l5_p99_mm']:.2f} mm", flush=True)


def run_trials(scenes: dict, methods: list[str], args) -> tuple[list[dict], dict]:
    """Every (scene, motion, seed, method), methods interleaved: the rows and, per
    (method, motion), the cycle arrays."""
    limits = JointLimits.from_servos(ik.Arm())
    rows, pooled = [], {}
    trials = [(sn, sc, mn, hs, seed, m) for sn, sc in scenes.items() for mn, hs in MOTIONS.items()
              for seed in range(args.seeds) for m in methods]
    for scene_name, scene, motion_name, hs, seed, method in trials:
        motion = synthetic_hand_motion(scene.T_world_base, args.duration,
                                       np.random.default_rng(seed), hs)
        t0 = time.perf_counter()
        r = track(scene, TARGET, motion, rate_hz=args.rate,
                  settings=TrackSettings(degrade_method=method))
        key = {"method": method, "scene": scene_name, "motion": motion_name, "seed": seed}
        row, cycles = trial_row(r, time.perf_counter() - t0, limits, key, args.rate)
        rows.append(row)
        pooled.setdefault((method, motion_name), []).append(cycles)
        print_trial(row)
    return rows, pooled


def _write_csv(path: Path, rows: list[dict]) -> None:
    with path.open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)


def write_cycles(path: Path, pooled: dict) -> None:
    with path.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["method", "motion", "level", "cycle_compute_ms", "cycle_cpu_ms"])
        for (method, name), arrs in pooled.items():
            for a in arrs:
                for lev, c, u in a.tolist():
                    w.writerow([method, name, int(lev), f"{c:.4f}", f"{u:.4f}"])


def print_pooled(pooled: dict) -> None:
    for (method, name), arrs in pooled.items():
        a = np.vstack(arrs)
        deg = a[a[:, 0] != 5]
        print(f"pooled {method:6s} {name:8s}: cycle p50 {_pct(a[:, 1], 50):.2f} p99 "
              f"{_pct(a[:, 1], 99):.2f} ms, cpu p99 {_pct(a[:, 2], 99):.2f} ms; degraded cycles "
              f"{len(deg)}: p99 {_pct(deg[:, 1], 99):.2f} ms (cpu {_pct(deg[:, 2], 99):.2f})")


def pooled_levels(pooled: dict, methods: list[str], args) -> list[dict]:
    """Per-level rows per method and, with ``--baseline-commit``, for that commit's code."""
    levels = []
    for method in methods:
        arrs = [a for (m, _), v in pooled.items() if m == method for a in v]
        levels += level_rows(method, np.vstack(arrs))
    if args.baseline_commit:
        levels += level_rows(f"baseline {args.baseline_commit}",
                             baseline_cycles(args.baseline_commit, args))
    return levels


def print_amplitudes() -> None:
    limits = JointLimits.from_servos(ik.Arm())
    for f_hz in (1.0, 10.0):
        amp = trackable_amplitudes(limits, f_hz)
        print(f"largest joint sinusoid at {f_hz:g} Hz: velocity {amp['velocity']:.2e} rad, "
              f"acceleration {amp['acceleration']:.2e} rad, jerk {amp['jerk']:.2e} rad")


def main(argv=None) -> int:
    args = _parse(argv)
    methods = args.methods.split(",")
    logging.basicConfig(level=logging.WARNING)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    base_scene = env.Scene.load(SCENE)
    warm_up(base_scene, methods)
    rows, pooled = run_trials({"cavity-01": base_scene, "cavity-01-free": free_copy(base_scene)},
                              methods, args)
    paths = out / "tracking_speed.csv", out / "tracking_cycles.csv", out / "tracking_levels.csv"
    _write_csv(paths[0], rows)
    write_cycles(paths[1], pooled)
    print_pooled(pooled)
    levels = pooled_levels(pooled, methods, args)
    _write_csv(paths[2], levels)
    print(f"wrote {paths[0]}, {paths[1]} and {paths[2]}")
    print_levels(levels)
    print_amplitudes()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
