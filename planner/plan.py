"""``plan()``: a collision-free joint path from the start to a configuration reaching a pose.

The IK's every branch and range become goals (paper III-C: "a path planning algorithm can
use all the possible solutions"), chosen by a strategy of ``planner.goals``; OMPL plans
in joint space with batched edge checks, simplifies, and the result is re-checked with
``env.path_is_free`` (certified where the checker certifies edges). It returns a
``planner.Plan``: the same object ``plan.json`` holds.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from tentacle.core.frames import pose_base_from_world, rotate, world_from_base
from tentacle.core.motion import densify  # noqa: F401  (the one edge-sampling rule; planner exports it)
from tentacle.planner import approach as approach_mod
from tentacle.planner import goals as goals_mod
from tentacle.planner.errors import PlannerInputError
from tentacle.planner.planfile import Plan, PlanStatistics, PlanStatus
from tentacle.planner.settings import (
    DIRECTION_TOLERANCE,
    POSE_TOLERANCE_M,
    PlanSettings,
)

log = logging.getLogger(__name__)


# ---------------------------------------------------------------------------------------
# Input handling
# ---------------------------------------------------------------------------------------


def _vec(x, n: int, what: str) -> np.ndarray:
    a = np.asarray(x, dtype=float)
    if a.shape != (n,):
        raise PlannerInputError(f"{what} must have shape ({n},), got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise PlannerInputError(f"{what} must be finite, got {a.tolist()}")
    return a


def _resolve_target(scene, target) -> tuple[str | None, np.ndarray, np.ndarray]:
    """(name, position, unit direction) in the world from a name, a Target or a pair."""
    if isinstance(target, str):
        try:
            t = scene.target(target)
        except KeyError:
            names = [t.name for t in getattr(scene, "targets", ())]
            raise PlannerInputError(f"scene has no target {target!r}; it has {names}") from None
        return target, _vec(t.position, 3, "target position"), _unit(t.direction)
    if hasattr(target, "position") and hasattr(target, "direction"):
        return (getattr(target, "name", None), _vec(target.position, 3, "target position"),
                _unit(target.direction))
    try:
        p, d = target
    except (TypeError, ValueError):
        raise PlannerInputError("target must be a scene target name, a Target, or a pair "
                         f"(position (3,), direction (3,)); got {target!r}") from None
    return None, _vec(p, 3, "target position"), _unit(d)


def _unit(d) -> np.ndarray:
    d = _vec(d, 3, "target direction")
    n = float(np.linalg.norm(d))
    if n < 1e-12:
        raise PlannerInputError("target direction must be non-zero")
    return d / n


def _path_length(Q: np.ndarray) -> float:
    return float(np.sum(np.linalg.norm(np.diff(Q, axis=0), axis=1))) if len(Q) > 1 else 0.0


def _path_is_free(Q: np.ndarray, checker, settings: PlanSettings) -> bool:
    """The re-check of a returned path: ``env.path_is_free`` with the settings' method and
    resolution."""
    from tentacle.env.paths import path_is_free

    return path_is_free(Q, checker, settings.dense_resolution_rad, method=settings.recheck)


def _edges(checker, settings: PlanSettings) -> str:
    """How the re-check checks edges: ``"certified"`` only for whole-motion checks by a
    checker that certifies them."""
    from tentacle.env.paths import edges_label

    return edges_label(checker) if settings.recheck == "motions" else "sampled"


# ---------------------------------------------------------------------------------------
# plan()
# ---------------------------------------------------------------------------------------


def plan(scene, target, start=None, planner: str = "RRTConnect",
         strategy: str = "all-ranges", time_limit_s: float = 1.0,
         rng: np.random.Generator | None = None, *, arm=None, checker=None,
         model: str = "capsules", settings: PlanSettings | None = None,
         planner_params: dict | None = None, backend: str = "compiled") -> Plan:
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
        Wall-clock budget of OMPL's ``solve``. Optimising planners use all of it unless
        ``settings.stop_at_first_solution``; IK, goal selection and simplification are extra
        and reported separately.
    rng : np.random.Generator, optional
        Source of every random draw (OMPL's seed, goal sampling, numeric restarts).
        Default a fresh unseeded generator.
    arm : ik.Arm, optional
        Default ``ik.Arm()``.
    checker : env.CollisionChecker, optional
        Reuse a checker (it must belong to ``scene`` and ``arm``); default a new
        ``env.CollisionChecker(scene, arm, model=model, backend=backend)``.
    model : str
        Collision model of the new checker.
    backend : str
        Collision backend of the new checker: ``"compiled"`` or ``"fcl"`` (the baseline).
    settings : PlanSettings, optional
    planner_params : dict, optional
        OMPL parameters by declared name (override ``settings.planner_params``).

    Returns
    -------
    Plan
        Never None; failures are statuses.

    Raises
    ------
    ValueError
        Unknown planner, strategy or parameter; malformed start, target or time limit.

    Notes
    -----
    Not thread-safe: OMPL's seed generator and log handler are process-wide.
    """
    t_total = time.perf_counter()
    q = _query(scene, target, start, planner, strategy, time_limit_s, rng, arm, checker,
               model, settings, planner_params, backend)
    run = _Run(q, t_total, _solve_ik(q))
    if not q.arm.within_limits(q.start):
        return run.finish(PlanStatus.INVALID_START, "start configuration is outside the joint limits")
    if not q.checker.is_valid(q.start):
        return run.finish(PlanStatus.INVALID_START, "start configuration is in collision")
    selection = _select_goals(q, run)
    run.approach = selection.approach  # approach strategy (issue 23)
    if not selection.has_goal:
        n = len(selection.candidates)
        return run.finish(PlanStatus.NO_GOAL,
                          f"no valid goal configuration for the target (level {run.ikr.level}, "
                          f"{n} candidate{'s' * (n != 1)}, {selection.goals_valid} valid, "
                          f"strategy {strategy})", candidates=selection.candidates)
    exact, raw, path = _search(q, selection, run)
    raw, path = approach_mod.attach(selection.approach, raw, path)  # approach strategy (issue 23)
    if not exact:
        return run.finish(PlanStatus.TIMEOUT,
                          f"{planner} found no path within {q.time_limit_s:g} s "
                          f"({run.stats['planner_status'] or 'no status'})",
                          candidates=selection.candidates)
    ok, path, raw = _recheck(q, run, path, raw)
    if not ok:
        return run.finish(PlanStatus.INVALID_PATH,
                          f"the planned path fails the re-check ({q.settings.recheck}, "
                          f"{q.settings.dense_resolution_rad:g} rad)",
                          path_raw=raw, candidates=selection.candidates)
    return run.finish(PlanStatus.SOLVED, "", path=path, path_raw=raw, goal=path[-1].copy(),
                      candidates=selection.candidates)


