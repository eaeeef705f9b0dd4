"""Replanning with the base moved: what handheld execution calls when its route stays blocked.

``replanner(...)`` returns a ``driver.handheld.Replanner``: a function of the arm's
configuration, the base pose where the hand has it now and the remaining goal's world pose,
which plans from there with ``plan()`` (its own certified checker for the moved base).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from tentacle.env.geometry import rpy_from_rotation
from tentacle.planner.plan import plan
from tentacle.planner.settings import PlanSettings

#: Budget of one replan, seconds (handheld execution runs it across control cycles).
REPLAN_TIME_LIMIT_S = 0.2


def replanner(scene, arm, model: str = "capsules", clearance_m: float | None = None,
              rng: np.random.Generator | None = None, time_limit_s: float = REPLAN_TIME_LIMIT_S):
    """A ``driver.handheld.Replanner`` for ``scene`` and ``arm``: ``plan()`` with the scene's
    base moved to ``T_world_base`` (4, 4), from ``start`` (6,) radians to the world pose
    ``(position, direction)``; returns the (K, 6) path, or None when nothing is found."""
    rng = rng or np.random.default_rng(0)
    settings = PlanSettings() if clearance_m is None else PlanSettings(clearance_m=clearance_m)

    def replan(start, T_world_base, position, direction):
        moved = dataclasses.replace(scene, base_position=tuple(T_world_base[:3, 3]),
                                    base_rpy=tuple(rpy_from_rotation(T_world_base[:3, :3])),
                                    start=tuple(float(v) for v in start))
        res = plan(moved, (position, direction), start=start, time_limit_s=time_limit_s,
                   rng=rng, arm=arm, model=model, settings=settings)
        return res.path if res.solved else None

    return replan
