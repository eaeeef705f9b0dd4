"""``plan.json``: the ``tentacle.plan/1`` schema as one frozen dataclass, its reader and writer.

Every reader (the executor's CLI, the viewer, the benchmarks) goes through :class:`PlanFile`;
the checks of blocks that other file formats share (arrays, the arm, the base) are public here.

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

Optional keys, written by the ``approach`` strategy only (issue 23)::

    approach_start_index  int | null  index in path of the stand-off where the straight
                                      approach along the tool axis begins (null unless solved)
    approach_m            m | null    length of that approach (null unless solved with one)
    approach_status       str         "full" | "shortened" | "no_approach"
    approach_reason       str         one line when not full, "" when full
    approach_fallback     str | null  "all-ranges" when no approach was free

Readers must ignore keys they do not know; writers add keys only with a new schema
version when a meaning changes.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from tentacle.core.errors import TentacleError
from tentacle.core.files import read_text, write_text_atomic
from tentacle.core.tolerances import PLAN_START_TOL_RAD
from tentacle.env.tolerances import MIN_DIRECTION_NORM
from tentacle.planner.approach import plan_keys

log = logging.getLogger(__name__)

SCHEMA = "tentacle.plan/1"

REQUIRED_KEYS = ("schema", "scene", "arm", "base", "model", "start", "target", "level",
                 "achieved", "status", "planner", "strategy", "seed", "goal", "path",
                 "path_raw", "candidates", "statistics")
STATUSES = ("solved", "invalid_start", "no_goal", "timeout", "invalid_path")


class PlanFileError(TentacleError, ValueError):
    """A plan (or tour) file that cannot be read or does not fit its schema; the message
    names the file and the key."""


# -- checks shared by the planner's file formats ----------------------------------------

def file_error(path, key: str, msg: str) -> PlanFileError:
    """The one error shape: ``<file>: key '<key>': <what is wrong>``."""
    return PlanFileError(f"{path}: key {key!r}: {msg}")


def read_json_object(path, schema: str) -> dict:
    """The JSON object in ``path`` whose ``schema`` key is ``schema``.

    Raises
    ------
    PlanFileError
        Unreadable, not JSON, not an object, or another schema.
    """
    path = Path(path)
    text = read_text(path, PlanFileError)
    try:
        data = json.loads(text, parse_constant=lambda c: _reject_constant(path, c))
    except json.JSONDecodeError as exc:
        raise PlanFileError(f"{path}: not valid JSON ({exc})") from None
    if not isinstance(data, dict):
        raise PlanFileError(f"{path}: the file must be a JSON object")
    if data.get("schema") != schema:
        raise file_error(path, "schema", f"must be {schema!r}, got {data.get('schema')!r}")
    return data


def _reject_constant(path, constant: str):
    raise PlanFileError(f"{path}: {constant} is not a number a plan may hold")


def require_keys(data: dict, keys, path) -> None:
    """Raise naming the first of ``keys`` missing from ``data``."""
    missing = [k for k in keys if k not in data]
    if missing:
        raise file_error(path, missing[0], f"missing (missing keys: {missing})")


def floats(value, key: str, shape: tuple, path) -> np.ndarray:
    """``value`` as a finite float array of ``shape`` (``None`` in ``shape``: any length)."""
    try:
        a = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise file_error(path, key, f"must be numbers of shape {_shape_text(shape)}, "
                                    f"got {value!r:.60}") from None
    if len(shape) == 2 and a.size == 0:
        a = a.reshape(0, shape[1])
    if a.ndim != len(shape) or any(n is not None and n != m for n, m in zip(shape, a.shape)):
        raise file_error(path, key, f"must have shape {_shape_text(shape)}, got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise file_error(path, key, "contains non-finite values")
    return a


def _shape_text(shape) -> str:
    return "(" + ", ".join("K" if n is None else str(n) for n in shape) + ("," if len(shape) == 1 else "") + ")"


def block(data: dict, key: str, fields: tuple, path) -> dict:
    """The JSON object at ``data[key]``, which must hold ``fields``."""
    b = data.get(key)
    if not isinstance(b, dict) or any(f not in b for f in fields):
        raise file_error(path, key, f"must be an object with {', '.join(map(repr, fields))}")
    return b


def text(value, key: str, path, *, optional: bool = False) -> str | None:
    """``value`` as a string (or None when ``optional``)."""
    if value is None and optional:
        return None
    if not isinstance(value, str):
        raise file_error(path, key, f"must be a string{' or null' if optional else ''}, "
                                    f"got {value!r:.60}")
    return value


def integer(value, key: str, path, *, optional: bool = False) -> int | None:
    """``value`` as an int (JSON integer; not a bool)."""
    if value is None and optional:
        return None
    if isinstance(value, bool) or not isinstance(value, int):
        raise file_error(path, key, f"must be an integer{' or null' if optional else ''}, "
                                    f"got {value!r:.60}")
    return value


def read_arm(data: dict, path):
    """The ``arm`` block as an ``ik.Arm``."""
    from tentacle.ik import Arm

    b = block(data, "arm", ("lengths", "limits"), path)
    lengths = floats(b["lengths"], "arm.lengths", (7,), path)
    limits = floats(b["limits"], "arm.limits", (6,), path)
    try:
        return Arm(lengths=tuple(lengths.tolist()), limits=tuple(limits.tolist()))
    except ValueError as exc:
        raise file_error(path, "arm", str(exc)) from None


def arm_dict(arm) -> dict:
    """The ``arm`` block of an ``ik.Arm``."""
    return {"lengths": [float(v) for v in arm.lengths], "limits": [float(v) for v in arm.limits]}


def read_base(data: dict, path) -> tuple[np.ndarray, np.ndarray]:
    """The ``base`` block: position (3,) metres and URDF rpy (3,) radians."""
    b = block(data, "base", ("position", "rpy"), path)
    return floats(b["position"], "base.position", (3,), path), floats(b["rpy"], "base.rpy", (3,), path)


def base_dict(T_world_base) -> dict:
    """The ``base`` block of a (4, 4) base pose."""
    from tentacle.env.geometry import rpy_from_rotation

    T = np.asarray(T_world_base, dtype=float)
    return {"position": T[:3, 3].tolist(), "rpy": [float(v) for v in rpy_from_rotation(T[:3, :3])]}


def read_direction(value, key: str, path) -> np.ndarray:
    """A non-zero direction (3,), returned as written (not normalised)."""
    d = floats(value, key, (3,), path)
    if np.linalg.norm(d) < MIN_DIRECTION_NORM:
        raise file_error(path, key, "must be non-zero")
    return d


def joint_path(value, key: str, path, *, min_waypoints: int = 0) -> np.ndarray:
    """A joint path (K, 6), radians, finite, with at least ``min_waypoints`` rows."""
    Q = floats(value, key, (None, 6), path)
    if len(Q) < min_waypoints:
        raise file_error(path, key, f"must have at least {min_waypoints} waypoints, got {len(Q)}")
    return Q


def check_starts_at(Q: np.ndarray, start: np.ndarray, key: str, path) -> None:
    """``Q[0]`` is ``start`` within ``core.tolerances.PLAN_START_TOL_RAD``."""
    if len(Q) and float(np.max(np.abs(Q[0] - start))) > PLAN_START_TOL_RAD:
        raise file_error(path, key, f"does not begin at 'start' (within {PLAN_START_TOL_RAD:g} rad)")


def check_within_limits(Q: np.ndarray, arm, key: str, path) -> None:
    """Every waypoint of ``Q`` within the arm's joint limits (no slack)."""
    over = np.argwhere(np.abs(Q) > arm.limits_array)
    if over.size:
        k, j = (int(v) for v in over[0])
        raise file_error(path, key, f"waypoint {k} joint {j + 1} = {Q[k, j]:.4f} rad is outside "
                                    "the arm's limits")


