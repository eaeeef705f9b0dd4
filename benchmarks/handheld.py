"""Handheld execution (issue 26 part 5): plans and tours of every scene family executed under
the synthetic hand at three intensities, with compensation and without, in the same run.

Run as ``python -m benchmarks.handheld [--out handheld.csv] [--families shelf,...] [--seeds N]
[--modes compensated,...] [--smoke]``. One flat row per trial (family x motion kind x intensity
x seed x mode; the modes are :data:`MODES`): world
tool error (median, p99; at level 5 with the direction too), time at level 5, pauses,
replans and their latency, collisions at the logged base poses (the FCL back-end, densely
between cycles), cycle compute p99, the duration against the fixed-base duration, and how
much of the plan's own clock the hand leaves reachable at all (``reference_reachable_fraction``).
The replanner (``planner.replan``) is the one ``tentacle execute --hand`` uses.
"""

from __future__ import annotations

import argparse
import logging
import math
import time
from pathlib import Path

import numpy as np

from tentacle import env, ik, planner
from tentacle.benchmarks.rows import write_csv
from tentacle.core.frames import pose_base_from_world
from tentacle.driver import JointLimits, Transmission, synthetic_hand_motion, time_parameterize
from tentacle.driver.handheld import TIMING_SCALE, HandheldSettings, WorldReference, run_handheld
from tentacle.driver.handmotion import HAND_INTENSITIES
from tentacle.driver.tour_timing import time_tour
from tentacle.ik import Arm
from tentacle.planner.replan import replanner

ROOT = Path(__file__).resolve().parent.parent
FAMILIES = ("shelf", "pipes", "cavity", "occluded", "clutter")
RATE_HZ = 200.0
DWELL_S = 0.5
TOUR_TARGETS = 3
#: Samples checked per control cycle between two logged commands (the collision audit).
AUDIT_SAMPLES = 4
#: metres: what the plans and replans keep from the scene (the hand moves the arm after
#: planning, so a plan that grazes an obstacle cannot be compensated without touching it)
PLAN_CLEARANCE_M = 0.005
#: metres: what each cycle's command keeps from the scene where the base is (the base and
#: the arm move on before the next cycle's check; the audit checks with no margin)
CYCLE_CLEARANCE_M = 0.002


def motions(scene, arm, checker, rng) -> dict:
    """``{"plan": (trajectory, fixed-base duration), "tour": ...}`` timed under the scaled
    limits (the handheld timing); a kind the scene cannot give is left out."""
    full = JointLimits.from_servos(arm, Transmission())
    slow = full.scaled(TIMING_SCALE, TIMING_SCALE, TIMING_SCALE)
    out = {}
    for t in scene.targets:
        p = planner.plan(scene, t.name, rng=rng, arm=arm, checker=checker)
        if p.solved:
            out["plan"] = (time_parameterize(p.path, slow, "exact", RATE_HZ),
                           time_parameterize(p.path, full, "exact", RATE_HZ).duration_s)
            break
    names = [t.name for t in scene.targets[:TOUR_TARGETS]]
    tour = planner.plan_tour(scene, names, rng=rng, arm=arm, checker=checker)
    if tour.solved:
        paths = [leg.path for leg in tour.legs]
        out["tour"] = (time_tour(paths, slow, "exact", RATE_HZ, DWELL_S),
                       time_tour(paths, full, "exact", RATE_HZ, DWELL_S).duration_s)
    return out


def collisions(result, motion, fcl) -> int:
    """Cycles whose swept command (``AUDIT_SAMPLES`` between it and the next) collides with
    the base where the motion had it (the FCL back-end: independent of the compiled one)."""
    lg = result.log
    f = np.linspace(0.0, 1.0, AUDIT_SAMPLES, endpoint=False)
    n = 0
    for k in range(len(lg)):
        q1 = lg.q[min(k + 1, len(lg) - 1)]
        Q = lg.q[k] + f[:, None] * (q1 - lg.q[k])
        T = motion.pose(lg.time_s[k])
        n += int(not fcl.is_valid_many(Q, T_world_base=T).all())
    return n


