"""``env.path_is_free`` / ``env.check_path``: the one path check, against slow references
(issue 21, item 5)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tentacle import env, ik
from tentacle.core.motion import densify

SHELF = Path(__file__).parents[2] / "examples" / "scenes" / "shelf-01.yaml"


@pytest.fixture(scope="module")
def shelf():
    scene = env.Scene.load(SHELF)
    return scene, env.CollisionChecker(scene, ik.Arm())


def _random_path(scene, arm, seed: int, n: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    P = scene.start_array + np.cumsum(rng.uniform(-0.5, 0.5, (n, 6)), axis=0)
    lim = arm.limits_array
    return np.clip(np.vstack([scene.start_array, P]), -lim, lim)


def _first_bad_edge_by_states(Q, checker, res) -> int | None:
    """Slow reference: every edge sampled on its own, state by state."""
    for k, (a, b) in enumerate(zip(Q[:-1], Q[1:])):
        for s in env.motion_fractions(a, b, res):
            if not checker.is_valid(a + s * (b - a)):
                return k
    return None


def _first_bad_edge_by_motions(Q, checker, res) -> int | None:
    """Slow reference: every edge through check_motion, one at a time."""
    for k, (a, b) in enumerate(zip(Q[:-1], Q[1:])):
        if checker.check_motion(a, b, res) is not None:
            return k
    return None


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), n=st.integers(1, 4))
def test_check_path_agrees_with_the_references(shelf, seed, n):
    scene, checker = shelf
    Q = _random_path(scene, checker.arm, seed, n)
    res = 0.01
    motions = env.check_path(Q, checker, res)
    assert motions.index == _first_bad_edge_by_motions(Q, checker, res)
    assert motions.free == (motions.index is None) == env.path_is_free(Q, checker, res)
    states = env.check_path(Q, checker, res, method="states")
    assert states.index == _first_bad_edge_by_states(Q, checker, res)
    # certified motions are at least as strict as dense states (free => free)
    assert not (motions.free and not states.free)
    if not motions.free:
        assert 0.0 <= motions.fraction <= 1.0 and motions.reason


def test_the_states_method_is_densify(shelf):
    """Its verdict is that of every state of ``core.motion.densify`` (the one sampling rule)."""
    scene, checker = shelf
    verdicts = set()
    for seed in range(30):
        Q = _random_path(scene, checker.arm, seed, 3)
        ok = bool(np.all([checker.is_valid(q) for q in densify(Q, 0.01)]))
        assert env.path_is_free(Q, checker, 0.01, method="states") == ok
        verdicts.add(ok)
    assert verdicts == {True, False}  # both occur: the test can fail


def test_one_state_and_bad_arguments(shelf):
    scene, checker = shelf
    assert env.path_is_free(scene.start_array[None], checker)
    inside = np.zeros((1, 6))  # q = 0 points the arm into the shelf's back (see test_scene)
    assert env.path_is_free(inside, checker) == checker.is_valid(inside[0])
    outside = scene.start_array.copy()
    outside[1] = 3.5  # beyond joint 2's limit
    assert not env.path_is_free(np.vstack([scene.start_array, outside]), checker)
    with pytest.raises(ValueError, match="shape"):
        env.check_path(np.zeros((2, 5)), checker)
    with pytest.raises(ValueError, match="resolution_rad"):
        env.check_path(np.zeros((2, 6)), checker, 0.0)
    with pytest.raises(ValueError, match="method"):
        env.check_path(np.zeros((2, 6)), checker, method="dense")


def test_edges_certified_follows_the_checker(shelf):
    scene, checker = shelf
    assert env.edges_certified(checker)
    assert not env.edges_certified(env.CollisionChecker(scene, ik.Arm(), backend="fcl"))

    class Says:
        certified = False
        backend = "compiled"

    assert not env.edges_certified(Says())  # the checker's own word comes first
