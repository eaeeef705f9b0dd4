"""How the benchmark drives OMPL's planners (issue 24, items 1 and 2): the first-solution
stop of every optimising planner, the overrun rule, and the strict re-check of solved paths."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from tentacle import env, ik, planner
from tentacle.benchmarks.batch.strict import STRICT_RESOLUTION_RAD, strict_failure
from tentacle.core.motion import densify
from tentacle.planner import ompl_setup

SCENES = Path(__file__).resolve().parents[2] / "benchmarks" / "results" / "headline-scenes"
OPTIMISING = [n for n, s in ompl_setup.PLANNERS.items()
              if s.optimizing and n in ("RRTstar", "InformedRRTstar", "BITstar", "PRM", "AORRTC")]


@pytest.fixture(scope="module")
def arm():
    return ik.Arm()


@pytest.fixture(scope="module")
def pipes(arm):
    """pipes-00 of the headline: every planner solves its first target in milliseconds."""
    scene = env.Scene.load(SCENES / "pipes-00.yaml")
    return scene, env.CollisionChecker(scene, arm), env.CollisionChecker(scene, arm, backend="fcl")


def _plan(scene, checker, arm, name, limit_s, stop):
    return planner.plan(scene, scene.targets[0].name, planner=name, strategy="all-ranges",
                        time_limit_s=limit_s, rng=np.random.default_rng(3), arm=arm,
                        checker=checker,
                        settings=planner.PlanSettings(stop_at_first_solution=stop))


def test_the_optimising_planners_are_the_ones_the_issue_names():
    assert set(OPTIMISING) == {"RRTstar", "InformedRRTstar", "BITstar", "PRM", "AORRTC"}


@pytest.mark.parametrize("name", OPTIMISING)
def test_every_optimising_planner_stops_at_its_first_solution(pipes, arm, name):
    """With the stop, a solve returns with its first path instead of running out a long
    budget (RRT*, Informed RRT* and PRM used to ignore the exact-solution condition: they
    publish their path only when solve returns). If the stop broke, this run would take
    the whole 20 s and fail."""
    scene, checker, _ = pipes
    res = _plan(scene, checker, arm, name, 20.0, stop=True)
    assert res.solved, res.reason
    assert res.statistics.planning_time_s < 10.0


def test_without_the_stop_an_optimising_planner_uses_its_budget(pipes, arm):
    scene, checker, _ = pipes
    res = _plan(scene, checker, arm, "RRTstar", 0.3, stop=False)
    assert res.solved, res.reason
    assert res.statistics.planning_time_s >= 0.3


def test_overran_is_five_percent_plus_ten_ms():
    assert not ompl_setup.overran(0.1, 0.1)
    assert not ompl_setup.overran(0.1 * 1.05 + 0.010, 0.1)
    assert ompl_setup.overran(0.1 * 1.05 + 0.0101, 0.1)
    assert ompl_setup.overran(0.23, 0.1)  # AORRTC's 0.23 s at 0.1 s in the issue
    assert not ompl_setup.overran(0.52, 0.5) and ompl_setup.overran(0.54, 0.5)


def test_a_solved_path_passes_the_strict_recheck(pipes, arm):
    scene, checker, fcl = pipes
    res = _plan(scene, checker, arm, "RRTConnect", 1.0, stop=True)
    assert res.solved
    args = (res.start, arm, fcl, res.T_world_base, res.achieved_position, res.achieved_direction)
    assert strict_failure(res.path, *args) == ""
    # the slow, obviously correct reference: every dense state one by one through FCL
    dense = densify(res.path, STRICT_RESOLUTION_RAD)
    assert all(fcl.is_valid(q) for q in dense)


def test_the_strict_recheck_names_each_fault(pipes, arm):
    scene, checker, fcl = pipes
    res = _plan(scene, checker, arm, "RRTConnect", 1.0, stop=True)
    assert res.solved
    args = (arm, fcl, res.T_world_base, res.achieved_position, res.achieved_direction)
    path = res.path
    assert "begin at the start" in strict_failure(path, path[0] + 1e-3, *args)
    assert "misses the goal" in strict_failure(path[:-1], res.start, *args)
    outside = path.copy()
    outside[len(path) // 2, 0] = arm.limits_array[0] + 0.1
    assert "joint limits" in strict_failure(outside, res.start, *args)
    # a detour through a configuration in collision (found by the reference checker)
    rng = np.random.default_rng(0)
    lim = arm.limits_array
    bad = next(q for q in rng.uniform(-lim, lim, (2000, 6)) if not fcl.is_valid(q))
    detour = np.vstack([path[:1], bad[None], path[1:]])
    assert "collides" in strict_failure(detour, res.start, *args)
    assert "shape" in strict_failure(np.zeros((0, 6)), res.start, *args)


def test_aorrtc_draws_only_its_few_region_goals(pipes, arm):
    """AORRTC's informed sampler draws maxSampleCount goals when its solve starts: at the
    region's 10 000 it spent its whole 0.1 s budget (and more) drawing goals in Python."""
    scene, checker, _ = pipes
    res = _plan(scene, checker, arm, "AORRTC", 1.0, stop=True)
    assert res.solved, res.reason
    # each of its searches (it restarts) draws at most the cap for its informed sampler and
    # as many again as goal roots: far from the region's 10 000
    assert 0 < res.statistics.goal_samples < ompl_setup.SampledGoalRegion.MAX_SAMPLES / 20
