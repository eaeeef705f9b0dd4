"""The tour: one frozen :class:`Tour`, what ``plan_tour`` returns and what ``tour.json`` holds.

Schema ``tentacle.tour/1`` (JSON object; SI units, radians in the base frame)::

    schema        "tentacle.tour/1"
    scene         str          the scene's name
    order         [str, ...]   visited targets in visiting order (== the legs' targets)
    legs          [{"target": str, "status": "solved", "path": [[6] rad, ...] (K >= 2),
                    "goal": [6] rad (== path[-1]), "duration_s": s,
                    "branch": [l3_sign, base_elbow, tip_elbow] | null, "level": int,
                    "length_rad": rad}, ...]
    skipped       [{"target": str, "reason": str}, ...]
    duration_s    s            sum of the legs' durations (no dwell)

Added keys (the schema allows them; readers ignore what they do not know):
``scene_file`` (the scene YAML relative to this file's folder, or null),
``scene_file_absolute`` (its absolute path when written: a copied file still finds it),
``arm`` (``{"lengths", "limits"}`` as in ``tentacle.plan/1``), ``base``
(``{"position", "rpy"}``), ``start`` ([6] rad), ``model`` (the collision model),
``planner``, ``strategy``, ``order_mode``, ``seed``, ``planning_time_s``, ``ompl_time_s``,
``legs_planned``, ``length_rad``, ``estimated_duration_s``, ``baseline_duration_s``,
``edges`` ("certified" | "sampled": how the legs' edges were re-checked; "sampled" when
absent), ``edge_resolution_rad`` and ``min_clearance_m`` (as in ``tentacle.plan/1``), and
per leg ``attempts``.

Optional ``coverage`` (an inspection tour, ``planner.plan_inspection``, issue 25)::

    coverage      {"part": str, "camera": {"fov_deg", "standoff_min_m", "standoff_max_m",
                   "incidence_deg"}, "spacing_m": m, "samples": int, "coverable": int,
                   "covered": int,
                   "sample_points_m": [[x, y, z], ...] (optional, world metres),
                   "sample_state": [int, ...] (optional: 0 unreachable, 1 coverable but
                                   missed, 2 seen by the tour)}

``0 <= covered <= coverable <= samples``; with the points, one point and one state per
sample, as many states 2 as ``covered`` and states >= 1 as ``coverable``.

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
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from tentacle.core.files import write_text_atomic
from tentacle.core.tolerances import PLAN_START_TOL_RAD
from tentacle.planner.camera import Camera, InspectionError
from tentacle.planner.planfile import (
    PlanFileError,
    PlanStatus,
    arm_dict,
    base_dict,
    check_scene_matches,
    check_starts_at,
    check_within_limits,
    file_error,
    floats,
    integer,
    joint_path,
    optional_number,
    read_arm,
    read_base,
    read_clearance,
    read_edges,
    read_json_object,
    require_keys,
    resolve_scene,
    scene_absolute,
    scene_relative,
    text,
)

log = logging.getLogger(__name__)

TOUR_SCHEMA = "tentacle.tour/1"
REQUIRED_KEYS = ("schema", "scene", "order", "legs", "skipped", "duration_s")
_LEG_KEYS = ("target", "status", "path", "goal", "duration_s")
_TIMES = ("planning_time_s", "ompl_time_s", "length_rad", "estimated_duration_s",
          "baseline_duration_s")
_KNOWN = set(REQUIRED_KEYS) | {"scene_file", "scene_file_absolute", "arm", "base", "start",
                               "model", "planner", "strategy", "order_mode", "seed",
                               "legs_planned", "edges", "edge_resolution_rad",
                               "min_clearance_m", "coverage", *_TIMES}
_COVERAGE_KEYS = ("part", "camera", "spacing_m", "samples", "coverable", "covered")
_CAMERA_KEYS = ("fov_deg", "standoff_min_m", "standoff_max_m", "incidence_deg")

__all__ = ["TOUR_SCHEMA", "Coverage", "PlanFileError", "SkippedTarget", "Tour", "TourLeg",
           "read_tour", "write_tour"]


@dataclass(frozen=True, eq=False)
class TourLeg:
    """One planned move of a tour, from the previous leg's end to a target (``legs[i]``).

    Attributes
    ----------
    target : str
    status : PlanStatus
        ``SOLVED`` for every leg of a tour (failed attempts are not legs).
    path : (K, 6) float, radians
        Re-checked by ``plan()``; ``path[0]`` is the previous leg's ``path[-1]``.
    goal : (6,) float, radians
        The configuration chosen for the target (``path[-1]``).
    duration_s : float, seconds
        The leg's duration (rest to rest at every waypoint): the tour's time model, or the
        executor's timing where the caller re-timed the tour (:meth:`Tour.with_durations`).
    branch : (l3_sign, base_elbow, tip_elbow) or None
        The IK branch of ``goal`` (None for a level-2 pointing solution).
    level : int or None
        IK level of the target.
    length_rad : float or None, radians
        Joint-space length of the path.
    attempts : int or None
        Legs planned into this target (failures and superseded plans included).
    plan : planner.Plan or None
        The ``plan()`` result of this leg (None when read from a file).
    """

    target: str
    status: PlanStatus
    path: np.ndarray
    goal: np.ndarray
    duration_s: float
    branch: tuple | None = None
    level: int | None = None
    length_rad: float | None = None
    attempts: int | None = None
    plan: Any = field(repr=False, default=None)


@dataclass(frozen=True)
class SkippedTarget:
    """A target the tour does not visit, and why (one line)."""

    target: str
    reason: str


@dataclass(frozen=True, eq=False)
class Coverage:
    """What an inspection tour sees of its part (the ``coverage`` section, issue 25).

    Attributes
    ----------
    part : str, the scene object inspected
    camera : planner.Camera, field of view, working distance, incidence limit
    spacing_m : float, metres, one surface sample per spacing squared of area
    samples : int, surface samples of the part
    coverable : int, samples some reachable view sees
    covered : int, samples the tour's views see
    points : (N, 3) float, metres, world, or None: the samples
    state : (N,) int8 or None: 0 unreachable, 1 coverable but missed, 2 seen
    """

    part: str
    camera: Camera
    spacing_m: float
    samples: int
    coverable: int
    covered: int
    points: np.ndarray | None = field(default=None, repr=False)
    state: np.ndarray | None = field(default=None, repr=False)

    def to_dict(self) -> dict:
        out = {"part": self.part, "camera": self.camera.to_dict(),
               "spacing_m": float(self.spacing_m), "samples": int(self.samples),
               "coverable": int(self.coverable), "covered": int(self.covered)}
        if self.points is not None:
            out["sample_points_m"] = np.round(np.asarray(self.points, float), 7).tolist()
            out["sample_state"] = [int(v) for v in self.state]
        return out


@dataclass(frozen=True, eq=False)
class Tour:
    """A tour: what ``plan_tour`` returns, ``tour.json`` holds and the viewer draws.

    Attributes
    ----------
    scene : str
        The scene's name.
    order : tuple of str
        The visited targets in visiting order (``legs[k].target == order[k]``).
    legs : tuple of TourLeg
    skipped : tuple of SkippedTarget
    duration_s : float, seconds
        Sum of the legs' durations (no dwell).
    start : (6,) float, radians
        The scene's start; the first leg begins here.
    arm : ik.Arm
    T_world_base : (4, 4) float or None (an older file without ``base``)
    model : str
        The collision model the legs were checked with ("capsules", "carved").
    planner, strategy, order_mode : str or None
        How it was planned (``order_mode`` is ``"optimise"`` or ``"given"``).
    planning_time_s : float or None, seconds
        The whole ``plan_tour`` call.
    ompl_time_s : float or None, seconds
        Time inside ``plan()`` (every leg attempt).
    legs_planned : int or None
        ``plan()`` calls, failed and superseded ones included.
    length_rad : float or None, radians
        Sum of the legs' joint-space lengths.
    estimated_duration_s : float or None, seconds
        The chosen tour's straight-line estimate before its legs were planned.
    baseline_duration_s : float or None, seconds
        Straight-line estimate of the baseline tour over the same visited targets: the
        given order, each target at its valid IK midpoint nearest the previous
        configuration (NaN, null in the file, if some target has no valid midpoint).
    edges : {"certified", "sampled"}
        How every leg's edges were re-checked ("certified" only if every leg's were).
    edge_resolution_rad : float or None, radians
    min_clearance_m : float or None, metres
    time_model : planner.MoveTimeModel or None
        The cost the tour was planned with (None when read from a file).
    scene_file, scene_file_absolute : str or None
        The scene file as written (relative to the file's folder; absolute).
    seed : int or None
    coverage : Coverage or None
        An inspection tour's coverage of its part (``planner.plan_inspection``).
    extra : dict, unknown keys (kept and written back)
    source : Path or None, the file it was read from
    """

    scene: str
    order: tuple
    legs: tuple
    skipped: tuple
    duration_s: float
    start: np.ndarray
    arm: Any = None
    T_world_base: np.ndarray | None = None
    model: str = "capsules"
    planner: str | None = None
    strategy: str | None = None
    order_mode: str | None = None
    planning_time_s: float | None = None
    ompl_time_s: float | None = None
    legs_planned: int | None = None
    length_rad: float | None = None
    estimated_duration_s: float | None = None
    baseline_duration_s: float | None = None
    edges: str = "sampled"
    edge_resolution_rad: float | None = None
    min_clearance_m: float | None = None
    time_model: Any = field(repr=False, default=None)
    scene_file: str | None = None
    scene_file_absolute: str | None = None
    seed: int | None = None
    coverage: Coverage | None = None
    extra: dict = field(default_factory=dict, repr=False)
    source: Path | None = None

    @property
    def complete(self) -> bool:
        """Every requested target visited."""
        return not self.skipped

    @property
    def solved(self) -> bool:
        """The tour has a leg to run."""
        return bool(self.legs)

    @property
    def scene_path(self) -> Path | None:
        """The scene file (``planfile.resolve_scene``; None if unknown)."""
        return resolve_scene(self.scene_file, self.scene_file_absolute, self.source)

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
    def goals(self) -> np.ndarray:
        """(n, 6) float, radians: the configuration reached at each target, in visiting order."""
        return np.array([leg.goal for leg in self.legs], dtype=float).reshape(-1, 6)

    @property
    def numbers(self) -> dict[str, int]:
        """Target name -> its place in the visiting order (1 first)."""
        return {name: k for k, name in enumerate(self.order, start=1)}

    @property
    def level(self) -> int:
        """The lowest IK level of the legs (5 for a tour without levels)."""
        levels = [leg.level for leg in self.legs if leg.level is not None]
        return min(levels) if levels else 5

    def require_solved(self) -> "Tour":
        """This tour, if it has a leg to execute; else a PlanFileError."""
        if not self.legs:
            raise file_error(self.source, "legs", "is empty: no target was visited, nothing "
                                                  "to execute")
        return self

    def check_scene(self, scene) -> "Tour":
        """This tour if it was made in ``scene`` (its start and base pose); else a
        PlanFileError (``planfile.check_scene_matches``)."""
        check_scene_matches(self.source, self.start, self.T_world_base, scene, "tour")
        return self

    def with_durations(self, durations_s) -> "Tour":
        """This tour with each leg's duration replaced (seconds, one per leg) and
        ``duration_s`` their sum: the CLI gives the executor's timing of each leg, so that
        what ``tentacle tour`` reports is what ``tentacle execute`` runs."""
        d = [float(v) for v in durations_s]
        if len(d) != len(self.legs) or not all(math.isfinite(v) and v >= 0 for v in d):
            raise ValueError(f"durations_s must be {len(self.legs)} finite numbers >= 0, got {d}")
        legs = tuple(replace(leg, duration_s=v) for leg, v in zip(self.legs, d))
        return replace(self, legs=legs, duration_s=float(sum(d)))

    def for_file(self, *, scene_path=None, tour_path=None, seed: int | None = None) -> "Tour":
        """This tour as written at ``tour_path``: the scene relative to its folder (and
        absolute), the seed recorded."""
        return replace(self, scene_file=scene_relative(scene_path, tour_path),
                       scene_file_absolute=scene_absolute(scene_path),
                       seed=None if seed is None else int(seed))

    # -- files -----------------------------------------------------------------------
    @classmethod
    def from_dict(cls, data: dict, source=None, scene=None) -> "Tour":
        """Check a parsed ``tentacle.tour/1`` mapping (and, given ``scene``, its start)."""
        where = source if source is not None else "<tour>"
        if not isinstance(data, dict):
            raise PlanFileError(f"{where}: a tour must be a JSON object")
        if data.get("schema") != TOUR_SCHEMA:
            raise file_error(where, "schema", f"must be {TOUR_SCHEMA!r}, got {data.get('schema')!r}")
        require_keys(data, REQUIRED_KEYS, where)
        tour = _parse(data, where, None if source is None else Path(source))
        return tour if scene is None else tour.check_scene(scene)

    @classmethod
    def read(cls, path, scene=None) -> "Tour":
        """Read and check a ``tentacle.tour/1`` file (and, given ``scene``, its start)."""
        path = Path(path)
        return cls.from_dict(read_json_object(path, TOUR_SCHEMA), path, scene)

    def to_dict(self) -> dict:
        out = {
            "schema": TOUR_SCHEMA, "scene": self.scene, "order": list(self.order),
            "legs": [_leg_dict(leg) for leg in self.legs],
            "skipped": [{"target": s.target, "reason": s.reason} for s in self.skipped],
            "duration_s": float(self.duration_s),
            "scene_file": self.scene_file, "start": _list(self.start), "model": self.model,
            "planner": self.planner, "strategy": self.strategy, "order_mode": self.order_mode,
            "seed": self.seed, "legs_planned": self.legs_planned,
            **{k: optional_number(getattr(self, k)) for k in _TIMES},
            "edges": self.edges, "edge_resolution_rad": optional_number(self.edge_resolution_rad),
        }
        if self.scene_file_absolute is not None:
            out["scene_file_absolute"] = self.scene_file_absolute
        if self.min_clearance_m is not None:
            out["min_clearance_m"] = float(self.min_clearance_m)
        if self.arm is not None:
            out["arm"] = arm_dict(self.arm)
        if self.T_world_base is not None:
            out["base"] = base_dict(self.T_world_base)
        if self.coverage is not None:
            out["coverage"] = self.coverage.to_dict()
        return {**out, **{k: v for k, v in self.extra.items() if k not in out}}

    def write(self, path) -> Path:
        """Write the file atomically at ``path`` as it is (see :meth:`for_file`)."""
        path = Path(path)
        write_text_atomic(path, json.dumps(self.to_dict(), indent=1, allow_nan=False) + "\n")
        log.info("wrote tour (%d legs, %d skipped) to %s", len(self.legs), len(self.skipped), path)
        return path


def _list(a) -> list:
    return np.asarray(a, dtype=float).tolist()


def _leg_dict(leg: TourLeg) -> dict:
    out = {"target": leg.target, "status": str(leg.status), "path": _list(leg.path),
           "goal": _list(leg.goal), "duration_s": float(leg.duration_s),
           "branch": None if leg.branch is None else [int(b) for b in leg.branch],
           "level": None if leg.level is None else int(leg.level),
           "length_rad": None if leg.length_rad is None else optional_number(leg.length_rad)}
    if leg.attempts is not None:
        out["attempts"] = int(leg.attempts)
    return out


# -- reading, key by key -------------------------------------------------------------

def _parse(data: dict, where, source: Path | None) -> Tour:
    from tentacle.env.geometry import transform_from_pose
    from tentacle.ik import Arm

    arm = read_arm(data, where) if "arm" in data else Arm()
    T = transform_from_pose(*read_base(data, where)) if "base" in data else None
    legs = _read_legs(data["legs"], arm, where)
    start = (floats(data["start"], "start", (6,), where) if data.get("start") is not None
             else legs[0].path[0] if legs else None)
    if start is None:
        raise file_error(where, "start", "missing, and there is no leg to take it from")
    _check_chain(legs, start, where)
    order = _read_names(data["order"], "order", where)
    if order != tuple(leg.target for leg in legs):
        raise file_error(where, "order", "must list the legs' targets in the legs' order")
    skipped = _read_skipped(data["skipped"], where)
    both = set(order) & {s.target for s in skipped}
    if both:
        raise file_error(where, "skipped", f"names visited targets: {sorted(both)}")
    edges, resolution = read_edges(data, where)
    return Tour(
        scene=text(data["scene"], "scene", where), order=order, legs=legs, skipped=skipped,
        duration_s=_seconds(data["duration_s"], "duration_s", where), start=start, arm=arm,
        T_world_base=T, model=text(data.get("model", "capsules"), "model", where),
        planner=text(data.get("planner"), "planner", where, optional=True),
        strategy=text(data.get("strategy"), "strategy", where, optional=True),
        order_mode=text(data.get("order_mode"), "order_mode", where, optional=True),
        legs_planned=integer(data.get("legs_planned"), "legs_planned", where, optional=True),
        **{k: _optional_seconds(data.get(k), k, where) for k in _TIMES},
        edges=edges, edge_resolution_rad=resolution, min_clearance_m=read_clearance(data, where),
        scene_file=text(data.get("scene_file"), "scene_file", where, optional=True),
        scene_file_absolute=text(data.get("scene_file_absolute"), "scene_file_absolute", where,
                                 optional=True),
        seed=integer(data.get("seed"), "seed", where, optional=True),
        coverage=_read_coverage(data["coverage"], where) if data.get("coverage") is not None
        else None,
        extra={k: v for k, v in data.items() if k not in _KNOWN}, source=source)


def _read_coverage(value, path) -> Coverage:
    if not isinstance(value, dict):
        raise file_error(path, "coverage", "must be an object")
    require_keys(value, _COVERAGE_KEYS, f"{path}: coverage")
    cam = value["camera"]
    if not isinstance(cam, dict):
        raise file_error(path, "coverage.camera", "must be an object")
    require_keys(cam, _CAMERA_KEYS, f"{path}: coverage.camera")
    try:
        camera = Camera(**{k: floats(cam[k], f"coverage.camera.{k}", (), path).item()
                           for k in _CAMERA_KEYS})
    except InspectionError as exc:
        raise file_error(path, "coverage.camera", str(exc)) from None
    spacing = float(floats(value["spacing_m"], "coverage.spacing_m", (), path))
    if not spacing > 0:
        raise file_error(path, "coverage.spacing_m", f"must be > 0, got {spacing}")
    n, c, k = (integer(value[key], f"coverage.{key}", path)
               for key in ("samples", "coverable", "covered"))
    if not 0 <= k <= c <= n:
        raise file_error(path, "coverage", f"needs 0 <= covered <= coverable <= samples, got "
                                           f"{k}, {c}, {n}")
    points, state = _read_sample_states(value, n, c, k, path)
    return Coverage(text(value["part"], "coverage.part", path), camera, spacing, n, c, k,
                    points, state)


def _read_sample_states(value, n: int, c: int, k: int, path):
    if value.get("sample_points_m") is None and value.get("sample_state") is None:
        return None, None
    points = floats(value.get("sample_points_m"), "coverage.sample_points_m", (n, 3), path)
    raw = value.get("sample_state")
    if not isinstance(raw, list) or len(raw) != n:
        raise file_error(path, "coverage.sample_state", f"must be a list of {n} states")
    state = np.array([integer(v, "coverage.sample_state", path) for v in raw], dtype=np.int8)
    if np.any((state < 0) | (state > 2)):
        raise file_error(path, "coverage.sample_state", "states must be 0, 1 or 2")
    if int(np.sum(state == 2)) != k or int(np.sum(state >= 1)) != c:
        raise file_error(path, "coverage.sample_state", "does not match covered and coverable")
    return points, state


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


def _read_leg(leg, key: str, arm, path) -> TourLeg:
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
    return TourLeg(text(leg["target"], f"{key}.target", path), PlanStatus(status), Q, goal,
                   _seconds(leg["duration_s"], f"{key}.duration_s", path), branch,
                   integer(leg.get("level"), f"{key}.level", path, optional=True),
                   _optional_seconds(leg.get("length_rad"), f"{key}.length_rad", path),
                   integer(leg.get("attempts"), f"{key}.attempts", path, optional=True))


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
        out.append(SkippedTarget(text(s["target"], f"skipped[{i}].target", path),
                                 text(s["reason"], f"skipped[{i}].reason", path)))
    return tuple(out)


# -- the functions, as the planner exports them for plans -----------------------------

def write_tour(tour: Tour, path, *, scene_path=None, seed: int | None = None) -> Path:
    """Write ``tour`` as ``tour.json`` at ``path`` (atomically); returns the path."""
    return tour.for_file(scene_path=scene_path, tour_path=path, seed=seed).write(path)


def read_tour(path, scene=None) -> Tour:
    """Read and check a ``tentacle.tour/1`` file (:meth:`Tour.read`)."""
    return Tour.read(path, scene=scene)
