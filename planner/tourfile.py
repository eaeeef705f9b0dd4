"""``tour.json``: a ``TourResult`` on disk, read by the executor, the viewer and the renderer.

Schema ``tentacle.tour/1`` (JSON object; SI units, radians in the base frame)::

    schema        "tentacle.tour/1"
    scene         str          the scene's name
    order         [str, ...]   visited targets in visiting order (== the legs' targets)
    legs          [{"target": str, "status": "solved", "path": [[6] rad, ...] (K >= 2),
                    "goal": [6] rad (== path[-1]), "duration_s": s,
                    "branch": [l3_sign, base_elbow, tip_elbow] | null, "level": int,
                    "length_rad": rad}, ...]
    skipped       [{"target": str, "reason": str}, ...]
    duration_s    s            sum of the legs' durations (the tour's time model, no dwell)

Added keys (the schema allows them; readers ignore what they do not know):
``scene_file`` (the scene YAML relative to this file's folder, or null), ``arm``
(``{"lengths", "limits"}`` as in ``tentacle.plan/1``), ``base`` (``{"position", "rpy"}``),
``start`` ([6] rad), ``model`` (the collision model), ``planner``, ``strategy``,
``order_mode``, ``seed``,
``planning_time_s``, ``length_rad``, ``estimated_duration_s``, ``baseline_duration_s``.

Checks on reading: the first leg begins at ``start``, each later leg where the previous one
ends (``core.tolerances.PLAN_START_TOL_RAD``), every waypoint within the arm's joint limits,
``goal == path[-1]``, ``order`` equal to the legs' targets, no target twice. With a scene,
``start`` must be the scene's. Every failure is a ``planner.planfile.PlanFileError`` naming
the file and the key (the one error type of the planner's files).
"""

from __future__ import annotations

import json
import logging
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from tentacle.core.files import write_text_atomic
from tentacle.core.tolerances import PLAN_START_TOL_RAD
from tentacle.planner.planfile import (
    PlanFileError,
    arm_dict,
    base_dict,
    block,
    check_starts_at,
    check_within_limits,
    file_error,
    floats,
    integer,
    joint_path,
    read_arm,
    read_base,
    read_json_object,
    require_keys,
    scene_relative,
    text,
)

log = logging.getLogger(__name__)

TOUR_SCHEMA = "tentacle.tour/1"
REQUIRED_KEYS = ("schema", "scene", "order", "legs", "skipped", "duration_s")
_LEG_KEYS = ("target", "status", "path", "goal", "duration_s")
_KNOWN = set(REQUIRED_KEYS) | {"scene_file", "arm", "base", "start", "model", "planner", "strategy",
                               "order_mode", "seed", "planning_time_s", "length_rad",
                               "estimated_duration_s", "baseline_duration_s"}

__all__ = ["TOUR_SCHEMA", "PlanFileError", "TourFile", "TourFileLeg", "read_tour", "write_tour"]


@dataclass(frozen=True, eq=False)
class TourFileLeg:
    """One leg of ``legs``: ``path`` (K, 6) and ``goal`` (6,) radians, ``duration_s`` seconds."""

    target: str
    status: str
    path: np.ndarray
    goal: np.ndarray
    duration_s: float
    branch: tuple | None = None
    level: int | None = None
    length_rad: float | None = None


