"""The plan: one frozen :class:`Plan`, what ``plan()`` returns and what ``plan.json`` holds.

The result is the file: ``Plan.to_dict``/``Plan.from_dict`` are the ``tentacle.plan/1``
schema, and every reader (the executor's CLI, the viewer, the benchmarks) goes through
:meth:`Plan.read` (or ``planner.read_motion``). The checks of blocks that other file formats
share (arrays, the arm, the base) are public here.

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
    path          [[6] rad, ...]   simplified path, re-checked (env.path_is_free), start to goal
                                   ([] unless solved)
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

Added keys (optional; readers of older files take the default in brackets)::

    scene_absolute       str | null   the scene YAML's absolute path when written: a copied
                                      plan still finds its scene [null]
    edges                "certified" | "sampled"   how the path's edges were re-checked:
                         certified whole (conservative advancement) or sampled ["sampled"]
    edge_resolution_rad  rad | null   the re-check's sampling step (where sampled) [null]
    min_clearance_m      m | null     smallest clearance along the path, when measured [null]
    approach_start_index int | null   strategy ``approach``: index in path of the stand-off
                                      where the straight approach along the tool axis
                                      begins (null unless solved with one) [absent]
    approach_m           m | null     length of that approach [absent]
    approach_status      str          "full" | "shortened" | "no_approach" [absent]
    approach_reason      str          one line when not full, "" when full [absent]
    approach_fallback    str | null   "all-ranges" when no approach was free [absent]

The scene is found relative to the plan file's folder, else at ``scene_absolute``, else
relative to the working directory. Readers must ignore keys they do not know; writers add
keys only with a new schema version when a meaning changes.
"""

from __future__ import annotations

import dataclasses
import enum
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

log = logging.getLogger(__name__)

SCHEMA = "tentacle.plan/1"

REQUIRED_KEYS = ("schema", "scene", "arm", "base", "model", "start", "target", "level",
                 "achieved", "status", "planner", "strategy", "seed", "goal", "path",
                 "path_raw", "candidates", "statistics")
STATUSES = ("solved", "invalid_start", "no_goal", "timeout", "invalid_path")
#: How a path's edges were checked (``edges``).
EDGES = ("certified", "sampled")


class PlanFileError(TentacleError, ValueError):
    """A plan (or tour) file that cannot be read or does not fit its schema; the message
    names the file and the key."""


# -- checks shared by the planner's file formats ----------------------------------------

def file_error(path, key: str, msg: str) -> PlanFileError:
    """The one error shape: ``<file>: key '<key>': <what is wrong>``."""
    return PlanFileError(f"{path}: key {key!r}: {msg}")


def read_json(path) -> dict:
    """The JSON object in ``path``, parsed once (its ``schema`` not checked yet).

    Raises
    ------
    PlanFileError
        Unreadable, not JSON, a NaN or infinite constant, not an object.
    """
    path = Path(path)
    text = read_text(path, PlanFileError)
    try:
        data = json.loads(text, parse_constant=lambda c: _reject_constant(path, c))
    except json.JSONDecodeError as exc:
        raise PlanFileError(f"{path}: not valid JSON ({exc})") from None
    if not isinstance(data, dict):
        raise PlanFileError(f"{path}: the file must be a JSON object")
    return data


def read_json_object(path, schema: str) -> dict:
    """The JSON object in ``path`` whose ``schema`` key is ``schema`` (:func:`read_json`).

    Raises
    ------
    PlanFileError
        Unreadable, not JSON, not an object, or another schema.
    """
    data = read_json(path)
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


def scene_absolute(scene_path) -> str | None:
    """The absolute path of a scene file (written beside the relative one)."""
    return None if scene_path is None else str(Path(scene_path).resolve())


