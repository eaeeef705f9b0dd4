"""The numeric baseline and the planar self-collision check."""

from __future__ import annotations

import numpy as np

from tentacle import ik
from tentacle.ik.numeric import solve_numeric
from tentacle.ik.selfcollision import planar_self_collision_free
from tests.helpers import assert_pose_close
from tests.ik import reference as ref

ARM = ik.Arm()


def test_numeric_solutions_reach_the_pose_and_lie_in_analytic_ranges():
    q = np.array([0.3, 0.5, -0.4, 0.2, 0.6, -0.3])
    p, d = ARM.fk(q)
    num = solve_numeric(ARM, p, d, rng=np.random.default_rng(0), starts=6)
    assert num.solutions.shape[0] >= 1
    assert_pose_close(ARM, num.solutions, p, d)
    res = ik.solve(ARM, p, d)
    for qn in num.solutions:
        psi = qn[0] + qn[1] + qn[2]
        u = np.array([np.cos(psi), np.sin(psi)])
        branch = (1 if u @ ref.horizontal(p, d) > 0 else -1, 1 if qn[1] > 0 else -1,
                  1 if qn[4] > 0 else -1)
        s = float((ARM.joint_points(qn)[4, :2] - p[:2]) @ u)
        assert any(r.branch == branch and r.s_min - 1e-7 <= s <= r.s_max + 1e-7
                   for r in res.ranges)


def test_numeric_is_reproducible_and_honours_stop_at_first():
    q = np.array([-0.7, 1.0, 0.4, -0.3, 0.9, 0.2])
    p, d = ARM.fk(q)
    a = solve_numeric(ARM, p, d, rng=np.random.default_rng(4), starts=4, stop_at_first=True)
    b = solve_numeric(ARM, p, d, rng=np.random.default_rng(4), starts=4, stop_at_first=True)
    assert a.solutions.shape[0] <= 1
    np.testing.assert_array_equal(a.solutions, b.solutions)


def test_planar_self_collision_matches_the_reference():
    rng = np.random.default_rng(2)
    Q = rng.uniform(-1, 1, (300, 6)) * np.array(ARM.limits)
    ours = planar_self_collision_free(ARM, Q)
    theirs = np.array([ref.planar_collision_free(ARM, q) for q in Q])
    np.testing.assert_array_equal(ours, theirs)
    assert 0 < ours.sum() < len(Q)  # both outcomes occur
