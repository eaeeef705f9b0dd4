"""Inspection tours: every target of a scene in one motion, order and IK configuration chosen.

Issue 13. Each target offers configurations sampled over its valid IK ranges (paper III-C);
the tour's cost is the duration of its moves under the servo-derived limits
(:class:`MoveTimeModel`); ``planner.tour_search`` chooses the order and the configurations
on straight-line costs, and every leg is then planned with ``plan()`` from where the last
one ended, its planned duration replacing the estimate (re-optimising when it differs).
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from tentacle.core.errors import TentacleError, six_positive
from tentacle.planner.goals import GoalCandidate, GoalSelection
from tentacle.planner.plan import Plan, plan
from tentacle.planner.tourfile import SkippedTarget, Tour, TourLeg
from tentacle.planner.settings import LIMIT_SLACK_RAD, PlanSettings
from tentacle.planner import approach as approach_mod
from tentacle.planner import tour_search

log = logging.getLogger(__name__)

#: How each target offers configurations: samples over every valid range, every valid
#: midpoint (best choice by the layered shortest path), or the valid midpoint nearest the
#: previous configuration (a single-answer IK: the baseline's rule).
TOUR_STRATEGIES = ("all-ranges", "all-midpoints", "nearest", "approach")
ORDERS = ("optimise", "given")
#: Fractions of each range's [s_min, s_max] sampled by ``all-ranges`` (the middle one is the
#: range's midpoint; the ends are avoided, where joints sit on their limits).
RANGE_FRACTIONS = (0.2, 0.5, 0.8)
#: Failed legs into a target before the target is skipped.
MAX_LEG_ATTEMPTS = 2
#: A planned leg slower than its straight-line estimate by more than this fraction sends
#: the search back to choose again with the planned cost.
REPLAN_RTOL = 0.05
#: Rounds of search after planned legs came out slower than estimated (failures and
#: blocked straight motions always send the search back).
REPLAN_ROUNDS = 4
#: A leg whose straight motion collides is estimated at this multiple of its straight
#: time until it is planned (planned detours of the generated scenes take 1.5-4x).
BLOCKED_FACTOR = 4.0
#: Arcs between the same two targets checked finely when a leg's straight motion is blocked.
FINE_BATCH = 32
#: Fractions along a straight motion sampled by the coarse screen of alternative arcs.
SCREEN_FRACTIONS = (0.25, 0.5, 0.75)
#: Rounds of search after finding blocked straight motions, before legs are planned as
#: they are (bounds the search's time in cluttered scenes).
CHECK_ROUNDS = 100
#: Legs planned per target (failed and superseded ones included) before the search stops
#: choosing again and the rest of the tour is planned target by target in its order.
LEG_PLANS_PER_TARGET = 5
#: Share of the time limit given to a leg's first attempt, at the chosen configuration alone.
FIXED_GOAL_TIME_SHARE = 0.25
#: Largest distance (radians) between a planned leg's end and its goal configuration.
GOAL_SNAP_RAD = 1e-9


class TourError(TentacleError, ValueError):
    """Bad input to ``plan_tour``: unknown or duplicate targets, an empty list, bad options."""


# ---------------------------------------------------------------------------------------
# The cost: move durations under the servo limits
# ---------------------------------------------------------------------------------------


def _matrix6(c) -> tuple:
    C = np.asarray(c, dtype=float)
    if C.shape != (6, 6) or not np.all(np.isfinite(C)):
        raise ValueError(f"coupling must be a finite (6, 6) matrix, got shape {C.shape}")
    return tuple(tuple(float(v) for v in row) for row in C)


@dataclass(frozen=True)
class MoveTimeModel:
    """Rest-to-rest duration of straight joint-space moves under per-axis drive limits.

    The drive axes (the tendon motors) turn with ``C q``; a straight segment ``dq`` moves
    them along ``C dq``, so its path parameter may go at most ``min_i v_i / |C dq|_i``
    (likewise acceleration and jerk) and the segment takes the jerk-limited rest-to-rest
    time of a unit move under those bounds (``core.profiles.straight_line_time_s``). With
    ``C = I`` the limits are per joint (:meth:`per_joint`). The planner does not import
    ``driver``: callers build the model from the servo limits and pass it in.

    Attributes
    ----------
    coupling : (6, 6) float
        ``C``: axis angle = C q (+ offset).
    velocity, acceleration, jerk : (6,) float
        Axis limits, rad/s, rad/s^2, rad/s^3.
    """

    coupling: tuple
    velocity: tuple
    acceleration: tuple
    jerk: tuple

    def __post_init__(self):
        object.__setattr__(self, "coupling", _matrix6(self.coupling))
        for name in ("velocity", "acceleration", "jerk"):
            object.__setattr__(self, name, six_positive(getattr(self, name), name))

    @classmethod
    def per_joint(cls, velocity, acceleration, jerk) -> "MoveTimeModel":
        """Independent joint limits (each joint its own share): ``C = I``."""
        return cls(np.eye(6), velocity, acceleration, jerk)

    @classmethod
    def of(cls, space) -> "MoveTimeModel":
        """The model of a timing space: anything with ``matrix`` (6, 6) and ``velocity``,
        ``acceleration``, ``jerk`` (6,) (``driver.ruckig_input.TimingSpace``)."""
        return cls(space.matrix, space.velocity, space.acceleration, space.jerk)

    def segment_times(self, dQ) -> np.ndarray:
        """Durations (N,) seconds of the straight moves ``dQ`` (N, 6) radians."""
        from tentacle.core.profiles import straight_line_time_s

        X = np.asarray(dQ, dtype=float).reshape(-1, 6) @ np.asarray(self.coupling).T
        return np.asarray(straight_line_time_s(X, self.velocity, self.acceleration, self.jerk),
                          dtype=float).reshape(-1)

    def pair_times(self, A, B) -> np.ndarray:
        """(n, m) durations of the straight moves from each row of A (n, 6) to each of B (m, 6)."""
        A = np.asarray(A, dtype=float).reshape(-1, 6)
        B = np.asarray(B, dtype=float).reshape(-1, 6)
        dQ = B[None, :, :] - A[:, None, :]
        return self.segment_times(dQ.reshape(-1, 6)).reshape(A.shape[0], B.shape[0])

    def path_time(self, Q) -> float:
        """Seconds to run the polyline Q (K, 6), stopping at every waypoint."""
        Q = np.asarray(Q, dtype=float).reshape(-1, 6)
        return float(np.sum(self.segment_times(np.diff(Q, axis=0)))) if len(Q) > 1 else 0.0


#: The MX-64T servos through equal pulleys (driver.limits: 3.30 rad/s, 8.25 rad/s^2 and
#: 41.3 rad/s^3 per motor, motor i turning with q_1 + ... + q_i). The CLI builds its model
#: from ``driver``; a test checks that this copy agrees with it.
_MX64_V = 63.0 * 2.0 * math.pi / 60.0 * 0.5
DEFAULT_TIME_MODEL = MoveTimeModel(np.tril(np.ones((6, 6))), (_MX64_V,) * 6,
                                   (_MX64_V / 0.4,) * 6, (_MX64_V / 0.4 / 0.2,) * 6)


# The result, planner.Tour (with its legs and skipped targets), is the tour.json type: see
# planner.tourfile.


# ---------------------------------------------------------------------------------------
# Inputs and candidates
# ---------------------------------------------------------------------------------------


def _target_names(scene, targets) -> list[str]:
    have = [t.name for t in scene.targets]
    if targets is None:
        names = have
        if not names:
            raise TourError(f"scene {scene.name!r} has no targets")
        return list(names)
    if isinstance(targets, str):
        raise TourError("targets must be a sequence of target names, not one string")
    names = [str(t) for t in targets]
    if not names:
        raise TourError("the target list is empty")
    unknown = [n for n in names if n not in have]
    if unknown:
        raise TourError(f"scene {scene.name!r} has no target {unknown[0]!r}; it has {have}")
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise TourError(f"duplicate targets: {dup}")
    return names


@dataclass(frozen=True, eq=False)
class _Candidates:
    """Valid configurations of one target: (m, 6), their branches, which are midpoints."""

    Q: np.ndarray
    branches: tuple
    midpoint: np.ndarray
    level: int
    reason: str
    ik_result: Any = None
    traces: tuple = ()  # approach tours: each stand-off's traced approach (issue 23)


def _candidates(scene, name: str, arm, checker, strategy: str, settings=None) -> _Candidates:
    from tentacle import ik

    p, d = scene.target_in_base(name)
    ikr = ik.solve(arm, p, d)
    if strategy == "approach":  # issue 23: stand-offs, each with its approach
        found = approach_mod.tour_candidates(ikr, arm, checker, settings or PlanSettings())
        if found is not None:
            return _Candidates(*found[:3], int(ikr.level), "", ikr, found[3])
    parts, branches, mids = [], [], []
    if ikr.ranges:
        fractions = RANGE_FRACTIONS if strategy in ("all-ranges", "approach") else (0.5,)
        for r in ikr.ranges:
            parts.append(r.at_many([r.s_min + f * (r.s_max - r.s_min) for f in fractions]))
            branches += [r.branch] * len(fractions)
            mids += [f == 0.5 for f in fractions]
    else:  # level 2: the pointing solution
        parts.append(np.asarray(ikr.solutions, dtype=float).reshape(-1, 6))
        branches += [None] * parts[-1].shape[0]
        mids += [True] * parts[-1].shape[0]
    Q = np.concatenate(parts) if parts else np.zeros((0, 6))
    ok = np.zeros(Q.shape[0], dtype=bool)
    if Q.shape[0]:
        ok = np.asarray(arm.within_limits(Q), dtype=bool) & np.asarray(
            checker.is_valid_many(Q), dtype=bool)
    reason = "" if ok.any() else (
        f"no collision-free IK configuration (level {ikr.level}, {Q.shape[0]} sampled)")
    return _Candidates(Q[ok], tuple(b for b, k in zip(branches, ok) if k),
                       np.asarray(mids, dtype=bool)[ok], int(ikr.level), reason, ikr)


def _branch_of(arm, ikr, q: np.ndarray) -> tuple | None:
    """The IK branch of ``q`` for the pose ``ikr`` reached (None without ranges: pointing)."""
    from tentacle.ik.branches import branch_of

    return branch_of(arm, q, ikr.position, ikr.direction)[0] if ikr.ranges else None


def _fixed_goal(Q: np.ndarray, source: str, trace=None):
    """A goal strategy for ``plan()`` offering exactly the configurations Q (k, 6), all
    already checked valid (with ``trace``: Q is its stand-off, and the path continues along it)."""
    Q = np.array(Q, dtype=float).reshape(-1, 6)

    def tour_goal(ik_result, start, arm, checker, settings, rng) -> GoalSelection:
        cands = tuple(GoalCandidate(q, source, None, True, True, None) for q in Q)
        return GoalSelection("tour-goal", cands, Q, None, 0.0, approach_mod.fixed(trace))

    return tour_goal


def _start_problem(arm, checker, start) -> str:
    if not arm.within_limits(start, tol=LIMIT_SLACK_RAD):
        return "the scene's start configuration is outside the joint limits"
    if not checker.is_valid(start):
        return "the scene's start configuration is in collision"
    return ""


# ---------------------------------------------------------------------------------------
# Planning the legs
# ---------------------------------------------------------------------------------------


class _LegPlanner:
    """Plans arcs of the tour graph with ``plan()``, once each, and writes their costs back.

    A leg first goes to the chosen configuration alone, with ``FIXED_GOAL_TIME_SHARE`` of
    the time limit; if that fails, ``plan()`` runs as for a single target with the tour's
    fallback strategy (the whole goal region of ``all-ranges``, or every valid midpoint)
    and the whole time limit, and the configuration it reaches joins the target's nodes.
    """

    def __init__(self, scene, names, graph, sources, branches, ik_results, arm, checker,
                 plan_kwargs, time_model, time_limit_s: float, fallback: str):
        self.scene, self.names, self.graph = scene, names, graph
        self.time_limit_s, self.fallback = float(time_limit_s), fallback
        self.sources, self.branches, self.ik_results = sources, branches, ik_results
        self.arm, self.checker = arm, checker
        self.kwargs, self.model = plan_kwargs, time_model
        self.planned: dict[tuple[int, int], tuple[Plan, np.ndarray | None]] = {}
        self.straight: dict[tuple[int, int], bool] = {}  # straight motion free?
        self.screened: set[tuple[int, int]] = set()  # passed the coarse screen
        settings = plan_kwargs.get("settings") or PlanSettings()
        self.resolution_rad = settings.resolution_rad
        self.dense_resolution_rad = settings.dense_resolution_rad
        self.attempts: dict[int, int] = {}
        self.failures: dict[int, int] = {}
        self.reasons: dict[int, str] = {}
        self.ompl_time_s = 0.0
        self.traces: list = []  # approach tours: the traced approach of each node, or None

    def _plan(self, a: int, group: int, goal, time_limit_s: float) -> Plan:
        t0 = time.perf_counter()
        res = plan(self.scene, self.names[group], start=self.graph.Q[a], strategy=goal,
                   arm=self.arm, checker=self.checker, time_limit_s=time_limit_s, **self.kwargs)
        self.ompl_time_s += time.perf_counter() - t0
        res = approach_mod.to_standoff(res)  # issue 23: _record adds approach and retreat
        self.attempts[group] = self.attempts.get(group, 0) + 1
        if not res.solved:
            self.reasons[group] = f"{res.status}: {res.reason}"
            log.info("tour leg to %s failed: %s", self.names[group], self.reasons[group])
        return res

    def _record(self, a: int, b: int, res: Plan) -> None:
        path = res.path.copy()
        path[0], path[-1] = self.graph.Q[a], self.graph.Q[b]
        path = fewer_stops(path, self.arm, self.checker, self.resolution_rad,
                           self.dense_resolution_rad)
        cost = self.model.path_time(path)
        if self.traces:  # issue 23: retreat out of a's target, approach into b's
            path, extra = approach_mod.with_excursions(path, self.traces[a], self.traces[b], self.model)
            cost += extra
        self.graph.set_cost(a, b, cost)
        self.planned[a, b] = (res, path)

    def _node_of(self, q: np.ndarray, group: int) -> int:
        """The group's node at q (within GOAL_SNAP_RAD), added if it is new."""
        g = self.graph.groups[group]
        d = np.max(np.abs(self.graph.Q[g] - q), axis=1)
        k = int(np.argmin(d))
        if d[k] <= GOAL_SNAP_RAD:
            return int(g[k])
        self.sources.append("range")
        self.branches.append(_branch_of(self.arm, self.ik_results[group], q))
        if self.traces:
            self.traces.append(None)  # reached by the fallback: no approach
        return self.graph.add_node(q, group, self.model.pair_times)

    def leg(self, a: int, b: int, group: int) -> int | None:
        """Plan towards arc a -> b; the node reached (b, another of the group's, or None).

        After a failed first attempt every other unplanned arc from a into the group is
        closed: near a configuration that straight-line estimates misjudge, the fallback's
        reached configuration is the group's one way in from a.
        """
        if (a, b) in self.planned:
            return b if self.planned[a, b][1] is not None else None
        Q = self.graph.Q
        res = self._plan(a, group, _fixed_goal(Q[b], self.sources[b],
                                               self.traces[b] if self.traces else None),
                         self.time_limit_s * FIXED_GOAL_TIME_SHARE)
        if res.solved and np.max(np.abs(res.path[-1] - Q[b])) <= GOAL_SNAP_RAD:
            self._record(a, b, res)
            return b
        for n in self.graph.groups[group]:
            if (a, int(n)) not in self.planned:
                self.graph.set_cost(a, int(n), np.inf)
                self.planned[a, int(n)] = (res, None)
        res = self._plan(a, group, self.fallback, self.time_limit_s)
        if not res.solved:
            self.failures[group] = self.failures.get(group, 0) + 1
            return None
        reached = self._node_of(res.path[-1], group)
        self._record(a, reached, res)
        return reached


