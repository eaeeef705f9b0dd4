"""``tentacle execute plan.json``: time the plan with ruckig, re-check it against its scene and
run it on the servos (or only check it, ``--dry-run``).

Nothing moves before the plan's scene is loaded, the plan's start is found to be the scene's,
and the whole timed motion (approach, corners and all) is re-checked for collisions: a
hand-edited plan that runs through an obstacle is refused, in the dry run as in the real run.
"""

from __future__ import annotations

import math
import sys

from tentacle.commands.args import (CommandInputError, add_clearance, check_within_limits, joint_vector,
                                    number, output_file, rate_hz, seed)
from tentacle.commands.servo import add_bus_arguments, open_bus

# A tour holds still this long at each target by default (seconds): the inspection image.
DWELL_S = 0.5
# Control rate of a handheld execution by default (the tracking loop's), Hz.
HAND_RATE_HZ = 200.0
# Plain progress lines (not a TTY) are printed this often (seconds of motion).
PROGRESS_PERIOD_S = 1.0


def register(subparsers) -> None:
    p = subparsers.add_parser("execute", help="time a plan.json or tour.json with ruckig and execute it on the servos")
    p.add_argument("plan", help="plan file written by `tentacle plan` (schema tentacle.plan/1) or "
                   "tour file written by `tentacle tour` (tentacle.tour/1)")
    p.add_argument("--dwell", type=number(0.0, 3600.0, unit="s"), default=None, metavar="S",
                   help=f"a tour: seconds held still at each target, [0, 3600] (default {DWELL_S:g})")
    add_bus_arguments(p)
    p.add_argument("--mode", choices=("exact", "blended"), default="exact",
                   help="exact: stop at every waypoint; blended: pass through them (re-checked)")
    p.add_argument("--rate", type=number(1.0, 1000.0, unit="Hz"), default=None,
                   help="control rate in Hz, [1, 1000] (default 100; 200 with --hand)")
    p.add_argument("--hand", default=None, metavar="synthetic|MOTION.csv",
                   help="the hand moves the base: 'synthetic' (the synthetic hand, --seed) or a CSV "
                   "as `tentacle track --motion` reads; the tool is kept on its planned path in the world")
    p.add_argument("--seed", type=seed, default=1, help="seed of the synthetic hand, >= 0 (default 1)")
    p.add_argument("--log", type=output_file(".csv"), default=None, metavar="RUN.csv",
                   help="with --hand: write one row per control cycle (replay with `tentacle view RUN.csv`)")
    p.add_argument("--no-compensation", action="store_true",
                   help="with --hand: stream the joint path as planned while the hand moves (the baseline)")
    p.add_argument("--read-rate", type=rate_hz, default=25.0, help="read-back rate in Hz, (0, 1000] (default 25)")
    p.add_argument("--dry-run", action="store_true", help="time and check the motion, send nothing")
    p.add_argument("--no-approach", action="store_true", help="refuse if the arm is not at the plan's start")
    add_clearance(p, "the re-check: the timed motion must")
    p.add_argument("--no-scene-check", action="store_true",
                   help="execute even without a loadable scene to re-check the motion against (UNSAFE)")
    p.add_argument("--sim-start", type=joint_vector, default=None, metavar="Q1,...,Q6",
                   help="with --port sim: the simulated arm's starting joint angles in radians "
                   "(default: the plan's start)")
    p.add_argument("--calibration", default=None, help="calibration file (default: the one `tentacle "
                   "calibrate` writes; with --port sim the simulated arm's own)")
    p.add_argument("--uncalibrated", action="store_true", help="move with zero encoder offsets (unsafe)")
    p.add_argument("--at-end", choices=("hold", "release"), default="hold", help="torque after the motion")
    p.add_argument("--on-fault", choices=("hold", "release"), default="hold", help="torque after a fault")
    p.set_defaults(func=run)


def _load_scene(plan, no_scene_check: bool):
    """``(scene, None)``, or ``(None, why)`` when there is no loadable scene and --no-scene-check."""
    from tentacle import env

    problem = None
    if plan.scene_path is None:
        problem = f"plan {plan.source} names no scene"
    elif not plan.scene_path.is_file():
        problem = f"the plan's scene {plan.scene_path} does not exist"
    else:
        try:
            return env.Scene.load(str(plan.scene_path)), None
        except env.SceneError as exc:
            problem = f"the plan's scene cannot be loaded ({exc})"
    if not no_scene_check:
        raise CommandInputError(f"{problem}: the motion cannot be re-checked for collisions; "
                                "refusing (pass --no-scene-check to execute it unchecked)")
    return None, problem


