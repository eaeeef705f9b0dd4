"""plan_tour: every leg re-checked densely, the legs chain, skipped targets say why, the
cost model agrees with the executor's timing."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tentacle import env
from tentacle import ik
from tentacle.core.motion import densify
from tentacle.core.profiles import rest_to_rest_time_s
from tentacle.planner import DEFAULT_TIME_MODEL, MoveTimeModel, TourError, plan_tour
from tentacle.planner.settings import DEFAULT_RESOLUTION_RAD
from tentacle.planner.tour import RANGE_FRACTIONS
from tests.conftest import generated_scene

RECHECK_RESOLUTION_RAD = DEFAULT_RESOLUTION_RAD / 8
POSE_TOL = 1e-6


@pytest.fixture(scope="module")
def scene5(arm):
    scene = generated_scene("clutter", 0, n_targets=5)
    return scene, env.CollisionChecker(scene, arm)


@pytest.fixture(scope="module")
def tour(scene5, arm):
    scene, checker = scene5
    return plan_tour(scene, rng=np.random.default_rng(3), arm=arm, checker=checker)


def assert_valid_tour(result, scene, checker, arm):
    """Legs chain from the start; each leg within limits, collision-free when re-checked
    densely, and ending at a configuration that reaches its target."""
    prev = scene.start_array
    T = scene.T_world_base
    for leg in result.legs:
        assert str(leg.status) == "solved"
        np.testing.assert_array_equal(leg.path[0], prev)
        np.testing.assert_array_equal(leg.path[-1], leg.goal)
        assert np.all(np.abs(leg.path) <= arm.limits_array + 1e-9)
        D = densify(leg.path, RECHECK_RESOLUTION_RAD)
        assert np.all(checker.is_valid_many(D)), f"leg to {leg.target} collides"
        p, d = arm.fk(leg.goal)
        t = scene.target(leg.target)
        assert np.linalg.norm(T[:3, :3] @ p + T[:3, 3] - t.position_array) < POSE_TOL
        assert np.linalg.norm(T[:3, :3] @ d - t.direction_array) < POSE_TOL
        prev = leg.path[-1]
    np.testing.assert_array_equal(result.path[-1], prev)


def test_tour_visits_every_target_once_and_every_leg_is_valid(tour, scene5, arm):
    scene, checker = scene5
    assert tour.complete and not tour.skipped
    assert sorted(tour.order) == sorted(t.name for t in scene.targets)
    assert tuple(leg.target for leg in tour.legs) == tour.order
    assert_valid_tour(tour, scene, checker, arm)


def test_totals_are_the_sums_of_the_legs(tour):
    assert tour.duration_s == pytest.approx(sum(leg.duration_s for leg in tour.legs), rel=1e-12)
    for leg in tour.legs:
        assert leg.duration_s == pytest.approx(DEFAULT_TIME_MODEL.path_time(leg.path), rel=1e-12)
        assert leg.length_rad == pytest.approx(
            np.sum(np.linalg.norm(np.diff(leg.path, axis=0), axis=1)), rel=1e-12)
    assert tour.length_rad == pytest.approx(sum(leg.length_rad for leg in tour.legs))
    assert tour.legs_planned >= len(tour.legs)
    assert tour.planning_time_s >= tour.ompl_time_s > 0


def test_branches_are_the_goals_branches(tour, scene5, arm):
    """Each leg's branch is that of the IK range its goal lies on."""
    scene, _ = scene5
    for leg in tour.legs:
        p, d = scene.target_in_base(leg.target)
        ranges = [r for r in ik.solve(arm, p, d).ranges if r.branch == leg.branch]
        dist = min(np.min(np.linalg.norm(r.at_many(np.linspace(r.s_min, r.s_max, 2001))
                                         - leg.goal, axis=1)) for r in ranges)
        assert dist < 1e-2


def _nearest_midpoint_walk(scene, names, arm, checker, model):
    """The baseline by hand: file order, the valid midpoint nearest the previous one."""
    prev, total = scene.start_array, 0.0
    for name in names:
        p, d = scene.target_in_base(name)
        Q = np.array([r.at(0.5 * (r.s_min + r.s_max)) for r in ik.solve(arm, p, d).ranges])
        Q = Q[checker.is_valid_many(Q) & arm.within_limits(Q)]
        q = Q[np.argmin(np.linalg.norm(Q - prev, axis=1))]
        total += model.path_time(np.array([prev, q]))
        prev = q
    return total


def test_baseline_estimate_is_the_nearest_midpoint_walk(tour, scene5, arm):
    scene, checker = scene5
    names = [t.name for t in scene.targets]
    ref = _nearest_midpoint_walk(scene, names, arm, checker, DEFAULT_TIME_MODEL)
    assert tour.baseline_duration_s == pytest.approx(ref, rel=1e-9)
    # the optimised order and configurations are never estimated slower than the baseline
    assert tour.estimated_duration_s <= tour.baseline_duration_s + 1e-9


def test_given_order_and_nearest_strategy_is_the_baseline(scene5, arm):
    scene, checker = scene5
    names = ["t3", "t0", "t4"]
    r = plan_tour(scene, names, order="given", strategy="nearest",
                  rng=np.random.default_rng(1), arm=arm, checker=checker)
    assert r.order == tuple(names)
    assert_valid_tour(r, scene, checker, arm)
    ref = _nearest_midpoint_walk(scene, names, arm, checker, DEFAULT_TIME_MODEL)
    assert r.estimated_duration_s == pytest.approx(ref, rel=1e-9)
    assert r.baseline_duration_s == pytest.approx(ref, rel=1e-9)


