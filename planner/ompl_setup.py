"""OMPL glue: the joint state space, validity and batched motion checking, goal adaptors,
the registry of geometric planners by name with settable parameters, and OMPL's log.

Everything OMPL-specific lives here so ``planner.plan`` reads as the algorithm. Notes on
the pip ``ompl`` 2.x (nanobind) bindings that shaped this module:

- ``Planner.params()`` cannot be converted to Python, so parameters are read from
  ``printSettings()`` and set through the planners' ``set*`` methods (``PARAM_SETTERS``).
- A Python ``MotionValidator`` and a Python ``GoalSampleableRegion`` work. The region's
  ``distanceGoal`` is only consulted through ``isSatisfied(state, &distance)``, which
  BIT*, FMT and BFMT do not call, and informed samplers enumerate it (slow); PRM/PRM* sample goals from a second C++ thread, which
  deadlocks on the GIL. Those planners get the goal region as fixed ``GoalStates``, and
  PRM/PRM* solve the reversed query (see ``PlannerSpec.reverse_query``).
- An AORRTC destroyed before ``setup()`` crashes; planners are always set up here.
- A first-solution stop needs the objective's cost threshold at infinity (``solve``):
  RRT*, Informed RRT* and PRM publish their path only when ``solve`` returns.
- AORRTC's informed sampler draws every goal the region offers before it first checks
  its budget (``PlannerSpec.region_samples``); graph planners add unchecked samples as
  vertices (``PlannerSpec.vertex_validity``).
- OMPL's own log cannot be routed to Python directly (``OutputHandler`` has no Python
  constructor), so it goes to a temporary file that is replayed into ``logging``.
"""

from __future__ import annotations

import contextlib
import logging
import math
import os
import re
import tempfile
import time
from dataclasses import dataclass
from typing import Any, Callable, Iterator, Mapping

import numpy as np
from ompl import base as ob
from ompl import geometric as og
from ompl import util as ou

from tentacle.planner.errors import PlannerInputError
from tentacle.planner.settings import GOAL_THRESHOLD_RAD

log = logging.getLogger(__name__)
_ompl_log = logging.getLogger("tentacle.planner.ompl")

DOF = 6


# ---------------------------------------------------------------------------------------
# Planner registry
# ---------------------------------------------------------------------------------------


@dataclass(frozen=True)
class PlannerSpec:
    """A geometric planner of the installed OMPL, as the registry knows it.

    Attributes
    ----------
    name : str
        The name users select it by (the OMPL class name).
    factory : callable
        ``factory(si) -> ompl Planner``.
    optimizing : bool
        Asymptotically optimal: gets the path-length objective and uses the whole time
        limit unless told to stop at the first solution.
    goal_region : bool
        Accepts a Python ``GoalSampleableRegion``; if False, sampled goal regions are
        offered to it as fixed goal states.
    reverse_query : bool
        Solve the reversed query (goals as start states, the start as the one goal).
        PRM adds goals after the first from a second C++ thread, whose Python
        callbacks deadlock on the GIL; start states are all added up front instead.
    single_goal : bool
        Hangs with more than one start-goal pair (SORRTstar: OMPL 2.0.1's ordered
        informed sampler never returns); it is given only the strategy's first goal.
    region_samples : int or None
        How many goals a Python goal region offers this planner (its ``maxSampleCount``)
        when it stops at its first solution; None for :attr:`SampledGoalRegion.MAX_SAMPLES`.
        AORRTC's informed sampler draws that many goals when its solve starts (one
        informed subset per goal), before its termination condition is first checked: at
        10 000 it spent 0.07-1.1 s, in Python, drawing goals, and overran 0.1 s budgets.
        Without the stop the cap is not applied: AORRTC's improvement phase (OMPL 2.0.1
        ``AOXRRTConnect::solve``'s connect loop, which never checks the termination
        condition) then spun for over 90 s on clutter-00 at 8 and 32 goals.
    vertex_validity : bool
        Adds sampled states to its graph without checking an edge to them (PRM's roadmap,
        BIT*'s and FMT's sample sets): its state checks must test collisions too, even
        with ``PlanSettings.edge_validity``, or colliding samples become vertices that
        fill its nearest-neighbour slots and cost an edge check each (on shelf 3x the edge
        checks and fewer solved; RESULTS.md, "How the drivers changed").
    """

    name: str
    factory: Callable[[Any], Any]
    optimizing: bool
    goal_region: bool
    reverse_query: bool = False
    single_goal: bool = False
    region_samples: int | None = None
    vertex_validity: bool = False


