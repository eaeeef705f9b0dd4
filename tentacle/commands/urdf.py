"""``tentacle urdf > arm.urdf``: the arm's chain as URDF, on standard output."""

from __future__ import annotations

import sys

from tentacle.commands.args import robot_name
from tentacle.commands.ik import add_arm_arguments, arm_from_args


def register(sub) -> None:
    p = sub.add_parser("urdf", help="write the arm's URDF to standard output")
    p.add_argument("--name", type=robot_name, default="tentacle", help="robot name in the URDF "
                   "(letters, digits, _ and -)")
    add_arm_arguments(p)
    p.set_defaults(func=run)


def run(args) -> int:
    from tentacle.ik.urdf import urdf_from_arm

    sys.stdout.write(urdf_from_arm(arm_from_args(args), name=args.name))
    return 0
