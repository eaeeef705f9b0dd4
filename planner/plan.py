"""``plan()``: a collision-free joint path from the start to a configuration reaching a pose.

The IK's every branch and range become goals (paper III-C: "a path planning algorithm can
use all the possible solutions"), chosen by a strategy of ``planner.goals``; OMPL plans
in joint space with batched edge checks, simplifies, and the result is re-checked densely.
"""

from __future__ import annotations

import enum
import logging
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from planner import goals as goals_mod
from planner.settings import (
    DIRECTION_TOLERANCE,
    LIMIT_SLACK_RAD,
    POSE_TOLERANCE_M,
    PlanSettings,
)

log = logging.getLogger(__name__)


class PlanStatus(str, enum.Enum):
    """How a plan ended. ``SOLVED`` is the only success."""

    SOLVED = "solved"
    INVALID_START = "invalid_start"  # start outside the limits or in collision
    NO_GOAL = "no_goal"  # no valid goal configuration to offer
    TIMEOUT = "timeout"  # no exact path within the time limit
    INVALID_PATH = "invalid_path"  # a path was found but failed the dense re-check

    def __str__(self) -> str:
        return self.value


@dataclass(frozen=True)
class PlanStatistics:
    """Where the time went and what was checked.

    Attributes
    ----------
    planning_time_s : float, seconds
        OMPL ``solve``.
    simplification_time_s : float, seconds
        OMPL's path simplifier.
    ik_time_s : float, seconds
        The analytic IK of the target.
    goal_time_s : float, seconds
        Goal selection: checking candidates, probing ranges, the numeric baseline.
    validation_time_s : float, seconds
        Dense re-check of the returned path.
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
        The simplified path failed the dense re-check and the raw path was returned.
    ompl_seed : int
        The seed given to OMPL's generator.
    planner_status : str
        OMPL's own status text ("Exact solution", "Timeout", ...); empty if not run.
    """

    planning_time_s: float = 0.0
    simplification_time_s: float = 0.0
    ik_time_s: float = 0.0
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