@dataclass(frozen=True, eq=False)
class _Query:
    """One ``plan()`` call's inputs, checked and completed with their defaults."""

    planner: str
    strategy: str
    spec: Any
    choose: Any
    time_limit_s: float
    settings: PlanSettings
    rng: np.random.Generator
    arm: Any
    checker: Any
    model: str
    target_name: str | None
    p_world: np.ndarray
    d_world: np.ndarray
    start: np.ndarray
    T_world_base: np.ndarray
    setup_time_s: float = 0.0


def _query(scene, target, start, planner, strategy, time_limit_s, rng, arm, checker, model,
           settings, planner_params, backend="compiled") -> _Query:
    """Check the inputs of ``plan()`` and fill in the defaults (one ValueError per fault)."""
    from tentacle import ik

    from tentacle.planner import ompl_setup as om

    settings = settings or PlanSettings()
    if planner_params is not None:
        settings = dataclasses.replace(
            settings, planner_params={**dict(settings.planner_params), **planner_params})
    if not isinstance(time_limit_s, (int, float)) or isinstance(time_limit_s, bool) \
            or not math.isfinite(time_limit_s) or time_limit_s <= 0:
        raise ValueError(f"time_limit_s must be a positive finite number, got {time_limit_s!r}")
    spec = om.planner_spec(planner)
    if callable(strategy):
        choose, strategy = strategy, getattr(strategy, "__name__", "custom")
    else:
        choose = goals_mod.strategy(strategy)
    rng = np.random.default_rng() if rng is None else rng
    if not isinstance(rng, np.random.Generator):
        raise PlannerInputError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
    arm = ik.Arm() if arm is None else arm
    target_name, p_world, d_world = _resolve_target(scene, target)
    start = _vec(scene.start if start is None else start, 6, "start")
    setup_time = 0.0
    if checker is None:
        from tentacle import env

        t0 = time.perf_counter()
        checker = env.CollisionChecker(scene, arm, model=model, backend=backend,
                                       clearance_m=settings.clearance_m)
        setup_time = time.perf_counter() - t0
    return _Query(planner, strategy, spec, choose, float(time_limit_s), settings, rng, arm,
                  checker, str(getattr(checker, "model", model)), target_name, p_world, d_world,
                  start, np.asarray(scene.T_world_base, dtype=float), setup_time)