#: The modes each trial runs in: the default compensation; the same with the reference
#: clock's speed kept at 1 whatever the tool error (``slow_above_m=None``, the first pass's
#: clock); the same aiming from the hand's pose with its tremor filtered out
#: (``tremor_cutoff_hz``); and the joint path streamed as planned (the baseline).
MODES = {
    "compensated": HandheldSettings(),
    "comp-full-speed": HandheldSettings(slow_above_m=None),
    "comp-filtered": HandheldSettings(tremor_cutoff_hz=1.5),
    "uncompensated": HandheldSettings(compensate=False),
}


def reachable_fraction(traj, motion, scene, arm, checker) -> float:
    """The fraction of the plan's cycles, on its own clock, at which the planned tool pose is
    reachable exactly (IK level 5) with the base where the hand has it, by some solution
    free there (5 samples per range): how much of the run the hand leaves the arm able to
    hold the reference on time, whatever the controller."""
    ref = WorldReference.of(traj, scene.T_world_base, arm)
    ts = np.arange(0.0, traj.duration_s, 1.0 / RATE_HZ)
    T = [motion.pose(t) for t in ts]
    P, D = zip(*(pose_base_from_world(Tk, *ref.pose(t)) for Tk, t in zip(T, ts)))
    n = 0
    for r, Tk in zip(ik.solve_many(arm, np.array(P), np.array(D), degrade_to=5), T):
        if r.level == 5:
            Q = np.array([g.at(x) for g in r.ranges for x in np.linspace(g.s_min, g.s_max, 5)])
            n += bool(checker.is_valid_many(Q, T_world_base=Tk).any())
    return n / len(ts)


def hand_motion(scene, traj, intensity: str, seed: int):
    """The synthetic hand of one trial, the same in every mode: long enough for the longest
    run the settings allow (the modes share ``max_duration_factor`` and ``max_wait_s``)."""
    s = HandheldSettings()
    span = s.max_duration_factor * traj.duration_s + s.max_wait_s + 5.0
    return synthetic_hand_motion(scene.T_world_base, span, np.random.default_rng(seed),
                                 HAND_INTENSITIES[intensity])


def trial(family, kind, intensity, seed, mode, traj, fixed_s, scene, arm, checker, fcl, motion,
          reachable: float) -> dict:
    """One run of ``traj`` under ``motion`` in ``mode``; ``reachable`` is the motion's
    :func:`reachable_fraction` (it does not depend on the mode)."""
    s = MODES[mode]
    compensate = s.compensate
    full = JointLimits.from_servos(arm, Transmission())
    t0 = time.perf_counter()
    r = run_handheld(traj, motion, scene.T_world_base, arm, checker=checker, limits=full,
                     replanner=replanner(scene, arm, clearance_m=PLAN_CLEARANCE_M,
                                         rng=np.random.default_rng(seed)) if compensate else None,
                     settings=s)
    wall = time.perf_counter() - t0
    S = r.summary
    lat = S.replan_latency_s
    return {
        "family": family, "kind": kind, "intensity": intensity, "seed": seed,
        "mode": mode, "status": r.status,
        "n_cycles": len(r.log),
        "tool_error_p50_m": S.position_error_m["p50"], "tool_error_p99_m": S.position_error_m["p99"],
        "tool_error_level5_p99_m": S.position_error_level5_m["p99"],
        "direction_error_level5_p99_rad": S.direction_error_level5_rad["p99"],
        "dwell_error_max_m": S.dwell_position_error_max_m,
        "level5_fraction": S.fraction_at_level5 if compensate else math.nan,
        "n_pauses": S.n_pauses, "n_replans": S.n_replans, "n_failed_replans": S.n_failed_replans,
        "replan_latency_p50_s": float(np.median(lat)) if lat else math.nan,
        "collisions": collisions(r, motion, fcl),
        "reference_reachable_fraction": reachable,
        "cycle_compute_p99_s": S.cycle_compute_s["p99"],
        "duration_s": S.duration_s, "timed_duration_s": traj.duration_s, "fixed_base_duration_s": fixed_s,
        "wall_s": wall,
    }