def scene_relative(scene_path, file_path) -> str | None:
    """A scene path as written into a file at ``file_path``: relative to its folder."""
    if scene_path is None:
        return None
    if file_path is None:
        return str(scene_path)
    return os.path.relpath(Path(scene_path).resolve(), Path(file_path).resolve().parent)


# -- the schema ----------------------------------------------------------------------

@dataclass(frozen=True)
class CandidateRange:
    """The IK range a candidate goal came from (``candidates[i].range``)."""

    l3_sign: int
    base_elbow: int
    tip_elbow: int
    s_min: float
    s_max: float

    @property
    def branch(self) -> tuple[int, int, int]:
        return (self.l3_sign, self.base_elbow, self.tip_elbow)


@dataclass(frozen=True, eq=False)
class PlanCandidate:
    """One goal considered (``candidates[i]``); ``q`` (6,) radians."""

    q: np.ndarray
    source: str
    range: CandidateRange | None
    valid: bool
    offered: bool
    reason: str | None


@dataclass(frozen=True, eq=False)
class PlanFile:
    """A ``tentacle.plan/1`` file (see the module docstring for every key and unit).

    Attributes
    ----------
    scene : str or None, the scene path as written (relative to the file's folder)
    arm : ik.Arm
    base_position : (3,) float, metres; base_rpy : (3,) float, radians
    model : str
    start : (6,) float, radians
    target_name : str or None; target_position : (3,) float, m; target_direction : (3,) float
    level : int
    achieved_position : (3,) float, m; achieved_direction : (3,) float
    status, reason, planner, strategy : str
    seed : int or None
    goal : (6,) float, radians, or None
    path : (K, 6) float, radians, K >= 2 when solved, (0, 6) otherwise; path[0] == start
    path_raw : (K', 6) float, radians
    candidates : tuple of PlanCandidate
    statistics : dict, name -> number or text (``planner.PlanStatistics``' fields)
    extra : dict, keys this version does not know (kept, and written back)
    source : Path or None, the file it was read from
    """

    scene: str | None
    arm: Any
    base_position: np.ndarray
    base_rpy: np.ndarray
    model: str
    start: np.ndarray
    target_name: str | None
    target_position: np.ndarray
    target_direction: np.ndarray
    level: int
    achieved_position: np.ndarray
    achieved_direction: np.ndarray
    status: str
    reason: str
    planner: str
    strategy: str
    seed: int | None
    goal: np.ndarray | None
    path: np.ndarray
    path_raw: np.ndarray
    candidates: tuple = ()
    statistics: dict = field(default_factory=dict)
    extra: dict = field(default_factory=dict)
    source: Path | None = None

    @property
    def solved(self) -> bool:
        return self.status == "solved"

    @property
    def T_world_base(self) -> np.ndarray:
        """(4, 4) float: the base pose in the world."""
        from tentacle.env.geometry import transform_from_pose

        return transform_from_pose(self.base_position, self.base_rpy)

    @property
    def scene_path(self) -> Path | None:
        """The scene file, resolved against the folder of :attr:`source` (None if no scene)."""
        if not self.scene:
            return None
        folder = self.source.parent if self.source is not None else Path(".")
        return (folder / self.scene).resolve()

    def require_solved(self) -> "PlanFile":
        """This plan, if it has a path to execute; else a PlanFileError naming the status."""
        if not self.solved:
            raise file_error(self.source, "status", f"is {self.status!r}: the planner found no "
                                                    "path, nothing to execute")
        return self

    # -- files -----------------------------------------------------------------------
    @classmethod
    def read(cls, path) -> "PlanFile":
        """Read and check a ``tentacle.plan/1`` file.

        Raises
        ------
        PlanFileError
            Naming the file and the key: not JSON, another schema, a missing or malformed
            key, a non-finite number, a path outside the arm's limits or not beginning at
            ``start``, a solved plan with fewer than two waypoints.
        """
        path = Path(path)
        data = read_json_object(path, SCHEMA)
        require_keys(data, REQUIRED_KEYS, path)
        return _parse(data, path)

    def to_dict(self) -> dict:
        """The JSON mapping (unknown keys read from a file are written back)."""
        out = {
            "schema": SCHEMA,
            "scene": self.scene,
            "arm": arm_dict(self.arm),
            "base": {"position": _list(self.base_position), "rpy": _list(self.base_rpy)},
            "model": self.model,
            "start": _list(self.start),
            "target": {"name": self.target_name, "position": _list(self.target_position),
                       "direction": _list(self.target_direction)},
            "level": int(self.level),
            "achieved": {"position": _list(self.achieved_position),
                         "direction": _list(self.achieved_direction)},
            "status": self.status,
            "reason": self.reason,
            "planner": self.planner,
            "strategy": self.strategy,
            "seed": self.seed,
            "goal": None if self.goal is None else _list(self.goal),
            "path": _list(self.path),
            "path_raw": _list(self.path_raw),
            "candidates": [_candidate_dict(c) for c in self.candidates],
            "statistics": dict(self.statistics),
        }
        return {**out, **{k: v for k, v in self.extra.items() if k not in out}}

    def write(self, path) -> Path:
        """Write the file atomically at ``path``; returns the path."""
        path = Path(path)
        write_text_atomic(path, json.dumps(self.to_dict(), indent=1, allow_nan=False) + "\n")
        log.info("wrote plan (%s) to %s", self.status, path)
        return path

    @classmethod
    def from_result(cls, result, *, scene_path=None, plan_path=None,
                    seed: int | None = None) -> "PlanFile":
        """The file of a ``PlanResult``; ``scene_path`` is made relative to ``plan_path``'s folder."""
        T = np.asarray(result.T_world_base, dtype=float)
        base = base_dict(T)
        stats = {k: (v.item() if isinstance(v, np.generic) else v)
                 for k, v in dataclasses.asdict(result.statistics).items()}
        return cls(
            scene=scene_relative(scene_path, plan_path), arm=result.arm,
            base_position=np.array(base["position"]), base_rpy=np.array(base["rpy"]),
            model=str(result.model), start=_array(result.start),
            target_name=result.target_name, target_position=_array(result.target_position),
            target_direction=_array(result.target_direction), level=int(result.level),
            achieved_position=_array(result.achieved_position),
            achieved_direction=_array(result.achieved_direction),
            status=str(result.status), reason=result.reason, planner=result.planner,
            strategy=result.strategy, seed=None if seed is None else int(seed),
            goal=_array(result.goal) if result.solved else None,
            path=_array(result.path).reshape(-1, 6), path_raw=_array(result.path_raw).reshape(-1, 6),
            candidates=tuple(_candidate_of(c) for c in result.candidates), statistics=stats,
            extra=plan_keys(getattr(result, "approach", None)))  # approach strategy (issue 23)


