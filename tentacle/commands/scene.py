"""``tentacle scene generate|show|check``: make, picture and check inspection scenes."""

from __future__ import annotations

import contextlib
import json
import math

from tentacle.commands.args import CommandInputError, number, output_file, seed

# env.family_params' limit of the ``targets`` parameter (not imported here: the parser is
# built at every start, before any command needs env); a test keeps the two equal.
MAX_TARGETS = 64


def _params(pairs) -> dict:
    """``--param key=value`` pairs; values parsed as JSON where they can be (numbers, lists).

    The values are checked by ``env.generate`` (GenerationError names the parameter).
    """
    from tentacle.env.family_params import GenerationError

    out = {}
    for item in pairs or []:
        k, eq, v = item.partition("=")
        if not eq or not k:
            raise GenerationError(f"--param wants KEY=VALUE, got {item!r}")
        if k in out:
            raise GenerationError(f"--param {k} given twice")
        try:
            out[k] = json.loads(v)
        except json.JSONDecodeError:
            out[k] = v
    return out


def register(sub) -> None:
    from tentacle.commands.ik import add_arm_arguments

    p = sub.add_parser("scene", help="generate, picture or check inspection scenes",
                       description="Inspection scenes: generate one of a family, draw a "
                       "PNG of it, or check that every target has a collision-free IK solution.")
    ss = p.add_subparsers(dest="scene_command", metavar="ACTION")
    ss.required = True
    g = ss.add_parser("generate", help="generate a scene of a family")
    g.add_argument("family", help="shelf, pipes, cavity, occluded or clutter")
    g.add_argument("--seed", type=seed, default=0, help="random seed, >= 0 (default 0)")
    g.add_argument("-o", "--out", type=output_file(".yaml", ".yml"), required=True, help="output scene YAML file")
    g.add_argument("--targets", type=number(1, MAX_TARGETS, integer=True), default=None,
                   help=f"number of targets to keep, 1..{MAX_TARGETS} (default: the family's)")
    g.add_argument("--param", action="append", metavar="KEY=VALUE",
                   help="family parameter, e.g. n_objects=50 or rows=3 (repeatable)")
    g.add_argument("--png", type=output_file(".png"), metavar="FILE.png", help="also write a picture here")
    g.add_argument("--no-certify", action="store_true",
                   help="skip the witness path search (targets stay uncertified)")
    add_arm_arguments(g)
    s = ss.add_parser("show", help="write a PNG picture of a scene")
    s.add_argument("scene", help="scene YAML file")
    s.add_argument("-o", "--out", type=output_file(".png"), required=True, help="output PNG file")
    s.add_argument("--no-solutions", action="store_true",
                   help="do not draw a collision-free IK solution per target")
    add_arm_arguments(s)
    c = ss.add_parser("check", help="check the start and every target of a scene")
    c.add_argument("scene", help="scene YAML file")
    add_arm_arguments(c)
    for q in (g, s, c):
        q.set_defaults(func=run)


def _generate(args, arm) -> int:
    from tentacle import env
    from tentacle.core.files import atomic_path

    if args.family not in env.FAMILIES:
        raise CommandInputError(f"family: unknown scene family {args.family!r}; choose one of {list(env.FAMILIES)}")
    params = _params(args.param)
    if args.no_certify:
        params["certify"] = False
    scene = env.generate(args.family, args.seed, arm=arm, n_targets=args.targets, **params)
    checker = env.CollisionChecker(scene, arm)  # the command's one checker, of its arm
    env.check_witnesses(scene, checker, source=args.out)  # what is written is certified
    with contextlib.ExitStack() as stack:  # the scene and its picture: both or neither
        if args.png:
            witnesses = _solutions(scene, checker)
            env.render_scene(scene, stack.enter_context(atomic_path(args.png)), arm,
                             [q for q in witnesses.values() if q is not None])
        with atomic_path(args.out) as tmp:
            scene.save(tmp)
    uncertified = [t.name for t in scene.targets if t.witness is None]
    print(f"{scene.name}: {len(scene.objects)} objects, {len(scene.targets)} targets, "
          f"{len(scene.targets) - len(uncertified)} certified -> {args.out}")
    if uncertified and not args.no_certify:
        print(f"uncertified (no witness path found; kept): {', '.join(uncertified)}")
    if args.png:
        print(f"picture -> {args.png}")
    return 0


def _solutions(scene, checker) -> dict:
    """``{target name: a collision-free IK solution (6,) or None}`` by the command's checker
    (the last state of the target's witness when it has one)."""
    from tentacle.env.families import target_witness

    return {t.name: target_witness(checker, scene, t.name) for t in scene.targets}


def _show(args, scene, arm) -> int:
    from tentacle import env
    from tentacle.core.files import atomic_path

    qs = []
    checker = env.CollisionChecker(scene, arm)
    if not args.no_solutions and _start_problem(scene, checker) is None:
        qs = [q for q in _solutions(scene, checker).values() if q is not None]
    with atomic_path(args.out) as tmp:
        env.render_scene(scene, tmp, arm, qs)
    print(f"picture of {scene.name} -> {args.out}")
    return 0


def _start_problem(scene, checker) -> str | None:
    """Why the scene's start configuration is not valid (limits or collision), or None."""
    import numpy as np

    q, lim = scene.start_array, checker.arm.limits_array
    out = np.flatnonzero(np.abs(q) > lim)
    if out.size:
        j = int(out[0])
        return (f"start joint {j + 1} = {math.degrees(q[j]):.1f} deg is outside its limit "
                f"+-{math.degrees(lim[j]):.1f} deg")
    if not checker.is_valid(q):
        return "the start configuration collides (with an object or the arm itself)"
    return None


def _check(args, scene, arm) -> int:
    from tentacle import env

    checker = env.CollisionChecker(scene, arm)  # the command's one checker, of its arm
    problem = _start_problem(scene, checker)
    if problem is not None:
        print(f"{scene.name}: start NOT valid: {problem}")
        return 2
    env.check_witnesses(scene, checker, source=args.scene)  # SceneError: one line, exit 1
    witnesses = _solutions(scene, checker)
    bad = [name for name, q in witnesses.items() if q is None]
    for name, q in witnesses.items():
        state = "ok" if q is not None else "NO collision-free IK solution"
        print(f"  {name}: {state}")
    print(f"{scene.name}: start valid, {len(witnesses) - len(bad)}/{len(witnesses)} targets ok")
    return 2 if bad else 0


def run(args) -> int:
    from tentacle import env
    from tentacle.commands.ik import arm_from_args

    arm = arm_from_args(args)
    if args.scene_command == "generate":
        return _generate(args, arm)
    scene = env.Scene.load(args.scene)
    if args.scene_command == "show":
        return _show(args, scene, arm)
    return _check(args, scene, arm)