def resolve_scene(relative: str | None, absolute: str | None, source) -> Path | None:
    """The scene file of a plan or tour: ``relative`` to the folder of ``source`` (the file
    read), else ``absolute``, else ``relative`` to the working directory; the first that
    exists, or the first candidate when none does (its error then names it).

    ``absolute`` is where the writer found the scene; it stands in only for the same file
    (same name as ``relative``): a hand-edited ``relative`` names the scene meant.
    """
    if not relative and not absolute:
        return None
    candidates = []
    if relative:
        folder = Path(source).parent if source is not None else Path(".")
        candidates.append((folder / relative).resolve())
    if absolute and (not relative or Path(absolute).name == Path(relative).name):
        candidates.append(Path(absolute))
    if relative and source is not None:
        candidates.append(Path(relative).resolve())
    return next((c for c in candidates if c.is_file()), candidates[0])


#: A plan's base pose counts as its scene's within this on every entry of the 4x4 transform
#: (metres, unitless).
BASE_MATCH_TOL = 1e-6


def check_scene_matches(source, start, T_world_base, scene, what: str = "plan") -> None:
    """Refuse a plan or tour made in another scene (or the scene changed since): the start
    within ``core.tolerances.PLAN_START_TOL_RAD`` of the scene's, the base pose within
    :data:`BASE_MATCH_TOL` (skipped when ``T_world_base`` is None, an older tour).

    Raises
    ------
    PlanFileError
        Naming the file, the key and the scene.
    """
    gap = float(np.max(np.abs(np.asarray(scene.start_array, float) - np.asarray(start, float))))
    if gap > PLAN_START_TOL_RAD:
        raise file_error(source, "start", f"is not the start of scene {scene.name!r}: it differs "
                                          f"from its scene's start by {math.degrees(gap):.3f} deg; "
                                          f"the {what} was made in another scene, or the scene "
                                          "changed since; plan again")
    if T_world_base is not None:
        moved = float(np.max(np.abs(np.asarray(T_world_base, float) - scene.T_world_base)))
        if moved > BASE_MATCH_TOL:
            raise file_error(source, "base", f"is not the base pose of scene {scene.name!r}: the "
                                             f"{what} was made in another scene, or the scene "
                                             "changed since; plan again")


def read_edges(data: dict, path) -> tuple[str, float | None]:
    """The ``edges`` and ``edge_resolution_rad`` keys (``"sampled"``, None when absent)."""
    edges = text(data.get("edges", "sampled"), "edges", path)
    if edges not in EDGES:
        raise file_error(path, "edges", f"must be one of {EDGES}, got {edges!r}")
    res = data.get("edge_resolution_rad")
    if res is not None:
        res = float(floats(res, "edge_resolution_rad", (), path))
        if res <= 0:
            raise file_error(path, "edge_resolution_rad", f"must be > 0, got {res}")
    return edges, res


def read_clearance(data: dict, path) -> float | None:
    """The optional ``min_clearance_m`` key (metres, >= 0)."""
    c = data.get("min_clearance_m")
    if c is None:
        return None
    c = float(floats(c, "min_clearance_m", (), path))
    if c < 0:
        raise file_error(path, "min_clearance_m", f"must be >= 0, got {c}")
    return c


def optional_number(x):
    """A float for JSON, or None (None and non-finite values)."""
    return None if x is None or not math.isfinite(x) else float(x)


# -- the plan ----------------------------------------------------------------------

class PlanStatus(str, enum.Enum):
    """How a plan ended. ``SOLVED`` is the only success."""

    SOLVED = "solved"
    INVALID_START = "invalid_start"  # start outside the limits or in collision
    NO_GOAL = "no_goal"  # no valid goal configuration to offer
    TIMEOUT = "timeout"  # no exact path within the time limit
    INVALID_PATH = "invalid_path"  # a path was found but failed the re-check

    def __str__(self) -> str:
        return self.value