def fewer_stops(path: np.ndarray, arm, checker, resolution_rad: float,
                dense_resolution_rad: float) -> np.ndarray:
    """The path with waypoints dropped wherever a straight motion skips them.

    The executor stops at every waypoint, so a leg's duration grows with its waypoints
    (OMPL's smoothing adds many). From each kept waypoint the farthest later one whose
    straight motion is valid (checked in one batch at ``resolution_rad``) is kept next.
    The result is re-checked as ``plan()`` checks its paths (``dense_resolution_rad``);
    if that fails, the path is returned unchanged.

    Parameters
    ----------
    path : (K, 6) float, radians, a valid path
    Returns
    -------
    (K', 6) float, K' <= K, same first and last waypoint
    """
    from tentacle.env.paths import path_is_free

    if len(path) <= 2:
        return path
    keep, i = [0], 0
    while i < len(path) - 1:
        later = np.arange(i + 2, len(path))
        ok = (np.isnan(checker.check_motions(np.repeat(path[i:i + 1], len(later), axis=0),
                                             path[later], resolution_rad))
              if later.size else np.zeros(0, dtype=bool))
        i = int(later[ok][-1]) if ok.any() else i + 1
        keep.append(i)
    short = path[keep]
    if len(short) < len(path) and path_is_free(short, checker, dense_resolution_rad):
        return short
    return path


