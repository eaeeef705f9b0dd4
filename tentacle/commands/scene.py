"""``tentacle scene generate|show|check``: make, picture and check inspection scenes."""

from __future__ import annotations

import json


def _params(pairs) -> dict:
    """``--param key=value`` pairs; values parsed as JSON where they can be (numbers, lists).

    The values are checked by ``env.generate`` (GenerationError names the parameter).
    """
    from env.family_params import GenerationError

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
    g.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    g.add_argument("-o", "--out", required=True, help="output scene YAML file")
    g.add_argument("--targets", type=int, default=None, help="number of targets to keep")
    g.add_argument("--param", action="append", metavar="KEY=VALUE",
                   help="family parameter, e.g. n_objects=50 or rows=3 (repeatable)")
    g.add_argument("--png", help="also write a picture here")
    g.add_argument("--no-certify", action="store_true",
                   help="skip the witness path search (targets stay uncertified)")
    add_arm_arguments(g)
    s = ss.add_parser("show", help="write a PNG picture of a scene")
    s.add_argument("scene", help="scene YAML file")
    s.add_argument("-o", "--out", required=True, help="output PNG file")
    s.add_argument("--no-solutions", action="store_true",
                   help="do not draw a collision-free IK solution per target")
    add_arm_arguments(s)
    c = ss.add_parser("check", help="check the start and every target of a scene")
    c.add_argument("scene", help="scene YAML file")
    add_arm_arguments(c)
    for q in (g, s, c):
        q.set_defaults(func=run)


def run(args) -> int:
    import env
    from tentacle.commands.ik import arm_from_args

    arm = arm_from_args(args)
    if args.scene_command == "generate":
        params = _params(args.param)
        if args.targets is not None:
            params["targets"] = args.targets
        if args.no_certify:
            params["certify"] = False
        scene = env.generate(args.family, args.seed, arm=arm, **params)
        scene.save(args.out)
        uncertified = [t.name for t in scene.targets if t.witness is None]
        print(f"{scene.name}: {len(scene.objects)} objects, {len(scene.targets)} targets, "
              f"{len(scene.targets) - len(uncertified)} certified -> {args.out}")
        if uncertified and not args.no_certify:
            print(f"uncertified (no witness path found; kept): {', '.join(uncertified)}")
        if args.png:
            witnesses = env.verify_scene(scene, arm)
            env.render_scene(scene, args.png, arm, [q for q in witnesses.values()
                                                    if q is not None])
            print(f"picture -> {args.png}")
        return 0
    scene = env.Scene.load(args.scene)
    if args.scene_command == "show":
        qs = []
        if not getattr(args, "no_solutions", False):
            try:
                qs = [q for q in env.verify_scene(scene, arm).values() if q is not None]
            except env.SceneError:
                qs = []
        env.render_scene(scene, args.out, arm, qs)
        print(f"picture of {scene.name} -> {args.out}")
        return 0
    # check
    try:
        witnesses = env.verify_scene(scene, arm)
    except env.SceneError as exc:
        print(f"{scene.name}: {exc}")
        return 2
    bad = [name for name, q in witnesses.items() if q is None]
    for name, q in witnesses.items():
        state = "ok" if q is not None else "NO collision-free IK solution"
        print(f"  {name}: {state}")
    print(f"{scene.name}: start valid, {len(witnesses) - len(bad)}/{len(witnesses)} targets ok")
    return 2 if bad else 0