def _spec(name: str, optimizing: bool, goal_region: bool = True, reverse_query=False,
          single_goal=False, region_samples=None, vertex_validity=False,
          **kwargs) -> PlannerSpec:
    cls = getattr(og, name)
    return PlannerSpec(name, lambda si: cls(si, **kwargs), optimizing, goal_region,
                       reverse_query, single_goal, region_samples, vertex_validity)


#: Goals AORRTC's region offers (see ``PlannerSpec.region_samples``; measured in RESULTS.md,
#: "How the drivers changed").
AORRTC_REGION_SAMPLES = 8

#: Every geometric planner the installed bindings expose, by name.
PLANNERS: dict[str, PlannerSpec] = {
    s.name: s
    for s in (
        _spec("RRTConnect", False),
        _spec("RRT", False),
        _spec("RRTstar", True),
        _spec("InformedRRTstar", True, goal_region=False),
        _spec("SORRTstar", True, goal_region=False, single_goal=True),
        _spec("BITstar", True, goal_region=False, vertex_validity=True),
        _spec("AORRTC", True, region_samples=AORRTC_REGION_SAMPLES),
        _spec("PRM", True, goal_region=False, reverse_query=True, vertex_validity=True),
        _spec("PRMstar", True, goal_region=False, reverse_query=True, vertex_validity=True),
        _spec("KPIECE1", False),
        _spec("BKPIECE1", False),
        _spec("LBKPIECE1", False),
        _spec("FMT", True, goal_region=False, vertex_validity=True),
        _spec("BFMT", True, goal_region=False, vertex_validity=True),
    )
}

#: OMPL's declared parameter name -> setter, where ``set`` + CamelCase(name) is wrong.
PARAM_SETTERS: dict[str, str] = {
    "delay_collision_checking": "setDelayCC",
    "number_sampling_attempts": "setNumSamplingAttempts",
    "ordering_batch_size": "setBatchSize",
    "use_admissible_heuristic": "setAdmissibleCostToCome",
    "delay_rewiring_to_first_solution": "setDelayRewiringUntilInitialSolution",
    "drop_unconnected_samples_on_prune": "setDropSamplesOnPrune",
    "find_approximate_solutions": "setConsiderApproximateSolutions",
    "prune_threshold_as_fractional_cost_change": "setPruneThresholdFraction",
    "stop_on_each_solution_improvement": "setStopOnSolnImprovement",
    "use_graph_pruning": "setPruning",
    "use_strict_queue_ordering": "setStrictQueueOrdering",
    "use_just_in_time_sampling": "setJustInTimeSampling",
    "failed_expansion_score_factor": "setFailedExpansionCellScoreFactor",
    "extended_fmt": "setExtendedFMT",
    "cache_cc": "setCacheCC",
}
# Names whose setter depends on the planner (RRT* says use_k_nearest -> setKNearest,
# BIT* setUseKNearest, FMT setNearestK).
_PER_PLANNER_SETTERS = {
    ("use_k_nearest", "RRTstar"): "setKNearest",
    ("use_k_nearest", "InformedRRTstar"): "setKNearest",
    ("use_k_nearest", "SORRTstar"): "setKNearest",
    ("use_k_nearest", "BITstar"): "setUseKNearest",
    ("use_k_nearest", "FMT"): "setNearestK",
}


#: Allowed values of OMPL's numeric parameters: (low, high, low excluded). OMPL's setters
#: take almost anything: a negative range silently means "automatic", a goal bias of 2 is a
#: probability above 1. Parameters not listed (the 0/1 switches) are checked by type alone.
PARAM_BOUNDS: dict[str, tuple[float, float, bool]] = {
    "range": (0.0, math.inf, False),  # 0: OMPL picks it from the space's extent
    "goal_bias": (0.0, 1.0, False),
    "prune_threshold": (0.0, 1.0, False),
    "prune_threshold_as_fractional_cost_change": (0.0, 1.0, False),
    "border_fraction": (0.0, 1.0, True),
    "failed_expansion_score_factor": (0.0, 1.0, True),
    "min_valid_path_fraction": (0.0, 1.0, True),
    "rewire_factor": (0.0, math.inf, True),
    "radius_multiplier": (0.0, math.inf, True),
    "number_sampling_attempts": (1, math.inf, False),
    "ordering_batch_size": (1, math.inf, False),
    "samples_per_batch": (1, math.inf, False),
    "num_samples": (1, math.inf, False),
    "max_nearest_neighbors": (0, math.inf, False),
}