def _array(a) -> np.ndarray:
    return np.array(a, dtype=float)


def _list(a) -> list:
    return np.asarray(a, dtype=float).tolist()


def _candidate_of(c) -> PlanCandidate:
    r = c.range
    rng = None if r is None else CandidateRange(int(r.l3_sign), int(r.base_elbow), int(r.tip_elbow),
                                                float(r.s_min), float(r.s_max))
    return PlanCandidate(_array(c.q), str(c.source), rng, bool(c.valid), bool(c.offered), c.reason)


def _candidate_dict(c: PlanCandidate) -> dict:
    r = None if c.range is None else dataclasses.asdict(c.range)
    return {"q": _list(c.q), "source": c.source, "range": r, "valid": c.valid,
            "offered": c.offered, "reason": c.reason}


# -- reading, key by key -------------------------------------------------------------

def _parse(data: dict, path: Path) -> PlanFile:
    arm = read_arm(data, path)
    base_position, base_rpy = read_base(data, path)
    target = block(data, "target", ("position", "direction"), path)
    achieved = block(data, "achieved", ("position", "direction"), path)
    start = floats(data["start"], "start", (6,), path)
    status = text(data["status"], "status", path)
    Q = joint_path(data["path"], "path", path, min_waypoints=2 if status == "solved" else 0)
    check_starts_at(Q, start, "path", path)
    check_within_limits(Q, arm, "path", path)
    known = set(REQUIRED_KEYS) | {"reason"}
    return PlanFile(
        scene=text(data["scene"], "scene", path, optional=True), arm=arm,
        base_position=base_position, base_rpy=base_rpy,
        model=text(data["model"], "model", path), start=start,
        target_name=text(target.get("name"), "target.name", path, optional=True),
        target_position=floats(target["position"], "target.position", (3,), path),
        target_direction=read_direction(target["direction"], "target.direction", path),
        level=integer(data["level"], "level", path),
        achieved_position=floats(achieved["position"], "achieved.position", (3,), path),
        achieved_direction=floats(achieved["direction"], "achieved.direction", (3,), path),
        status=status, reason=text(data.get("reason", ""), "reason", path),
        planner=text(data["planner"], "planner", path),
        strategy=text(data["strategy"], "strategy", path),
        seed=integer(data["seed"], "seed", path, optional=True),
        goal=None if data["goal"] is None else floats(data["goal"], "goal", (6,), path),
        path=Q, path_raw=joint_path(data["path_raw"], "path_raw", path),
        candidates=_read_candidates(data["candidates"], path),
        statistics=_read_statistics(data["statistics"], path),
        extra={k: v for k, v in data.items() if k not in known}, source=path)


