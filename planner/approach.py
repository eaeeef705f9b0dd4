"""Approach moves: the last part of a path enters the target along the tool axis (issue 23).

Every pose on the target's line ``p - t d`` (t from 0 to ``approach_m``, the direction d
held) has its exact IK ranges (paper III-C), so a whole approach is traced in closed form:
start at a configuration reaching the target, keep its branch and move its range point
continuously (joint 4 stays where it was along L, clipped into the range), sample the line
until the joint-space polyline keeps the tip within :data:`LINE_TOL_M` of the line and the
direction within :data:`ANGLE_TOL_RAD` of d (checked by FK of a dense interpolation), and
certify every step with the checker's motion check. The end of a valid trace outside the
target is a stand-off: the sampling planner only has to reach it.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import numpy as np

log = logging.getLogger(__name__)

#: What an approach guarantees, by FK of its dense path: the tool tip within this distance
#: (metres) of the target's line, and the direction within this angle (radians) of d.
LINE_TOL_M = 0.5e-3
ANGLE_TOL_RAD = math.radians(0.5)
#: The trace refines to this share of the guarantees, so that a denser check than its own
#: (the tests', a viewer's) still finds the path inside them.
_TRACE_SHARE = 0.8
#: Spacing (metres) of the first samples along the line, before refinement (the default
#: 30 mm and its halvings down to 5 mm fall on this grid).
COARSE_STEP_M = 0.0025
#: Interpolated configurations per segment whose FK is checked against the line.
CHECK_FRACTIONS = np.linspace(0.0, 1.0, 17)[1:-1]
#: A segment shorter than this along the line (metres) that still leaves the line is a
#: jump of the IK solution (its range vanished or split): the trace ends before it.
MIN_STEP_M = 2e-5
#: Relative places in each range where traces start: the middle first, the others only
#: when no middle reaches the full length (``find_approaches``). On the first targets of 10
#: development scenes each of shelf, cavity and clutter at 0.1 s, offering the middles alone
#: solved as many (10, 4, 10 against 10, 3, 10) in less time (median solve 17.6, 102, 3.2 ms
#: against 19.1, 103, 4.5, under load).
SEED_FRACTIONS = (0.5, 0.2, 0.8)

#: ``Approach.status`` values.
FULL, SHORTENED, NO_APPROACH = "full", "shortened", "no_approach"


@dataclass(frozen=True, eq=False)
class Trace:
    """One traced approach.

    Attributes
    ----------
    path : (K, 6) float, radians
        Stand-off first, the configuration reaching the target last.
    t : (K,) float, metres
        Distance back along the line of each state (decreasing to 0).
    length_m : float, metres
        The approach's length (``t[0]``).
    range_index : int
        The IK range at the target it started from.
    seed_fraction : float
        Its relative place in that range.
    """

    path: np.ndarray
    t: np.ndarray
    length_m: float
    range_index: int
    seed_fraction: float

    @property
    def standoff(self) -> np.ndarray:
        return self.path[0]


@dataclass(frozen=True, eq=False)
class Approach:
    """What the ``approach`` strategy found, recorded on the plan result.

    Attributes
    ----------
    status : str
        ``"full"`` (``requested_m`` reached), ``"shortened"`` (a halved length reached) or
        ``"no_approach"`` (none down to ``min_m``: the goals fell back to ``fallback``).
    reason : str
        One line saying why it is not full ("" when it is).
    requested_m, min_m : float, metres
        ``PlanSettings.approach_m`` and ``approach_min_m``.
    length_m : float, metres
        The length of the offered approaches (0 when none).
    fallback : str or None
        The strategy whose goals were offered instead (``"all-ranges"``) or None.
    traces : tuple of Trace
        The approaches offered (their stand-offs are the goal states, in the same order).
    start_index : int or None
        Index in the returned path of the state where the approach begins (the stand-off);
        None unless the plan is solved with an approach.
    """

    status: str
    reason: str
    requested_m: float
    min_m: float
    length_m: float
    fallback: str | None
    traces: tuple = ()
    start_index: int | None = None


# ---------------------------------------------------------------------------------------
# The line and its check
# ---------------------------------------------------------------------------------------


def line_errors(arm, Q, position, direction) -> tuple[np.ndarray, np.ndarray]:
    """Distance (metres) of each tip of ``Q`` (N, 6) from the line through ``position``
    along ``direction`` (3,) unit, and the angle (radians) of its direction from ``direction``."""
    P, D = arm.fk(np.asarray(Q, dtype=float).reshape(-1, 6))
    v = P - position
    off = v - (v @ direction)[:, None] * direction[None, :]
    cross = np.linalg.norm(np.cross(D, direction), axis=1)
    return np.linalg.norm(off, axis=1), np.arctan2(cross, D @ direction)


def _segments_ok(arm, Q0, Q1, position, direction) -> np.ndarray:
    """(M,) bool: the straight joint motions ``Q0 -> Q1`` (M, 6) keep the tip on the line."""
    if len(Q0) == 0:
        return np.zeros(0, dtype=bool)
    f = CHECK_FRACTIONS[None, :, None]
    Q = (Q0[:, None, :] + (Q1 - Q0)[:, None, :] * f).reshape(-1, 6)
    dist, ang = line_errors(arm, Q, position, direction)
    n = len(CHECK_FRACTIONS)
    return ((dist.reshape(-1, n).max(axis=1) <= _TRACE_SHARE * LINE_TOL_M)
            & (ang.reshape(-1, n).max(axis=1) <= _TRACE_SHARE * ANGLE_TOL_RAD))


# ---------------------------------------------------------------------------------------
# Tracing solutions back along the line
# ---------------------------------------------------------------------------------------


class _Line:
    """The target's line ``p - t d`` in the base frame and the IK of its poses, once per t.

    A trace is a branch and joint 4's place along L at the target, ``s0``: the line L of
    every pose on the line is the same line of the base plane, its foot moving by
    ``t |d_xy|`` along h, so joint 4 held still is ``s(t) = s0 + l3_sign t |d_xy|``, clipped
    into the branch's range at t (the nearest range when the branch has several).
    """

    def __init__(self, arm, position, direction):
        from tentacle.ik.solve import kernel_params

        self.arm, self.p, self.d = arm, np.asarray(position, float), np.asarray(direction, float)
        self.L, self.M, self.scale = kernel_params(arm)
        self.d_xy = math.hypot(float(self.d[0]), float(self.d[1]))
        self._ik: dict[float, object] = {}

    def point(self, t: float) -> np.ndarray:
        return self.p - t * self.d

    def solve(self, T) -> None:
        """The IK of the poses at distances ``T`` (metres), in one batched call."""
        from tentacle import ik

        todo = [t for t in np.asarray(T, float).tolist() if t not in self._ik]
        if todo:
            P = self.p[None, :] - np.asarray(todo)[:, None] * self.d[None, :]
            # errstate: ik.solve_many scales its unused (uninitialised) range rows too, which
            # warns when they hold NaN; the rows it returns are unaffected
            with np.errstate(invalid="ignore"):
                res = ik.solve_many(self.arm, P, np.tile(self.d, (len(todo), 1)), degrade_to=5)
            self._ik.update(zip(todo, res))

    def configs(self, t: float, branches: np.ndarray, s0: np.ndarray) -> np.ndarray:
        """(n, 6) configurations of traces (``branches`` (n, 3), ``s0`` (n,) metres) at
        distance t; NaN rows where the pose has no range of the trace's branch."""
        return self.configs_many(np.array([t]), branches, s0)[:, 0]

    def configs_many(self, T: np.ndarray, branches: np.ndarray, s0: np.ndarray) -> np.ndarray:
        """(n, m, 6): :meth:`configs` at each distance of ``T`` (m,), the range choice of
        every (trace, distance) pair made in one pass and each (distance, range) pair's
        configurations in one kernel call."""
        from tentacle.ik import kernel

        T = np.asarray(T, dtype=float)
        self.solve(T)
        tables = [self._ik[t].range_table for t in T.tolist()]
        n, m = len(s0), len(T)
        out = np.full((n, m, 6), np.nan)
        R = max((tb.shape[0] for tb in tables), default=0)
        if R == 0:
            return out
        table = np.full((m, R, 5), np.nan)
        for j, tb in enumerate(tables):
            table[j, : tb.shape[0]] = tb
        s = s0[:, None] + branches[:, 0:1] * T[None, :] * self.d_xy  # (n, m)
        same = np.all(branches[:, None, None, :] == table[None, :, :, :3], axis=3)  # (n, m, R)
        clipped = np.clip(s[:, :, None], table[None, :, :, 3], table[None, :, :, 4])
        gap = np.where(same, np.abs(clipped - s[:, :, None]), np.inf)
        pick = np.argmin(gap, axis=2)  # (n, m)
        has = np.isfinite(np.take_along_axis(gap, pick[:, :, None], axis=2)[:, :, 0])
        S_all = np.take_along_axis(clipped, pick[:, :, None], axis=2)[:, :, 0]
        rows_i, cols_j = np.nonzero(has)
        keys = cols_j * R + pick[rows_i, cols_j]
        order = np.argsort(keys, kind="stable")
        bounds = np.flatnonzero(np.diff(keys[order])) + 1
        for grp in np.split(order, bounds):
            if grp.size == 0:
                continue
            j, k = int(cols_j[grp[0]]), int(pick[rows_i[grp[0]], cols_j[grp[0]]])
            r = table[j, k]
            p_n = self.point(float(T[j])) / self.scale
            S = np.ascontiguousarray(S_all[rows_i[grp], j] / self.scale)
            Q = np.empty((len(grp), 6))
            kernel.q_at_many(self.L, self.M, p_n[0], p_n[1], p_n[2], self.d[0], self.d[1], self.d[2],
                             float(r[0]), float(r[1]), float(r[2]), S, Q)
            out[rows_i[grp], j] = Q
        return out