@dataclass(frozen=True)
class PlanStatistics:
    """Where the time went and what was checked (``statistics`` in ``plan.json``).

    Attributes
    ----------
    planning_time_s : float, seconds
        OMPL ``solve``.
    simplification_time_s : float, seconds
        OMPL's path simplifier.
    ik_time_s : float, seconds
        The analytic IK of the target.
    setup_time_s : float, seconds
        Building the collision checker and loading its compiled kernels (0 when a checker
        is passed in); in a fresh process it includes numba's one-time start-up.
    goal_time_s : float, seconds
        Goal selection: checking candidates, probing ranges, the numeric baseline.
    validation_time_s : float, seconds
        Re-check of the returned path (``env.path_is_free``).
    total_time_s : float, seconds
        The whole ``plan()`` call.
    collision_checks : int
        Configurations given to the collision checker during planning (states plus the
        interpolated states of checked edges).
    state_checks, motion_checks : int
        OMPL's calls into the state validity checker and the motion validator.
    goal_samples : int
        Goals OMPL asked the goal region / goal states for.
    goals_offered : int
        Fixed goal states plus live ranges offered to the planner.
    goals_valid : int
        Candidates that passed the validity check.
    path_length_raw_rad, path_length_rad : float, radians
        Joint-space (Euclidean) length of the planner's path and of the returned path.
    path_states_raw, path_states : int
        Waypoints of those paths.
    simplified_rejected : bool
        The simplified path failed the re-check and the raw path was returned.
    ompl_seed : int
        The seed given to OMPL's generator.
    planner_status : str
        OMPL's own status text ("Exact solution", "Timeout", ...); empty if not run.
    """

    planning_time_s: float = 0.0
    simplification_time_s: float = 0.0
    ik_time_s: float = 0.0
    setup_time_s: float = 0.0
    goal_time_s: float = 0.0
    validation_time_s: float = 0.0
    total_time_s: float = 0.0
    collision_checks: int = 0
    state_checks: int = 0
    motion_checks: int = 0
    goal_samples: int = 0
    goals_offered: int = 0
    goals_valid: int = 0
    path_length_raw_rad: float = 0.0
    path_length_rad: float = 0.0
    path_states_raw: int = 0
    path_states: int = 0
    simplified_rejected: bool = False
    ompl_seed: int = 0
    planner_status: str = ""

    def to_dict(self) -> dict:
        return {k: (v.item() if isinstance(v, np.generic) else v)
                for k, v in dataclasses.asdict(self).items()}

    @classmethod
    def from_dict(cls, d: dict) -> "PlanStatistics":
        """From the ``statistics`` object; missing keys take their defaults, unknown ones
        are ignored."""
        names = {f.name for f in dataclasses.fields(cls)}
        return cls(**{k: v for k, v in d.items() if k in names})


@dataclass(frozen=True)
class CandidateRange:
    """The IK range a candidate goal came from, as ``plan.json`` keeps it (the branch and
    the interval of l3; ``ik.SolutionRange`` has the same fields)."""

    l3_sign: int
    base_elbow: int
    tip_elbow: int
    s_min: float
    s_max: float

    @property
    def branch(self) -> tuple[int, int, int]:
        return (self.l3_sign, self.base_elbow, self.tip_elbow)