def _parse(argv):
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--out", default="handheld.csv", help="CSV of one row per trial")
    ap.add_argument("--families", default=",".join(FAMILIES))
    ap.add_argument("--intensities", default=",".join(HAND_INTENSITIES))
    ap.add_argument("--seeds", type=int, default=2)
    ap.add_argument("--modes", default=",".join(MODES), help=f"some of {', '.join(MODES)}")
    ap.add_argument("--smoke", action="store_true", help="pipes, plan only, normal hand, one seed")
    return ap.parse_args(argv)


def _summary(rows) -> None:
    print(f"{'family':9s} {'kind':5s} {'hand':7s} {'mode':15s} {'err p50/p99 mm':>15s} "
          f"{'L5 p99 mm/deg':>14s} {'L5 %':>5s} {'reach':>5s} {'pause':>5s} {'repl':>4s} {'coll':>4s} {'cyc p99':>7s} {'dur/fixed':>9s}")
    for r in rows:
        print(f"{r['family']:9s} {r['kind']:5s} {r['intensity']:7s} {r['mode']:15s} "
              f"{1e3 * r['tool_error_p50_m']:6.2f}/{1e3 * r['tool_error_p99_m']:7.2f} "
              f"{1e3 * r['tool_error_level5_p99_m']:6.2f}/{math.degrees(r['direction_error_level5_p99_rad']):6.2f} "
              f"{100 * r['level5_fraction']:5.1f} {100 * r['reference_reachable_fraction']:5.1f} {r['n_pauses']:5d} {r['n_replans']:4d} {r['collisions']:4d} "
              f"{1e3 * r['cycle_compute_p99_s']:5.2f}ms {r['duration_s'] / r['fixed_base_duration_s']:9.2f}")


def main(argv=None) -> int:
    args = _parse(argv)
    logging.basicConfig(level=logging.WARNING)
    families = ["pipes"] if args.smoke else args.families.split(",")
    intensities = ["normal"] if args.smoke else args.intensities.split(",")
    seeds = 1 if args.smoke else args.seeds
    modes = args.modes.split(",")
    unknown = sorted(set(modes) - set(MODES))
    if unknown:
        raise SystemExit(f"benchmarks.handheld: unknown mode(s) {unknown}; choose from {list(MODES)}")
    arm = Arm()
    rows = []
    for fam in families:
        scene = env.Scene.load(ROOT / "examples" / "scenes" / f"{fam}-01.yaml")
        planning = env.CollisionChecker(scene, arm, clearance_m=PLAN_CLEARANCE_M)
        checker = env.CollisionChecker(scene, arm, clearance_m=CYCLE_CLEARANCE_M)
        fcl = env.CollisionChecker(scene, arm, backend="fcl")
        kinds = motions(scene, arm, planning, np.random.default_rng(1))
        if args.smoke:
            kinds = {k: v for k, v in kinds.items() if k == "plan"}
        for kind, (traj, fixed_s) in kinds.items():
            for intensity in intensities:
                for seed in range(seeds):
                    motion = hand_motion(scene, traj, intensity, seed)
                    reach = reachable_fraction(traj, motion, scene, arm, checker)
                    for mode in modes:
                        rows.append(trial(fam, kind, intensity, seed, mode, traj, fixed_s,
                                          scene, arm, checker, fcl, motion, reach))
    write_csv(args.out, rows)
    _summary(rows)
    print(f"wrote {args.out} ({len(rows)} trials)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
