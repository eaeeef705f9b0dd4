"""Driver speed: motor-space vs per-joint-share timing side by side, ruckig time per segment,
the exact mode's optimum, and streaming (rate, jitter, tracking error) on the simulated bus.

Run as ``python -m benchmarks.driver_speed [--out DIR] [--paths N] [--segments N] [--plans-per-family N]
[--seed S]``. Writes flat CSVs with units in the column names: ``driver_timing.csv`` (one row
per path, timing space and mode; sets ``plan-like``, ``segment`` and ``plan:<family>``) and
``driver_bus.csv`` (one row per streamed run on the simulated bus, per protocol and space)
and ``driver_tracking.csv`` (the tracking loop in simulated time, per scene, motion, seed and space).
"""

from __future__ import annotations

import argparse
import csv
import logging
import os
import time
from pathlib import Path

import numpy as np

from tentacle.driver import (
    ExecuteSettings,
    JointLimits,
    ServoBus,
    SimulatedBus,
    calibrate,
    execute,
    time_parameterize,
)
from tentacle.driver.timing import segment_optimum_times_s
from tentacle.ik.arm import Arm

SPACES = ("joint", "motor")  # the old per-joint share first: the baseline
MODES = ("exact", "blended")


def always_valid(Q):
    return np.ones(len(Q), dtype=bool)


def typical_path(rng: np.random.Generator, limits: JointLimits) -> np.ndarray:
    """A plan-like path: start to goal with 2-6 perturbed inner waypoints (a simplified RRT path)."""
    pos = np.array(limits.position_rad)
    k = int(rng.integers(4, 9))
    a = rng.uniform(-0.6, 0.6, 6) * pos
    b = rng.uniform(-0.6, 0.6, 6) * pos
    P = a + (b - a) * np.linspace(0.0, 1.0, k)[:, None]
    P[1:-1] += rng.normal(0.0, 0.15, (k - 2, 6))
    return np.clip(P, -0.95 * pos, 0.95 * pos)


def random_segment(rng: np.random.Generator, limits: JointLimits) -> np.ndarray:
    pos = np.array(limits.position_rad)
    return rng.uniform(-0.6, 0.6, (2, 6)) * pos


def time_side_by_side(name: str, i: int, P, limits, is_valid_many, modes=MODES) -> list[dict]:
    """One row per space and mode for one path."""
    rows, base = [], {}
    for space in SPACES:
        optimum = float(np.sum(segment_optimum_times_s(P, limits, space)))
        for mode in modes:
            t0 = time.perf_counter()
            traj = time_parameterize(P, limits, mode, is_valid_many=is_valid_many, space=space)
            wall = time.perf_counter() - t0
            base.setdefault(mode, traj.duration_s)
            rows.append({
                "set": name,
                "path": i,
                "space": space,
                "mode": mode,
                "n_segments": traj.n_segments,
                "duration_s": round(traj.duration_s, 4),
                "exact_optimum_s": round(optimum, 4),
                "duration_vs_optimum": round(traj.duration_s / optimum, 4) if optimum > 0 else 1.0,
                "joint_over_this": round(base[mode] / traj.duration_s, 4) if traj.duration_s > 0 else 1.0,
                "ruckig_per_segment_us": round(1e6 * float(np.mean(traj.calculation_times_s)), 2),
                "parameterize_wall_ms": round(1e3 * wall, 3),
                "n_fallback_segments": len(traj.fallback_segments),
            })
    return rows


def bench_timing(n_paths: int, n_segments: int, rng, limits) -> list[dict]:
    rows = []
    for i in range(n_paths):
        rows += time_side_by_side("plan-like", i, typical_path(rng, limits), limits, always_valid)
    for i in range(n_segments):
        rows += time_side_by_side("segment", i, random_segment(rng, limits), limits, always_valid, ("exact",))
    return rows


def bench_plans(per_family: int, time_limit_s: float, limits, arm) -> list[dict]:
    """Real plans: the planner's simplified paths in scenes of every family, re-checked by
    the scene's collision checker in blended mode."""
    from tentacle import env
    from tentacle import planner

    rows = []
    for family in env.FAMILIES:
        n = 0
        for seed in range(20):
            if n >= per_family:
                break
            scene = env.generate(family, seed, arm=arm)
            checker = env.CollisionChecker(scene, arm)
            for target in scene.targets:
                if n >= per_family:
                    break
                r = planner.plan(scene, target.name, time_limit_s=time_limit_s,
                                 rng=np.random.default_rng(seed), arm=arm, checker=checker)
                if not r.solved:
                    continue
                rows += time_side_by_side(f"plan:{family}", n, r.path, limits, checker.is_valid_many)
                n += 1
        print(f"  {family}: {n} plans timed", flush=True)
    return rows


