"""``tentacle render plan.json | SCENE.yaml -o out.png``: a headless picture of it."""

from __future__ import annotations

from tentacle.commands.args import image_size, output_file


def register(sub) -> None:
    from tentacle.commands.view import add_content_arguments
    from tentacle.pictures import DEFAULT_SIZE_PX, VIEWS

    p = sub.add_parser("render", help="write a PNG of a scene, its IK or a plan",
                       description="Draw what `tentacle view` shows into a PNG (matplotlib): "
                       "obstacles, targets, the IK ghost arms by branch with L, the planes "
                       "and the ranges, and a plan's motion and tip trace.")
    add_content_arguments(p)
    p.add_argument("-o", "--out", type=output_file(".png"), required=True, help="output PNG file")
    p.add_argument("--view", choices=sorted(VIEWS), default="iso",
                   help="camera: iso (default), top or side")
    p.add_argument("--size", type=image_size, default=DEFAULT_SIZE_PX, metavar="WxH",
                   help="image size in pixels, each in [100, 8192] (default %dx%d)" % DEFAULT_SIZE_PX)
    p.add_argument("--no-ik", action="store_true",
                   help="leave out the IK ghosts, L, the planes and the ranges")
    p.add_argument("--title", help="replace the title")
    p.set_defaults(func=run)


def run(args) -> int:
    from tentacle.core.files import atomic_path
    from tentacle.commands.view import load_content
    from tentacle.pictures import render

    content = load_content(args)
    with atomic_path(args.out) as tmp:
        w, h = render(content, tmp, view=args.view, size_px=args.size,
                      show_ik=not args.no_ik, title=args.title)
    print(f"picture of {content.name} ({args.view}, {w}x{h}) -> {args.out}")
    return 0
