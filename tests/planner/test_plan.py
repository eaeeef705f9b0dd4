"""plan(): returned paths, statuses, time limits, reproducibility and bad input."""

from __future__ import annotations

import numpy as np
import pytest

from tentacle.planner import STRATEGIES, PlanSettings, PlanStatus, plan, planner_names
from tests.planner.fakes import BoxChecker, FakeScene, FakeTarget
from tests.planner.helpers import assert_valid_plan

FAST = PlanSettings(simplify_time_s=0.05)


@pytest.mark.parametrize("strategy", list(STRATEGIES))
def test_every_strategy_returns_a_valid_path_in_a_scene(clutter, arm, strategy):
    scene, checker = clutter
    for k, target in enumerate(scene.targets):
        r = plan(scene, target.name, strategy=strategy, time_limit_s=1.0,
                 rng=np.random.default_rng(k), checker=checker, arm=arm, settings=FAST)
        assert r.level == 5
        assert_valid_plan(r, checker, arm)
        assert r.strategy == strategy and r.planner == "RRTConnect"
        assert r.statistics.goals_offered >= 1
        assert r.statistics.planning_time_s > 0 and r.statistics.collision_checks > 0


def _box_world(arm, reachable_pose, boxes=(), start=(0.0,) * 6):
    p, d, _ = reachable_pose
    scene = FakeScene(start=start, targets=(FakeTarget("t", tuple(p), tuple(d)),))
    return scene, BoxChecker(arm, boxes)


@pytest.mark.parametrize("planner", planner_names())
def test_every_planner_by_name_solves_an_open_problem(arm, reachable_pose, planner):
    scene, checker = _box_world(arm, reachable_pose)
    # FMT and BFMT take about 45 ms here alone; the limit leaves room for a loaded machine
    # (the first solution ends the query)
    r = plan(scene, "t", planner=planner, strategy="all-midpoints", time_limit_s=2.0,
             rng=np.random.default_rng(0), checker=checker, arm=arm,
             settings=PlanSettings(simplify_time_s=0.02, stop_at_first_solution=True))
    assert_valid_plan(r, checker, arm)


@pytest.mark.parametrize("planner", ["RRTConnect", "RRTstar", "BITstar", "PRM", "FMT"])
def test_ranges_serve_when_every_midpoint_collides(arm, reachable_pose, planner):
    from tentacle import ik

    p, d, _ = reachable_pose
    ikr = ik.solve(arm, p, d)
    assert len(ikr.ranges) >= 2
    # a small joint-space box around every midpoint: the ranges stay mostly free
    boxes = [(m - 0.02, m + 0.02) for m in ikr.solutions]
    scene, checker = _box_world(arm, reachable_pose, boxes)
    for strategy in ("nearest", "all-midpoints", "clearance", "random-one"):
        r = plan(scene, "t", strategy=strategy, time_limit_s=0.2, checker=checker, arm=arm,
                 rng=np.random.default_rng(0))
        assert r.status is PlanStatus.NO_GOAL
        assert all(c.reason == "in collision" for c in r.candidates)
        assert r.reason
    # 2 s: FMT timed out at 0.5 s once under make test's load (alone the test takes 3 s
    # for all five planners); the first solution ends the query
    r = plan(scene, "t", planner=planner, strategy="all-ranges", time_limit_s=2.0,
             checker=checker, arm=arm, rng=np.random.default_rng(0),
             settings=PlanSettings(simplify_time_s=0.02, stop_at_first_solution=True))
    assert_valid_plan(r, checker, arm)
    assert any(np.linalg.norm(r.goal - m) > 0.02 for m in ikr.solutions)


def test_nearest_takes_the_nearest_midpoint_even_if_it_collides(arm, reachable_pose):
    from tentacle import ik

    p, d, _ = reachable_pose
    ikr = ik.solve(arm, p, d)
    k = int(np.argmin(np.linalg.norm(ikr.solutions, axis=1)))
    m = ikr.solutions[k]
    scene, checker = _box_world(arm, reachable_pose, [(m - 0.01, m + 0.01)])
    r = plan(scene, "t", strategy="nearest", checker=checker, arm=arm,
             rng=np.random.default_rng(0), time_limit_s=0.2)
    assert r.status is PlanStatus.NO_GOAL
    r = plan(scene, "t", strategy="all-midpoints", checker=checker, arm=arm,
             rng=np.random.default_rng(0), time_limit_s=0.5)
    assert_valid_plan(r, checker, arm)