def _arcs(walk) -> list[tuple[int, int, int]]:
    """(from node, to node, target group) of every leg of the walk."""
    nodes = (0, *walk.nodes)
    return [(a, b, g) for a, b, g in zip(nodes[:-1], nodes[1:], walk.order)]


def _block(legs: _LegPlanner, arcs, hits) -> None:
    for (a, b), hit in zip(arcs, hits):
        if hit:
            legs.straight[a, b] = False
            legs.graph.set_cost(a, b, legs.graph.cost[a, b] * BLOCKED_FACTOR)


def _screen(walk, legs: _LegPlanner) -> set:
    """Coarse look at every arc between consecutive targets of the walk's order (once
    each): a collision at one of ``SCREEN_FRACTIONS`` along the straight motion blocks an
    arc. Returns the arcs it blocked."""
    graph, arcs = legs.graph, []
    for prev, g in zip((None, *walk.order[:-1]), walk.order):
        rows = [0] if prev is None else graph.groups[prev]
        arcs += [(int(a), int(b)) for a in rows for b in graph.groups[g]
                 if (int(a), int(b)) not in legs.screened]
    arcs = [arc for arc in arcs if arc not in legs.straight and arc not in legs.planned]
    if not arcs:
        return set()
    A, B = (graph.Q[list(col)] for col in zip(*arcs))
    f = np.asarray(SCREEN_FRACTIONS)[None, :, None]
    S = (A[:, None, :] + f * (B - A)[:, None, :]).reshape(-1, 6)
    hits = ~np.asarray(legs.checker.is_valid_many(S), dtype=bool).reshape(len(arcs), -1).all(axis=1)
    legs.screened.update(arcs)
    _block(legs, arcs, hits)
    return {arc for arc, hit in zip(arcs, hits) if hit}