@dataclass(frozen=True, eq=False)
class Plan:
    """A plan: what ``plan()`` returns, ``plan.json`` holds and the viewer draws.

    Attributes
    ----------
    status : PlanStatus
    reason : str
        One line saying why it is not solved (empty when solved).
    path : (K, 6) float, radians
        The returned (simplified, re-checked) path, start first, goal last, K >= 2;
        (0, 6) when not solved.
    path_raw : (K', 6) float, radians
        The planner's path before simplification.
    start : (6,) float, radians
    goal : (6,) float, radians
        The goal configuration reached (NaN when not solved; null in the file).
    level : int
        The IK level of the target (5 pose reached ... 2 pointing); the goals reach the
        achieved pose of that level.
    target_name : str or None
    target_position, target_direction : (3,) float, world frame
        The pose asked for.
    achieved_position, achieved_direction : (3,) float, world frame
        The pose the goals reach (differs from the target below level 5).
    candidates : tuple of planner.GoalCandidate
        Every goal considered, with why any was not offered (read from a file, a
        candidate's ``range`` is a :class:`CandidateRange`).
    statistics : PlanStatistics
    planner, strategy : str
    model : str
        The collision model of the checker ("capsules", "carved").
    arm : ik.Arm
    T_world_base : (4, 4) float
    edges : {"certified", "sampled"}
        How the path's edges were re-checked: certified whole, or sampled at
        ``edge_resolution_rad``.
    edge_resolution_rad : float or None, radians
        The re-check's sampling step (None: not recorded, an older file).
    min_clearance_m : float or None, metres
        Smallest clearance along the path, when it was measured.
    scene : str or None
        The scene file as written in ``plan.json`` (relative to the file's folder); None
        for a plan not written yet.
    scene_absolute : str or None
        The scene file's absolute path when written.
    seed : int or None
        The seed the plan was made with (set by the writer; ``plan()`` takes a generator).
    ik_result : ik.IKResult or None
        The IK of the target in the base frame (None when read from a file).
    extra : dict
        Keys of a file that this version does not know (kept, and written back).
    source : Path or None
        The file it was read from.
    """

    status: PlanStatus
    reason: str
    path: np.ndarray
    path_raw: np.ndarray
    start: np.ndarray
    goal: np.ndarray
    level: int
    target_name: str | None
    target_position: np.ndarray
    target_direction: np.ndarray
    achieved_position: np.ndarray
    achieved_direction: np.ndarray
    candidates: tuple
    statistics: PlanStatistics
    planner: str
    strategy: str
    model: str
    arm: Any
    T_world_base: np.ndarray
    edges: str = "sampled"
    edge_resolution_rad: float | None = None
    min_clearance_m: float | None = None
    scene: str | None = None
    scene_absolute: str | None = None
    seed: int | None = None
    ik_result: Any = field(repr=False, default=None)
    extra: dict = field(default_factory=dict, repr=False)
    source: Path | None = None
    approach: Any = field(repr=False, default=None)

    @property
    def solved(self) -> bool:
        return self.status is PlanStatus.SOLVED

    @property
    def approach_start_index(self) -> int | None:
        """Strategy ``approach``: where in ``path`` the straight entry along the tool axis
        begins (the stand-off); None for other strategies or without an approach."""
        return self.extra.get("approach_start_index")

    @property
    def base_position(self) -> np.ndarray:
        """(3,) float, metres: the base's position in the world."""
        return np.array(base_dict(self.T_world_base)["position"])

    @property
    def base_rpy(self) -> np.ndarray:
        """(3,) float, radians: the base's URDF roll, pitch, yaw."""
        return np.array(base_dict(self.T_world_base)["rpy"])

    @property
    def scene_path(self) -> Path | None:
        """The scene file (see :func:`resolve_scene`; None if the plan names no scene)."""
        return resolve_scene(self.scene, self.scene_absolute, self.source)

    def require_solved(self) -> "Plan":
        """This plan, if it has a path to execute; else a PlanFileError naming the status."""
        if not self.solved:
            raise file_error(self.source, "status", f"is {str(self.status)!r}: the planner found "
                                                    "no path, nothing to execute")
        return self

    def check_scene(self, scene) -> "Plan":
        """This plan if it was made in ``scene`` (its start and base pose); else a
        PlanFileError (:func:`check_scene_matches`)."""
        check_scene_matches(self.source, self.start, self.T_world_base, scene, "plan")
        return self

    def for_file(self, *, scene_path=None, plan_path=None, seed: int | None = None) -> "Plan":
        """This plan as written at ``plan_path``: the scene relative to its folder (and
        absolute), the seed recorded."""
        return dataclasses.replace(self, scene=scene_relative(scene_path, plan_path),
                                   scene_absolute=scene_absolute(scene_path),
                                   seed=None if seed is None else int(seed))

    # -- the schema ------------------------------------------------------------------
    def to_dict(self) -> dict:
        """The ``tentacle.plan/1`` mapping (unknown keys read from a file are written back)."""
        base = base_dict(self.T_world_base)
        out = {
            "schema": SCHEMA,
            "scene": self.scene,
            "arm": arm_dict(self.arm),
            "base": base,
            "model": str(self.model),
            "start": _list(self.start),
            "target": {"name": self.target_name, "position": _list(self.target_position),
                       "direction": _list(self.target_direction)},
            "level": int(self.level),
            "achieved": {"position": _list(self.achieved_position),
                         "direction": _list(self.achieved_direction)},
            "status": str(self.status),
            "reason": self.reason,
            "planner": self.planner,
            "strategy": self.strategy,
            "seed": self.seed,
            "goal": _list(self.goal) if self.solved else None,
            "path": _list(np.reshape(self.path, (-1, 6))),
            "path_raw": _list(np.reshape(self.path_raw, (-1, 6))),
            "candidates": [_candidate_dict(c) for c in self.candidates],
            "statistics": self.statistics.to_dict(),
            "edges": self.edges,
            "edge_resolution_rad": optional_number(self.edge_resolution_rad),
        }
        if self.scene_absolute is not None:
            out["scene_absolute"] = self.scene_absolute
        if self.min_clearance_m is not None:
            out["min_clearance_m"] = float(self.min_clearance_m)
        return {**out, **{k: v for k, v in self.extra.items() if k not in out}}

    @classmethod
    def from_dict(cls, data: dict, source=None) -> "Plan":
        """Check a parsed ``tentacle.plan/1`` mapping; errors name ``source`` and the key.

        Raises
        ------
        PlanFileError
            Another schema, a missing or malformed key, a non-finite number, a path outside
            the arm's limits or not beginning at ``start``, a solved plan with fewer than
            two waypoints.
        """
        where = source if source is not None else "<plan>"
        if not isinstance(data, dict):
            raise PlanFileError(f"{where}: a plan must be a JSON object")
        if data.get("schema") != SCHEMA:
            raise file_error(where, "schema", f"must be {SCHEMA!r}, got {data.get('schema')!r}")
        require_keys(data, REQUIRED_KEYS, where)
        return _parse(data, where, None if source is None else Path(source))

    @classmethod
    def read(cls, path) -> "Plan":
        """Read and check a ``tentacle.plan/1`` file (:meth:`from_dict`)."""
        path = Path(path)
        return cls.from_dict(read_json_object(path, SCHEMA), path)

    def write(self, path) -> Path:
        """Write the file atomically at ``path`` as it is (see :meth:`for_file`)."""
        path = Path(path)
        write_text_atomic(path, json.dumps(self.to_dict(), indent=1, allow_nan=False) + "\n")
        log.info("wrote plan (%s) to %s", self.status, path)
        return path


