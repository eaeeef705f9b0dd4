"""What every returned path must satisfy, checked one way for all planner tests."""

from __future__ import annotations

import numpy as np

from tentacle.planner import PlanStatus, densify

#: The re-check is finer than the planner's own dense check (resolution / 4).
RECHECK_FACTOR = 8
POSE_TOL = 1e-6


def assert_valid_plan(result, checker, arm=None):
    """Solved; starts at the start; ends at a goal reaching the achieved pose; within the
    limits; collision-free when re-checked at resolution / RECHECK_FACTOR."""
    from tentacle.planner.settings import DEFAULT_RESOLUTION_RAD

    arm = arm or result.arm
    assert result.status is PlanStatus.SOLVED, result.reason
    Q = result.path
    assert Q.ndim == 2 and Q.shape[1] == 6 and Q.shape[0] >= 2
    np.testing.assert_array_equal(Q[0], result.start)
    np.testing.assert_array_equal(Q[-1], result.goal)
    T = result.T_world_base
    p_base, d_base = arm.fk(result.goal)
    p_world = T[:3, :3] @ p_base + T[:3, 3]
    d_world = T[:3, :3] @ d_base
    assert np.linalg.norm(p_world - result.achieved_position) < POSE_TOL
    assert np.linalg.norm(d_world - result.achieved_direction) < POSE_TOL
    if result.level == 5:
        assert np.linalg.norm(p_world - result.target_position) < POSE_TOL
        assert np.linalg.norm(d_world - result.target_direction) < POSE_TOL
    assert np.all(np.abs(Q) <= arm.limits_array + 1e-9)
    D = densify(Q, DEFAULT_RESOLUTION_RAD / RECHECK_FACTOR)
    assert np.all(checker.is_valid_many(D)), "path collides when re-checked densely"
    s = result.statistics
    assert s.path_length_rad > 0 and s.path_length_raw_rad > 0