def _fine_check(legs: _LegPlanner, arcs) -> np.ndarray:
    """Check straight motions at the planner's resolution in one batch; True where blocked."""
    Q = legs.graph.Q
    A, B = (Q[list(col)] for col in zip(*arcs))
    hits = ~np.isnan(legs.checker.check_motions(A, B, legs.resolution_rad))
    for arc, hit in zip(arcs, hits):
        legs.straight[arc] = not hit
    _block(legs, arcs, hits)
    return hits


def _cheapest_unchecked(legs: _LegPlanner, prev, g) -> list:
    """Up to ``FINE_BATCH`` unverified arcs from group ``prev`` (None: the start) into
    group ``g``, cheapest first."""
    graph = legs.graph
    rows = np.array([0]) if prev is None else graph.groups[prev]
    B = graph.block(-1 if prev is None else prev, g)
    out = []
    for flat in np.argsort(B, axis=None, kind="stable"):
        i, j = np.unravel_index(flat, B.shape)
        arc = (int(rows[i]), int(graph.groups[g][j]))
        if arc not in legs.straight and arc not in legs.planned and np.isfinite(B[i, j]):
            out.append(arc)
            if len(out) == FINE_BATCH:
                break
    return out


def _check_straight(walk, legs: _LegPlanner) -> bool:
    """Screen the arcs between the walk's consecutive targets, then check the straight
    motions of its unplanned legs at the planner's resolution; where one is blocked, also
    the ``FINE_BATCH`` cheapest unverified arcs between the same two targets. A blocked
    arc costs ``BLOCKED_FACTOR`` times its estimate. True if a leg of the walk was found
    blocked (a walk through arcs known to be blocked is planned: they are its best bet)."""
    newly = _screen(walk, legs)
    arcs = [(a, b) for a, b, _ in _arcs(walk)]
    if newly.intersection(arcs):
        return True
    todo = [arc for arc in arcs if arc not in legs.planned and arc not in legs.straight]
    if not todo:
        return False
    hits = _fine_check(legs, todo)
    prev_of = dict(zip(walk.order, (None, *walk.order[:-1])))
    owner = dict(zip(arcs, walk.order))
    for arc, hit in zip(todo, hits):
        if hit:
            more = _cheapest_unchecked(legs, prev_of[owner[arc]], owner[arc])
            if more:
                _fine_check(legs, more)
    return bool(hits.any())