def bench_bus(rates_hz, repeats: int, rng, limits) -> list[dict]:
    rows = []
    for protocol in (1, 2):
        with SimulatedBus(protocol=protocol) as sim:
            for rate in rates_hz:
                for rep in range(repeats):
                    P = np.vstack([np.zeros(6), typical_path(rng, limits)[1:]])
                    P = P[:3] * 0.5  # ~1-4 s of motion per run
                    for space in SPACES:
                        rows.append(_stream_once(sim, protocol, rate, rep, P, limits, space))
                        r = rows[-1]
                        print(f"protocol {protocol} {rate:g} Hz run {rep} {space:5s}: {r['duration_s']} s, "
                              f"{r['rate_achieved_hz']} Hz, jitter std {r['jitter_std_ms']} ms, "
                              f"tracking max {r['tracking_error_max_deg']} deg", flush=True)
    return rows


def _stream_once(sim, protocol, rate, rep, P, limits, space) -> dict:
    with ServoBus(sim.port, protocol=protocol) as bus:
        bus.connect()
        bus.set_torque(False)
        for sid, t in zip(sim.config.ids, sim.config.initial_ticks):
            sim.set_position(sid, t)
        cal = calibrate(bus)
        traj = time_parameterize(P, limits, "exact", rate_hz=rate, space=space)
        t0 = time.perf_counter()
        # An empty bench, no scene: the stream is measured, the scene re-check is off.
        res = execute(traj, bus, cal, settings=ExecuteSettings(read_rate_hz=min(25.0, rate),
                                                               require_scene_check=False))
        wall = time.perf_counter() - t0
    peak = np.max(np.abs(traj.samples()[2]), axis=0)  # each joint's top speed, rad/s
    moving = peak > 1e-3
    # The simulated servo is a first-order position loop: it lags by speed / gain, so the
    # lag time (error over speed) compares runs at different speeds.
    lag = np.max(res.tracking_error_max_rad[moving] / peak[moving]) if moving.any() else 0.0
    return {
        "protocol": protocol,
        "rate_target_hz": rate,
        "repeat": rep,
        "space": space,
        "duration_s": round(res.duration_s, 3),
        "wall_s": round(wall, 3),
        "n_cycles": res.n_cycles,
        "rate_achieved_hz": round(res.achieved_rate_hz, 3),
        "jitter_std_ms": round(1e3 * res.jitter_std_s, 4),
        "jitter_max_ms": round(1e3 * res.jitter_max_s, 4),
        "n_late_cycles": res.n_late_cycles,
        "n_reads": res.n_reads,
        "tracking_error_max_deg": round(float(np.degrees(res.tracking_error_max_rad.max())), 4),
        "tracking_error_rms_deg": round(float(np.degrees(res.tracking_error_rms_rad.mean())), 4),
        "final_error_max_deg": round(float(np.degrees(np.nanmax(res.final_error_rad))), 4),
        "peak_joint_speed_deg_s": round(float(np.degrees(peak.max())), 2),
        "tracking_lag_max_ms": round(1e3 * float(lag), 2),
    }


def bench_tracking(seconds: float, seeds: int, rate_hz: float = 200.0) -> list[dict]:
    """The handheld tracking loop in simulated time, online ruckig in each space (issue 8's
    scene and hand motions)."""
    from tentacle import env
    from tentacle.benchmarks.tracking_speed import MOTIONS, SCENE, TARGET, free_copy
    from tentacle.driver import TrackSettings, synthetic_hand_motion, track

    base = env.Scene.load(SCENE)
    rows = []
    for scene_name, scene in (("cavity-01-free", free_copy(base)), ("cavity-01", base)):
        for motion_name in ("tremor", "hand"):
            for seed in range(seeds):
                motion = synthetic_hand_motion(scene.T_world_base, seconds, np.random.default_rng(seed),
                                               MOTIONS[motion_name])
                for space in SPACES:
                    r = track(scene, TARGET, motion, rate_hz=rate_hz, settings=TrackSettings(), space=space)
                    rec = r.records[1:]
                    e5 = rec["position_error_m"][rec["level"] == 5] * 1e3
                    rows.append({
                        "scene": scene_name, "motion": motion_name, "seed": seed, "space": space,
                        "duration_s": r.summary.duration_s,
                        "time_level5_s": r.summary.time_at_level_s[5],
                        "pos_err_l5_p50_mm": round(float(np.percentile(e5, 50)), 3) if e5.size else np.nan,
                        "pos_err_l5_p99_mm": round(float(np.percentile(e5, 99)), 3) if e5.size else np.nan,
                        "pos_err_all_p50_mm": round(1e3 * r.summary.position_error_m["p50"], 3),
                        "pos_err_all_p99_mm": round(1e3 * r.summary.position_error_m["p99"], 3),
                    })
    return rows


