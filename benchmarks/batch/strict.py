"""The ``correct_strict`` re-check of a solved run, in OMPL's benchmark sense (issue 24, item 2).

Every solved path is checked again by a method independent of the one that planned and
certified it: the FCL back-end of ``env.CollisionChecker`` (not the compiled capsule
kernels) at every state of the path densified at :data:`STRICT_RESOLUTION_RAD`, the joint
limits at the waypoints, the start, and the tool pose of the last state by forward
kinematics against the pose the IK promised.
"""

from __future__ import annotations

import numpy as np

#: Largest step of any joint between the re-checked states (radians); 0.002 rad moves a
#: point 0.3 m out along the arm by 0.6 mm, below the scenes' 5 mm generation margin.
STRICT_RESOLUTION_RAD = 0.002
#: How far the path's first state may be from the query's start (radians, any joint).
START_TOLERANCE_RAD = 1e-9


def strict_failure(path: np.ndarray, start: np.ndarray, arm, fcl_checker, T_world_base,
                   achieved_position, achieved_direction,
                   resolution_rad: float = STRICT_RESOLUTION_RAD) -> str:
    """Why ``path`` is not a correct solution, or ``""`` when it is.

    Parameters
    ----------
    path : (K, 6) float, radians
        The solved path, start first.
    start : (6,) float, radians
    arm : ik.Arm
    fcl_checker : env.CollisionChecker
        A checker with ``backend="fcl"`` of the run's scene, arm and model.
    T_world_base : (4, 4) float
    achieved_position : (3,) float, metres, world frame
    achieved_direction : (3,) float, unit, world frame
        The pose the planner's IK promised (the target, or its degraded version).
    resolution_rad : float, radians

    Returns
    -------
    str
        Empty when correct; else one line naming the first fault found.
    """
    from tentacle.core.frames import rotate, world_from_base
    from tentacle.core.motion import densify
    from tentacle.planner.settings import DIRECTION_TOLERANCE, LIMIT_SLACK_RAD, POSE_TOLERANCE_M

    Q = np.asarray(path, dtype=float)
    if Q.ndim != 2 or Q.shape[1] != 6 or len(Q) == 0:
        return f"the path has shape {Q.shape}, expected (K, 6) with K >= 1"
    if np.max(np.abs(Q[0] - np.asarray(start, float))) > START_TOLERANCE_RAD:
        return "the path does not begin at the start"
    inside = np.asarray(arm.within_limits(Q, tol=LIMIT_SLACK_RAD), bool)
    if not np.all(inside):
        return f"waypoint {int(np.argmin(inside))} is outside the joint limits"
    D = densify(Q, resolution_rad)
    valid = np.asarray(fcl_checker.is_valid_many(D), bool)
    if not np.all(valid):
        i = int(np.argmin(valid))
        return f"state {i} of {len(D)} (at {resolution_rad:g} rad) collides (FCL)"
    p_base, d_base = arm.fk(Q[-1])
    p = world_from_base(T_world_base, p_base)
    d = rotate(T_world_base, d_base)
    dp = float(np.linalg.norm(p - np.asarray(achieved_position, float)))
    dd = float(np.linalg.norm(d - np.asarray(achieved_direction, float)))
    if dp > POSE_TOLERANCE_M or dd > DIRECTION_TOLERANCE:
        return f"the last state misses the goal pose by {dp:.3g} m, {dd:.3g} in direction"
    return ""