def _check_bounds(name: str, key: str, value) -> None:
    """PlannerInputError unless a numeric ``value`` (or numeric text) is in ``key``'s domain."""
    if key not in PARAM_BOUNDS or isinstance(value, bool):
        return
    try:
        v = float(value)
    except (TypeError, ValueError):
        return  # not a number: the setter's type check names it
    lo, hi, lo_open = PARAM_BOUNDS[key]
    if not (math.isfinite(v) and (v > lo if lo_open else v >= lo) and v <= hi):
        span = f"{'(' if lo_open else '['}{lo:g}, {hi:g}" + ("]" if math.isfinite(hi) else ")")
        raise PlannerInputError(f"planner {name}: {key} must be a finite number in {span}, got {value!r}")


def planner_names() -> list[str]:
    """Names of every selectable planner, in registry order."""
    return list(PLANNERS)


def planner_spec(name: str) -> PlannerSpec:
    """The registry entry of ``name``; ``ValueError`` listing the choices if unknown."""
    try:
        return PLANNERS[name]
    except KeyError:
        raise PlannerInputError(f"unknown planner {name!r}; choose one of {planner_names()}") from None


def _setter_name(param: str, planner: str) -> str:
    if (param, planner) in _PER_PLANNER_SETTERS:
        return _PER_PLANNER_SETTERS[(param, planner)]
    if param in PARAM_SETTERS:
        return PARAM_SETTERS[param]
    return "set" + "".join(w.capitalize() for w in param.split("_"))


def declared_parameters(planner) -> dict[str, str]:
    """The parameters an OMPL planner object declares, name -> current value (as text)."""
    return dict(re.findall(r"^(\w+) = (.*)$", planner.printSettings(), re.M))


def set_planner_parameters(planner, name: str, params: Mapping[str, Any]) -> None:
    """Set OMPL parameters on ``planner`` (registry name ``name``) by declared name.

    Raises
    ------
    ValueError
        For a name the planner does not declare or cannot set, or a value of the wrong type.
    """
    declared = declared_parameters(planner)
    for key, value in params.items():
        setter = getattr(planner, _setter_name(key, name), None)
        if key not in declared or setter is None:
            settable = sorted(k for k in declared if hasattr(planner, _setter_name(k, name)))
            raise PlannerInputError(f"planner {name} has no settable parameter {key!r}; it has {settable}")
        current = declared[key]
        _check_bounds(name, key, value)
        try:
            if isinstance(value, str):
                value = float(value) if re.fullmatch(r"[-+0-9.eE]+", value) else value
            if current in ("0", "1") and isinstance(value, (bool, int, float)) and value in (0, 1):
                try:
                    setter(bool(value))
                    continue
                except TypeError:
                    pass
            try:
                setter(value)
            except TypeError:
                setter(int(value) if float(value).is_integer() else float(value))
        except (TypeError, ValueError, RuntimeError) as exc:  # RuntimeError: OMPL's own check
            raise PlannerInputError(f"planner {name}: bad value {value!r} for {key!r}: {exc}") from None
        log.debug("%s: %s = %r", name, key, value)


# ---------------------------------------------------------------------------------------
# State space, validity, motions
# ---------------------------------------------------------------------------------------


def q_from_state(state) -> np.ndarray:
    """(6,) float from an OMPL RealVector state."""
    return np.array([state[0], state[1], state[2], state[3], state[4], state[5]])


def set_state(state, q) -> None:
    """Write the (6,) configuration ``q`` into an OMPL state."""
    for i in range(DOF):
        state[i] = float(q[i])


class Counters:
    """Calls OMPL made into Python during one plan (plain ints: updated in hot loops).

    ``motion_states`` counts the two ends of every checked edge; the planner reports the
    checker's own count of evaluated states where the checker keeps one.
    """

    __slots__ = ("states", "motions", "motion_states", "goal_samples")

    def __init__(self):
        self.states = 0
        self.motions = 0
        self.motion_states = 0
        self.goal_samples = 0


