"""``tentacle plan``: plan a collision-free path to a scene target or a pose, write plan.json.

Exit codes: 0 solved, 2 not solved (the reason in one line), 1 bad input.
"""

from __future__ import annotations

import argparse

from tentacle.commands.args import (CommandInputError, add_clearance, add_links, approach_m,
                                    approach_settings, collision_model, duration_s, finite,
                                    output_file, seed)

MODELS = ("capsules", "carved")


def register(sub) -> None:
    from tentacle.commands.ik import add_arm_arguments

    p = sub.add_parser(
        "plan", help="plan a collision-free joint path to a target (OMPL)",
        description="Plan from the scene's start to a configuration reaching a target, "
        "using every analytic IK branch and range as goals. Writes plan.json "
        "(schema tentacle.plan/1) and optionally a PNG.")
    p.add_argument("scene", help="scene YAML file")
    which = p.add_mutually_exclusive_group(required=True)
    which.add_argument("--target", metavar="NAME", help="a target of the scene")
    which.add_argument("--pose", type=finite, nargs=6, metavar=("X", "Y", "Z", "DX", "DY", "DZ"),
                       help="tool-tip position (m) and direction, world frame")
    which.add_argument("--all", action="store_true",
                       help="plan every target of the scene and print a table (plan files "
                       "OUT-STEM-TARGET.json, pictures PNG-STEM-TARGET.png)")
    p.add_argument("--planner", default="RRTConnect",
                   help="OMPL planner: RRTConnect (default), RRT, RRTstar, InformedRRTstar, "
                   "SORRTstar, BITstar, AORRTC, PRM, PRMstar, KPIECE1, BKPIECE1, LBKPIECE1, "
                   "FMT, BFMT")
    p.add_argument("--strategy", default="all-ranges",
                   help="goal selection: all-ranges (default), all-midpoints, nearest, "
                   "clearance, random-one, numeric, approach (enter along the tool axis)")
    p.add_argument("--approach", type=approach_m, default=None, metavar="M",
                   help="with --strategy approach: length of the straight entry along the tool "
                   "axis in metres, (0, 0.2] (default 0.03)")
    p.add_argument("--time", type=duration_s, default=1.0, metavar="SECONDS",
                   help="planning time limit in seconds, (0, 3600] (default 1.0)")
    p.add_argument("--seed", type=seed, default=None, help="random seed, >= 0 (default: unseeded)")
    p.add_argument("--model", choices=MODELS, default=None,
                   help="collision model (default capsules; carved with --links)")
    add_links(p)
    p.add_argument("--param", action="append", metavar="NAME=VALUE",
                   help="OMPL planner parameter, e.g. range=0.5 (repeatable)")
    p.add_argument("--first-solution", action="store_true",
                   help="optimising planners stop at their first solution")
    p.add_argument("--out", type=output_file(".json"), default="plan.json",
                   help="plan file to write (default plan.json)")
    p.add_argument("--png", type=output_file(".png"), help="also write a picture of the plan here")
    add_clearance(p, "every state and edge of the path must")
    add_arm_arguments(p)
    p.set_defaults(func=run)


def _params(pairs) -> dict:
    out = {}
    for item in pairs or []:
        if "=" not in item:
            raise CommandInputError(f"--param wants NAME=VALUE, got {item!r}")
        k, v = item.split("=", 1)
        low = v.strip().lower()
        if low in ("true", "false"):
            out[k] = low == "true"
        else:
            try:
                out[k] = int(v)
            except ValueError:
                try:
                    out[k] = float(v)
                except ValueError:
                    raise CommandInputError(f"--param {k}: {v!r} is not a number or true/false") from None
    return out


def _check_names(args) -> None:
    """The planner and strategy exist (before the scene is loaded or anything is planned)."""
    from tentacle import planner

    if args.planner not in planner.PLANNERS:
        raise CommandInputError(f"--planner: unknown planner {args.planner!r}; choose one of "
                                f"{planner.planner_names()}")
    if args.strategy not in planner.STRATEGIES:
        raise CommandInputError(f"--strategy: unknown strategy {args.strategy!r}; choose one of "
                                f"{list(planner.STRATEGIES)}")
    approach_settings(args)


def _write(result, scene, out, png, args) -> None:
    """The plan file and its picture, both or neither (atomic writes, committed together)."""
    import contextlib

    from tentacle import planner
    from tentacle.core.files import atomic_path
    from tentacle.pictures import render_plan

    with contextlib.ExitStack() as stack:
        if png:
            render_plan(result, scene, stack.enter_context(atomic_path(png)))
        with atomic_path(out) as tmp:
            planner.write_plan(result, tmp, scene_path=args.scene, seed=args.seed)  # same folder as out