def _list(a) -> list:
    return np.asarray(a, dtype=float).tolist()


def _candidate_dict(c) -> dict:
    r = c.range
    rd = None if r is None else {"l3_sign": int(r.l3_sign), "base_elbow": int(r.base_elbow),
                                 "tip_elbow": int(r.tip_elbow), "s_min": float(r.s_min),
                                 "s_max": float(r.s_max)}
    return {"q": _list(c.q), "source": str(c.source), "range": rd, "valid": bool(c.valid),
            "offered": bool(c.offered), "reason": c.reason}


# -- reading, key by key -------------------------------------------------------------

def _parse(data: dict, where, source: Path | None) -> Plan:
    arm = read_arm(data, where)
    base_position, base_rpy = read_base(data, where)
    target = block(data, "target", ("position", "direction"), where)
    achieved = block(data, "achieved", ("position", "direction"), where)
    start = floats(data["start"], "start", (6,), where)
    status = text(data["status"], "status", where)
    if status not in STATUSES:
        raise file_error(where, "status", f"must be one of {STATUSES}, got {status!r}")
    Q = joint_path(data["path"], "path", where, min_waypoints=2 if status == "solved" else 0)
    check_starts_at(Q, start, "path", where)
    check_within_limits(Q, arm, "path", where)
    edges, resolution = read_edges(data, where)
    _check_approach_index(data, len(Q), where)
    goal = None if data["goal"] is None else floats(data["goal"], "goal", (6,), where)
    if status == "solved" and goal is None:
        raise file_error(where, "goal", "must be the goal configuration of a solved plan")
    known = set(REQUIRED_KEYS) | {"reason", "edges", "edge_resolution_rad", "min_clearance_m",
                                  "scene_absolute"}
    from tentacle.env.geometry import transform_from_pose

    return Plan(
        status=PlanStatus(status), reason=text(data.get("reason", ""), "reason", where),
        path=Q, path_raw=joint_path(data["path_raw"], "path_raw", where), start=start,
        goal=np.full(6, np.nan) if goal is None else goal,
        level=integer(data["level"], "level", where),
        target_name=text(target.get("name"), "target.name", where, optional=True),
        target_position=floats(target["position"], "target.position", (3,), where),
        target_direction=read_direction(target["direction"], "target.direction", where),
        achieved_position=floats(achieved["position"], "achieved.position", (3,), where),
        achieved_direction=floats(achieved["direction"], "achieved.direction", (3,), where),
        candidates=_read_candidates(data["candidates"], where),
        statistics=_read_statistics(data["statistics"], where),
        planner=text(data["planner"], "planner", where),
        strategy=text(data["strategy"], "strategy", where),
        model=text(data["model"], "model", where), arm=arm,
        T_world_base=transform_from_pose(base_position, base_rpy),
        edges=edges, edge_resolution_rad=resolution,
        min_clearance_m=read_clearance(data, where),
        scene=text(data["scene"], "scene", where, optional=True),
        scene_absolute=text(data.get("scene_absolute"), "scene_absolute", where, optional=True),
        seed=integer(data["seed"], "seed", where, optional=True),
        extra={k: v for k, v in data.items() if k not in known}, source=source)