def _plan_walk(walk, legs: _LegPlanner, rounds_left: list) -> tuple[str, int | None]:
    """Plan the walk's legs in order. Returns ("done", None); ("again", None) after a failed
    leg, a leg reaching another configuration, or legs much slower than estimated (while
    ``rounds_left``); or ("skip", group) when the walk needs an arc known to fail."""
    slow = False
    for a, b, g in _arcs(walk):
        known = (a, b) in legs.planned
        estimate = legs.graph.cost[a, b]
        reached = legs.leg(a, b, g)
        if reached is None:
            return ("skip", g) if known or legs.failures[g] >= MAX_LEG_ATTEMPTS else ("again", None)
        if reached != b:
            return "again", None
        slow |= not known and legs.graph.cost[a, b] > estimate * (1.0 + REPLAN_RTOL) + 1e-12
    if slow and rounds_left[0] > 0:
        rounds_left[0] -= 1
        return "again", None
    return "done", None


def _tour(graph, active: list[int], legs: _LegPlanner, optimise: bool, choose: str):
    """Search, check, plan, and search again until every leg of the chosen tour is planned.

    While straight motions of the walk turn out blocked, only the configurations are
    chosen again (for the same order: one shortest path); the order is searched again
    once the walk is clear, and after planned legs changed the costs.
    """
    rounds_left = [REPLAN_ROUNDS, CHECK_ROUNDS]
    budget = LEG_PLANS_PER_TARGET * len(active)
    first_estimate, warm, full = None, None, True
    while active:
        if sum(legs.attempts.values()) >= budget:
            log.info("tour: %d legs planned; planning the rest target by target", budget)
            return _in_turn(warm or tuple(active), active, legs), (first_estimate or 0.0)
        if full or warm is None:
            walk = tour_search.search(graph, active, optimise_order=optimise, choose=choose,
                                      warm=warm)
        else:
            walk = tour_search.search(graph, warm, optimise_order=False, choose=choose)
        first_estimate = walk.cost if first_estimate is None else first_estimate
        warm, searched, full = walk.order, full, True
        if walk.blocked is not None:  # no way into this target from what comes before it
            active.remove(walk.order[walk.blocked])
            warm = None
            continue
        if rounds_left[1] > 0 and _check_straight(walk, legs):
            rounds_left[1] -= 1
            full = False
            continue
        if optimise and not searched:
            continue  # a clear walk for the old order: search the order once more
        outcome, group = _plan_walk(walk, legs, rounds_left)
        if outcome == "done":
            return walk, first_estimate
        if outcome == "skip":
            active.remove(group)
            warm = None
    return tour_search.Walk((), (), 0.0), (first_estimate or 0.0)