@dataclass(frozen=True, eq=False)
class PlanResult:
    """The outcome of ``plan()``.

    Attributes
    ----------
    status : PlanStatus
    reason : str
        One line saying why it is not solved (empty when solved).
    path : (K, 6) float, radians
        The returned (simplified, densely re-checked) path, start first, goal last;
        (0, 6) when not solved.
    path_raw : (K', 6) float, radians
        The planner's path before simplification.
    start : (6,) float, radians
    goal : (6,) float, radians
        The goal configuration reached (NaN when not solved).
    level : int
        The IK level of the target (5 pose reached ... 2 pointing); the goals reach the
        achieved pose of that level.
    target_name : str or None
    target_position, target_direction : (3,) float, world frame
        The pose asked for.
    achieved_position, achieved_direction : (3,) float, world frame
        The pose the goals reach (differs from the target below level 5).
    candidates : tuple of GoalCandidate
        Every goal considered, with why any was not offered.
    statistics : PlanStatistics
    planner, strategy : str
    model : str
        The collision model of the checker ("capsules", ...).
    arm : ik.Arm
    T_world_base : (4, 4) float
    ik_result : ik.IKResult
        The IK of the target in the base frame.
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
    ik_result: Any = field(repr=False, default=None)

    @property
    def solved(self) -> bool:
        return self.status is PlanStatus.SOLVED


# ---------------------------------------------------------------------------------------
# Input handling
# ---------------------------------------------------------------------------------------


def _vec(x, n: int, what: str) -> np.ndarray:
    a = np.asarray(x, dtype=float)
    if a.shape != (n,):
        raise ValueError(f"{what} must have shape ({n},), got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{what} must be finite, got {a.tolist()}")
    return a


def _resolve_target(scene, target) -> tuple[str | None, np.ndarray, np.ndarray]:
    """(name, position, unit direction) in the world from a name, a Target or a pair."""
    if isinstance(target, str):
        try:
            t = scene.target(target)
        except KeyError:
            names = [t.name for t in getattr(scene, "targets", ())]
            raise ValueError(f"scene has no target {target!r}; it has {names}") from None
        return target, _vec(t.position, 3, "target position"), _unit(t.direction)
    if hasattr(target, "position") and hasattr(target, "direction"):
        return (getattr(target, "name", None), _vec(target.position, 3, "target position"),
                _unit(target.direction))
    try:
        p, d = target
    except (TypeError, ValueError):
        raise ValueError("target must be a scene target name, a Target, or a pair "
                         f"(position (3,), direction (3,)); got {target!r}") from None
    return None, _vec(p, 3, "target position"), _unit(d)


def _unit(d) -> np.ndarray:
    d = _vec(d, 3, "target direction")
    n = float(np.linalg.norm(d))
    if n < 1e-12:
        raise ValueError("target direction must be non-zero")
    return d / n


def _path_length(Q: np.ndarray) -> float:
    return float(np.sum(np.linalg.norm(np.diff(Q, axis=0), axis=1))) if len(Q) > 1 else 0.0


def densify(Q: np.ndarray, resolution_rad: float) -> np.ndarray:
    """Configurations along the polyline ``Q`` (K, 6), no joint stepping more than the resolution.

    Returns
    -------
    (M, 6) float, radians: every waypoint and the interpolated states between them.
    """
    Q = np.asarray(Q, dtype=float)
    if len(Q) < 2:
        return Q.copy()
    out = [Q[:1]]
    for a, b in zip(Q[:-1], Q[1:]):
        n = max(1, int(np.ceil(np.max(np.abs(b - a)) / resolution_rad)))
        t = np.arange(1, n + 1)[:, None] / n
        out.append(a + (b - a) * t)
    return np.concatenate(out)


def path_is_valid(Q: np.ndarray, arm, checker, resolution_rad: float) -> bool:
    """Within limits and collision-free at every state of ``densify(Q, resolution_rad)``."""
    D = densify(Q, resolution_rad)
    if not np.all(arm.within_limits(D, tol=LIMIT_SLACK_RAD)):
        return False
    return bool(np.all(checker.is_valid_many(D)))


def _collision_count(checker) -> int | None:
    """Configurations the checker has checked so far, if it counts them."""
    stats = getattr(checker, "stats", None)
    if stats is None:
        return None
    for name in ("states_checked", "configurations", "states"):
        v = stats.get(name) if isinstance(stats, dict) else getattr(stats, name, None)
        if isinstance(v, (int, np.integer)):
            return int(v)
    return None


# ---------------------------------------------------------------------------------------
# plan()
# ---------------------------------------------------------------------------------------


def plan(scene, target, start=None, planner: str = "RRTConnect",
         strategy: str = "all-ranges", time_limit_s: float = 1.0,
         rng: np.random.Generator | None = None, *, arm=None, checker=None,
         model: str = "capsules", settings: PlanSettings | None = None,
         planner_params: dict | None = None) -> PlanResult:
    """Plan a collision-free joint path from ``start`` to a configuration reaching ``target``.

    Parameters
    ----------
    scene : env.Scene
        Base pose, start, obstacles and named targets.
    target : str, Target, or (position (3,), direction (3,))
        The name of a scene target, or a world-frame pose (metres; direction any
        non-zero length).
    start : (6,) float, radians, optional
        Default the scene's start.
    planner : str
        An OMPL geometric planner by name (``planner.planner_names()``).
    strategy : str or callable
        A goal-selection strategy by name (``planner.STRATEGIES``), or a callable with the
        strategies' signature (``planner.tour`` offers a fixed goal this way); the result
        records the callable's ``__name__``.
    time_limit_s : float, seconds
        Budget of OMPL's solve (overrides ``settings.time_limit_s``).
    rng : np.random.Generator, optional
        Source of every random draw (OMPL's seed, goal sampling, numeric restarts).
        Default a fresh unseeded generator.
    arm : ik.Arm, optional
        Default ``ik.Arm()``.
    checker : env.CollisionChecker, optional
        Reuse a checker (it must belong to ``scene`` and ``arm``); default a new
        ``env.CollisionChecker(scene, arm, model=model)``.
    model : str
        Collision model of the new checker.
    settings : PlanSettings, optional
    planner_params : dict, optional
        OMPL parameters by declared name (override ``settings.planner_params``).

    Returns
    -------
    PlanResult
        Never None; failures are statuses.

    Raises
    ------
    ValueError
        Unknown planner, strategy or parameter; malformed start or target.

    Notes
    -----
    Not thread-safe: OMPL's seed generator and log handler are process-wide.
    """
    t_total = time.perf_counter()
    import ik

    from planner import ompl_setup as om

    settings = settings or PlanSettings()
    overrides: dict[str, Any] = {"time_limit_s": time_limit_s}
    if planner_params is not None:
        overrides["planner_params"] = {**dict(settings.planner_params), **planner_params}
    settings = PlanSettings(**{**settings.__dict__, **overrides})
    spec = om.planner_spec(planner)
    if callable(strategy):
        choose, strategy = strategy, getattr(strategy, "__name__", "custom")
    else:
        choose = goals_mod.strategy(strategy)
    rng = np.random.default_rng() if rng is None else rng
    if not isinstance(rng, np.random.Generator):
        raise ValueError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
    arm = ik.Arm() if arm is None else arm
    target_name, p_world, d_world = _resolve_target(scene, target)
    start = _vec(scene.start if start is None else start, 6, "start")
    T = np.asarray(scene.T_world_base, dtype=float)
    R, t = T[:3, :3], T[:3, 3]
    if checker is None:
        import env

        checker = env.CollisionChecker(scene, arm, model=model)
    model = getattr(checker, "model", model)

    # -- IK in the base frame ----------------------------------------------------------
    t0 = time.perf_counter()
    ikr = ik.solve(arm, R.T @ (p_world - t), R.T @ d_world)
    ik_time = time.perf_counter() - t0
    achieved_p = R @ np.asarray(ikr.position) + t
    achieved_d = R @ np.asarray(ikr.direction)

    stats: dict[str, Any] = {"ik_time_s": ik_time}

    def finish(status, reason, path=None, path_raw=None, goal=None, candidates=()):
        stats["total_time_s"] = time.perf_counter() - t_total
        path = np.zeros((0, 6)) if path is None else path
        path_raw = np.zeros((0, 6)) if path_raw is None else path_raw
        stats.setdefault("path_length_raw_rad", _path_length(path_raw))
        stats.setdefault("path_states_raw", int(len(path_raw)))
        stats["path_length_rad"] = _path_length(path)
        stats["path_states"] = int(len(path))
        if reason:
            log.info("plan %s/%s: %s: %s", planner, strategy, status, reason)
        return PlanResult(
            status=status, reason=reason, path=path, path_raw=path_raw, start=start,
            goal=np.full(6, np.nan) if goal is None else goal, level=int(ikr.level),
            target_name=target_name, target_position=p_world, target_direction=d_world,
            achieved_position=achieved_p, achieved_direction=achieved_d,
            candidates=tuple(candidates), statistics=PlanStatistics(**stats),
            planner=planner, strategy=strategy, model=str(model), arm=arm,
            T_world_base=T, ik_result=ikr)

    # -- start ---------------------------------------------------------------------------
    if not arm.within_limits(start):
        return finish(PlanStatus.INVALID_START, "start configuration is outside the joint limits")
    if not checker.is_valid(start):
        return finish(PlanStatus.INVALID_START, "start configuration is in collision")

    # -- goals ---------------------------------------------------------------------------
    selection = choose(ikr, start, arm, checker, settings, rng)
    stats.update(goal_time_s=selection.time_s, goals_offered=selection.goals_offered,
                 goals_valid=selection.goals_valid)
    if not selection.has_goal:
        n = len(selection.candidates)
        return finish(PlanStatus.NO_GOAL,
                      f"no valid goal configuration for the target (level {ikr.level}, "
                      f"{n} candidate{'s' * (n != 1)}, {selection.goals_valid} valid, "
                      f"strategy {strategy})", candidates=selection.candidates)

    # -- OMPL ----------------------------------------------------------------------------
    ompl_seed = int(rng.integers(1, 2**31 - 1))
    stats["ompl_seed"] = ompl_seed
    count0 = _collision_count(checker)
    with om.ompl_log():
        om.seed_ompl(ompl_seed)
        problem = om.joint_problem(arm.limits_array, checker.is_valid, checker.check_motion,
                                   settings.resolution_rad, settings.edge_validity)
        region = selection.sampler is not None and spec.goal_region
        if region:
            goal = om.SampledGoalRegion(problem.si, selection.sampler, problem.counters)
        elif selection.sampler is not None:
            goal_Q = selection.sampler.materialise(settings.materialised_per_range)
        else:
            goal_Q = selection.states
        if spec.single_goal and not region and len(goal_Q) > 1:
            log.warning("%s hangs with several goals in this OMPL; offering the first of %d",
                        planner, len(goal_Q))
            goal_Q = goal_Q[:1]
            stats["goals_offered"] = 1
        if spec.reverse_query and not region:  # goals as start states, the start as goal
            for q in goal_Q:
                problem.pdef.addStartState(problem.state(q))
            goal = om.goal_states(problem.si, start[None, :])
        else:
            problem.pdef.addStartState(problem.state(start))
            if not region:
                goal = om.goal_states(problem.si, goal_Q)
        problem.pdef.setGoal(goal)
        if spec.optimizing:
            problem.pdef.setOptimizationObjective(om.path_length_objective(problem.si))
        ompl_planner = om.make_planner(problem, spec, dict(settings.planner_params))

        t0 = time.perf_counter()
        if spec.optimizing and settings.stop_at_first_solution:
            status = ompl_planner.solve(om.first_solution_condition(problem.pdef,
                                                                    settings.time_limit_s))
        else:
            status = ompl_planner.solve(settings.time_limit_s)
        stats["planning_time_s"] = time.perf_counter() - t0
        stats["planner_status"] = status.asString() if hasattr(status, "asString") else str(status)
        exact = problem.pdef.hasExactSolution()
        raw = path = None
        if exact:
            solution = problem.pdef.getSolutionPath()
            raw = om.path_array(solution)
            path = raw
            if settings.simplify and len(raw) > 2:
                t0 = time.perf_counter()
                simplifier = om.og.PathSimplifier(problem.si, goal)
                # a termination condition rather than a duration: with atLeastOnce the
                # simplifier finishes a whole round whatever its budget (seconds here)
                simplifier.simplify(solution, om.timed_condition(settings.simplify_time_s),
                                    False)
                stats["simplification_time_s"] = time.perf_counter() - t0
                path = om.path_array(solution)
            if spec.reverse_query and not region:
                raw, path = raw[::-1].copy(), path[::-1].copy()
        c = problem.counters
        stats.update(state_checks=c.states, motion_checks=c.motions, goal_samples=c.goal_samples)
        count1 = _collision_count(checker)
        stats["collision_checks"] = (count1 - count0 if count0 is not None and count1 is not None
                                     else c.states + c.motion_states)
        del ompl_planner, goal, problem  # free OMPL objects inside the log context

    if not exact:
        return finish(PlanStatus.TIMEOUT,
                      f"{planner} found no path within {settings.time_limit_s:g} s "
                      f"({stats['planner_status'] or 'no status'})",
                      candidates=selection.candidates)

    # -- dense re-check --------------------------------------------------------------------
    t0 = time.perf_counter()
    res = settings.dense_resolution_rad
    path = _anchor(path, start)
    raw = _anchor(raw, start)
    ok = _reaches(arm, path[-1], ikr) and path_is_valid(path, arm, checker, res)
    if not ok:
        stats["simplified_rejected"] = True
        log.warning("simplified path failed the dense re-check; returning the raw path")
        path = raw
        ok = _reaches(arm, path[-1], ikr) and path_is_valid(path, arm, checker, res)
    stats["validation_time_s"] = time.perf_counter() - t0
    stats["path_length_raw_rad"] = _path_length(raw)
    stats["path_states_raw"] = int(len(raw))
    if not ok:
        return finish(PlanStatus.INVALID_PATH,
                      f"the planned path fails the dense re-check at {res:g} rad",
                      path_raw=raw, candidates=selection.candidates)
    return finish(PlanStatus.SOLVED, "", path=path, path_raw=raw, goal=path[-1].copy(),
                  candidates=selection.candidates)


def _anchor(Q: np.ndarray, start: np.ndarray) -> np.ndarray:
    """The path beginning exactly at the start, without repeated states.

    OMPL copies can round the start; AORRTC (OMPL 2.0.1) reports a zero-length path
    ``[goal, goal]`` when the straight edge from the start is free, so a missing start
    is put back in front. The dense re-check that follows validates the result.
    """
    Q = np.array(Q, dtype=float)
    if np.allclose(Q[0], start, atol=1e-9, rtol=0):
        Q[0] = start
    else:
        log.info("planner path does not begin at the start; prepending it")
        Q = np.concatenate([start[None, :], Q])
    keep = np.concatenate([[True], np.any(np.abs(np.diff(Q, axis=0)) > 0, axis=1)])
    Q = Q[keep]
    return Q if len(Q) > 1 else np.concatenate([Q, Q])


def _reaches(arm, q: np.ndarray, ikr) -> bool:
    """FK of ``q`` reaches the IK's achieved pose within the planner's tolerances."""
    p, d = arm.fk(q)
    return (float(np.linalg.norm(p - ikr.position)) <= POSE_TOLERANCE_M
            and float(np.linalg.norm(d - ikr.direction)) <= DIRECTION_TOLERANCE)