def test_invalid_start_is_a_status(arm, reachable_pose):
    scene, checker = _box_world(arm, reachable_pose, [(np.full(6, -0.1), np.full(6, 0.1))])
    r = plan(scene, "t", checker=checker, arm=arm, rng=np.random.default_rng(0))
    assert r.status is PlanStatus.INVALID_START and "collision" in r.reason
    assert r.path.shape == (0, 6) and np.all(np.isnan(r.goal))
    beyond = np.array(arm.limits) + 0.1
    r = plan(scene, "t", start=beyond, checker=checker, arm=arm, rng=np.random.default_rng(0))
    assert r.status is PlanStatus.INVALID_START and "limits" in r.reason


def test_unreachable_target_plans_to_the_degraded_pose(clutter, arm):
    scene, checker = clutter
    far = scene.T_world_base[:3, 3] + np.array([0.0, 0.0, 0.6])
    r = plan(scene, (far, (1.0, 0.0, 0.0)), checker=checker, arm=arm,
             rng=np.random.default_rng(0), time_limit_s=1.0, settings=FAST)
    assert r.level < 5
    assert np.linalg.norm(r.achieved_position - far) > 0.1
    if r.solved:
        assert_valid_plan(r, checker, arm)
    else:
        assert r.status in (PlanStatus.NO_GOAL, PlanStatus.TIMEOUT)


def test_time_limit_is_respected_when_no_path_exists(arm, reachable_pose):
    # walls on every side of the start's joint-space cell |q_j| < 0.1: nothing leaves it
    walls = []
    for j in range(6):
        for a, b in ((0.1, 0.2), (-0.2, -0.1)):
            lo, hi = np.full(6, -4.0), np.full(6, 4.0)
            lo[j], hi[j] = a, b
            walls.append((lo, hi))
    scene, checker = _box_world(arm, reachable_pose, walls)
    for planner, limit in (("RRTConnect", 0.2), ("RRTstar", 0.2)):
        r = plan(scene, "t", planner=planner, strategy="all-ranges", time_limit_s=limit,
                 checker=checker, arm=arm, rng=np.random.default_rng(0))
        assert r.status in (PlanStatus.TIMEOUT, PlanStatus.NO_GOAL), r.status
        assert r.statistics.planning_time_s <= limit + 0.5  # generous: a loaded machine


def test_same_seed_same_path(clutter, arm):
    scene, checker = clutter
    target = scene.targets[0].name
    a = plan(scene, target, rng=np.random.default_rng(7), checker=checker, arm=arm,
             settings=PlanSettings(simplify=False))
    b = plan(scene, target, rng=np.random.default_rng(7), checker=checker, arm=arm,
             settings=PlanSettings(simplify=False))
    assert a.solved and b.solved
    np.testing.assert_array_equal(a.path, b.path)
    assert a.statistics.ompl_seed == b.statistics.ompl_seed


def test_optimizing_planner_uses_the_whole_time_limit(arm, reachable_pose):
    scene, checker = _box_world(arm, reachable_pose)
    r = plan(scene, "t", planner="RRTstar", strategy="all-midpoints", time_limit_s=0.15,
             checker=checker, arm=arm, rng=np.random.default_rng(0), settings=FAST)
    assert_valid_plan(r, checker, arm)
    assert r.statistics.planning_time_s >= 0.15 * 0.9


def test_planner_parameters_are_set_by_name(arm, reachable_pose):
    scene, checker = _box_world(arm, reachable_pose)
    for planner, params in (("RRTConnect", {"range": 0.5}), ("RRTstar", {"rewire_factor": 1.5,
                            "delay_collision_checking": False}),
                            ("BITstar", {"samples_per_batch": 50}), ("FMT", {"num_samples": 200}),
                            ("KPIECE1", {"goal_bias": 0.1, "border_fraction": 0.8})):
        r = plan(scene, "t", planner=planner, strategy="all-midpoints", time_limit_s=0.3,
                 checker=checker, arm=arm, rng=np.random.default_rng(0),
                 planner_params=params,
                 settings=PlanSettings(simplify_time_s=0.02, stop_at_first_solution=True))
        assert r.solved, (planner, r.reason)