def _solve_ik(q: _Query):
    """The IK of the target in the base frame, and the seconds it took."""
    from tentacle import ik

    t0 = time.perf_counter()
    ikr = ik.solve(q.arm, *pose_base_from_world(q.T_world_base, q.p_world, q.d_world))
    return ikr, time.perf_counter() - t0


class _Run:
    """The statistics of one ``plan()`` call as they accrue, and the result it ends with."""

    def __init__(self, q: _Query, t_total: float, ik_solution):
        self.q, self.t_total = q, t_total
        self.ikr, ik_time = ik_solution
        self.stats: dict[str, Any] = {"ik_time_s": ik_time, "setup_time_s": q.setup_time_s}
        self.approach = None  # the approach strategy's Approach, once goals are selected

    def finish(self, status, reason, path=None, path_raw=None, goal=None, candidates=()):
        q, stats = self.q, self.stats
        stats["total_time_s"] = time.perf_counter() - self.t_total
        path = np.zeros((0, 6)) if path is None else path
        path_raw = np.zeros((0, 6)) if path_raw is None else path_raw
        stats.setdefault("path_length_raw_rad", _path_length(path_raw))
        stats.setdefault("path_states_raw", int(len(path_raw)))
        stats["path_length_rad"] = _path_length(path)
        stats["path_states"] = int(len(path))
        if reason:
            log.info("plan %s/%s: %s: %s", q.planner, q.strategy, status, reason)
        approach = approach_mod.finished(self.approach, path if status is PlanStatus.SOLVED else None)
        return Plan(
            status=status, reason=reason, path=path, path_raw=path_raw, start=q.start,
            goal=np.full(6, np.nan) if goal is None else goal, level=int(self.ikr.level),
            target_name=q.target_name, target_position=q.p_world, target_direction=q.d_world,
            achieved_position=world_from_base(q.T_world_base, self.ikr.position),
            achieved_direction=rotate(q.T_world_base, self.ikr.direction),
            candidates=tuple(candidates), statistics=PlanStatistics(**stats),
            planner=q.planner, strategy=q.strategy, model=q.model, arm=q.arm,
            T_world_base=q.T_world_base, edges=_edges(q.checker, q.settings),
            edge_resolution_rad=float(q.settings.dense_resolution_rad), ik_result=self.ikr,
            approach=approach, extra=approach_mod.plan_keys(approach))  # approach strategy (issue 23)


def _select_goals(q: _Query, run: _Run):
    """The strategy's goal candidates and what it offers the planner."""
    selection = q.choose(run.ikr, q.start, q.arm, q.checker, q.settings, q.rng)
    run.stats.update(goal_time_s=selection.time_s, goals_offered=selection.goals_offered,
                     goals_valid=selection.goals_valid)
    return selection


def _search(q: _Query, selection, run: _Run):
    """OMPL: set up, solve within the time limit, simplify. Returns (exact, raw, path), the
    paths start first, or (False, None, None)."""
    from tentacle.planner import ompl_setup as om

    ompl_seed = int(q.rng.integers(1, 2**31 - 1))
    run.stats["ompl_seed"] = ompl_seed
    checked0 = q.checker.stats.states_checked
    with om.ompl_log():
        om.seed_ompl(ompl_seed)
        problem = om.joint_problem(q.arm.limits_array, q.checker.is_valid, q.checker.check_motion,
                                   q.settings.resolution_rad, q.settings.edge_validity,
                                   q.checker.motion_is_valid)
        goal, reverse = _offer_goals(q, selection, problem, run.stats)
        ompl_planner = om.make_planner(problem, q.spec, dict(q.settings.planner_params))
        exact = _solve(q, problem, ompl_planner, run.stats)
        raw = path = None
        if exact:
            raw, path = _simplified(q, problem, goal, run.stats)
            if reverse:
                raw, path = raw[::-1].copy(), path[::-1].copy()
        c = problem.counters
        run.stats.update(state_checks=c.states, motion_checks=c.motions,
                         goal_samples=c.goal_samples,
                         collision_checks=q.checker.stats.states_checked - checked0)
        del ompl_planner, goal, problem  # free OMPL objects inside the log context
    return exact, raw, path