def _read_candidates(value, path) -> tuple:
    if not isinstance(value, list):
        raise file_error(path, "candidates", "must be a list")
    return tuple(_read_candidate(c, f"candidates[{i}]", path) for i, c in enumerate(value))


def _read_candidate(c, key: str, path) -> PlanCandidate:
    if not isinstance(c, dict) or "q" not in c or "source" not in c:
        raise file_error(path, key, "must be an object with 'q' and 'source'")
    r = c.get("range")
    rng = None
    if r is not None:
        if not isinstance(r, dict) or any(k not in r for k in ("l3_sign", "base_elbow", "tip_elbow")):
            raise file_error(path, f"{key}.range", "must be null or an object with 'l3_sign', "
                                                   "'base_elbow', 'tip_elbow', 's_min', 's_max'")
        s = floats([r.get("s_min", math.nan), r.get("s_max", math.nan)], f"{key}.range.s", (2,), path)
        rng = CandidateRange(*(integer(r[k], f"{key}.range.{k}", path)
                               for k in ("l3_sign", "base_elbow", "tip_elbow")), *s.tolist())
    return PlanCandidate(floats(c["q"], f"{key}.q", (6,), path), text(c["source"], f"{key}.source", path),
                         rng, bool(c.get("valid", True)), bool(c.get("offered", False)),
                         text(c.get("reason"), f"{key}.reason", path, optional=True))


def _read_statistics(value, path) -> dict:
    if not isinstance(value, dict):
        raise file_error(path, "statistics", "must be an object")
    return dict(value)


# -- the functions the planner has always exported ---------------------------------------

def plan_to_dict(result, *, scene_path=None, plan_path=None, seed: int | None = None) -> dict:
    """The ``tentacle.plan/1`` mapping of a ``PlanResult`` (see :meth:`PlanFile.from_result`)."""
    return PlanFile.from_result(result, scene_path=scene_path, plan_path=plan_path,
                                seed=seed).to_dict()


def write_plan(result, path, *, scene_path=None, seed: int | None = None) -> Path:
    """Write ``result`` as ``plan.json`` at ``path`` (atomically); returns the path."""
    return PlanFile.from_result(result, scene_path=scene_path, plan_path=path, seed=seed).write(path)


def read_plan(path) -> PlanFile:
    """Read and check a ``tentacle.plan/1`` file (:meth:`PlanFile.read`)."""
    return PlanFile.read(path)