@dataclass(frozen=True, eq=False)
class TourFile:
    """A ``tentacle.tour/1`` file (see the module docstring for the keys and units).

    Attributes
    ----------
    scene : str, the scene's name
    order : tuple of str
    legs : tuple of TourFileLeg
    skipped : tuple of (target, reason)
    duration_s : float, seconds
    start : (6,) float, radians (``legs[0].path[0]`` when the file has no ``start``)
    scene_file : str or None, as written (relative to the file's folder)
    arm : ik.Arm (default ``ik.Arm()`` when the file has none)
    base_position : (3,) float or None; base_rpy : (3,) float or None
    model : str, the collision model of the legs' checks (default "capsules")
    planner, strategy, order_mode : str or None
    seed : int or None
    planning_time_s, length_rad, estimated_duration_s, baseline_duration_s : float or None
    extra : dict, unknown keys (kept and written back)
    source : Path or None, the file it was read from
    """

    scene: str
    order: tuple
    legs: tuple
    skipped: tuple
    duration_s: float
    start: np.ndarray
    scene_file: str | None = None
    arm: Any = None
    base_position: np.ndarray | None = None
    base_rpy: np.ndarray | None = None
    model: str = "capsules"
    planner: str | None = None
    strategy: str | None = None
    order_mode: str | None = None
    seed: int | None = None
    planning_time_s: float | None = None
    length_rad: float | None = None
    estimated_duration_s: float | None = None
    baseline_duration_s: float | None = None
    extra: dict = field(default_factory=dict)
    source: Path | None = None

    @property
    def scene_path(self) -> Path | None:
        """The scene file resolved against the folder of :attr:`source` (None if unknown)."""
        if not self.scene_file:
            return None
        folder = self.source.parent if self.source is not None else Path(".")
        return (folder / self.scene_file).resolve()

    @property
    def path(self) -> np.ndarray:
        """(K, 6) the whole tour as one polyline (legs joined at their shared ends)."""
        if not self.legs:
            return self.start[None, :].copy()
        return np.concatenate([self.legs[0].path] + [leg.path[1:] for leg in self.legs[1:]])

    @property
    def stops(self) -> np.ndarray:
        """(n,) int: index in :attr:`path` of each leg's end (where the arm dwells)."""
        return np.cumsum([len(leg.path) - 1 for leg in self.legs]).astype(int)

    @property
    def T_world_base(self) -> np.ndarray | None:
        if self.base_position is None:
            return None
        from tentacle.env.geometry import transform_from_pose

        return transform_from_pose(self.base_position, self.base_rpy)

    def require_solved(self) -> "TourFile":
        """This tour, if it has a leg to execute; else a PlanFileError."""
        if not self.legs:
            raise file_error(self.source, "legs", "is empty: no target was visited, nothing "
                                                  "to execute")
        return self

    def check_scene(self, scene) -> "TourFile":
        """This tour if it belongs to ``scene`` (its start); else a PlanFileError."""
        d = float(np.max(np.abs(np.asarray(scene.start_array) - self.start)))
        if d > PLAN_START_TOL_RAD:
            raise file_error(self.source, "start", f"is not the start of scene {scene.name!r} "
                                                   f"(differs by {d:.3g} rad)")
        return self

    # -- files -----------------------------------------------------------------------
    @classmethod
    def read(cls, path, scene=None) -> "TourFile":
        """Read and check a ``tentacle.tour/1`` file (and, given ``scene``, its start)."""
        path = Path(path)
        data = read_json_object(path, TOUR_SCHEMA)
        require_keys(data, REQUIRED_KEYS, path)
        tour = _parse(data, path)
        return tour if scene is None else tour.check_scene(scene)

    def to_dict(self) -> dict:
        out = {
            "schema": TOUR_SCHEMA, "scene": self.scene, "order": list(self.order),
            "legs": [_leg_dict(leg) for leg in self.legs],
            "skipped": [{"target": t, "reason": r} for t, r in self.skipped],
            "duration_s": float(self.duration_s),
            "scene_file": self.scene_file, "start": _list(self.start), "model": self.model,
            "planner": self.planner, "strategy": self.strategy, "order_mode": self.order_mode,
            "seed": self.seed, "planning_time_s": _num(self.planning_time_s),
            "length_rad": _num(self.length_rad),
            "estimated_duration_s": _num(self.estimated_duration_s),
            "baseline_duration_s": _num(self.baseline_duration_s),
        }
        if self.arm is not None:
            out["arm"] = arm_dict(self.arm)
        if self.base_position is not None:
            out["base"] = {"position": _list(self.base_position), "rpy": _list(self.base_rpy)}
        return {**out, **{k: v for k, v in self.extra.items() if k not in out}}

    def write(self, path) -> Path:
        """Write the file atomically at ``path``; returns the path."""
        path = Path(path)
        write_text_atomic(path, json.dumps(self.to_dict(), indent=1, allow_nan=False) + "\n")
        log.info("wrote tour (%d legs, %d skipped) to %s", len(self.legs), len(self.skipped), path)
        return path

    @classmethod
    def from_result(cls, result, *, scene_path=None, tour_path=None,
                    seed: int | None = None) -> "TourFile":
        """The file of a ``planner.TourResult``; ``scene_path`` relative to ``tour_path``'s folder."""
        base = base_dict(result.T_world_base)
        legs = tuple(TourFileLeg(leg.target, str(leg.status), np.array(leg.path, float),
                                 np.array(leg.goal, float), float(leg.duration_s),
                                 None if leg.branch is None else tuple(int(v) for v in leg.branch),
                                 int(leg.level), float(leg.length_rad)) for leg in result.legs)
        return cls(scene=result.scene, order=tuple(result.order), legs=legs,
                   skipped=tuple((s.target, s.reason) for s in result.skipped),
                   duration_s=float(result.duration_s), start=np.array(result.start, float),
                   scene_file=scene_relative(scene_path, tour_path), arm=result.arm,
                   base_position=np.array(base["position"]), base_rpy=np.array(base["rpy"]),
                   model=str(result.model), planner=result.planner, strategy=result.strategy,
                   order_mode=result.order_mode, seed=None if seed is None else int(seed),
                   planning_time_s=float(result.planning_time_s),
                   length_rad=float(result.length_rad),
                   estimated_duration_s=float(result.estimated_duration_s),
                   baseline_duration_s=float(result.baseline_duration_s))


