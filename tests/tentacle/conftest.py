"""Fixtures of the viewer and render tests: a scene and a hand-made plan on it."""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

import numpy as np
import pytest

EXAMPLES = Path(__file__).resolve().parents[2] / "examples" / "scenes"
SCENE = EXAMPLES / "clutter-01.yaml"


def make_plan(scene_path: Path, plan_path: Path, target: str | None = None) -> dict:
    """Write a ``tentacle.plan/1`` file whose path runs straight from the scene's start to
    an IK solution of a target through their midpoint, every motion checked collision-free.

    Stands in for the planner's output so these tests do not depend on OMPL.
    """
    from tentacle import env
    from tentacle import ik
    from tentacle.env.geometry import rpy_from_rotation

    scene = env.Scene.load(scene_path)
    arm = ik.Arm()
    checker = env.CollisionChecker(scene, arm)
    name = target or scene.targets[0].name
    p, d = scene.target_in_base(name)
    res = ik.solve(arm, p, d)
    start = scene.start_array
    for i, goal in enumerate(res.solutions):
        mid = 0.5 * (start + goal)
        path = np.array([start, mid, goal])
        if all(checker.check_motion(a, b) is None for a, b in zip(path[:-1], path[1:])):
            break
    else:
        raise AssertionError(f"no straight collision-free path to {name} in {scene_path}")
    T = scene.T_world_base
    t = scene.target(name)
    r = res.ranges[i]
    data = {
        "schema": "tentacle.plan/1",
        "scene": os.path.relpath(scene_path, plan_path.parent),
        "arm": {"lengths": list(arm.lengths), "limits": list(arm.limits)},
        "base": {"position": T[:3, 3].tolist(),
                 "rpy": [float(v) for v in rpy_from_rotation(T[:3, :3])]},
        "model": "capsules",
        "start": start.tolist(),
        "target": {"name": name, "position": list(t.position), "direction": list(t.direction)},
        "level": int(res.level),
        "achieved": {"position": res.position.tolist(), "direction": res.direction.tolist()},
        "status": "solved", "reason": "", "planner": "hand-made", "strategy": "test",
        "seed": None, "goal": goal.tolist(), "path": path.tolist(), "path_raw": path.tolist(),
        "candidates": [{"q": goal.tolist(), "source": "midpoint",
                        "range": {"l3_sign": r.l3_sign, "base_elbow": r.base_elbow,
                                  "tip_elbow": r.tip_elbow, "s_min": r.s_min,
                                  "s_max": r.s_max},
                        "valid": True, "offered": True, "reason": None}],
        "statistics": {},
    }
    plan_path.write_text(json.dumps(data, indent=1))
    return data


@pytest.fixture(scope="session")
def plan_file(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("plan")
    scene = folder / SCENE.name
    shutil.copy(SCENE, scene)
    path = folder / "plan.json"
    make_plan(scene, path)
    return path