def _in_turn(order, active: list[int], legs: _LegPlanner):
    """The targets of ``order`` one after the other, each from where the last leg ended, to
    its cheapest configuration (or where the fallback reaches); failures are skipped."""
    graph, prev, done, nodes = legs.graph, 0, [], []
    for g in [g for g in order if g in active]:
        group = graph.groups[g]
        b = int(group[int(np.argmin(graph.cost[prev, group]))])
        reached = legs.leg(prev, b, g) if np.isfinite(graph.cost[prev, b]) else None
        if reached is None:
            active.remove(g)
            continue
        done.append(g)
        nodes.append(reached)
        prev = reached
    return tour_search.Walk(tuple(done), tuple(nodes), graph.walk_cost(nodes))


def _baseline_estimate(Q, mid_groups, cost, visited: list[int]) -> float:
    if any(mid_groups[g].size == 0 for g in visited):
        return float("nan")
    graph = tour_search.TourGraph(Q, mid_groups, cost)
    return graph.nearest_nodes(visited).cost


# ---------------------------------------------------------------------------------------
# plan_tour()
# ---------------------------------------------------------------------------------------


def _check_options(planner, strategy, order, time_limit_s, rng):
    from tentacle.planner import ompl_setup as om

    om.planner_spec(planner)
    if strategy not in TOUR_STRATEGIES:
        raise TourError(f"unknown tour strategy {strategy!r}; choose one of {list(TOUR_STRATEGIES)}")
    if order not in ORDERS:
        raise TourError(f"unknown order {order!r}; choose one of {list(ORDERS)}")
    if not (isinstance(time_limit_s, (int, float)) and math.isfinite(time_limit_s)
            and time_limit_s > 0):
        raise TourError(f"time_limit_s must be a positive number of seconds, got {time_limit_s!r}")
    if rng is not None and not isinstance(rng, np.random.Generator):
        raise TourError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")