def _refined(line: _Line, branch, s0, t0: float, q0, t1: float, q1, out: list) -> bool:
    """Append states after (t0, q0) up to (t1, q1), halving the step until every segment
    keeps the tip on the line; False (what was appended is valid) when the solution jumps."""
    seg = _segments_ok(line.arm, q0[None], q1[None], line.p, line.d)[0]
    if seg:
        out.append((t1, q1))
        return True
    if abs(t1 - t0) < MIN_STEP_M:
        return False
    tm = 0.5 * (t0 + t1)
    qm = line.configs(tm, branch[None], np.array([s0]))[0]
    if np.isnan(qm[0]):
        return False
    return (_refined(line, branch, s0, t0, q0, tm, qm, out)
            and _refined(line, branch, s0, tm, qm, t1, q1, out))


def _grid(approach_m: float, lengths: tuple) -> np.ndarray:
    n = max(1, int(math.ceil(approach_m / COARSE_STEP_M - 1e-9)))
    return np.unique(np.concatenate([np.linspace(0.0, approach_m, n + 1), lengths]))


def trace_all(line: _Line, branches: np.ndarray, s0: np.ndarray, grid: np.ndarray) -> list:
    """Trace solutions (``branches`` (n, 3), joint 4 at ``s0`` (n,) metres at the target)
    back along the line over ``grid`` (increasing distances from 0, metres).

    Returns
    -------
    list of (T (K,) metres increasing from 0, Q (K, 6) radians), one per trace; a trace stops
    where its branch has no solution or the solution jumps (the line check fails at
    :data:`MIN_STEP_M`), so ``T[-1]`` may fall short of ``grid[-1]``.
    """
    line.solve(grid)
    n, m = len(s0), len(grid)
    G = line.configs_many(grid, branches, s0)  # (n, m, 6)
    alive = np.cumprod(~np.isnan(G[:, :, 0]), axis=1).astype(bool)
    ok = np.zeros((n, m - 1), dtype=bool)
    both = alive[:, 1:]
    if both.any():
        idx = np.nonzero(both)
        ok[idx] = _segments_ok(line.arm, G[:, :-1][idx], G[:, 1:][idx], line.p, line.d)
    out = []
    for i in range(n):
        states = [(0.0, G[i, 0])]
        for j in range(m - 1):
            if not both[i, j]:
                break
            if ok[i, j]:
                states.append((float(grid[j + 1]), G[i, j + 1]))
            elif not _refined(line, branches[i], float(s0[i]), float(grid[j]), G[i, j],
                              float(grid[j + 1]), G[i, j + 1], states):
                break
        out.append((np.array([s[0] for s in states]), np.array([s[1] for s in states])))
    return out


