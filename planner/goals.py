"""Goal-selection strategies: which IK configurations the planner may end in (paper III-C).

An analytic IK gives every solution range of a pose; a numeric IK gives one answer. The
strategies below turn an ``IKResult`` into the goals offered to OMPL, each checked for
collision (scene and the arm's self-collision) and joint limits before it is offered.
Every strategy has the signature ``strategy(ik_result, start, arm, checker, settings, rng)
-> GoalSelection`` and is chosen by name from ``STRATEGIES``.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import time
from collections import deque
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from tentacle.planner.errors import PlannerInputError
from tentacle.planner.settings import DIRECTION_TOLERANCE, POSE_TOLERANCE_M, PlanSettings

log = logging.getLogger(__name__)

#: Points per range kept as the region's reference for goal distances.
_REFERENCE_POINTS_PER_RANGE = 33


@dataclass(frozen=True, eq=False)
class GoalCandidate:
    """One configuration (or range) considered as a goal.

    Attributes
    ----------
    q : (6,) float, radians
        The configuration (for a range: its midpoint).
    source : str
        ``"midpoint"`` (an IK range midpoint or a level-2 pointing solution), ``"range"``
        (a whole solution range), ``"numeric"`` (a least-squares solution) or
        ``"approach"`` (the stand-off of a traced approach; the range is where it starts).
    range : SolutionRange or None
        The IK range it comes from, if any.
    valid : bool
        Within joint limits and collision-free (scene and self).
    offered : bool
        Whether it was given to the planner as a goal.
    reason : str or None
        Why it was not offered (None when offered).
    """

    q: np.ndarray
    source: str
    range: object | None
    valid: bool
    offered: bool
    reason: str | None


@dataclass(frozen=True, eq=False)
class GoalSelection:
    """What a strategy hands to the planner.

    Attributes
    ----------
    strategy : str
        The strategy's name.
    candidates : tuple of GoalCandidate
        Everything considered, offered or not, with reasons.
    states : (K, 6) float, radians
        Fixed goal states, in the order the planner should try them (empty when the
        goals are a sampled region).
    sampler : RangeGoalSampler or None
        The goal region over whole IK ranges (``all-ranges``, and ``approach`` when it falls
        back).
    time_s : float, seconds
        Time spent selecting and checking goals.
    approach : planner.approach.Approach or None
        The ``approach`` strategy's traced approaches: ``states`` are their stand-offs, and
        the planned path continues along the one it reaches (None for the others).
    """

    strategy: str
    candidates: tuple
    states: np.ndarray
    sampler: "RangeGoalSampler | None" = None
    time_s: float = 0.0
    approach: object | None = None

    @property
    def goals_offered(self) -> int:
        """Fixed goal states plus ranges of the region offered to the planner."""
        return int(self.states.shape[0]) + (self.sampler.n_alive if self.sampler else 0)

    @property
    def goals_valid(self) -> int:
        """Candidates that passed the validity check."""
        return sum(1 for c in self.candidates if c.valid)

    @property
    def has_goal(self) -> bool:
        return self.goals_offered > 0


# ---------------------------------------------------------------------------------------
# Validity helpers
# ---------------------------------------------------------------------------------------


def _reasons(Q: np.ndarray, arm, checker) -> list[str | None]:
    """None for each valid row of Q (N, 6), else why it is not valid."""
    if Q.shape[0] == 0:
        return []
    within = np.asarray(arm.within_limits(Q), dtype=bool).reshape(-1)
    valid = np.asarray(checker.is_valid_many(Q), dtype=bool).reshape(-1)
    return [None if v else ("outside joint limits" if not w else "in collision")
            for v, w in zip(valid, within)]


def _range_of(ik_result, i: int):
    return ik_result.ranges[i] if i < len(ik_result.ranges) else None


def _midpoint_candidates(ik_result, arm, checker) -> tuple[np.ndarray, list]:
    Q = np.asarray(ik_result.solutions, dtype=float).reshape(-1, 6)
    return Q, _reasons(Q, arm, checker)


def _selection(name, t0, candidates, states, sampler=None, approach=None) -> GoalSelection:
    states = np.asarray(states, dtype=float).reshape(-1, 6)
    return GoalSelection(name, tuple(candidates), states, sampler, time.perf_counter() - t0,
                         approach)


# ---------------------------------------------------------------------------------------
# Strategies
# ---------------------------------------------------------------------------------------


def nearest(ik_result, start, arm, checker, settings: PlanSettings,
            rng: np.random.Generator) -> GoalSelection:
    """The single IK midpoint nearest the start in joint space (Euclidean).

    What an IK that returns one answer gives: the nearest midpoint is chosen *before*
    collision checking, so if it collides there is no goal, even when another midpoint
    is free.
    """
    t0 = time.perf_counter()
    Q, reasons = _midpoint_candidates(ik_result, arm, checker)
    if Q.shape[0] == 0:
        return _selection("nearest", t0, [], Q)
    k = int(np.argmin(np.linalg.norm(Q - start, axis=1)))
    cands, states = [], []
    for i, (q, r) in enumerate(zip(Q, reasons)):
        if i == k:
            cands.append(GoalCandidate(q, "midpoint", _range_of(ik_result, i), r is None,
                                       r is None, r))
            if r is None:
                states.append(q)
        else:
            cands.append(GoalCandidate(q, "midpoint", _range_of(ik_result, i), r is None,
                                       False, r or "not the nearest to the start"))
    return _selection("nearest", t0, cands, states)


def all_midpoints(ik_result, start, arm, checker, settings: PlanSettings,
                  rng: np.random.Generator) -> GoalSelection:
    """Every valid IK midpoint (up to 24) as goal states, nearest to the start first."""
    t0 = time.perf_counter()
    Q, reasons = _midpoint_candidates(ik_result, arm, checker)
    order = np.argsort(np.linalg.norm(Q - start, axis=1), kind="stable")
    cands = [GoalCandidate(Q[i], "midpoint", _range_of(ik_result, i), reasons[i] is None,
                           reasons[i] is None, reasons[i]) for i in range(Q.shape[0])]
    states = [Q[i] for i in order if reasons[i] is None]
    return _selection("all-midpoints", t0, cands, states)


def clearance(ik_result, start, arm, checker, settings: PlanSettings,
              rng: np.random.Generator) -> GoalSelection:
    """Every valid IK midpoint, ranked by clearance (most clearance first).

    Trees root their first goal at the configuration farthest from obstacles, which is
    the easiest to connect to; the others follow in clearance order.
    """
    t0 = time.perf_counter()
    Q, reasons = _midpoint_candidates(ik_result, arm, checker)
    valid = [i for i in range(Q.shape[0]) if reasons[i] is None]
    clear = {i: float(checker.clearance(Q[i])) for i in valid}
    order = sorted(valid, key=lambda i: -clear[i])
    cands = [GoalCandidate(Q[i], "midpoint", _range_of(ik_result, i), reasons[i] is None,
                           reasons[i] is None, reasons[i]) for i in range(Q.shape[0])]
    return _selection("clearance", t0, cands, [Q[i] for i in order])


def random_one(ik_result, start, arm, checker, settings: PlanSettings,
               rng: np.random.Generator) -> GoalSelection:
    """One valid IK midpoint drawn uniformly with ``rng``."""
    t0 = time.perf_counter()
    Q, reasons = _midpoint_candidates(ik_result, arm, checker)
    valid = [i for i in range(Q.shape[0]) if reasons[i] is None]
    k = int(rng.choice(valid)) if valid else -1
    cands = [GoalCandidate(Q[i], "midpoint", _range_of(ik_result, i), reasons[i] is None,
                           i == k, reasons[i] or (None if i == k else "not drawn"))
             for i in range(Q.shape[0])]
    return _selection("random-one", t0, cands, [Q[k]] if valid else [])


def all_ranges(ik_result, start, arm, checker, settings: PlanSettings,
               rng: np.random.Generator) -> GoalSelection:
    """Goals drawn across every whole IK range, not only midpoints.

    A ``RangeGoalSampler`` draws s uniformly over each range, branch by branch, keeping
    only collision-free configurations; a range whose midpoint collides still serves if
    some of it is free. A range is offered when ``settings.range_probe`` draws find at
    least one valid configuration. Without ranges (level 2) the pointing solutions are
    offered as fixed states.
    """
    t0 = time.perf_counter()
    if not ik_result.ranges:
        sel = all_midpoints(ik_result, start, arm, checker, settings, rng)
        return _selection("all-ranges", t0, sel.candidates, sel.states)
    sampler = RangeGoalSampler(ik_result.ranges, checker.is_valid_many, rng,
                               batch=settings.range_batch)
    found = sampler.probe(settings.range_probe)
    cands = []
    for r, n in zip(ik_result.ranges, found):
        reason = None if n else f"no collision-free configuration in {settings.range_probe} draws"
        cands.append(GoalCandidate(r.midpoint(), "range", r, n > 0, n > 0, reason))
    return _selection("all-ranges", t0, cands, np.zeros((0, 6)), sampler)


def numeric(ik_result, start, arm, checker, settings: PlanSettings,
            rng: np.random.Generator) -> GoalSelection:
    """The baseline without analytic IK: least squares from random starts.

    ``scipy.optimize.least_squares`` on the FK pose error (bounded by the joint limits)
    from configurations drawn uniformly with ``rng``, until one converges to the
    achieved pose and is collision-free; that one is the goal. At most
    ``settings.numeric_attempts`` restarts. Converged but colliding solutions are listed
    as candidates.
    """
    from tentacle.ik.numeric import converged_solutions

    t0 = time.perf_counter()
    p_star = np.asarray(ik_result.position, dtype=float)
    d_star = np.asarray(ik_result.direction, dtype=float)
    m = np.asarray(arm.limits, dtype=float)
    starts = (rng.uniform(-m, m) for _ in range(settings.numeric_attempts))
    cands = []
    for q, _ in converged_solutions(arm, p_star, d_star, starts,
                                    tol=min(POSE_TOLERANCE_M, DIRECTION_TOLERANCE), xtol=1e-12,
                                    max_nfev=None):
        if q is None:
            continue
        reason = _reasons(q[None, :], arm, checker)[0]
        cands.append(GoalCandidate(q, "numeric", None, reason is None, reason is None, reason))
        if reason is None:
            return _selection("numeric", t0, cands, [q])
    log.info("numeric IK: no valid solution in %d restarts (%d converged)",
             settings.numeric_attempts, len(cands))
    return _selection("numeric", t0, cands, [])


def approach(ik_result, start, arm, checker, settings: PlanSettings,
             rng: np.random.Generator) -> GoalSelection:
    """Stand-offs outside the target whose straight approach along the tool axis is free.

    Every IK range is traced back along the target's line over ``settings.approach_m``
    (``planner.approach``); the stand-offs of the traces that are free over the longest
    length reached (halved down to ``settings.approach_min_m``) are the goal states, nearest
    to the start first, and the planned path ends with the approach of the one reached.
    With no free approach (or no IK range: level 2) the goals fall back to ``all-ranges``;
    ``GoalSelection.approach`` says so and why.
    """
    from tentacle.planner import approach as ap

    t0 = time.perf_counter()
    found, attempts = ap.find_approaches(ik_result, arm, checker, settings.approach_m,
                                         settings.approach_min_m, settings.dense_resolution_rad)
    if found.status == ap.NO_APPROACH:
        fb = all_ranges(ik_result, start, arm, checker, settings, rng)
        return GoalSelection("approach", fb.candidates, fb.states, fb.sampler,
                             time.perf_counter() - t0, found)
    cands = [GoalCandidate(ap.candidate_q(a, found.length_m), "approach", _range_of(ik_result, a.range_index),
                           a.reason is None, ap.reason_of(a, found.length_m) is None,
                           ap.reason_of(a, found.length_m)) for a in attempts]
    S = np.array([tr.standoff for tr in found.traces]).reshape(-1, 6)
    order = np.argsort(np.linalg.norm(S - start, axis=1), kind="stable")
    found = dataclasses.replace(found, traces=tuple(found.traces[i] for i in order))
    return _selection("approach", t0, cands, S[order], approach=found)


Strategy = Callable[..., GoalSelection]

#: Every goal-selection strategy by name (the CLI's ``--strategy`` choices).
STRATEGIES: dict[str, Strategy] = {
    "nearest": nearest,
    "all-midpoints": all_midpoints,
    "all-ranges": all_ranges,
    "clearance": clearance,
    "random-one": random_one,
    "numeric": numeric,
    "approach": approach,
}


def strategy(name: str) -> Strategy:
    """The strategy called ``name``; ``ValueError`` listing the choices if unknown."""
    try:
        return STRATEGIES[name]
    except KeyError:
        raise PlannerInputError(f"unknown strategy {name!r}; choose one of {list(STRATEGIES)}") from None


# ---------------------------------------------------------------------------------------
# The all-ranges region
# ---------------------------------------------------------------------------------------


class RangeGoalSampler:
    """Valid goal configurations drawn uniformly over IK ranges, branch by branch.

    Each range keeps a queue of configurations drawn with s uniform over
    ``[s_min, s_max]`` and checked in one batch; ``draw`` takes the ranges in turn so
    every branch contributes goals. A range that yields nothing valid in a refill is
    skipped for that turn; after ``patience`` empty refills in a row it is retired.

    Parameters
    ----------
    ranges : sequence of SolutionRange
    is_valid_many : callable ``(Q (N, 6)) -> (N,) bool``
    rng : np.random.Generator
    batch : int
        Draws per refill.
    patience : int
        Empty refills in a row before a range is retired.
    """

    def __init__(self, ranges, is_valid_many, rng: np.random.Generator, batch: int = 16,
                 patience: int = 4):
        self.ranges = tuple(ranges)
        self._valid_many = is_valid_many
        self._rng = rng
        self._batch = int(batch)
        self._patience = int(patience)
        n = len(self.ranges)
        self._queues = [deque() for _ in range(n)]
        self._alive = [True] * n
        self._empty = [0] * n
        self._turn = 0
        self._drawn: list[np.ndarray] = []
        self._reference = np.concatenate(
            [r.at_many(np.linspace(r.s_min, r.s_max, _REFERENCE_POINTS_PER_RANGE))
             for r in self.ranges]) if n else np.zeros((0, 6))
        self._points = self._reference
        self._dirty = False
        self.draws = 0  # configurations drawn (checked) so far

    @property
    def n_alive(self) -> int:
        """Ranges still able to give goals."""
        return sum(self._alive)

    def _refill(self, i: int, n: int) -> int:
        r = self.ranges[i]
        Q = r.sample(self._rng, n) if r.s_max > r.s_min else r.at_many(np.full(n, r.s_min))[:1]
        self.draws += Q.shape[0]
        ok = np.asarray(self._valid_many(Q), dtype=bool).reshape(-1)
        self._queues[i].extend(Q[ok])
        return int(ok.sum())

    def probe(self, n: int) -> list[int]:
        """Draw ``n`` configurations per range, all checked in one batch; retire the
        ranges with none valid. Returns the number of valid draws per range."""
        parts = [r.sample(self._rng, n) if r.s_max > r.s_min else r.at_many([r.s_min])
                 for r in self.ranges]
        if not parts:
            return []
        Q = np.concatenate(parts)
        self.draws += Q.shape[0]
        ok = np.asarray(self._valid_many(Q), dtype=bool).reshape(-1)
        found, a = [], 0
        for i, part in enumerate(parts):
            b = a + part.shape[0]
            self._queues[i].extend(Q[a:b][ok[a:b]])
            found.append(int(ok[a:b].sum()))
            if found[-1] == 0:
                self._alive[i] = False
            a = b
        return found

    def can_draw(self) -> bool:
        return any(self._alive)

    def draw(self) -> np.ndarray | None:
        """The next valid goal (6,), taking ranges in turn; None if none can give one."""
        n = len(self.ranges)
        for _ in range(n):
            i = self._turn
            self._turn = (self._turn + 1) % n
            if not self._alive[i]:
                continue
            if not self._queues[i]:
                if self._refill(i, self._batch) == 0:
                    self._empty[i] += 1
                    if self._empty[i] >= self._patience:
                        self._alive[i] = False
                    continue
                self._empty[i] = 0
            q = self._queues[i].popleft()
            self._drawn.append(q)
            self._dirty = True
            return q
        return None

    def any_goal(self) -> np.ndarray:
        """A goal already drawn (or, before any, a fresh one); for OMPL's fallbacks."""
        if self._drawn:
            return self._drawn[-1]
        q = self.draw()
        if q is None:
            raise RuntimeError("the goal region has no valid configuration")
        return q

    def distance(self, q: np.ndarray) -> float:
        """Joint-space distance from ``q`` to the nearest drawn goal or range point."""
        if self._dirty:
            self._points = np.concatenate([self._reference, np.array(self._drawn)])
            self._dirty = False
        d = self._points - q  # ndarray methods: this runs in OMPL's hot loop
        return math.sqrt((d * d).sum(axis=1).min())

    def materialise(self, per_range: int) -> np.ndarray:
        """(M, 6) goals, up to ``per_range`` per live range, for planners without regions."""
        out = []
        for _ in range(per_range * len(self.ranges)):
            q = self.draw()
            if q is None:
                break
            out.append(q)
        return np.array(out).reshape(-1, 6)