def test_target_without_a_free_configuration_is_skipped_with_a_reason(scene5, arm):
    scene, _ = scene5
    box = next(o for o in scene.objects if type(o).__name__ == "Box")
    buried = env.Target("buried", box.position, (0.0, 0.0, -1.0))
    scene = scene.replace(targets=scene.targets[:2] + (buried,))
    checker = env.CollisionChecker(scene, arm)
    r = plan_tour(scene, rng=np.random.default_rng(2), arm=arm, checker=checker)
    assert [s.target for s in r.skipped] == ["buried"]
    assert "no collision-free IK configuration" in r.skipped[0].reason
    assert sorted(r.order) == ["t0", "t1"] and not r.complete
    assert_valid_tour(r, scene, checker, arm)


def test_invalid_start_skips_every_target(scene5, arm):
    scene, _ = scene5
    bad = scene.replace(start=(3.0,) * 6)
    r = plan_tour(bad, rng=np.random.default_rng(0), arm=arm)
    assert not r.legs and len(r.skipped) == len(scene.targets)
    assert all("start" in s.reason and "limits" in s.reason for s in r.skipped)


@pytest.mark.parametrize("targets, match", [
    (["t0", "nope"], "no target 'nope'"), (["t0", "t0"], "duplicate"), ([], "empty"),
    ("t0", "sequence"),
])
def test_bad_target_lists_raise(scene5, targets, match):
    scene, _ = scene5
    with pytest.raises(TourError, match=match):
        plan_tour(scene, targets)


@pytest.mark.parametrize("kwargs", [{"strategy": "numeric"}, {"order": "random"},
                                    {"time_limit_s": 0}, {"planner": "NoSuchPlanner"}])
def test_bad_options_raise_value_errors(scene5, kwargs):
    scene, _ = scene5
    with pytest.raises(ValueError):
        plan_tour(scene, ["t0"], **kwargs)


# -- the cost model ---------------------------------------------------------------------

def test_default_model_is_the_servos_through_equal_pulleys():
    from tentacle.driver import JointLimits
    from tentacle.driver.ruckig_input import TimingSpace

    sp = TimingSpace.of(JointLimits.from_servos(ik.Arm()), "motor")
    np.testing.assert_allclose(np.array(DEFAULT_TIME_MODEL.coupling), sp.matrix, rtol=1e-15)
    for name in ("velocity", "acceleration", "jerk"):
        np.testing.assert_allclose(getattr(DEFAULT_TIME_MODEL, name), getattr(sp, name),
                                   rtol=1e-12)


@pytest.mark.parametrize("space", ["motor", "joint"])
def test_path_time_is_the_executors_exact_timing(space):
    """Equal to the driver's closed-form optimum per segment, and to ruckig's exact-mode
    duration up to rounding each segment to whole control periods."""
    from tentacle.driver import JointLimits, time_parameterize
    from tentacle.driver.ruckig_input import TimingSpace
    from tentacle.driver.timing import segment_optimum_times_s

    arm = ik.Arm()
    limits = JointLimits.from_servos(arm)
    model = MoveTimeModel.of(TimingSpace.of(limits, space))
    rng = np.random.default_rng(7)
    for _ in range(5):
        P = rng.uniform(-0.8, 0.8, size=(5, 6)) * arm.limits_array
        ref = segment_optimum_times_s(P, limits, space)
        np.testing.assert_allclose(model.segment_times(np.diff(P, axis=0)), ref, rtol=1e-9)
        traj = time_parameterize(P, limits, mode="exact", space=space)
        assert model.path_time(P) <= traj.duration_s + 1e-9
        assert traj.duration_s <= model.path_time(P) + (len(P) - 1) / traj.rate_hz + 1e-9


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 5), st.floats(1e-3, 3.0), st.booleans())
def test_a_single_joint_move_under_per_joint_limits(j, dist, negative):
    v, a, jk = np.linspace(0.4, 0.9, 6), np.linspace(1.0, 2.0, 6), np.linspace(5.0, 8.0, 6)
    model = MoveTimeModel.per_joint(v, a, jk)
    dq = np.zeros(6)
    dq[j] = -dist if negative else dist
    t = model.segment_times(dq[None])[0]
    assert t == pytest.approx(rest_to_rest_time_s(dist, v[j], a[j], jk[j]), rel=1e-12)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(-2, 2), min_size=6, max_size=6), st.floats(1.0, 4.0))
def test_longer_moves_take_longer_and_direction_does_not_matter(dq, k):
    dq = np.array(dq)
    t = DEFAULT_TIME_MODEL.segment_times(np.array([dq, -dq, k * dq]))
    assert t[0] == pytest.approx(t[1], rel=1e-12)
    assert t[2] >= t[0] - 1e-12
    assert DEFAULT_TIME_MODEL.pair_times(np.zeros((1, 6)), dq[None])[0, 0] == pytest.approx(t[0])


def test_range_fractions_include_the_midpoint():
    assert 0.5 in RANGE_FRACTIONS and all(0 < f < 1 for f in RANGE_FRACTIONS)


def test_out_of_budget_the_rest_is_planned_in_turn(scene5, arm, monkeypatch):
    """With no leg budget the search is skipped: the targets are planned one after the
    other (from the start, in the given order), and the legs are as valid as ever."""
    from tentacle.planner import tour as tour_mod

    scene, checker = scene5
    monkeypatch.setattr(tour_mod, "LEG_PLANS_PER_TARGET", 0)
    r = plan_tour(scene, order="given", rng=np.random.default_rng(4), arm=arm, checker=checker)
    assert r.order == tuple(t.name for t in scene.targets) and r.complete
    assert r.legs_planned >= len(r.legs)
    assert_valid_tour(r, scene, checker, arm)