def _valid_extents(traces: list, checker, resolution_rad: float) -> list[float]:
    """Per trace, the largest t such that every motion from the target out to it is valid
    (the checker's motion check, all traces in one batch)."""
    segs = [(Q[:-1], Q[1:]) for _, Q in traces]
    counts = [len(a) for a, _ in segs]
    if sum(counts) == 0:
        return [0.0] * len(traces)
    s = np.asarray(checker.check_motions(np.concatenate([a for a, _ in segs]),
                                         np.concatenate([b for _, b in segs]), resolution_rad), float)
    out, a = [], 0
    for (T, _), c in zip(traces, counts):
        bad = np.flatnonzero(~np.isnan(s[a:a + c]))
        out.append(float(T[bad[0]]) if bad.size else float(T[-1]))
        a += c
    return out


def lengths_to_try(approach_m: float, min_m: float) -> tuple:
    """``approach_m``, halved while not below ``min_m``, then ``min_m`` itself (metres)."""
    out = [approach_m]
    while out[-1] / 2.0 >= min_m * (1 - 1e-12):
        out.append(out[-1] / 2.0)
    if out[-1] > min_m * (1 + 1e-12):
        out.append(min_m)
    return tuple(out)


# ---------------------------------------------------------------------------------------
# All traces of a target
# ---------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class Attempt:
    """One trace started at the target: its seed, states and how far out it is valid."""

    range_index: int
    seed_fraction: float
    q: np.ndarray
    T: np.ndarray
    Q: np.ndarray
    extent_m: float
    reason: str | None


