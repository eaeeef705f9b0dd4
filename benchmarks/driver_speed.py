"""Driver speed: ruckig time per segment, exact vs blended durations, control rate and jitter.

Run as ``python -m benchmarks.driver_speed [--out DIR] [--paths N] [--seed S]``. Writes two
flat CSVs with units in the column names: ``driver_timing.csv`` (one row per path and mode)
and ``driver_bus.csv`` (one row per streamed run on the simulated bus, per protocol).
"""

from __future__ import annotations

import argparse
import csv
import logging
import time
from pathlib import Path

import numpy as np

from driver import (
    ExecuteSettings,
    JointLimits,
    ServoBus,
    SimulatedBus,
    calibrate,
    execute,
    time_parameterize,
)
from ik.arm import Arm


def typical_path(rng: np.random.Generator, limits: JointLimits) -> np.ndarray:
    """A plan-like path: start to goal with 2-6 perturbed inner waypoints (a simplified RRT path)."""
    pos = np.array(limits.position_rad)
    k = int(rng.integers(4, 9))
    a = rng.uniform(-0.6, 0.6, 6) * pos
    b = rng.uniform(-0.6, 0.6, 6) * pos
    P = a + (b - a) * np.linspace(0.0, 1.0, k)[:, None]
    P[1:-1] += rng.normal(0.0, 0.15, (k - 2, 6))
    return np.clip(P, -0.95 * pos, 0.95 * pos)


def bench_timing(n_paths: int, rng: np.random.Generator, limits: JointLimits) -> list[dict]:
    rows = []
    ok = lambda Q: np.ones(len(Q), dtype=bool)  # noqa: E731 (free space: the timing cost alone)
    for i in range(n_paths):
        P = typical_path(rng, limits)
        exact = None
        for mode in ("exact", "blended"):
            t0 = time.perf_counter()
            traj = time_parameterize(P, limits, mode, is_valid_many=ok)
            wall = time.perf_counter() - t0
            exact = traj if mode == "exact" else exact
            rows.append({
                "path": i,
                "mode": mode,
                "n_segments": traj.n_segments,
                "duration_s": round(traj.duration_s, 4),
                "duration_vs_exact": round(traj.duration_s / exact.duration_s, 4),
                "ruckig_per_segment_us": round(1e6 * float(np.mean(traj.calculation_times_s)), 2),
                "parameterize_wall_ms": round(1e3 * wall, 3),
                "n_fallback_segments": len(traj.fallback_segments),
            })
    return rows


def bench_bus(rates_hz, repeats: int, rng: np.random.Generator, limits: JointLimits) -> list[dict]:
    rows = []
    for protocol in (1, 2):
        with SimulatedBus(protocol=protocol) as sim:
            for rate in rates_hz:
                for rep in range(repeats):
                    with ServoBus(sim.port, protocol=protocol) as bus:
                        bus.connect()
                        bus.set_torque(False)
                        for sid, t in zip(sim.config.ids, sim.config.initial_ticks):
                            sim.set_position(sid, t)
                        cal = calibrate(bus)
                        P = np.vstack([np.zeros(6), typical_path(rng, limits)[1:]])
                        P = P[:3] * 0.5  # ~2-4 s of motion per run
                        traj = time_parameterize(P, limits, "exact", rate_hz=rate)
                        t0 = time.perf_counter()
                        res = execute(traj, bus, cal, settings=ExecuteSettings(read_rate_hz=min(25.0, rate)),
                                      is_valid_many=lambda Q: np.ones(len(Q), bool))
                        wall = time.perf_counter() - t0
                    rows.append({
                        "protocol": protocol,
                        "rate_target_hz": rate,
                        "repeat": rep,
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
                    })
                    print(f"protocol {protocol} {rate:g} Hz run {rep}: {rows[-1]['rate_achieved_hz']} Hz, "
                          f"jitter std {rows[-1]['jitter_std_ms']} ms max {rows[-1]['jitter_max_ms']} ms")
    return rows


def write_csv(rows: list[dict], path: Path) -> None:
    with path.open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.driver_speed", description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="benchmarks/results", help="output folder")
    ap.add_argument("--paths", type=int, default=200, help="paths for the timing benchmark")
    ap.add_argument("--repeats", type=int, default=3, help="streamed runs per protocol and rate")
    ap.add_argument("--rates", default="50,100,200", help="control rates in Hz")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.WARNING)
    rng = np.random.default_rng(args.seed)
    limits = JointLimits.from_servos(Arm())
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    timing = bench_timing(args.paths, rng, limits)
    write_csv(timing, out / "driver_timing.csv")
    ex = [r for r in timing if r["mode"] == "exact"]
    bl = [r for r in timing if r["mode"] == "blended"]
    print(f"timing: {len(ex)} paths, {np.mean([r['n_segments'] for r in ex]):.1f} segments on average")
    print(f"  ruckig per segment: exact {np.median([r['ruckig_per_segment_us'] for r in ex]):.1f} us, "
          f"blended {np.median([r['ruckig_per_segment_us'] for r in bl]):.1f} us (median)")
    print(f"  duration: exact {np.mean([r['duration_s'] for r in ex]):.2f} s, blended "
          f"{np.mean([r['duration_s'] for r in bl]):.2f} s; blended/exact median "
          f"{np.median([r['duration_vs_exact'] for r in bl]):.3f}, "
          f"range {min(r['duration_vs_exact'] for r in bl):.3f}-{max(r['duration_vs_exact'] for r in bl):.3f}")
    rates = [float(v) for v in args.rates.split(",")]
    bus = bench_bus(rates, args.repeats, rng, limits)
    write_csv(bus, out / "driver_bus.csv")
    print(f"wrote {out / 'driver_timing.csv'} and {out / 'driver_bus.csv'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