def _check_plan_matches(plan, scene) -> None:
    """The plan was made in this scene: same start, same base pose (the scene may have changed)."""
    from tentacle.planner import PlanFileError

    try:
        plan.check_scene(scene)
    except PlanFileError as exc:
        raise CommandInputError(str(exc)) from None


def _scene_checker(plan, args):
    """The plan scene's collision checker for the plan's arm and model, or None (--no-scene-check,
    after every other argument was found good: the warning is the last word before the work)."""
    from tentacle import env

    scene, problem = _load_scene(plan, args.no_scene_check)
    if scene is None:
        if args.mode == "blended":
            raise CommandInputError("--mode blended needs the plan's scene to re-check the corners; "
                                    "use --mode exact with --no-scene-check")
        print(f"warning: {problem}; --no-scene-check: the motion is NOT checked for collisions",
              file=sys.stderr)
        return None
    _check_plan_matches(plan, scene)
    return env.CollisionChecker(scene, plan.arm, model=plan.model, clearance_m=args.clearance)


def _read_motion(path, args):
    """The plan or tour to execute (``planner.read_motion``: the file parsed once); a tour's
    legs chain and keep the joint limits (checked by its reader) before anything moves."""
    from tentacle.planner import Tour, read_motion

    motion = read_motion(path)
    if args.dwell is not None and not isinstance(motion, Tour):
        raise CommandInputError("--dwell: only a tour (tentacle.tour/1) holds at its targets")
    return motion.require_solved()


def _timed_tour(tour, limits, args, checker):
    from tentacle.driver.tour_timing import time_tour

    dwell = DWELL_S if args.dwell is None else args.dwell
    paths = [leg.path for leg in tour.legs]
    valid = checker.is_valid_many if args.mode == "blended" else None
    traj = time_tour(paths, limits, args.mode, args.rate, dwell, is_valid_many=valid)
    held = len(paths) * math.ceil(dwell * args.rate - 1e-9) / args.rate  # as time_tour holds
    print(f"tour: {len(paths)} legs ({args.mode}), {dwell:g} s at each target: "
          f"{traj.duration_s:.2f} s ({traj.duration_s - held:.2f} s of motion)")
    return traj


def _timed(plan, limits, args, checker):
    from tentacle.driver import time_parameterize
    from tentacle.planner import Tour

    if isinstance(plan, Tour):
        return _timed_tour(plan, limits, args, checker)
    k = plan.approach_start_index  # approach strategy: one straight motion (issue 23)
    exact = time_parameterize(plan.path, limits, "exact", args.rate, approach_start_index=k)
    if args.mode == "exact":
        print(f"duration: exact {exact.duration_s:.2f} s ({exact.n_segments} segments)")
        return exact
    traj = time_parameterize(plan.path, limits, "blended", args.rate, is_valid_many=checker.is_valid_many,
                             approach_start_index=k)
    note = f", segments {list(traj.fallback_segments)} fell back to exact" if traj.fallback_segments else ""
    print(f"durations: exact {exact.duration_s:.2f} s, blended {traj.duration_s:.2f} s{note}")
    return traj


def _calibration(args):
    """The calibration file's offsets, or None (the simulated arm's own, or --uncalibrated)."""
    from tentacle.driver import Calibration, default_calibration_path

    if args.calibration or (args.port != "sim" and not args.uncalibrated):
        return Calibration.load(args.calibration or default_calibration_path(), port=args.port)
    return None


def _dry_run(traj, calibration, checker, args, settings) -> int:
    import numpy as np

    from tentacle.driver import Transmission, preflight
    from tentacle.driver.control_table import control_table

    # driver.execute's own pre-flight, without the arm's position: the same verdict
    tr = Transmission().with_offsets(calibration.offsets_rad if calibration else np.zeros(6))
    preflight(traj, tr, control_table(args.protocol).multi_turn_range, args.ids, settings, checker)
    scene = "collision-free in its scene" if checker is not None else "NOT checked for collisions"
    print(f"dry run: {len(traj.times_s)} goals at {args.rate:g} Hz within every joint and motor limit, "
          f"{scene}; nothing sent")
    return 0


