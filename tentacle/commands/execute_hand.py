"""``tentacle execute plan.json|tour.json --hand synthetic|MOTION.csv``: execute while the hand
moves the base, the tool kept on its planned path in the world (issue 26).

Everything is checked before the bus is opened: the flags, the motion (its rate, its start
near the plan's base pose), the plan's scene and the timed motion's re-check. On ``--port
sim`` the simulated servos run in virtual time (the run takes its compute time only; replay it
with ``tentacle view RUN.csv --plan plan.json``).
"""

from __future__ import annotations

import math

import numpy as np

from tentacle.commands.args import CommandInputError

#: The synthetic hand's motion lasts this many times the timed motion plus a margin (seconds),
#: enough for the reference clock's pauses; the run stops before (HandheldSettings).
SYNTHETIC_MARGIN_S = 30.0


def _base_pose(plan):
    T = getattr(plan, "T_world_base", None)
    if T is None:
        raise CommandInputError(f"{plan.source}: the file records no base pose (an older tour): "
                                "--hand needs it; plan the tour again")
    return np.asarray(T, dtype=float)


def _hand_motion(args, T_world_base, duration_s: float):
    """The base motion (``--hand``), checked against the plan's base pose: nothing moved yet."""
    from tentacle.driver import load_base_motion, synthetic_hand_motion
    from tentacle.driver.handheld import HandheldSettings, check_hand_motion

    s = HandheldSettings()
    if args.hand == "synthetic":
        span = s.max_duration_factor * duration_s + s.max_wait_s + SYNTHETIC_MARGIN_S
        motion = synthetic_hand_motion(T_world_base, span, np.random.default_rng(args.seed))
    else:
        motion = load_base_motion(args.hand, T_world_base)
    check_hand_motion(motion, T_world_base, s)
    return motion


def _replanner(scene, arm, model: str, clearance_m: float, seed: int):
    """Plans with the base where the hand has it now (``planner.plan``: certified re-check);
    the benchmark's, so the figures are the command's."""
    from tentacle.planner.replan import replanner

    return replanner(scene, arm, model, clearance_m, np.random.default_rng(seed))


def _timed(plan, args, checker, limits):
    """The motion timed under the scaled limits (headroom for the hand), as execute times it."""
    from tentacle.commands import execute as cmd
    from tentacle.driver.handheld import TIMING_SCALE

    k = TIMING_SCALE
    return cmd._timed(plan, limits.scaled(k, k, k), args, checker)


def _on_bus(plan, traj, motion, calibration, checker, scene, limits, settings, args):
    from tentacle.driver import DriverError, execute, power_up_calibration
    from tentacle.driver.handheld import HandheldSettings

    hand = HandheldSettings(compensate=not args.no_compensation)
    replan = _replanner(scene, plan.arm, plan.model, args.clearance, args.seed)
    q_sim = args.sim_start if args.sim_start is not None else plan.start
    with _open_bus(args, q_sim) as (bus, sim):
        bus.connect()
        if calibration is None and sim is not None and not args.uncalibrated:
            calibration = power_up_calibration(sim.config)
        clock = sim.clock() if sim is not None else None
        kw = {"clock": clock} if clock is not None else {}
        try:
            return execute(traj, bus, calibration, settings=settings, checker=checker,
                           base_motion=motion, T_world_base=_base_pose(plan), arm=plan.arm,
                           handheld=hand, replanner=replan, hand_limits=limits, **kw)
        except DriverError as exc:
            if exc.fault in ("collision", "motion_file"):  # refused before anything was sent
                raise
            print(f"tentacle execute: stopped: {exc}")
            return None


def _open_bus(args, q_sim):
    """The bus: a simulated one in virtual time on ``--port sim``, else the device."""
    import contextlib

    from tentacle.commands.servo import open_bus
    from tentacle.driver import ServoBus, ServoBusConfig, SimulatedBus, SimulatedBusConfig, ticks_at_pose

    if args.port != "sim":
        return open_bus(args, sim_start=q_sim)

    @contextlib.contextmanager
    def virtual():
        cfg = SimulatedBusConfig(protocol=args.protocol, ids=args.ids, initial_ticks=ticks_at_pose(q_sim),
                                 virtual_time=True)
        sim = SimulatedBus(cfg).start()
        print(f"simulated bus (protocol {args.protocol}, virtual time) on {sim.port}")
        try:
            with ServoBus(ServoBusConfig(port=sim.port, protocol=args.protocol, baud=args.baud,
                                         ids=args.ids)) as bus:
                yield bus, sim
        finally:
            sim.close()

    return virtual()


def _report(result, args) -> int:
    run = result.handheld
    s = run.summary
    mode = "uncompensated (joint path as planned)" if args.no_compensation else "compensated"
    print(f"handheld {mode}: {run.status}, {s.duration_s:.2f} s ({len(run.log)} cycles at "
          f"{run.rate_hz:g} Hz; {s.reference_duration_s:.2f} s at a fixed base)")
    e, d = s.position_error_m, s.direction_error_rad
    print(f"world tool error (mm): p50 {1e3 * e['p50']:.2f}  p99 {1e3 * e['p99']:.2f}  max {1e3 * e['max']:.2f};"
          f" direction p99 {math.degrees(d['p99']):.2f} deg")
    if not args.no_compensation:
        e5 = s.position_error_level5_m
        print(f"level 5: {100 * s.fraction_at_level5:.1f} % of the time; error there p99 "
              f"{1e3 * e5['p99']:.2f} mm, direction p99 {math.degrees(s.direction_error_level5_rad['p99']):.2f} deg")
        lat = ", ".join(f"{1e3 * x:.0f} ms" for x in s.replan_latency_s)
        print(f"pauses: {s.n_pauses}; replans: {s.n_replans}" + (f" ({lat})" if lat else "")
              + (f", {s.n_failed_replans} failed" if s.n_failed_replans else "")
              + f"; cycle compute p99 {1e3 * s.cycle_compute_s['p99']:.2f} ms")
    if not math.isnan(s.dwell_position_error_max_m):
        print(f"dwell: tool within {1e3 * s.dwell_position_error_max_m:.2f} mm of the targets")
    for ev in run.events[:20]:
        print(f"  t = {ev.time_s:7.3f} s (plan {ev.ref_time_s:6.3f} s): {ev.text()}")
    if len(run.events) > 20:
        print(f"  ... {len(run.events) - 20} more events (in the log)")
    if args.log:
        from tentacle.core.files import atomic_path

        with atomic_path(args.log) as tmp:
            run.log.write(tmp)
        print(f"wrote {args.log}")
    return {"completed": 0, "interrupted": 130}.get(run.status, 2)


def run_in_hand(plan, calibration, settings, args) -> int:
    """``execute`` with ``--hand``: check everything, then run on the bus and report."""
    from tentacle.commands import execute as cmd
    from tentacle.driver import JointLimits, Transmission

    T = _base_pose(plan)
    if args.dry_run:
        raise CommandInputError("--dry-run with --hand: the hand's motion is only known while it moves")
    scene, problem = cmd._load_scene(plan, no_scene_check=False)
    cmd._check_plan_matches(plan, scene)
    from tentacle import env

    checker = env.CollisionChecker(scene, plan.arm, model=plan.model, clearance_m=args.clearance)
    limits = JointLimits.from_servos(plan.arm, Transmission())
    traj = _timed(plan, args, checker, limits)
    motion = _hand_motion(args, T, traj.duration_s)
    result = _on_bus(plan, traj, motion, calibration, checker, scene, limits, settings, args)
    if result is None:
        return 2
    return _report(result, args)