@pytest.mark.parametrize("kwargs, match", [
    ({"planner": "NoSuchPlanner"}, "unknown planner"),
    ({"strategy": "best"}, "unknown strategy"),
    ({"target": "nope"}, "no target"),
    ({"target": ((0, 0), (1, 0, 0))}, "shape"),
    ({"target": ((0, 0, 0), (0, 0, 0))}, "non-zero"),
    ({"start": np.zeros(5)}, "shape"),
    ({"start": np.full(6, np.nan)}, "finite"),
    ({"time_limit_s": 0.0}, "time_limit_s"),
    ({"rng": 3}, "Generator"),
    ({"planner_params": {"bogus": 1}}, "no settable parameter"),
])
def test_bad_input_raises_value_error(arm, reachable_pose, kwargs, match):
    scene, checker = _box_world(arm, reachable_pose)
    args = {"target": "t", "checker": checker, "arm": arm, "time_limit_s": 0.05, **kwargs}
    with pytest.raises(ValueError, match=match):
        plan(scene, **args)


def test_collision_checks_are_the_checkers_own_count(arm, reachable_pose):
    scene, checker = _box_world(arm, reachable_pose)
    r = plan(scene, "t", strategy="all-midpoints", time_limit_s=0.3, checker=checker, arm=arm,
             rng=np.random.default_rng(0), settings=FAST)
    assert r.solved
    # the statistics report the delta of the checker's own states_checked over the
    # search, read twice (before and after), not OMPL's estimate of it
    class Counting(BoxChecker):
        seen: list = []

        @property
        def stats(self):
            self.seen.append(super().stats.states_checked)
            return super().stats

    counting = Counting(arm, [])
    r = plan(scene, "t", strategy="all-midpoints", time_limit_s=0.3, checker=counting, arm=arm,
             rng=np.random.default_rng(0), settings=FAST)
    seen = Counting.seen
    assert r.solved and len(seen) == 2 and r.statistics.collision_checks == seen[1] - seen[0] > 0


def test_the_time_limit_is_plans_argument_not_a_setting(arm, reachable_pose):
    import dataclasses

    assert "time_limit_s" not in {f.name for f in dataclasses.fields(PlanSettings)}
    with pytest.raises(TypeError):
        PlanSettings(time_limit_s=1.0)
    # the start walled in by a joint-space shell: the search uses the budget it is given
    slabs = []
    for j in range(6):
        for lo_j, hi_j in ((0.1, 0.2), (-0.2, -0.1)):
            lo, hi = np.full(6, -0.2), np.full(6, 0.2)
            lo[j], hi[j] = lo_j, hi_j
            slabs.append((lo, hi))
    scene, checker = _box_world(arm, reachable_pose, slabs)
    r = plan(scene, "t", strategy="all-midpoints", time_limit_s=0.2, checker=checker, arm=arm,
             rng=np.random.default_rng(0))
    assert r.status is PlanStatus.TIMEOUT and "within 0.2 s" in r.reason


def test_the_motions_recheck_passes_nothing_the_dense_states_recheck_rejects():
    """The default re-check (certified motions) is at least as strict as dense states."""
    from tentacle import env
    from tentacle import ik
    arm = ik.Arm()
    scene = env.Scene.load("examples/scenes/shelf-01.yaml")
    checker = env.CollisionChecker(scene, arm)
    rng = np.random.default_rng(3)
    verdicts = []
    for _ in range(150):
        P = scene.start_array + np.cumsum(rng.uniform(-0.6, 0.6, (3, 6)), axis=0)
        lim = np.asarray(arm.limits)
        P = np.clip(np.vstack([scene.start_array, P]), -lim, lim)
        by_motions = env.path_is_free(P, checker, 0.005, method="motions")
        by_states = env.path_is_free(P, checker, 0.005, method="states")
        assert not (by_motions and not by_states), P
        verdicts.append(by_motions)
    assert 0 < sum(verdicts) < len(verdicts)  # both verdicts occur: the test can fail
