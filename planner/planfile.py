"""``plan.json``: a ``PlanResult`` on disk, read by the executor (``driver``) and the viewer.

Schema ``tentacle.plan/1`` (JSON object; SI units, radians, world frame unless said)::

    schema        "tentacle.plan/1"
    scene         str | null   scene YAML path relative to the plan file's folder
    arm           {"lengths": [7] m (a0..a6), "limits": [6] rad (symmetric |q_i| <= m_i)}
    base          {"position": [3] m, "rpy": [3] rad (URDF R = Rz Ry Rx)}  arm base in world
    model         str          collision model of the checker ("capsules", "carved")
    start         [6] rad      start configuration; path[0] == start
    target        {"name": str | null, "position": [3] m, "direction": [3] unit}  requested
    level         int          IK level: 5 pose reached, 4, 3 degraded, 2 pointing
    achieved      {"position": [3] m, "direction": [3] unit}  pose the goal reaches
    status        str          "solved" | "invalid_start" | "no_goal" | "timeout" | "invalid_path"
    reason        str          one line when not solved, "" when solved
    planner       str          OMPL planner name ("RRTConnect", ...)
    strategy      str          goal-selection strategy ("all-ranges", ...)
    seed          int | null   the seed the plan was made with (null: unseeded)
    goal          [6] rad | null   the goal configuration reached (null unless solved)
    path          [[6] rad, ...]   simplified, densely re-checked path, start to goal ([] unless solved)
    path_raw      [[6] rad, ...]   the planner's path before simplification
    candidates    [{"q": [6] rad, "source": "midpoint" | "range" | "numeric",
                    "range": {"l3_sign": int, "base_elbow": int, "tip_elbow": int,
                              "s_min": m, "s_max": m} | null,
                    "valid": bool, "offered": bool, "reason": str | null}, ...]
    statistics    {"planning_time_s", "simplification_time_s", "ik_time_s", "goal_time_s",
                   "validation_time_s", "total_time_s", "collision_checks", "state_checks",
                   "motion_checks", "goal_samples", "goals_offered", "goals_valid",
                   "path_length_raw_rad", "path_length_rad", "path_states_raw",
                   "path_states", "simplified_rejected", "ompl_seed", "planner_status"}

Readers must ignore keys they do not know; writers add keys only with a new schema
version when a meaning changes.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import os
from pathlib import Path

import numpy as np

log = logging.getLogger(__name__)

SCHEMA = "tentacle.plan/1"

_REQUIRED = ("schema", "scene", "arm", "base", "model", "start", "target", "level",
             "achieved", "status", "planner", "strategy", "seed", "goal", "path",
             "path_raw", "candidates", "statistics")


def _rpy_from_rotation(R: np.ndarray) -> list[float]:
    from env.geometry import rpy_from_rotation

    return [float(v) for v in rpy_from_rotation(R)]


def _floats(a) -> list:
    return np.asarray(a, dtype=float).tolist()


def _range_dict(r) -> dict | None:
    if r is None:
        return None
    return {"l3_sign": int(r.l3_sign), "base_elbow": int(r.base_elbow),
            "tip_elbow": int(r.tip_elbow), "s_min": float(r.s_min), "s_max": float(r.s_max)}


def plan_to_dict(result, *, scene_path=None, plan_path=None, seed: int | None = None) -> dict:
    """The ``tentacle.plan/1`` mapping of a ``PlanResult``.

    Parameters
    ----------
    result : PlanResult
    scene_path : str or Path, optional
        The scene YAML; written relative to ``plan_path``'s folder when that is given.
    plan_path : str or Path, optional
        Where the plan will be written.
    seed : int, optional
        The seed the caller built the plan's ``rng`` from.
    """
    scene = None
    if scene_path is not None:
        scene = str(scene_path)
        if plan_path is not None:
            scene = os.path.relpath(Path(scene_path).resolve(),
                                    Path(plan_path).resolve().parent)
    T = np.asarray(result.T_world_base, dtype=float)
    stats = {k: (v.item() if isinstance(v, np.generic) else v)
             for k, v in dataclasses.asdict(result.statistics).items()}
    return {
        "schema": SCHEMA,
        "scene": scene,
        "arm": {"lengths": list(result.arm.lengths), "limits": list(result.arm.limits)},
        "base": {"position": _floats(T[:3, 3]), "rpy": _rpy_from_rotation(T[:3, :3])},
        "model": result.model,
        "start": _floats(result.start),
        "target": {"name": result.target_name, "position": _floats(result.target_position),
                   "direction": _floats(result.target_direction)},
        "level": int(result.level),
        "achieved": {"position": _floats(result.achieved_position),
                     "direction": _floats(result.achieved_direction)},
        "status": str(result.status),
        "reason": result.reason,
        "planner": result.planner,
        "strategy": result.strategy,
        "seed": None if seed is None else int(seed),
        "goal": _floats(result.goal) if result.solved else None,
        "path": _floats(result.path),
        "path_raw": _floats(result.path_raw),
        "candidates": [
            {"q": _floats(c.q), "source": c.source, "range": _range_dict(c.range),
             "valid": bool(c.valid), "offered": bool(c.offered), "reason": c.reason}
            for c in result.candidates
        ],
        "statistics": stats,
    }


def write_plan(result, path, *, scene_path=None, seed: int | None = None) -> Path:
    """Write ``result`` as ``plan.json`` at ``path``; returns the path."""
    path = Path(path)
    data = plan_to_dict(result, scene_path=scene_path, plan_path=path, seed=seed)
    path.write_text(json.dumps(data, indent=1) + "\n")
    log.info("wrote plan (%s) to %s", data["status"], path)
    return path


def read_plan(path) -> dict:
    """Read a ``tentacle.plan/1`` file and check its keys and shapes.

    Returns
    -------
    dict
        The mapping, with ``start``, ``goal``, ``path`` and ``path_raw`` as float arrays
        ((6,), (6,) or None, (K, 6), (K', 6)) and ``scene`` resolved against the plan
        file's folder (a ``Path`` or None).

    Raises
    ------
    ValueError
        Naming the file and the offending key.
    """
    path = Path(path)
    try:
        data = json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise ValueError(f"{path}: not valid JSON ({exc})") from exc
    if not isinstance(data, dict):
        raise ValueError(f"{path}: a plan must be a JSON object")
    if data.get("schema") != SCHEMA:
        raise ValueError(f"{path}: key 'schema' must be {SCHEMA!r}, got {data.get('schema')!r}")
    missing = [k for k in _REQUIRED if k not in data]
    if missing:
        raise ValueError(f"{path}: missing keys {missing}")

    def arr(key, shape_tail):
        a = np.asarray(data[key], dtype=float)
        if a.size == 0 and len(shape_tail) == 1:
            a = a.reshape(0, *shape_tail)
        ok = a.shape[-len(shape_tail):] == shape_tail and a.ndim == len(shape_tail) + 1
        if not ok:
            raise ValueError(f"{path}: key {key!r} must be a list of {shape_tail[0]}-vectors, "
                             f"got shape {a.shape}")
        return a

    out = dict(data)
    start = np.asarray(data["start"], dtype=float)
    if start.shape != (6,):
        raise ValueError(f"{path}: key 'start' must have 6 values, got shape {start.shape}")
    out["start"] = start
    out["goal"] = None if data["goal"] is None else np.asarray(data["goal"], dtype=float)
    out["path"] = arr("path", (6,))
    out["path_raw"] = arr("path_raw", (6,))
    if out["path"].shape[0] and np.max(np.abs(out["path"][0] - start)) > 1e-9:
        raise ValueError(f"{path}: key 'path' does not begin at 'start'")
    out["scene"] = None if data["scene"] is None else (path.parent / data["scene"])
    return out
