"""``tentacle execute plan.json``: time the plan with ruckig and run it on the servos."""

from __future__ import annotations

from tentacle.commands.servo import add_bus_arguments, open_bus


def register(subparsers) -> None:
    p = subparsers.add_parser("execute", help="time a plan.json with ruckig and execute it on the servos")
    p.add_argument("plan", help="plan file written by `tentacle plan` (schema tentacle.plan/1)")
    add_bus_arguments(p)
    p.add_argument("--mode", choices=("exact", "blended"), default="exact",
                   help="exact: stop at every waypoint; blended: pass through them (re-checked)")
    p.add_argument("--rate", type=float, default=100.0, help="control rate in Hz (default 100)")
    p.add_argument("--read-rate", type=float, default=25.0, help="read-back rate in Hz (default 25)")
    p.add_argument("--dry-run", action="store_true", help="time and check the motion, send nothing")
    p.add_argument("--no-approach", action="store_true", help="refuse if the arm is not at the plan's start")
    p.add_argument("--calibration", default=None, help="calibration file (default: the one `tentacle "
                   "calibrate` writes; with --port sim the simulated arm is calibrated at power-up)")
    p.add_argument("--uncalibrated", action="store_true", help="move with zero encoder offsets (unsafe)")
    p.add_argument("--at-end", choices=("hold", "release"), default="hold", help="torque after the motion")
    p.add_argument("--on-fault", choices=("hold", "release"), default="hold", help="torque after a fault")
    p.set_defaults(func=run)


def _checker(plan):
    """The plan scene's ``is_valid_many``, or None (with the reason) if env cannot provide it."""
    try:
        import env
    except ImportError as exc:
        return None, f"env is not available ({exc})"
    try:
        scene = env.Scene.load(str(plan.scene)) if plan.scene is not None else env.Scene(name="empty")
        checker = env.CollisionChecker(scene, plan.arm, model=plan.model)
    except Exception as exc:  # env's own errors: report and carry on without a checker
        return None, f"cannot load the scene ({type(exc).__name__}: {exc})"
    return checker.is_valid_many, None


def run(args) -> int:
    import numpy as np

    from driver import (
        Calibration,
        DriverError,
        ExecuteSettings,
        JointLimits,
        Transmission,
        calibrate,
        check_trajectory,
        default_calibration_path,
        execute,
        load_plan,
        time_parameterize,
    )
    from driver.control_table import control_table

    plan = load_plan(args.plan)
    limits = JointLimits.from_servos(plan.arm, Transmission())
    is_valid_many, why = _checker(plan)
    if is_valid_many is None:
        print(f"warning: no collision checker: {why}")
        if args.mode == "blended":
            print("tentacle execute: blended mode needs the collision checker to re-check the corners")
            return 1
    exact = time_parameterize(plan.path, limits, "exact", args.rate)
    traj = exact
    if args.mode == "blended":
        traj = time_parameterize(plan.path, limits, "blended", args.rate, is_valid_many=is_valid_many)
        note = f", segments {list(traj.fallback_segments)} fell back to exact" if traj.fallback_segments else ""
        print(f"durations: exact {exact.duration_s:.2f} s, blended {traj.duration_s:.2f} s{note}")
    else:
        print(f"duration: exact {exact.duration_s:.2f} s ({exact.n_segments} segments)")
    settings = ExecuteSettings(
        read_rate_hz=args.read_rate,
        at_end=args.at_end,
        on_fault=args.on_fault,
        approach=not args.no_approach,
        allow_uncalibrated=args.uncalibrated,
    )
    calibration = None
    if args.calibration or (args.port != "sim" and not args.uncalibrated):
        calibration = Calibration.load(args.calibration or default_calibration_path())
    if args.dry_run:
        ct = control_table(args.protocol)
        tr = Transmission().with_offsets(calibration.offsets_rad if calibration else np.zeros(6))
        check_trajectory(traj, tr, ct.multi_turn_range, tuple(int(v) for v in args.ids.split(",")),
                         settings.motor_limits)
        print(f"dry run: {len(traj.times_s)} goals at {args.rate:g} Hz within every joint and motor limit; nothing sent")
        return 0
    with open_bus(args) as (bus, sim):
        bus.connect()
        if calibration is None and sim is not None and not args.uncalibrated:
            calibration = calibrate(bus)
            print("simulated arm calibrated at power-up (it starts at its zero pose)")
        try:
            result = execute(traj, bus, calibration, settings=settings, is_valid_many=is_valid_many)
        except DriverError as exc:
            print(f"tentacle execute: stopped: {exc}")
            return 2
    if result.status == "interrupted":
        print("interrupted: the arm was braked and is holding" if args.on_fault == "hold"
              else "interrupted: the arm was braked and released")
        return 130
    deg = np.degrees
    if result.approach_duration_s:
        print(f"approach move: {result.approach_duration_s:.2f} s")
    print(f"executed {result.duration_s:.2f} s: {result.n_cycles} goals at {result.achieved_rate_hz:.1f} Hz "
          f"(jitter std {1e3 * result.jitter_std_s:.2f} ms, max {1e3 * result.jitter_max_s:.2f} ms, "
          f"{result.n_late_cycles} late)")
    print("tracking error max (deg): " + " ".join(f"{v:.2f}" for v in deg(result.tracking_error_max_rad)))
    print("tracking error rms (deg): " + " ".join(f"{v:.2f}" for v in deg(result.tracking_error_rms_rad)))
    print("final error (deg):        " + " ".join(f"{v:.2f}" for v in deg(result.final_error_rad)))
    return 0