def find_approaches(ik_result, arm, checker, approach_m: float, min_m: float,
                    resolution_rad: float) -> tuple[Approach, list]:
    """Trace every range of ``ik_result`` back along its achieved pose's line.

    Traces start at the middle of every range; only when none of them is free over the
    full ``approach_m`` are the other :data:`SEED_FRACTIONS` traced as well (in one more
    batch), so the common case pays for one trace per range.

    Parameters
    ----------
    ik_result : ik.IKResult
    arm : ik.Arm
    checker : env.CollisionChecker (or the same interface)
    approach_m, min_m : float, metres
    resolution_rad : float, radians
        Sampling resolution of checkers that do not certify motions whole.

    Returns
    -------
    approach : Approach
        The longest length of :func:`lengths_to_try` reached by any trace, and the traces
        reaching it, in the order of their seeds.
    attempts : list of Attempt
        Every trace started, offered or not.
    """
    line = _Line(arm, ik_result.position, ik_result.direction)
    lengths = lengths_to_try(approach_m, min_m)
    grid = _grid(approach_m, lengths)
    # the middle of every range first; the other seeds only when no middle goes the full length
    attempts = _attempts(ik_result, line, grid, checker, resolution_rad, SEED_FRACTIONS[:1])
    found = _best(attempts, lengths, approach_m, min_m)
    if found.status == FULL:
        return found, attempts
    more = _attempts(ik_result, line, grid, checker, resolution_rad, SEED_FRACTIONS[1:])
    if not more:
        return found, attempts
    attempts = sorted(attempts + more, key=lambda a: (a.range_index, SEED_FRACTIONS.index(a.seed_fraction)))
    return _best(attempts, lengths, approach_m, min_m), attempts


