"""Shared helpers of the env tests: small scenes and random inputs."""

from __future__ import annotations

import numpy as np

from tentacle.env.scene import Box, Capsule, Cylinder, Scene, Sphere


def random_scene(rng: np.random.Generator, n: int = 30, name: str = "random") -> Scene:
    """A scene of n random primitives scattered around the arm's reach."""
    objs = []
    for i in range(n):
        p = rng.uniform([-0.1, -0.3, -0.2], [0.35, 0.3, 0.3])
        rpy = rng.uniform(-3, 3, 3)
        kind = i % 4
        if kind == 0:
            objs.append(Box(f"o{i}", p, rpy, size=rng.uniform(0.01, 0.05, 3)))
        elif kind == 1:
            objs.append(Sphere(f"o{i}", p, radius=rng.uniform(0.005, 0.025)))
        elif kind == 2:
            objs.append(Cylinder(f"o{i}", p, rpy, radius=rng.uniform(0.005, 0.02),
                                 length=rng.uniform(0.01, 0.06)))
        else:
            objs.append(Capsule(f"o{i}", p, rpy, radius=rng.uniform(0.005, 0.02),
                                length=rng.uniform(0.0, 0.05)))
    return Scene(name, base_position=(0.01, -0.02, 0.03), base_rpy=(0.1, -0.05, 0.3),
                 objects=tuple(objs))


def random_states(rng, arm, n, overshoot=1.05):
    """(n, 6) configurations drawn uniformly slightly beyond the joint limits."""
    lim = arm.limits_array * overshoot
    return rng.uniform(-lim, lim, size=(n, 6))


def free_path(checker, arm, rng, n_states: int = 4, scale_rad: float = 0.15) -> np.ndarray:
    """(n_states, 6) a path whose edges the checker calls free: from a random valid state,
    random steps of ``scale_rad`` kept when free."""
    Q = random_states(rng, arm, 300, 0.9)
    path = [Q[checker.is_valid_many(Q)][0]]
    while len(path) < n_states:
        q = path[-1] + rng.normal(scale=scale_rad, size=6)
        if checker.check_motion(path[-1], q) is None:
            path.append(q)
    return np.array(path)
