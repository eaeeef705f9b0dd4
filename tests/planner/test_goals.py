"""Each goal strategy yields goals of its definition; the range sampler covers every branch."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tentacle import ik
from tentacle.planner import STRATEGIES, PlanSettings, RangeGoalSampler
from tests.helpers import assert_pose_close
from tests.planner.fakes import BoxChecker

ARM = ik.Arm()
LIMITS = np.array(ARM.limits)
SETTINGS = PlanSettings()

q_strategy = st.lists(st.floats(-0.9, 0.9), min_size=6, max_size=6).map(
    lambda v: np.array(v) * LIMITS)


def _ik(q):
    p, d = ARM.fk(q)
    return ik.solve(ARM, p, d)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(q=q_strategy, seed=st.integers(0, 2**16))
def test_every_offered_goal_reaches_the_pose_and_is_valid(q, seed):
    ikr = _ik(q)
    checker = BoxChecker(ARM, [(np.full(6, -0.15), np.full(6, 0.15))])
    start = np.zeros(6)
    for name, choose in STRATEGIES.items():
        if name == "numeric" and seed % 5:  # the slow baseline: a fifth of the examples
            continue
        sel = choose(ikr, start, ARM, checker, SETTINGS, np.random.default_rng(seed))
        goals = list(sel.states)
        if sel.sampler is not None:
            goals += [sel.sampler.draw() for _ in range(8)]
            goals = [g for g in goals if g is not None]
        if sel.approach is not None and sel.approach.traces:
            # approach: the goals are stand-offs; the path continues along their traces
            assert len(goals) == len(sel.approach.traces)
            for g, tr in zip(goals, sel.approach.traces):
                assert np.array_equal(g, tr.standoff)
            goals = [tr.path[-1] for tr in sel.approach.traces]
        for g in goals:
            assert checker.is_valid(g)
            assert_pose_close(ARM, g, ikr.position, ikr.direction, tol=1e-6)
        for c in sel.candidates:
            assert c.valid == checker.is_valid(c.q) or c.source == "range"
            assert c.offered or c.reason


def test_strategies_choose_as_documented():
    q = np.array([0.5, -0.4, 0.3, 0.6, -0.5, 0.4])
    ikr = _ik(q)
    assert len(ikr.solutions) >= 3
    start = np.zeros(6)
    M = ikr.solutions
    # block one midpoint: the nearest one
    dist = np.linalg.norm(M - start, axis=1)
    k = int(np.argmin(dist))
    checker = BoxChecker(ARM, [(M[k] - 0.01, M[k] + 0.01)])
    rng = np.random.default_rng(0)

    sel = STRATEGIES["nearest"](ikr, start, ARM, checker, SETTINGS, rng)
    assert sel.states.shape == (0, 6) and not sel.has_goal
    assert sel.candidates[k].reason == "in collision"

    sel = STRATEGIES["all-midpoints"](ikr, start, ARM, checker, SETTINGS, rng)
    valid = [i for i in range(len(M)) if i != k]
    assert sel.states.shape == (len(valid), 6)
    np.testing.assert_allclose(sel.states, M[sorted(valid, key=lambda i: dist[i])])

    sel = STRATEGIES["clearance"](ikr, start, ARM, checker, SETTINGS, rng)
    c = [checker.clearance(g) for g in sel.states]
    assert c == sorted(c, reverse=True) and len(c) == len(valid)

    picks = {tuple(STRATEGIES["random-one"](ikr, start, ARM, checker, SETTINGS,
                                            np.random.default_rng(s)).states[0])
             for s in range(30)}
    assert len(picks) > 1 and all(any(np.allclose(p, M[i]) for i in valid) for p in picks)

    sel = STRATEGIES["all-ranges"](ikr, start, ARM, checker, SETTINGS, rng)
    assert sel.sampler is not None and sel.sampler.n_alive == len(ikr.ranges)
    assert all(c.source == "range" and c.range is not None for c in sel.candidates)

    sel = STRATEGIES["numeric"](ikr, start, ARM, checker, SETTINGS, np.random.default_rng(1))
    assert sel.states.shape == (1, 6) and sel.candidates[-1].source == "numeric"
    assert_pose_close(ARM, sel.states[0], ikr.position, ikr.direction, tol=1e-6)


def test_range_sampler_draws_uniformly_branch_by_branch():
    ikr = _ik(np.array([0.5, -0.4, 0.3, 0.6, -0.5, 0.4]))
    ranges = ikr.ranges
    checker = BoxChecker(ARM)
    sampler = RangeGoalSampler(ranges, checker.is_valid_many, np.random.default_rng(0), batch=8)
    assert sampler.probe(4) == [4] * len(ranges)
    drawn = [sampler.draw() for _ in range(40 * len(ranges))]

    def which(q):
        # the range whose curve passes nearest q (each q lies on exactly one)
        d = [np.min(np.linalg.norm(r.at_many(np.linspace(r.s_min, r.s_max, 400)) - q, axis=1))
             for r in ranges]
        return int(np.argmin(d))

    owners = [which(q) for q in drawn]
    # round-robin: consecutive draws come from consecutive ranges
    assert owners[:len(ranges)] == list(range(len(ranges)))
    assert all(owners.count(i) == 40 for i in range(len(ranges)))
    assert all(sampler.distance(q) < 1e-12 for q in drawn[:5])


def test_a_range_fully_in_collision_is_retired():
    ikr = _ik(np.array([0.5, -0.4, 0.3, 0.6, -0.5, 0.4]))
    r0 = ikr.ranges[0]
    Q = r0.at_many(np.linspace(r0.s_min, r0.s_max, 200))
    box = (Q.min(axis=0) - 1e-3, Q.max(axis=0) + 1e-3)
    checker = BoxChecker(ARM, [box])
    sampler = RangeGoalSampler(ikr.ranges, checker.is_valid_many, np.random.default_rng(0))
    found = sampler.probe(16)
    assert found[0] == 0
    for _ in range(20):
        q = sampler.draw()
        assert q is None or checker.is_valid(q)


def test_unknown_strategy_is_a_value_error():
    from tentacle.planner.goals import strategy

    with pytest.raises(ValueError, match="unknown strategy"):
        strategy("closest")