def _num(x):
    return None if x is None or not math.isfinite(x) else float(x)


def _list(a) -> list:
    return np.asarray(a, dtype=float).tolist()


def _leg_dict(leg: TourFileLeg) -> dict:
    return {"target": leg.target, "status": leg.status, "path": _list(leg.path),
            "goal": _list(leg.goal), "duration_s": float(leg.duration_s),
            "branch": None if leg.branch is None else list(leg.branch),
            "level": leg.level, "length_rad": _num(leg.length_rad)}


# -- reading, key by key -------------------------------------------------------------

def _parse(data: dict, path: Path) -> TourFile:
    from tentacle.ik import Arm

    arm = read_arm(data, path) if "arm" in data else Arm()
    base = read_base(data, path) if "base" in data else (None, None)
    legs = _read_legs(data["legs"], arm, path)
    start = (floats(data["start"], "start", (6,), path) if data.get("start") is not None
             else legs[0].path[0] if legs else None)
    if start is None:
        raise file_error(path, "start", "missing, and there is no leg to take it from")
    _check_chain(legs, start, path)
    order = _read_names(data["order"], "order", path)
    if order != tuple(leg.target for leg in legs):
        raise file_error(path, "order", "must list the legs' targets in the legs' order")
    skipped = _read_skipped(data["skipped"], path)
    both = set(order) & {t for t, _ in skipped}
    if both:
        raise file_error(path, "skipped", f"names visited targets: {sorted(both)}")
    return TourFile(
        scene=text(data["scene"], "scene", path), order=order, legs=legs, skipped=skipped,
        duration_s=_seconds(data["duration_s"], "duration_s", path), start=start,
        scene_file=text(data.get("scene_file"), "scene_file", path, optional=True), arm=arm,
        base_position=base[0], base_rpy=base[1],
        model=text(data.get("model", "capsules"), "model", path),
        planner=text(data.get("planner"), "planner", path, optional=True),
        strategy=text(data.get("strategy"), "strategy", path, optional=True),
        order_mode=text(data.get("order_mode"), "order_mode", path, optional=True),
        seed=integer(data.get("seed"), "seed", path, optional=True),
        **{k: _optional_seconds(data.get(k), k, path) for k in (
            "planning_time_s", "length_rad", "estimated_duration_s", "baseline_duration_s")},
        extra={k: v for k, v in data.items() if k not in _KNOWN}, source=path)


