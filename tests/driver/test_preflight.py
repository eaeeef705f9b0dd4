"""``driver.preflight``: the one check before anything moves, for the dry and the real run."""

from __future__ import annotations

import numpy as np
import pytest

from tentacle.driver import DriverError, ExecuteSettings, Transmission, preflight, time_parameterize
from tests.driver.conftest import FREE, StateChecker

TICKS = (-1_048_575, 1_048_575)  # multi-turn range: the limits that bind are the joints'
IDS = (1, 2, 3, 4, 5, 6)


def _traj(plan, limits):
    return time_parameterize(plan.path, limits, "exact")


def test_at_the_start_only_the_trajectory(plan, limits):
    traj = _traj(plan, limits)
    motions = preflight(traj, Transmission(), TICKS, IDS, ExecuteSettings(), FREE,
                        read_position=lambda: plan.start.copy())
    assert [phase for phase, _ in motions] == ["trajectory"] and motions[0][1] is traj


def test_away_from_the_start_the_approach_is_checked_first(plan, limits):
    traj = _traj(plan, limits)
    away = plan.start + 0.2
    motions = preflight(traj, Transmission(), TICKS, IDS, ExecuteSettings(), FREE,
                        read_position=lambda: away)
    assert [phase for phase, _ in motions] == ["approach", "trajectory"]
    np.testing.assert_allclose(motions[0][1].waypoints[[0, -1]], [away, plan.start])
    # an obstacle on the approach only: the approach is named
    mid = 0.5 * (away + plan.start)
    blocked = StateChecker(lambda Q: np.linalg.norm(Q - mid, axis=1) > 0.05)
    assert blocked.is_valid_many(plan.path).all()
    with pytest.raises(DriverError, match="the approach move") as exc:
        preflight(traj, Transmission(), TICKS, IDS, ExecuteSettings(), blocked,
                  read_position=lambda: away)
    assert exc.value.fault == "collision"
    with pytest.raises(DriverError, match="not_at_start|approach move is disabled"):
        preflight(traj, Transmission(), TICKS, IDS, ExecuteSettings(approach=False), FREE,
                  read_position=lambda: away)


def test_a_refused_trajectory_never_reads_the_arm(plan, limits):
    traj = _traj(plan, limits)
    reads = []
    narrow = (-10, 10)  # every servo out of range at once
    with pytest.raises(DriverError):
        preflight(traj, Transmission(), narrow, IDS, ExecuteSettings(), FREE,
                  read_position=lambda: reads.append(1) or plan.start)
    assert reads == []


def test_a_collision_is_named_by_time_and_the_checker_is_required(plan, limits):
    traj = _traj(plan, limits)
    q_mid = plan.path[len(plan.path) // 2]
    hit = StateChecker(lambda Q: np.linalg.norm(Q - q_mid, axis=1) > 0.02)
    with pytest.raises(DriverError, match=r"the trajectory collides at t = [0-9.]+ s") as exc:
        preflight(traj, Transmission(), TICKS, IDS, ExecuteSettings(), hit)
    assert exc.value.fault == "collision"
    with pytest.raises(DriverError, match="no collision checker"):
        preflight(traj, Transmission(), TICKS, IDS, ExecuteSettings(), None)
    assert preflight(traj, Transmission(), TICKS, IDS,
                     ExecuteSettings(require_scene_check=False), None)[0][0] == "trajectory"
