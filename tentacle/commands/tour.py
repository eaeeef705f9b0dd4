"""``tentacle tour``: visit every target of a scene in one motion, write tour.json.

Exit codes: 0 every target visited, 2 some skipped (the file is still written), 1 bad input.
"""

from __future__ import annotations

import argparse

from tentacle.commands.args import (CommandInputError, add_clearance, add_links, approach_m,
                                    approach_settings, collision_model, duration_s, output_file,
                                    seed)
from tentacle.commands.plan import warn_if_sampled, with_clearance

MODELS = ("capsules", "carved")


def register(sub) -> None:
    from tentacle.commands.ik import add_arm_arguments

    p = sub.add_parser(
        "tour", help="plan an inspection tour through the targets of a scene",
        description="Visit the scene's targets (or --targets) from its start in one motion, "
        "choosing the visiting order and each target's IK configuration to make the tour "
        "fastest under the servos' limits; every leg is planned with OMPL and re-checked. "
        "Writes tour.json (schema tentacle.tour/1) and optionally a PNG.")
    p.add_argument("scene", help="scene YAML file")
    p.add_argument("--targets", metavar="A,B,C",
                   help="comma-separated target names, in the given order (default: every "
                   "target of the scene, in file order)")
    p.add_argument("--order", default="optimise", choices=("optimise", "given"),
                   help="optimise the visiting order (default) or keep the given one")
    p.add_argument("--planner", default="RRTConnect", help="OMPL planner of every leg "
                   "(default RRTConnect; see `tentacle plan --help`)")
    p.add_argument("--strategy", default="all-ranges",
                   help="configurations each target offers: all-ranges (default; samples "
                   "over every IK range), all-midpoints, nearest (the midpoint nearest the "
                   "previous configuration), approach (enter and leave each target along its "
                   "tool axis)")
    p.add_argument("--approach", type=approach_m, default=None, metavar="M",
                   help="with --strategy approach: length of each entry and retreat along the "
                   "tool axis in metres, (0, 0.2] (default 0.03)")
    p.add_argument("--time", type=duration_s, default=1.0, metavar="SECONDS",
                   help="planning time limit of each leg in seconds, (0, 3600] (default 1.0)")
    p.add_argument("--seed", type=seed, default=None, help="random seed, >= 0 (default: unseeded)")
    p.add_argument("--model", choices=MODELS, default=None,
                   help="collision model (default capsules; carved with --links)")
    add_links(p)
    p.add_argument("--out", type=output_file(".json"), required=True,
                   help="tour file to write (.json)")
    p.add_argument("--png", type=output_file(".png"),
                   help="also write a picture of the tour here (.png)")
    add_clearance(p, "every state and edge of every leg must")
    add_arm_arguments(p)
    p.set_defaults(func=run)


def parse_targets(text: str | None) -> list[str] | None:
    """``a,b,c`` as a list of names (None: every target); an empty list for ``""``."""
    if text is None:
        return None
    names = [n.strip() for n in text.split(",")]
    if names == [""]:
        return []
    if any(not n for n in names):
        raise CommandInputError(f"--targets: an empty name in {text!r}")
    return names


def check_leg_choices(args) -> None:
    """``--planner`` and ``--strategy`` name a planner and a tour strategy (before the scene
    is loaded or anything is planned); ``tentacle inspect`` plans its tour with them too."""
    from tentacle import planner

    if args.planner not in planner.PLANNERS:
        raise CommandInputError(f"--planner: unknown planner {args.planner!r}; choose one of "
                                f"{planner.planner_names()}")
    if args.strategy not in planner.tour.TOUR_STRATEGIES:
        raise CommandInputError(f"--strategy: unknown tour strategy {args.strategy!r}; choose "
                                f"one of {list(planner.tour.TOUR_STRATEGIES)}")


def _check_choices(args) -> None:
    check_leg_choices(args)
    approach_settings(args)  # --approach only with --strategy approach (issue 23)


