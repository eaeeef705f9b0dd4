"""The branch of a configuration: which IK solution family (l3 along or against L, base and
tip elbow) it belongs to, and its range parameter s along L (paper III-C).

Defined once here; the driver's tracker, the viewer and the planner's pictures import it.
"""

from __future__ import annotations

import math

import numpy as np

from tentacle.core.frames import horizontal


def l3_sign(q, h) -> int:
    """+1 when link 3 of ``q`` points along the unit horizontal ``h`` (2,) of L, else -1.

    Link 3's heading in the base plane is ``psi = q1 + q2 + q3``; a heading square to L
    counts as along it.
    """
    psi = float(q[0]) + float(q[1]) + float(q[2])
    return 1 if math.cos(psi) * float(h[0]) + math.sin(psi) * float(h[1]) >= 0.0 else -1


def branch_of(arm, q, position, direction) -> tuple[tuple[int, int, int], float]:
    """The branch of ``q`` with respect to a pose, and its range parameter.

    Parameters
    ----------
    arm : ik.Arm
    q : (6,) float, radians
    position : (3,) float, metres, base frame
    direction : (3,) float, base frame

    Returns
    -------
    branch : (l3_sign, base_elbow, tip_elbow), each +1 or -1 (an elbow of exactly zero
        counts as -1)
    s : float, metres: joint 4's signed position along L from the target's foot, positive
        along l3 (the parameter of ``SolutionRange.at``)
    """
    q = np.asarray(q, dtype=float)
    h = horizontal(position, direction)
    sign = l3_sign(q, h)
    j4 = arm.joint_points(q)[4]
    s = float((j4[:2] - np.asarray(position, float)[:2]) @ (sign * h))
    return (sign, 1 if q[1] > 0.0 else -1, 1 if q[4] > 0.0 else -1), s