class BatchedMotionValidator(ob.MotionValidator):
    """Checks a whole edge with one call into the collision checker.

    ``check_motion(q0, q1, resolution)`` of the checker decides the edge in one call
    (the compiled checker certifies it in one compiled call); OMPL's default validator
    would instead call Python once per interpolated state. The callback only reads the
    two states, makes that call and returns.
    """

    def __init__(self, si, check_motion: Callable, resolution_rad: float, counters: Counters,
                 motion_is_valid: Callable | None = None):
        super().__init__(si)
        # OMPL asks only valid-or-not: a checker's ``motion_is_valid`` answers that alone
        # (the compiled checker then tests the end state before certifying the edge).
        self._valid = motion_is_valid if motion_is_valid is not None else (
            lambda q0, q1, res: check_motion(q0, q1, res) is None)
        self._res = resolution_rad
        self._counters = counters

    def checkMotion(self, s1, s2):  # noqa: N802 (OMPL's name)
        c = self._counters
        c.motions += 1
        c.motion_states += 2
        return self._valid(np.array([s1[0], s1[1], s1[2], s1[3], s1[4], s1[5]]),
                           np.array([s2[0], s2[1], s2[2], s2[3], s2[4], s2[5]]), self._res)


@dataclass
class JointProblem:
    """The OMPL objects of one planning problem; they live exactly as long as this does."""

    space: Any
    si: Any
    pdef: Any
    counters: Counters
    #: The state check that tests collisions too, when the one installed tests only the
    #: joint limits (``edge_validity``); None otherwise.
    full_validity: Callable | None = None

    def state(self, q):
        """A new OMPL state holding ``q`` (6,)."""
        s = self.space.allocState()
        set_state(s, q)
        return s


def joint_problem(limits: np.ndarray, is_valid: Callable, check_motion: Callable,
                  resolution_rad: float, edge_validity: bool = True,
                  motion_is_valid: Callable | None = None) -> JointProblem:
    """Build ``RealVectorStateSpace(6)`` bounded by ``+-limits`` with validity and motions.

    Parameters
    ----------
    limits : (6,) float, radians
        Symmetric joint limits (the state space bounds).
    is_valid : callable ``(q (6,)) -> bool``
    check_motion : callable ``(q0, q1, resolution) -> float | None``
        First invalid fraction of the straight edge, or None when all of it is valid.
    resolution_rad : float, radians
        Largest step of any joint between checked configurations on an edge.
    edge_validity : bool
        Leave collisions to the motion validator: OMPL's state check tests only the
        joint limits. Every state of a path is an end of a checked edge and edges are
        checked at both ends, so paths stay fully checked, and a tree extension costs
        one call into the collision checker instead of two.
    motion_is_valid : callable ``(q0, q1, resolution) -> bool``, optional
        What OMPL's motion validator asks (``check_motion(...) is None`` when not given).
    """
    limits = np.asarray(limits, dtype=float)
    space = ob.RealVectorStateSpace(DOF)
    bounds = ob.RealVectorBounds(DOF)
    bounds.low = [-float(m) for m in limits]
    bounds.high = [float(m) for m in limits]
    space.setBounds(bounds)
    # OMPL's fraction is of the space's extent; used by planners for their default range
    space.setLongestValidSegmentFraction(resolution_rad / space.getMaximumExtent())
    si = ob.SpaceInformation(space)
    counters = Counters()

    def _valid(state) -> bool:
        counters.states += 1
        return bool(is_valid(q_from_state(state)))

    l0, l1, l2, l3, l4, l5 = (float(m) for m in limits)

    def _within(state) -> bool:  # plain comparisons: no array per call
        counters.states += 1
        return (-l0 <= state[0] <= l0 and -l1 <= state[1] <= l1 and -l2 <= state[2] <= l2
                and -l3 <= state[3] <= l3 and -l4 <= state[4] <= l4 and -l5 <= state[5] <= l5)

    si.setStateValidityChecker(_within if edge_validity else _valid)
    si.setMotionValidator(BatchedMotionValidator(si, check_motion, resolution_rad, counters,
                                                 motion_is_valid))
    si.setup()
    pdef = ob.ProblemDefinition(si)
    return JointProblem(space, si, pdef, counters, _valid if edge_validity else None)


def path_length_objective(si):
    """OMPL's path-length objective (joint-space Euclidean length, radians)."""
    return ob.PathLengthOptimizationObjective(si)


def timed_condition(duration_s: float):
    """OMPL termination condition true after ``duration_s`` seconds."""
    return ob.timedPlannerTerminationCondition(float(duration_s))


def first_solution_condition(pdef, duration_s: float):
    """True after ``duration_s`` seconds or once ``pdef`` has an exact solution."""
    return ob.plannerOrTerminationCondition(timed_condition(duration_s),
                                            ob.exactSolnPlannerTerminationCondition(pdef))


