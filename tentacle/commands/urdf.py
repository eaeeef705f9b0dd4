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


def limits_comment(limits) -> str:
    """Where the URDF's joint velocities come from, with the figures of ``limits``."""
    from tentacle.driver.limits import SPEED_DERATING

    motor = max(limits.motor.velocity_rad_s)
    return (f"Joint velocity limits: the share of the servos' {motor:.2f} rad/s per motor (the "
            f"MX-64T's no-load speed derated to {100 * SPEED_DERATING:g} %) that keeps every motor within it whichever "
            f"way the joints move together: the tendons couple the joints (motor i turns with joints "
            f"1..i), and a URDF has per-joint limits only. tentacle's own timing bounds the motors "
            f"instead, so single joints may run faster (up to {motor:.2f} rad/s for joint 1 or 6 "
            f"alone). Effort: the servo's stall torque at the motor, N m.")


def run(args) -> int:
    from tentacle.driver.limits import JointLimits
    from tentacle.ik.urdf import urdf_from_arm

    arm = arm_from_args(args)
    limits = JointLimits.from_servos(arm)
    sys.stdout.write(urdf_from_arm(arm, name=args.name, velocity_rad_s=limits.velocity_rad_s,
                                   comment=limits_comment(limits)))
    return 0