def executor_timed(tour):
    """The tour with each leg's duration as ``tentacle execute`` times it (exact mode, the
    servo limits, the default control rate): the table and ``tour.json`` say what runs.

    The planner's time model is the straight-line cost it searches with; the executor also
    rounds every segment up to whole control periods, which is where they differ.
    """
    from tentacle.driver import JointLimits, time_parameterize

    limits = JointLimits.from_servos(tour.arm)
    return tour.with_durations([time_parameterize(leg.path, limits, "exact").duration_s
                                for leg in tour.legs])


def time_model(arm):
    """The tour's cost model from the servos' limits, in the executor's timing space."""
    from tentacle.driver import JointLimits
    from tentacle.driver.ruckig_input import TimingSpace
    from tentacle.planner import MoveTimeModel

    return MoveTimeModel.of(TimingSpace.of(JointLimits.from_servos(arm), "motor"))


def run(args: argparse.Namespace) -> int:
    import numpy as np

    from tentacle import env
    from tentacle import planner
    from tentacle.commands.ik import arm_from_args

    _check_choices(args)
    targets = parse_targets(args.targets)
    arm = arm_from_args(args)
    scene = env.Scene.load(args.scene)
    # the command's one checker
    args.model, links = collision_model(args)
    checker = env.CollisionChecker(scene, arm, model=args.model, link_meshes=links,
                                   clearance_m=args.clearance)
    result = planner.plan_tour(scene, targets, planner=args.planner,
                               strategy=args.strategy, order=args.order, time_limit_s=args.time,
                               rng=np.random.default_rng(args.seed), arm=arm, checker=checker,
                               time_model=time_model(arm),
                               settings=planner.PlanSettings(clearance_m=args.clearance,
                                                             **approach_settings(args)))
    result = with_clearance(executor_timed(result), checker)
    write_files(result, args)
    print_table(result)
    if result.legs:
        if result.min_clearance_m is not None:
            print(f"clearance >= {result.min_clearance_m * 1e3:.2f} mm along the tour")
        warn_if_sampled(result, "tour")
    print(f"tour -> {args.out}")
    if args.png:
        print(f"picture -> {args.png}")
    return 0 if result.complete else 2


def write_files(result, args) -> None:
    """tour.json and its picture: both or neither (the picture is drawn from the file)."""
    import contextlib

    from tentacle import planner
    from tentacle.core.files import atomic_path

    with contextlib.ExitStack() as stack:
        tmp = stack.enter_context(atomic_path(args.out))  # same folder: the scene path holds
        planner.write_tour(result, tmp, scene_path=args.scene, seed=args.seed)
        if args.png:
            from tentacle.content import load
            from tentacle.pictures import render

            content = load(tmp)
            render(content, stack.enter_context(atomic_path(args.png)))


def _branch(b) -> str:
    return "-" if b is None else "".join("+" if v > 0 else "-" for v in b)


def print_table(result) -> None:
    """The legs, the skipped targets and the totals, with the baseline's estimate beside."""
    print(f"{'#':>2s} {'target':18s} {'branch':6s} {'level':>5s} {'waypts':>6s} "
          f"{'length rad':>10s} {'duration s':>10s} {'tries':>5s}")
    for k, leg in enumerate(result.legs, start=1):
        print(f"{k:2d} {leg.target:18s} {_branch(leg.branch):6s} {leg.level:5d} "
              f"{len(leg.path):6d} {leg.length_rad:10.3f} {leg.duration_s:10.2f} "
              f"{leg.attempts:5d}")
    for s in result.skipped:
        print(f" - {s.target:18s} skipped: {s.reason}")
    n = len(result.legs) + len(result.skipped)
    print(f"visited {len(result.legs)}/{n} targets ({result.order_mode} order, "
          f"{result.strategy}, {result.planner}, edges {result.edges}): "
          f"{result.duration_s:.2f} s of motion, "
          f"{result.length_rad:.2f} rad, planned in {result.planning_time_s:.2f} s "
          f"({result.legs_planned} legs planned)")
    print(f"straight-line estimate: this tour {result.estimated_duration_s:.2f} s, baseline "
          f"(given order, nearest midpoints) {result.baseline_duration_s:.2f} s")