def _check_approach_index(data: dict, n_states: int, where) -> None:
    """The optional ``approach_start_index``: null, or a waypoint before the path's last."""
    k = integer(data.get("approach_start_index"), "approach_start_index", where, optional=True)
    if k is not None and not 0 <= k < n_states - 1:
        raise file_error(where, "approach_start_index",
                         f"must index a waypoint before the last of the path's {n_states}, got {k}")


def _read_candidates(value, path) -> tuple:
    if not isinstance(value, list):
        raise file_error(path, "candidates", "must be a list")
    return tuple(_read_candidate(c, f"candidates[{i}]", path) for i, c in enumerate(value))


def _read_candidate(c, key: str, path):
    from tentacle.planner.goals import GoalCandidate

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
    return GoalCandidate(floats(c["q"], f"{key}.q", (6,), path),
                         text(c["source"], f"{key}.source", path), rng,
                         bool(c.get("valid", True)), bool(c.get("offered", False)),
                         text(c.get("reason"), f"{key}.reason", path, optional=True))


def _read_statistics(value, path) -> PlanStatistics:
    if not isinstance(value, dict):
        raise file_error(path, "statistics", "must be an object")
    try:
        return PlanStatistics.from_dict(value)
    except TypeError as exc:
        raise file_error(path, "statistics", str(exc)) from None


# -- the functions the planner has always exported ---------------------------------------

def plan_to_dict(plan: Plan, *, scene_path=None, plan_path=None, seed: int | None = None) -> dict:
    """The ``tentacle.plan/1`` mapping of ``plan`` as written at ``plan_path``."""
    return plan.for_file(scene_path=scene_path, plan_path=plan_path, seed=seed).to_dict()


def write_plan(plan: Plan, path, *, scene_path=None, seed: int | None = None) -> Path:
    """Write ``plan`` as ``plan.json`` at ``path`` (atomically); returns the path."""
    return plan.for_file(scene_path=scene_path, plan_path=path, seed=seed).write(path)


def read_plan(path) -> Plan:
    """Read and check a ``tentacle.plan/1`` file (:meth:`Plan.read`)."""
    return Plan.read(path)