#: A solve may exceed its budget by this fraction of it plus OVERRUN_SLACK_S (a planner
#: checks its termination condition between iterations, and one iteration, one batch of
#: BIT* samples or one PRM roadmap step, takes a few milliseconds) before it counts as
#: ``overran``: its result is then not a result within the budget.
OVERRUN_FRACTION = 0.05
OVERRUN_SLACK_S = 0.010


def overran(planning_time_s: float, time_limit_s: float) -> bool:
    """Whether a solve of ``planning_time_s`` seconds overran its ``time_limit_s`` budget."""
    return bool(planning_time_s > time_limit_s * (1.0 + OVERRUN_FRACTION) + OVERRUN_SLACK_S)


@dataclass(frozen=True)
class SolveOutcome:
    """What one call of :func:`solve` did.

    Attributes
    ----------
    exact : bool
        The problem definition holds an exact solution.
    status : str
        OMPL's ``PlannerStatus`` as text.
    planning_time_s : float, seconds
        Wall time of the planner's ``solve``.
    overran : bool
        ``planning_time_s`` exceeded the budget by more than the tolerance (:func:`overran`).
    """

    exact: bool
    status: str
    planning_time_s: float
    overran: bool


def solve(planner, problem: JointProblem, time_limit_s: float, first_solution: bool) -> SolveOutcome:
    """Run ``planner.solve`` under a termination condition of ``time_limit_s`` seconds.

    With ``first_solution`` an optimising planner stops at its first exact path: the
    objective's cost threshold is set to infinity (OMPL's convention: any path satisfies
    it, and RRT*, Informed RRT*, BIT* and PRM check it in their loops), and the condition
    also ends the solve once the problem definition holds an exact solution (for the
    planners that publish solutions as they find them). The condition alone is not enough:
    RRT*, Informed RRT* and PRM add their path to the problem definition only when
    ``solve`` returns, so it never fires for them.
    """
    pdef = problem.pdef
    objective = pdef.getOptimizationObjective() if pdef.hasOptimizationObjective() else None
    if first_solution and objective is not None:
        objective.setCostThreshold(ob.Cost(math.inf))
    goal = pdef.getGoal()
    spec = PLANNERS.get(planner.getName())
    if first_solution and isinstance(goal, SampledGoalRegion) and spec and spec.region_samples:
        # only with the stop: once AORRTC improves a solution, its connect loop (no
        # termination check inside) can spin for minutes when its goal tree has few roots
        goal.max_samples = int(spec.region_samples)
    ptc = first_solution_condition(pdef, time_limit_s) if first_solution else timed_condition(time_limit_s)
    t0 = time.perf_counter()
    status = planner.solve(ptc)
    elapsed = time.perf_counter() - t0
    text = status.asString() if hasattr(status, "asString") else str(status)
    late = overran(elapsed, time_limit_s)
    if late:
        log.warning("%s overran its budget: solve took %.3f s of %.3f s",
                    planner.getName(), elapsed, time_limit_s)
    return SolveOutcome(bool(pdef.hasExactSolution()), text, elapsed, late)


def make_planner(problem: JointProblem, spec: PlannerSpec, params: Mapping[str, Any]):
    """Allocate the planner, set its parameters, attach the problem and set it up."""
    if spec.vertex_validity and problem.full_validity is not None:
        problem.si.setStateValidityChecker(problem.full_validity)
        problem.full_validity = None
    planner = spec.factory(problem.si)
    planner.setProblemDefinition(problem.pdef)
    try:
        set_planner_parameters(planner, spec.name, params)
    finally:
        planner.setup()  # always: an AORRTC destroyed un-set-up crashes the process
    return planner


def path_array(path) -> np.ndarray:
    """(K, 6) float configurations of an OMPL ``PathGeometric``."""
    states = path.getStates()
    if not states:
        return np.zeros((0, DOF))
    return np.array([q_from_state(s) for s in states])


def geometric_path(si, Q: np.ndarray):
    """An OMPL ``PathGeometric`` through the configurations ``Q`` (K, 6)."""
    path = og.PathGeometric(si)
    for q in Q:
        s = si.allocState()
        set_state(s, q)
        path.append(s)
    return path


# ---------------------------------------------------------------------------------------
# Goals
# ---------------------------------------------------------------------------------------


def goal_states(si, Q: np.ndarray):
    """OMPL ``GoalStates`` holding the rows of ``Q`` (K, 6), sampled in that order."""
    goal = ob.GoalStates(si)
    for q in Q:
        s = si.allocState()
        set_state(s, q)
        goal.addState(s)
    goal.setThreshold(GOAL_THRESHOLD_RAD)
    return goal