def _build_graph(cands, start, time_model, strategy):
    """Nodes (start first), groups per target (all / midpoints) and the straight-line costs."""
    Q, groups, mid_groups, branches, sources = [start[None, :]], [], [], [None], ["start"]
    n = 1
    for c in cands:
        m = c.Q.shape[0]
        idx = np.arange(n, n + m)
        mid_groups.append(idx[c.midpoint])
        groups.append(idx if strategy in ("all-ranges", "approach") else idx[c.midpoint])
        Q.append(c.Q)
        branches += list(c.branches)
        sources += ["range" if b is not None else "midpoint" for b in c.branches]
        n += m
    Q = np.concatenate(Q)
    return Q, groups, mid_groups, branches, sources, time_model.pair_times(Q, Q)


def plan_tour(scene, targets=None, *, planner: str = "RRTConnect",
              strategy: str = "all-ranges", order: str = "optimise",
              time_limit_s: float = 1.0, rng: np.random.Generator | None = None,
              arm=None, checker=None, model: str = "capsules",
              time_model: MoveTimeModel | None = None,
              settings: PlanSettings | None = None) -> Tour:
    """Visit the targets in one motion from the scene's start, order and configurations chosen.

    Parameters
    ----------
    scene : env.Scene
    targets : sequence of str, optional
        Target names (default every target of the scene, in file order). Their order is
        the given order (``order="given"``, and the baseline's).
    planner : str
        OMPL planner of every leg (``planner.planner_names()``).
    strategy : {"all-ranges", "all-midpoints", "nearest", "approach"}
        Configurations each target offers: samples over every valid IK range
        (``RANGE_FRACTIONS``), every valid midpoint, the valid midpoint nearest the
        previous configuration, or (``approach``) the stand-offs of ``planner.approach``:
        each leg then ends with its approach into the target and the next begins with the
        retreat back out along the same line, both in the cost (a target without a free
        approach offers its ranges).
    order : {"optimise", "given"}
    time_limit_s : float, seconds
        OMPL budget of each leg.
    rng : np.random.Generator, optional
        Every random draw (the legs' OMPL seeds). Default a fresh unseeded generator.
    arm : ik.Arm, optional
    checker : env.CollisionChecker, optional
        Default a new one of ``scene`` with ``model``.
    model : str
        Collision model of the new checker.
    time_model : MoveTimeModel, optional
        The cost; default :data:`DEFAULT_TIME_MODEL` (the servos through equal pulleys).
    settings : PlanSettings, optional
        Passed to ``plan()`` for every leg.

    Returns
    -------
    Tour
        Targets that cannot be reached or planned are skipped with a reason; never raises
        for them.

    Raises
    ------
    TourError
        Unknown, duplicate or no targets; unknown strategy or order; bad time limit.
    ValueError
        Unknown planner.
    """
    t_total = time.perf_counter()
    from tentacle import ik

    names = _target_names(scene, targets)
    _check_options(planner, strategy, order, time_limit_s, rng)
    rng = np.random.default_rng() if rng is None else rng
    arm = ik.Arm() if arm is None else arm
    if checker is None:
        from tentacle import env

        checker = env.CollisionChecker(scene, arm, model=model,
                                       clearance_m=(settings or PlanSettings()).clearance_m)
    time_model = DEFAULT_TIME_MODEL if time_model is None else time_model
    start = scene.start_array
    from tentacle.env.paths import edges_label

    leg_settings = settings or PlanSettings()
    head = dict(scene=scene.name, start=start, planner=planner, strategy=strategy,
                order_mode=order, time_model=time_model, T_world_base=scene.T_world_base,
                arm=arm, model=str(getattr(checker, "model", model)),
                edges=edges_label(checker) if leg_settings.recheck == "motions" else "sampled",
                edge_resolution_rad=float(leg_settings.dense_resolution_rad))

    problem = _start_problem(arm, checker, start)
    if problem:
        return Tour(order=(), legs=(), skipped=tuple(SkippedTarget(n, problem) for n in names),
                    planning_time_s=time.perf_counter() - t_total, ompl_time_s=0.0,
                    legs_planned=0, length_rad=0.0, duration_s=0.0,
                    estimated_duration_s=0.0, baseline_duration_s=float("nan"), **head)
    cands = [_candidates(scene, n, arm, checker, strategy, settings) for n in names]
    Q, groups, mid_groups, branches, sources, cost = _build_graph(cands, start, time_model, strategy)
    traces = [None] + [t for c in cands for t in (c.traces or (None,) * len(c.Q))]
    if strategy == "approach":  # issue 23: the cost includes every retreat and approach
        cost = approach_mod.excursion_costs(cost, traces, time_model)
    graph = tour_search.TourGraph(Q, groups, cost)
    legs = _LegPlanner(scene, names, graph, sources, branches, [c.ik_result for c in cands],
                       arm, checker, dict(planner=planner, rng=rng, settings=settings),
                       time_model, time_limit_s,
                       "all-ranges" if strategy in ("all-ranges", "approach") else "all-midpoints")
    if strategy == "approach":
        legs.traces = traces
    active = [g for g, c in enumerate(cands) if not c.reason]
    choose = "nearest" if strategy == "nearest" else "best"
    walk, estimate = _tour(graph, active, legs, order == "optimise", choose)
    return _result(head, names, cands, walk, estimate, legs, branches,
                   _baseline_estimate(Q, mid_groups, cost, sorted(walk.order)),
                   time.perf_counter() - t_total)