def with_clearance(motion, checker):
    """``motion`` (a Plan or Tour) with ``min_clearance_m`` measured along its path: a
    certified lower bound of the arm's smallest distance to the scene and between its own
    links (``env.path_clearance``, the true link shapes, without the margin; carved links
    through their covers). Unsolved plans, empty tours and checkers with no certified
    clearance (FCL's distances may overestimate) are returned as they are."""
    import dataclasses

    from tentacle import env

    if not getattr(motion, "solved", True) or len(motion.path) == 0:
        return motion
    if getattr(motion, "legs", None) == () or checker.clearance_bounds(motion.path[:1]) is None:
        return motion
    return dataclasses.replace(motion, min_clearance_m=env.path_clearance(motion.path, checker))


def warn_if_sampled(motion, what: str = "path") -> None:
    """One line on stderr when a path's edges were only sampled, not certified."""
    import sys

    if motion.edges == "sampled":
        res = (f" at {motion.edge_resolution_rad:g} rad" if motion.edge_resolution_rad
               else "")
        print(f"warning: the {what}'s edges were only sampled{res}, not certified "
              f"(collision model {motion.model!r}): a thin obstacle between two samples is "
              "not seen", file=sys.stderr)


def run(args: argparse.Namespace) -> int:
    import numpy as np

    from tentacle import env
    from tentacle import planner
    from tentacle.commands.ik import arm_from_args

    _check_names(args)
    params = _params(args.param)
    arm = arm_from_args(args)
    scene = env.Scene.load(args.scene)
    # the command's one checker
    args.model, links = collision_model(args)
    checker = env.CollisionChecker(scene, arm, model=args.model, link_meshes=links,
                                   clearance_m=args.clearance)
    if args.target is not None:
        target = args.target
        if target not in {t.name for t in scene.targets}:
            _no_target(scene, target)
    elif args.pose is not None:
        target = (args.pose[:3], args.pose[3:])
    rng = np.random.default_rng(args.seed)
    settings = planner.PlanSettings(stop_at_first_solution=args.first_solution,
                                    clearance_m=args.clearance, **approach_settings(args))

    def one(target):
        return with_clearance(planner.plan(scene, target, planner=args.planner,
                                           strategy=args.strategy, time_limit_s=args.time,
                                           rng=rng, arm=arm, checker=checker,
                                           settings=settings, planner_params=params), checker)

    if args.all:
        return _run_all(args, scene, one)
    result = one(target)
    _write(result, scene, args.out, args.png, args)
    s = result.statistics
    name = result.target_name or "pose"
    if result.solved:
        print(f"{name}: solved, level {result.level}, {result.planner}/{result.strategy}, "
              f"{len(result.path)} waypoints, {s.path_length_rad:.3f} rad "
              f"(raw {s.path_length_raw_rad:.3f}), planning {s.planning_time_s * 1e3:.1f} ms, "
              f"{s.goals_offered} goals offered, edges {result.edges}"
              + (f", clearance >= {result.min_clearance_m * 1e3:.2f} mm"
                 if result.min_clearance_m is not None else "") + f" -> {args.out}")
        if result.approach is not None:
            a = result.approach
            print(f"approach: {a.status}, {a.length_m * 1e3:.1f} mm along the tool axis"
                  + (f" from waypoint {a.start_index}" if a.start_index is not None else "")
                  + (f" ({a.reason})" if a.reason else ""))
        warn_if_sampled(result)
    if args.png:
        print(f"picture -> {args.png}")
    if not result.solved:
        print(f"{name}: not solved ({result.status}): {result.reason} -> {args.out}")
        return 2
    return 0


def _no_target(scene, name):
    raise CommandInputError(f"--target: scene {scene.name!r} has no target {name!r}; it has "
                            f"{[t.name for t in scene.targets]}")


def _run_all(args, scene, one) -> int:
    """Every target of the scene: one plan file (and picture with --png) each, and a table."""
    from pathlib import Path

    if not scene.targets:
        raise CommandInputError(f"--all: scene {scene.name!r} has no targets")
    out = Path(args.out)
    png = Path(args.png) if args.png else None
    print(f"{'target':18s} {'level':>5s} {'strategy':11s} {'status':13s} {'plan ms':>8s} "
          f"{'length rad':>10s} {'edges':9s}")
    solved, sampled = 0, None
    for t in scene.targets:
        r = one(t.name)
        if r.solved and r.edges == "sampled":
            sampled = r
        _write(r, scene, out.with_name(f"{out.stem}-{t.name}.json"),
               png.with_name(f"{png.stem}-{t.name}.png") if png else None, args)
        solved += r.solved
        length = f"{r.statistics.path_length_rad:10.3f}" if r.solved else f"{'-':>10s}"
        print(f"{t.name:18s} {r.level:>5d} {r.strategy:11s} {r.status!s:13s} "
              f"{r.statistics.planning_time_s * 1e3:8.1f} {length} {r.edges if r.solved else '-':9s}")
    print(f"{solved}/{len(scene.targets)} solved")
    if sampled is not None:
        warn_if_sampled(sampled, "paths")
    return 0 if solved == len(scene.targets) else 2