def _attempts(ik_result, line: _Line, grid: np.ndarray, checker, resolution_rad: float,
              fractions: tuple) -> list:
    """The traces started at ``fractions`` of every range (only the middle, 0.5, of a
    single-point range), all in one batch: their states and valid extents."""
    seeds, Qs = [], []
    for i, r in enumerate(ik_result.ranges):
        fr = fractions if r.s_max > r.s_min else tuple(f for f in fractions if f == 0.5)
        S = [r.s_min + f * (r.s_max - r.s_min) for f in fr]
        seeds += [(i, f, r.branch, s) for f, s in zip(fr, S)]
        if S:
            Qs.append(r.at_many(S))
    if not seeds:
        return []
    Q0 = np.concatenate(Qs)
    free = np.asarray(checker.is_valid_many(Q0), dtype=bool).reshape(-1)
    live = np.flatnonzero(free)
    traced = trace_all(line, np.array([seeds[k][2] for k in live], dtype=float).reshape(-1, 3),
                       np.array([seeds[k][3] for k in live]), grid)
    extents = _valid_extents(traced, checker, resolution_rad)
    by_seed = dict(zip(live.tolist(), zip(traced, extents)))
    attempts = []
    for k, (i, f, _, _) in enumerate(seeds):
        if k in by_seed:
            (T, Q), e = by_seed[k]
            attempts.append(Attempt(i, f, Q0[k], T, Q, e, None))
        else:
            attempts.append(Attempt(i, f, Q0[k], np.zeros(1), Q0[k][None], 0.0,
                                    "target configuration in collision"))
    return attempts


def _cut(a: Attempt, length_m: float) -> Trace:
    k = int(np.searchsorted(a.T, length_m - 1e-12))
    T, Q = a.T[: k + 1], a.Q[: k + 1]
    return Trace(Q[::-1].copy(), T[::-1].copy(), float(T[-1]), a.range_index, a.seed_fraction)


def _best(attempts: list, lengths: tuple, approach_m: float, min_m: float) -> Approach:
    for L in lengths:
        ok = [a for a in attempts if a.reason is None and a.extent_m >= L - 1e-12]
        if ok:
            traces = tuple(_cut(a, L) for a in ok)
            if L == approach_m:
                return Approach(FULL, "", approach_m, min_m, L, None, traces)
            return Approach(SHORTENED, f"the {approach_m:g} m approach is blocked; shortened to {L:g} m",
                            approach_m, min_m, L, None, traces)
    longest = max((a.extent_m for a in attempts), default=0.0)
    return Approach(NO_APPROACH,
                    f"no approach of {min_m:g} m or more is free (longest {longest * 1e3:.1f} mm "
                    f"over {len(attempts)} traces); goals fall back to all-ranges",
                    approach_m, min_m, 0.0, "all-ranges")


def candidate_q(a: Attempt, length_m: float) -> np.ndarray:
    """The configuration listed for a trace: its stand-off at ``length_m`` when it reaches
    that far, else its configuration at the target."""
    if reason_of(a, length_m) is None:
        return a.Q[int(np.searchsorted(a.T, length_m - 1e-12))]
    return a.q


def reason_of(a: Attempt, length_m: float) -> str | None:
    """Why a trace was not offered at ``length_m`` (None when it was)."""
    if a.reason is not None:
        return a.reason
    if a.extent_m >= length_m - 1e-12 and length_m > 0:
        return None
    return f"approach blocked or ended after {a.extent_m * 1e3:.1f} mm"


# ---------------------------------------------------------------------------------------
# The planned path: OMPL's path to a stand-off, then its approach
# ---------------------------------------------------------------------------------------


def attach(approach: Approach | None, raw, path, atol: float = 1e-7):
    """``raw`` and ``path`` (ending at a stand-off) with that stand-off's approach appended.

    Unchanged when there is no approach, or the path ends at no stand-off (then the re-check
    that follows rejects it: it does not reach the target).
    """
    if approach is None or not approach.traces or path is None:
        return raw, path
    return _append(approach, raw, atol), _append(approach, path, atol)


def _append(approach: Approach, Q, atol: float):
    Q = np.asarray(Q, dtype=float)
    S = np.array([tr.standoff for tr in approach.traces])
    k = int(np.argmin(np.max(np.abs(S - Q[-1]), axis=1)))
    if np.max(np.abs(S[k] - Q[-1])) > atol:
        log.warning("planned path ends at no stand-off; no approach appended")
        return Q
    tr = approach.traces[k]
    return np.concatenate([Q[:-1], tr.path])