class SampledGoalRegion(ob.GoalSampleableRegion):
    """A goal region drawn lazily from a sampler of valid goal configurations.

    ``sampler`` provides ``draw() -> (6,) | None`` (a new valid goal; None when it can
    give no more) and ``distance(q) -> float`` (joint-space distance to the region's
    known points). Sampling happens in the planner's own thread (no ``GoalLazySamples``).
    """

    #: How many samples OMPL may ask for; the region is continuous, so this only bounds
    #: how many goal roots a tree may grow.
    MAX_SAMPLES = 10_000

    def __init__(self, si, sampler, counters: Counters):
        super().__init__(si)
        self._sampler = sampler
        self._counters = counters
        #: This region's ``maxSampleCount`` (``make_planner`` lowers it for some planners).
        self.max_samples = self.MAX_SAMPLES
        self.setThreshold(GOAL_THRESHOLD_RAD)

    def sampleGoal(self, state):  # noqa: N802
        q = self._sampler.draw()
        if q is None:  # exhausted: repeat a known goal rather than hand OMPL garbage
            q = self._sampler.any_goal()
        self._counters.goal_samples += 1
        set_state(state, q)

    def maxSampleCount(self):  # noqa: N802
        return self.max_samples if self._sampler.can_draw() else 0

    def couldSample(self):  # noqa: N802
        return self._sampler.can_draw()

    def distanceGoal(self, state):  # noqa: N802
        return float(self._sampler.distance(q_from_state(state)))


# ---------------------------------------------------------------------------------------
# Seeding and log
# ---------------------------------------------------------------------------------------


def seed_ompl(seed: int) -> None:
    """Seed OMPL's global seed generator; planners allocated afterwards are reproducible.

    OMPL complains (as an error, in its log) when seeds were already handed out; the
    samplers and planners created after this call still draw from the new seed.
    """
    ou.RNG.setSeed(int(seed))


_LEVELS = {"Error": logging.WARNING, "Warning": logging.INFO, "Info": logging.DEBUG,
           "Debug": logging.DEBUG}
_QUIET = ("Random number generation already started",)
#: OMPL errors that are not failures here, logged at INFO. AORRTC (OMPL 2.0.1) finds a free
#: straight edge from the start to a goal in its first iteration; its own simplification of
#: that two-state path leaves a zero-length one ([goal, goal]), which it flags and answers
#: with status INVALID_GOAL while the problem definition holds the exact solution.
#: ``plan()`` puts the start back in front and re-checks the edge, and the benchmark's
#: strict re-check confirms such paths.
_BENIGN = ("Zero-length path found",)


class _LogFile:
    """One OMPL file handler per process, its file unlinked at once and read by offset."""

    def __init__(self):
        fd, name = tempfile.mkstemp(prefix="tentacle-ompl-", suffix=".log")
        self.handler = ou.OutputHandlerFile(name)  # kept alive: OMPL holds a raw pointer
        self.reader = os.fdopen(fd, "r")
        os.unlink(name)

    def read_new(self) -> str:
        return self.reader.read()


_log_file: _LogFile | None = None


@contextlib.contextmanager
def ompl_log() -> Iterator[None]:
    """Route OMPL's console output into ``logging`` (logger ``planner.ompl``) meanwhile.

    OMPL errors become warnings and its warnings info: inside a plan they are
    diagnostics (the plan's status says what happened), not failures.
    """
    global _log_file
    if _log_file is None:
        _log_file = _LogFile()
    ou.useOutputHandler(_log_file.handler)
    ou.setLogLevel(ou.LOG_INFO if _ompl_log.isEnabledFor(logging.DEBUG) else ou.LOG_WARN)
    try:
        yield
    finally:
        ou.noOutputHandler()
        _replay(_log_file.read_new())


def _replay(text: str) -> None:
    for block in re.split(r"\n(?=\w+:\s)", text.strip()):
        if not block:
            continue
        head, _, msg = block.partition(":")
        msg = " ".join(msg.split())
        level = _LEVELS.get(head, logging.DEBUG)
        if any(q in msg for q in _QUIET):
            level = logging.DEBUG
        elif any(q in msg for q in _BENIGN):
            level = min(level, logging.INFO)
        _ompl_log.log(level, "%s", msg)


def silence_ompl() -> None:
    """Stop OMPL writing to the console (the library never prints)."""
    ou.noOutputHandler()


silence_ompl()
