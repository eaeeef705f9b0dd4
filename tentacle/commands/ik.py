"""``tentacle ik X Y Z DX DY DZ``: every IK solution and range of a pose."""

from __future__ import annotations

import argparse
import json

import numpy as np

from tentacle.commands.args import finite, number

LINK_LENGTH_M = number(0.0, 10.0, lo_open=True, unit="m")
LIMIT_DEG = number(0.0, 179.999, lo_open=True, unit="degrees")


def add_arm_arguments(parser: argparse.ArgumentParser) -> None:
    """--lengths / --limits-deg, shared by the commands that build an Arm."""
    parser.add_argument("--lengths", type=LINK_LENGTH_M, nargs=7, metavar="A",
                        help="link lengths a0..a6 in metres, (0, 10] (default 0.05 each)")
    parser.add_argument("--limits-deg", type=LIMIT_DEG, nargs=6, metavar="M",
                        help="joint limits m1..m6 in degrees, (0, 180) (default the paper's)")


def arm_from_args(args):
    from tentacle import ik
    from tentacle.ik.arm import DEFAULT_LENGTHS_M, DEFAULT_LIMITS_DEG

    return ik.Arm.from_degrees(args.lengths or DEFAULT_LENGTHS_M,
                               args.limits_deg or DEFAULT_LIMITS_DEG)


def register(sub) -> None:
    p = sub.add_parser("ik", help="solve the analytic 5-DoF IK of a pose (base frame)",
                       description="Every solution range of a tool pose, degrading "
                       "gracefully when it is out of reach.")
    for name in ("x", "y", "z"):
        p.add_argument(name, type=finite, help=f"tool-tip {name} in metres, base frame")
    for name in ("dx", "dy", "dz"):
        p.add_argument(name, type=finite, help=f"tool direction {name[1]} component")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.add_argument("--radians", action="store_true", help="print angles in radians")
    add_arm_arguments(p)
    p.set_defaults(func=run)


LEVEL_TEXT = {
    5: "5 (pose reached)",
    4: "4 (position reached, yaw or pitch kept)",
    3: "3 (position reached, nearest direction)",
    2: "2 (out of reach: pointing at the target)",
}


def run(args) -> int:
    from tentacle import ik

    arm = arm_from_args(args)
    res = ik.solve(arm, [args.x, args.y, args.z], [args.dx, args.dy, args.dz])
    if args.json:
        out = res.to_dict()
        out["units"] = {"angles": "rad", "lengths": "m"}
        print(json.dumps(out, indent=2))
        return 0
    conv = (lambda a: a) if args.radians else np.degrees
    unit = "rad" if args.radians else "deg"
    print(f"level      {LEVEL_TEXT[res.level]}")
    print(f"achieved   position {np.array2string(res.position, precision=5)} m, "
          f"direction {np.array2string(res.direction, precision=5)}")
    print(f"error      position {res.position_error:.3g} m, "
          f"direction {np.degrees(res.direction_error):.3g} deg")
    print(f"solutions  {res.solutions.shape[0]}  (q1..q6 in {unit})")
    ranges = list(res.ranges) or [None] * res.solutions.shape[0]
    for i, (q, r) in enumerate(zip(res.solutions, ranges)):
        qs = " ".join(f"{v:9.3f}" if not args.radians else f"{v:9.5f}" for v in conv(q))
        if r is None:
            print(f"  {i:2d}  {qs}")
        else:
            print(f"  {i:2d}  {qs}   l3 {r.l3_sign:+d} base {r.base_elbow:+d} "
                  f"tip {r.tip_elbow:+d}  s [{r.s_min * 1e3:8.3f}, {r.s_max * 1e3:8.3f}] mm")
    return 0
