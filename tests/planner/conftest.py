"""Fixtures of the planner tests: a default arm, generated scenes and their checkers."""

from __future__ import annotations

import numpy as np
import pytest

from tentacle import ik
from tests.conftest import generated_scene


@pytest.fixture(scope="session")
def arm():
    return ik.Arm()


@pytest.fixture(scope="session")
def clutter(arm):
    """(scene, checker) of a clutter scene whose targets RRTConnect solves quickly."""
    from tentacle import env

    scene = generated_scene("clutter", 0)
    return scene, env.CollisionChecker(scene, arm)


@pytest.fixture(scope="session")
def reachable_pose(arm):
    """A base-frame pose with 4 IK ranges, and the configuration it was made from."""
    q = np.array([0.5, -0.4, 0.3, 0.6, -0.5, 0.4])
    p, d = arm.fk(q)
    return p, d, q