def summarize_tracking(rows: list[dict]) -> None:
    for scene in sorted({r["scene"] for r in rows}):
        for motion in ("tremor", "hand"):
            for space in SPACES:
                sel = [r for r in rows if r["scene"] == scene and r["motion"] == motion and r["space"] == space]
                print(f"  track {scene:15s} {motion:6s} {space:5s}: level 5 {np.mean([r['time_level5_s'] for r in sel]):.2f} s,"
                      f" error at level 5 p50 {np.median([r['pos_err_l5_p50_mm'] for r in sel]):.2f} mm, p99 "
                      f"{np.median([r['pos_err_l5_p99_mm'] for r in sel]):.2f} mm (median over seeds)")


def write_csv(rows: list[dict], path: Path) -> None:
    with path.open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)


def summarize_timing(rows: list[dict]) -> None:
    sets = sorted({r["set"] for r in rows}, key=lambda s: (s != "plan-like", s != "segment", s))
    print("set, mode: median joint/motor duration ratio | motor vs its exact optimum (median, max) | "
          "joint-space median duration -> motor")
    for name in sets:
        for mode in MODES:
            sel = [r for r in rows if r["set"] == name and r["mode"] == mode]
            new = [r for r in sel if r["space"] == "motor"]
            old = [r for r in sel if r["space"] == "joint"]
            if not new:
                continue
            gain = np.median([r["joint_over_this"] for r in new])
            vs = [r["duration_vs_optimum"] for r in new]
            print(f"  {name:14s} {mode:7s} n={len(new):3d}  {gain:.3f}x | {np.median(vs):.3f}, {max(vs):.3f} | "
                  f"{np.median([r['duration_s'] for r in old]):.2f} s -> {np.median([r['duration_s'] for r in new]):.2f} s"
                  f"  (ruckig {np.median([r['ruckig_per_segment_us'] for r in new]):.1f} us/segment, "
                  f"fallbacks {sum(r['n_fallback_segments'] for r in new)})")


def summarize_bus(rows: list[dict]) -> None:
    for space in SPACES:
        sel = [r for r in rows if r["space"] == space]
        print(f"  bus {space:5s}: duration median {np.median([r['duration_s'] for r in sel]):.2f} s, tracking "
              f"error max median {np.median([r['tracking_error_max_deg'] for r in sel]):.3f} deg "
              f"(worst {max(r['tracking_error_max_deg'] for r in sel):.3f}), rms median "
              f"{np.median([r['tracking_error_rms_deg'] for r in sel]):.3f} deg, final max "
              f"{max(r['final_error_max_deg'] for r in sel):.3f} deg, peak joint speed median "
              f"{np.median([r['peak_joint_speed_deg_s'] for r in sel]):.1f} deg/s, lag (error / speed) median "
              f"{np.median([r['tracking_lag_max_ms'] for r in sel]):.1f} ms")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.driver_speed", description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="benchmarks/results", help="output folder")
    ap.add_argument("--paths", type=int, default=200, help="plan-like paths for the timing benchmark")
    ap.add_argument("--segments", type=int, default=200, help="random single segments")
    ap.add_argument("--plans-per-family", type=int, default=6, help="real plans per scene family (0: none)")
    ap.add_argument("--plan-time", type=float, default=1.0, help="planner time limit per plan, seconds")
    ap.add_argument("--repeats", type=int, default=3, help="streamed runs per protocol and rate")
    ap.add_argument("--rates", default="50,100,200", help="control rates in Hz ('' for none)")
    ap.add_argument("--track-seconds", type=float, default=6.0, help="tracking runs' length (0: none)")
    ap.add_argument("--track-seeds", type=int, default=2)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.WARNING)
    print(f"load average at start: {os.getloadavg()[0]:.2f} {os.getloadavg()[1]:.2f} {os.getloadavg()[2]:.2f}")
    rng = np.random.default_rng(args.seed)
    arm = Arm()
    limits = JointLimits.from_servos(arm)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    timing = bench_timing(args.paths, args.segments, rng, limits)
    if args.plans_per_family:
        timing += bench_plans(args.plans_per_family, args.plan_time, limits, arm)
    write_csv(timing, out / "driver_timing.csv")
    summarize_timing(timing)
    rates = [float(v) for v in args.rates.split(",") if v]
    if rates:
        bus = bench_bus(rates, args.repeats, rng, limits)
        write_csv(bus, out / "driver_bus.csv")
        summarize_bus(bus)
    if args.track_seconds > 0:
        tracking = bench_tracking(args.track_seconds, args.track_seeds)
        write_csv(tracking, out / "driver_tracking.csv")
        summarize_tracking(tracking)
    print(f"load average at end: {os.getloadavg()[0]:.2f} {os.getloadavg()[1]:.2f} {os.getloadavg()[2]:.2f}")
    print(f"wrote {out / 'driver_timing.csv'}" + (f" and {out / 'driver_bus.csv'}" if rates else ""))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