class _Progress:
    """Prints execution progress: one rewritten line on a TTY, a plain line a second otherwise."""

    def __init__(self, stream=None):
        self.stream = stream or sys.stdout
        self.tty = self.stream.isatty()
        self.last = None  # (phase, time) of the last plain line

    def __call__(self, p) -> None:
        text = (f"{p.phase} t {p.time_s:6.2f}/{p.duration_s:.2f} s  segment {p.segment + 1}/{p.n_segments}  "
                f"tracking error {math.degrees(p.tracking_error_rad):.2f} deg")
        if self.tty:
            self.stream.write("\r" + text + "\033[K")
            self.stream.flush()
            return
        if self.last is None or self.last[0] != p.phase or p.time_s - self.last[1] >= PROGRESS_PERIOD_S \
                or p.time_s >= p.duration_s - 1e-3:
            print(text, file=self.stream, flush=True)
            self.last = (p.phase, p.time_s)

    def done(self) -> None:
        if self.tty:
            self.stream.write("\n")


def _on_bus(traj, plan, calibration, checker, args, settings) -> int:
    from tentacle.driver import DriverError, execute, power_up_calibration

    q_sim = args.sim_start if args.sim_start is not None else plan.start
    with open_bus(args, sim_start=q_sim) as (bus, sim):
        bus.connect()
        if calibration is None and sim is not None and not args.uncalibrated:
            calibration = power_up_calibration(sim.config)
            where = "--sim-start" if args.sim_start is not None else "the plan's start"
            print(f"simulated arm at {where}, calibrated at its zero pose")
        progress = _Progress()
        try:
            result = execute(traj, bus, calibration, settings=settings, checker=checker, progress=progress)
        except DriverError as exc:
            progress.done()
            if exc.fault == "collision":  # refused before anything was sent: the plan is unsafe
                raise
            print(f"tentacle execute: stopped: {exc}")
            return 2
        progress.done()
    return _report(result, args)


def _report(result, args) -> int:
    import numpy as np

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


def _check_hand_flags(args) -> None:
    if args.hand is None:
        for flag, given in (("--no-compensation", args.no_compensation), ("--log", args.log is not None)):
            if given:
                raise CommandInputError(f"{flag} needs --hand synthetic|MOTION.csv")
    elif args.port != "sim":
        # The hand's motion here is a model or a recording, not the base's live pose: on
        # hardware the arm would compensate a motion that is not happening, away from what
        # the pre-flight checked. Until a live base tracker exists (issue 26), sim only.
        raise CommandInputError(f"--hand runs on the simulated bus only (--port sim), not on "
                                f"{args.port!r}: the hand's motion is a model or a recording, "
                                "not the live base pose")
    args.rate = args.rate if args.rate is not None else (HAND_RATE_HZ if args.hand else 100.0)


def run(args) -> int:
    from tentacle.driver import ExecuteSettings, JointLimits, Transmission

    _check_hand_flags(args)
    if args.sim_start is not None and args.port != "sim":
        raise CommandInputError(f"--sim-start needs --port sim, got --port {args.port}")
    plan = _read_motion(args.plan, args)
    if args.sim_start is not None:
        check_within_limits("--sim-start", args.sim_start, plan.arm.limits)
    settings = ExecuteSettings(
        read_rate_hz=min(args.read_rate, args.rate),
        at_end=args.at_end,
        on_fault=args.on_fault,
        approach=not args.no_approach,
        require_scene_check=not args.no_scene_check,
        allow_uncalibrated=args.uncalibrated,
    )
    calibration = _calibration(args)
    if args.hand is not None:
        from tentacle.commands.execute_hand import run_in_hand

        return run_in_hand(plan, calibration, settings, args)
    checker = _scene_checker(plan, args)
    traj = _timed(plan, JointLimits.from_servos(plan.arm, Transmission()), args, checker)
    if args.dry_run:
        return _dry_run(traj, calibration, checker, args, settings)
    return _on_bus(traj, plan, calibration, checker, args, settings)