def _result(head, names, cands, walk, estimate, legs: _LegPlanner, branches, baseline,
            elapsed) -> Tour:
    out, prev = [], 0
    for g, node in zip(walk.order, walk.nodes):
        res, path = legs.planned[prev, node]  # solved: the walk is done
        # approach tours: the retreat and the approach are one motion each (issue 23)
        duration = legs.graph.cost[prev, node] if legs.traces else head["time_model"].path_time(path)
        out.append(TourLeg(names[g], res.status, path, path[-1].copy(), float(duration),
                           branches[node], cands[g].level,
                           float(np.sum(np.linalg.norm(np.diff(path, axis=0), axis=1))),
                           legs.attempts.get(g, 0), res))
        prev = node
    visited = set(walk.order)
    skipped = tuple(SkippedTarget(names[g], c.reason or legs.reasons.get(g, "not planned"))
                    for g, c in enumerate(cands) if g not in visited)
    if skipped:
        log.info("tour skips %d of %d targets", len(skipped), len(names))
    if any(leg.plan.edges != "certified" for leg in out):
        head = {**head, "edges": "sampled"}
    return Tour(order=tuple(leg.target for leg in out), legs=tuple(out), skipped=skipped,
                planning_time_s=elapsed, ompl_time_s=legs.ompl_time_s,
                legs_planned=sum(legs.attempts.values()),
                length_rad=float(sum(leg.length_rad for leg in out)),
                duration_s=float(sum(leg.duration_s for leg in out)),
                estimated_duration_s=float(estimate), baseline_duration_s=float(baseline),
                **head)