def _read_names(value, key: str, path) -> tuple:
    if not isinstance(value, list):
        raise file_error(path, key, "must be a list of target names")
    names = tuple(text(v, f"{key}[{i}]", path) for i, v in enumerate(value))
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise file_error(path, key, f"names a target twice: {dup}")
    return names


def _seconds(value, key: str, path) -> float:
    v = floats(value, key, (), path)
    if v < 0:
        raise file_error(path, key, f"must be >= 0, got {float(v)}")
    return float(v)


def _optional_seconds(value, key: str, path) -> float | None:
    return None if value is None else _seconds(value, key, path)


def _read_legs(value, arm, path) -> tuple:
    if not isinstance(value, list):
        raise file_error(path, "legs", "must be a list")
    return tuple(_read_leg(leg, f"legs[{i}]", arm, path) for i, leg in enumerate(value))


def _read_leg(leg, key: str, arm, path) -> TourFileLeg:
    if not isinstance(leg, dict):
        raise file_error(path, key, "must be an object")
    require_keys(leg, _LEG_KEYS, f"{path}: {key}")
    status = text(leg["status"], f"{key}.status", path)
    if status != "solved":
        raise file_error(path, f"{key}.status", f"must be 'solved', got {status!r}")
    Q = joint_path(leg["path"], f"{key}.path", path, min_waypoints=2)
    check_within_limits(Q, arm, f"{key}.path", path)
    goal = floats(leg["goal"], f"{key}.goal", (6,), path)
    if float(np.max(np.abs(goal - Q[-1]))) > PLAN_START_TOL_RAD:
        raise file_error(path, f"{key}.goal", "is not the last waypoint of the leg's path")
    branch = leg.get("branch")
    if branch is not None:
        if not isinstance(branch, list) or len(branch) != 3:
            raise file_error(path, f"{key}.branch", "must be null or [l3_sign, base_elbow, tip_elbow]")
        branch = tuple(integer(b, f"{key}.branch", path) for b in branch)
    return TourFileLeg(text(leg["target"], f"{key}.target", path), status, Q, goal,
                       _seconds(leg["duration_s"], f"{key}.duration_s", path), branch,
                       integer(leg.get("level"), f"{key}.level", path, optional=True),
                       _optional_seconds(leg.get("length_rad"), f"{key}.length_rad", path))


def _check_chain(legs, start, path) -> None:
    prev = start
    for i, leg in enumerate(legs):
        what = "'start'" if i == 0 else f"the end of legs[{i - 1}]"
        try:
            check_starts_at(leg.path, prev, f"legs[{i}].path", path)
        except PlanFileError:
            raise file_error(path, f"legs[{i}].path", f"does not begin at {what} "
                                                      f"(within {PLAN_START_TOL_RAD:g} rad)") from None
        prev = leg.path[-1]


def _read_skipped(value, path) -> tuple:
    if not isinstance(value, list):
        raise file_error(path, "skipped", "must be a list")
    out = []
    for i, s in enumerate(value):
        if not isinstance(s, dict) or "target" not in s or "reason" not in s:
            raise file_error(path, f"skipped[{i}]", "must be an object with 'target' and 'reason'")
        out.append((text(s["target"], f"skipped[{i}].target", path),
                    text(s["reason"], f"skipped[{i}].reason", path)))
    return tuple(out)


# -- the functions, as the planner exports them for plans -----------------------------

def write_tour(result, path, *, scene_path=None, seed: int | None = None) -> Path:
    """Write a ``TourResult`` as ``tour.json`` at ``path`` (atomically); returns the path."""
    return TourFile.from_result(result, scene_path=scene_path, tour_path=path, seed=seed).write(path)


def read_tour(path, scene=None) -> TourFile:
    """Read and check a ``tentacle.tour/1`` file (:meth:`TourFile.read`)."""
    return TourFile.read(path, scene=scene)