def _offer_goals(q: _Query, selection, problem, stats):
    """Give the problem its start and goal (a goal region, or fixed goal states; reversed
    for planners that need it). Returns (the OMPL goal, whether the query is reversed)."""
    from tentacle.planner import ompl_setup as om

    spec, start = q.spec, q.start
    region = selection.sampler is not None and spec.goal_region
    if region:
        goal = om.SampledGoalRegion(problem.si, selection.sampler, problem.counters)
    elif selection.sampler is not None:
        goal_Q = selection.sampler.materialise(q.settings.materialised_per_range)
    else:
        goal_Q = selection.states
    if spec.single_goal and not region and len(goal_Q) > 1:
        log.warning("%s hangs with several goals in this OMPL; offering the first of %d",
                    q.planner, len(goal_Q))
        goal_Q = goal_Q[:1]
        stats["goals_offered"] = 1
    reverse = spec.reverse_query and not region
    if reverse:  # goals as start states, the start as goal
        for g in goal_Q:
            problem.pdef.addStartState(problem.state(g))
        goal = om.goal_states(problem.si, start[None, :])
    else:
        problem.pdef.addStartState(problem.state(start))
        if not region:
            goal = om.goal_states(problem.si, goal_Q)
    problem.pdef.setGoal(goal)
    if spec.optimizing:
        problem.pdef.setOptimizationObjective(om.path_length_objective(problem.si))
    return goal, reverse


def _solve(q: _Query, problem, ompl_planner, stats) -> bool:
    """Run OMPL's solve within the time limit; whether it found an exact solution."""
    from tentacle.planner import ompl_setup as om

    first = q.spec.optimizing and q.settings.stop_at_first_solution
    outcome = om.solve(ompl_planner, problem, q.time_limit_s, first)
    stats["planning_time_s"] = outcome.planning_time_s
    stats["planner_status"] = outcome.status
    return outcome.exact


def _simplified(q: _Query, problem, goal, stats) -> tuple[np.ndarray, np.ndarray]:
    """The solution path as found and after OMPL's simplifier (if enabled)."""
    from tentacle.planner import ompl_setup as om

    solution = problem.pdef.getSolutionPath()
    raw = om.path_array(solution)
    if not (q.settings.simplify and len(raw) > 2):
        return raw, raw
    t0 = time.perf_counter()
    simplifier = om.og.PathSimplifier(problem.si, goal)
    # a termination condition rather than a duration: with atLeastOnce the
    # simplifier finishes a whole round whatever its budget (seconds here)
    simplifier.simplify(solution, om.timed_condition(q.settings.simplify_time_s), False)
    stats["simplification_time_s"] = time.perf_counter() - t0
    return raw, om.path_array(solution)


def _recheck(q: _Query, run: _Run, path, raw):
    """Re-check of the simplified path (``env.path_is_free``), falling back to the raw one.
    Returns (ok, path, raw), both anchored at the start."""
    t0 = time.perf_counter()
    path = _anchor(path, q.start)
    raw = _anchor(raw, q.start)

    def valid(Q):
        return _reaches(q.arm, Q[-1], run.ikr) and _path_is_free(Q, q.checker, q.settings)

    ok = valid(path)
    if not ok:
        run.stats["simplified_rejected"] = True
        log.warning("simplified path failed the re-check; returning the raw path")
        path = raw
        ok = valid(path)
    run.stats["validation_time_s"] = time.perf_counter() - t0
    run.stats["path_length_raw_rad"] = _path_length(raw)
    run.stats["path_states_raw"] = int(len(raw))
    return ok, path, raw


def _anchor(Q: np.ndarray, start: np.ndarray) -> np.ndarray:
    """The path beginning exactly at the start, without repeated states.

    OMPL copies can round the start; AORRTC (OMPL 2.0.1) reports a zero-length path
    ``[goal, goal]`` when the straight edge from the start is free, so a missing start
    is put back in front. The re-check that follows validates the result.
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
