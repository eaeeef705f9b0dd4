"""``tentacle inspect``: from a part of a scene and a camera to a coverage tour (issue 25).

Exit codes: 0 the tour sees ``--coverage`` of the coverable samples; 2 it does not, or
nothing can be seen (tour.json is still written, with the coverage figures); 1 bad input.
"""

from __future__ import annotations

import argparse

from tentacle.commands.args import CommandInputError, add_clearance, duration_s, output_file, seed


def _fov(text: str) -> float:
    return _float_in(text, 0.0, 180.0, "degrees", hi_open=True)


def _incidence(text: str) -> float:
    return _float_in(text, 0.0, 90.0, "degrees")


def _coverage(text: str) -> float:
    return _float_in(text, 0.0, 1.0, "")


def _spacing(text: str) -> float:
    return _float_in(text, 0.0, float("inf"), "m", hi_open=True)


def _float_in(text: str, lo: float, hi: float, unit: str, hi_open: bool = False) -> float:
    import math

    span = f"({lo:g}, {hi:g}{')' if hi_open else ']'}" + (f" {unit}" if unit else "")
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number in {span}, got {text!r}") from None
    if not (math.isfinite(v) and lo < v and (v < hi if hi_open else v <= hi)):
        raise argparse.ArgumentTypeError(f"must be a number in {span}, got {text}")
    return v


def _standoff(text: str) -> tuple[float, float]:
    import math

    parts = text.split(",")
    try:
        lo, hi = (float(p) for p in parts)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be MIN,MAX in metres, got {text!r}") from None
    if not (math.isfinite(lo) and math.isfinite(hi)):
        raise argparse.ArgumentTypeError(f"must be finite metres, got {text}")
    if lo < 0:
        raise argparse.ArgumentTypeError(f"MIN must be >= 0 m, got {lo:g}")
    if lo >= hi:
        raise argparse.ArgumentTypeError(f"MIN must be less than MAX, got {lo:g} >= {hi:g}")
    return lo, hi


def register(sub) -> None:
    from tentacle.commands.ik import add_arm_arguments

    p = sub.add_parser(
        "inspect", help="plan a tour of camera views that covers a part of a scene",
        description="Sample the surface of the scene object --part, find camera views on the "
        "tool axis that a collision-free IK range reaches, choose the fewest that see "
        "--coverage of what can be seen, and plan a tour through them. Writes tour.json "
        "(schema tentacle.tour/1, with a coverage section) and optionally a PNG.")
    p.add_argument("scene", help="scene YAML file")
    p.add_argument("--part", required=True, metavar="NAME", help="the scene object to inspect")
    p.add_argument("--fov", type=_fov, default=60.0, metavar="DEG",
                   help="full field-of-view cone in degrees, (0, 180) (default 60)")
    p.add_argument("--standoff", type=_standoff, default=(0.02, 0.08), metavar="MIN,MAX",
                   help="working distance from the tool tip in metres (default 0.02,0.08)")
    p.add_argument("--incidence", type=_incidence, default=60.0, metavar="DEG",
                   help="largest angle between view ray and surface normal, (0, 90] "
                   "(default 60)")
    p.add_argument("--spacing", type=_spacing, default=0.005, metavar="M",
                   help="surface sample spacing in metres (default 0.005)")
    p.add_argument("--coverage", type=_coverage, default=0.95, metavar="F",
                   help="share of the coverable samples to see, (0, 1] (default 0.95)")
    p.add_argument("--planner", default="RRTConnect", help="OMPL planner of every leg")
    p.add_argument("--strategy", default="approach",
                   help="tour strategy (default approach; see `tentacle tour --help`)")
    p.add_argument("--time", type=duration_s, default=1.0, metavar="SECONDS",
                   help="planning time limit of each leg in seconds (default 1.0)")
    p.add_argument("--seed", type=seed, default=None, help="random seed, >= 0 (default: unseeded)")
    p.add_argument("--out", type=output_file(".json"), required=True,
                   help="tour file to write (.json)")
    p.add_argument("--png", type=output_file(".png"),
                   help="also write a picture of the tour and the part's samples (.png)")
    add_clearance(p, "every state and edge of every leg must")
    add_arm_arguments(p)
    p.set_defaults(func=run)


def _check_choices(args, scene) -> None:
    from tentacle import planner
    from tentacle.commands.tour import check_leg_choices

    check_leg_choices(args)
    names = [o.name for o in scene.objects]
    if args.part not in names:
        raise CommandInputError(f"--part: scene {scene.name!r} has no object {args.part!r}; it "
                                f"has {names}")
    tri = planner.inspection.part_triangles(scene.object(args.part))
    n = planner.inspection.sample_count(tri, args.spacing)
    if n > planner.MAX_SAMPLES:
        raise CommandInputError(f"--spacing: {args.spacing:g} m gives {n} samples of part "
                                f"{args.part!r}, more than the limit of {planner.MAX_SAMPLES}")


def run(args: argparse.Namespace) -> int:
    import numpy as np

    from tentacle import env, planner
    from tentacle.commands.ik import arm_from_args
    from tentacle.commands.plan import with_clearance
    from tentacle.commands.tour import executor_timed, time_model, write_files

    arm = arm_from_args(args)
    scene = env.Scene.load(args.scene)
    _check_choices(args, scene)
    camera = planner.Camera(args.fov, args.standoff[0], args.standoff[1], args.incidence)
    checker = env.CollisionChecker(scene, arm, clearance_m=args.clearance)  # the command's one
    result = planner.plan_inspection(
        scene, args.part, camera, coverage=args.coverage, planner=args.planner,
        strategy=args.strategy, time_limit_s=args.time, rng=np.random.default_rng(args.seed),
        spacing_m=args.spacing, arm=arm, checker=checker, time_model=time_model(arm),
        settings=planner.PlanSettings(clearance_m=args.clearance))
    tour = with_clearance(executor_timed(result.tour), checker) if result.tour.legs else result.tour
    write_files(tour, args)
    print_summary(result, tour)
    print(f"tour -> {args.out}")
    if args.png:
        print(f"picture -> {args.png}")
    return 0 if result.reached else 2


def print_summary(result, tour) -> None:
    """Coverage, views and the tour's duration, one line each."""
    c = result.coverage
    pct = 100.0 * result.fraction
    print(f"part {c.part}: {c.samples} samples, {c.coverable} coverable "
          f"({result.reachable}/{result.candidates} candidate views reachable)")
    print(f"coverage: {c.covered}/{c.coverable} coverable samples seen ({pct:.1f}%, "
          f"wanted {result.target})")
    print(f"views: {len(tour.legs)} visited of {len(result.chosen)} chosen"
          + (f", {len(tour.skipped)} skipped" if tour.skipped else ""))
    print(f"tour: {tour.duration_s:.2f} s of motion, planned in {result.planning_time_s:.2f} s")