def finished(approach: Approach | None, path) -> Approach | None:
    """``approach`` with the index in ``path`` (the returned path, after ``attach``) where
    its approach begins; None for the strategies without approaches."""
    import dataclasses

    if approach is None:
        return None
    if path is None or len(path) == 0 or not approach.traces:
        return approach
    Q = np.asarray(path, dtype=float)
    for tr in approach.traces:
        k = len(Q) - len(tr.path)
        if k >= 0 and np.array_equal(Q[k:], tr.path):
            return dataclasses.replace(approach, start_index=k)
    return approach


def plan_keys(approach: Approach | None) -> dict:
    """The optional ``plan.json`` keys of an approach (none for the other strategies)."""
    if approach is None:
        return {}
    return {"approach_start_index": approach.start_index,
            "approach_m": approach.length_m if approach.start_index is not None else None,
            "approach_status": approach.status,
            "approach_reason": approach.reason,
            "approach_fallback": approach.fallback}


# ---------------------------------------------------------------------------------------
# Tours: each leg ends with its approach and the next begins with the retreat
# ---------------------------------------------------------------------------------------


def tour_candidates(ik_result, arm, checker, settings):
    """A tour target's stand-offs: ``(Q (m, 6), branches, midpoint flags (m,), traces)``,
    or None when no approach is free (the tour then offers the target's ranges directly)."""
    found, _ = find_approaches(ik_result, arm, checker, settings.approach_m, settings.approach_min_m,
                               settings.dense_resolution_rad)
    if found.status == NO_APPROACH:
        return None
    traces = found.traces
    Q = np.array([tr.standoff for tr in traces]).reshape(-1, 6)
    branches = tuple(ik_result.ranges[tr.range_index].branch for tr in traces)
    mids = np.array([tr.seed_fraction == 0.5 for tr in traces], dtype=bool)
    return Q, branches, mids, traces


def move_time_s(trace: Trace | None, time_model) -> float:
    """Seconds of one approach (or its retreat) under a tour's time model: one motion, so
    the straight move between its ends (0 for no trace)."""
    if trace is None:
        return 0.0
    return float(time_model.segment_times((trace.path[-1] - trace.path[0])[None, :])[0])


def excursion_costs(cost: np.ndarray, traces: list, time_model) -> np.ndarray:
    """The tour's arc costs (N, N) plus the retreat from each arc's first node and the
    approach into its second (nodes without a trace add nothing)."""
    t = np.array([move_time_s(tr, time_model) for tr in traces])
    return cost + t[:, None] + t[None, :]


def with_excursions(path: np.ndarray, trace_from: Trace | None, trace_to: Trace | None, time_model):
    """A leg between stand-offs, ``path`` (K, 6), with the retreat out of the previous target
    before it and the approach into the next after it; and their seconds (``move_time_s``)."""
    parts = [path]
    if trace_from is not None:
        parts.insert(0, trace_from.path[::-1][:-1])
    if trace_to is not None:
        parts[-1] = parts[-1][:-1]
        parts.append(trace_to.path)
    return np.concatenate(parts), move_time_s(trace_from, time_model) + move_time_s(trace_to, time_model)


def fixed(trace: Trace | None) -> Approach | None:
    """The ``Approach`` of a goal fixed at ``trace``'s stand-off (a tour leg), so ``plan()``
    appends it and re-checks the path into the target; None for no trace."""
    if trace is None:
        return None
    return Approach(FULL, "", trace.length_m, trace.length_m, trace.length_m, None, (trace,))


def to_standoff(result):
    """A plan result whose path ends with an approach, cut at its stand-off (tours append the
    approach themselves, with the retreat that follows it); other results unchanged."""
    import dataclasses

    a = getattr(result, "approach", None)
    if a is None or a.start_index is None:
        return result
    return dataclasses.replace(result, path=result.path[: a.start_index + 1].copy())
