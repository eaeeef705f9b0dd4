"""Witness paths: a collision-free joint path certifying that a (start, target) problem is solvable.

``find_witness`` is the generator's own offline planner, a plain bidirectional RRT-Connect
over the checker (no OMPL, so it is independent of every planner the benchmarks time), and
``witness_error`` is the re-check (``env.path_is_free``) that a stored witness must pass
(issue 12, item 3), made by :func:`check_witnesses` with the caller's checker.
"""

from __future__ import annotations

import logging
import math
import time

import numpy as np

from tentacle.env.tolerances import WITNESS_POSE_TOL, WITNESS_RESOLUTION_RAD, WITNESS_START_TOL_RAD

log = logging.getLogger(__name__)

#: Largest joint step (radians) between two nodes of a tree.
STEP_RAD = 0.35
#: Largest joint move (radians) of one random extension (RRT-Connect's range).
REACH_RAD = 1.0
#: Edge-check resolution of the RRT itself; the result is re-checked at WITNESS_RESOLUTION_RAD.
_EDGE_RESOLUTION_RAD = 0.02
#: Random shortcuts tried on a found path (fewer waypoints in the scene file).
_SHORTCUTS = 60


class _Tree:
    """Nodes (N, 6) with parent indices, grown in place."""

    def __init__(self, roots: np.ndarray):
        roots = np.atleast_2d(roots)
        self.Q = np.zeros((max(256, 2 * len(roots)), 6))
        self.Q[: len(roots)] = roots
        self.parent = np.full(len(self.Q), -1, dtype=np.int64)
        self.n = len(roots)

    def nearest(self, q) -> int:
        return int(np.argmin(np.max(np.abs(self.Q[: self.n] - q), axis=1)))

    def add(self, q, parent: int) -> int:
        if self.n == len(self.Q):
            self.Q = np.vstack([self.Q, np.zeros_like(self.Q)])
            self.parent = np.concatenate([self.parent, np.full(len(self.parent), -1)])
        self.Q[self.n], self.parent[self.n] = q, parent
        self.n += 1
        return self.n - 1

    def branch(self, i: int) -> list[np.ndarray]:
        """States from node ``i`` back to its root."""
        out = []
        while i >= 0:
            out.append(self.Q[i].copy())
            i = int(self.parent[i])
        return out


def _extend(tree: _Tree, q, checker, connect: bool) -> tuple[int, bool]:
    """Grow ``tree`` towards ``q``: one step of at most ``REACH_RAD``, or, when ``connect``,
    as far as the straight motion stays valid. The motion's states are checked in one
    batch; nodes are added every ``STEP_RAD`` along its valid part.

    Returns the last node added (-1 if none) and whether ``q`` itself was reached.
    """
    i = tree.nearest(q)
    q0 = tree.Q[i]
    d = q - q0
    span = float(np.max(np.abs(d)))
    if span == 0.0:
        return -1, True
    end = 1.0 if connect else min(1.0, REACH_RAD / span)
    n = max(1, int(math.ceil(end * span / _EDGE_RESOLUTION_RAD)))
    fr = end * np.arange(1, n + 1) / n
    good = _valid_prefix(checker, q0 + fr[:, None] * d)
    if good == 0:
        return -1, False
    f_last = fr[good - 1]
    reached = good == n and end == 1.0
    k = max(1, int(math.ceil(f_last * span / STEP_RAD)))
    F = np.concatenate([[0.0], f_last * np.arange(1, k + 1) / k])
    nodes = q0 + F[:, None] * d
    if reached:
        nodes[-1] = q
    # The checker's own motion check has the last word on every new edge (a compiled
    # checker certifies whole edges, which is stricter than the sampled states above).
    s = checker.check_motions(nodes[:-1], nodes[1:], _EDGE_RESOLUTION_RAD)
    bad = np.flatnonzero(~np.isnan(s))
    n_ok = k if len(bad) == 0 else int(bad[0])
    reached = reached and n_ok == k
    last = -1
    parent = i
    for q_new in nodes[1:n_ok + 1]:
        parent = last = tree.add(q_new, parent)
    return last, reached


def _valid_prefix(checker, Q: np.ndarray) -> int:
    """Number of leading valid states of ``Q`` (N, 6), checked in growing batches so that
    the states beyond the first collision are rarely checked."""
    start, size = 0, 4
    while start < len(Q):
        ok = checker.is_valid_many(Q[start:start + size])
        bad = np.flatnonzero(~ok)
        if len(bad):
            return start + int(bad[0])
        start += size
        size *= 2
    return len(Q)


def _shortcut(Q: np.ndarray, checker, rng) -> np.ndarray:
    path = list(Q)
    for _ in range(_SHORTCUTS):
        if len(path) <= 2:
            break
        i, j = sorted(rng.choice(len(path), 2, replace=False))
        if j - i < 2:
            continue
        if checker.check_motion(path[i], path[j], _EDGE_RESOLUTION_RAD) is None:
            path = path[: i + 1] + path[j:]
    return np.array(path)


def find_witness(checker, start, goals, rng: np.random.Generator,
                 time_limit_s: float = 10.0) -> np.ndarray | None:
    """A collision-free joint path from ``start`` to one of ``goals``, or None in the budget.

    Parameters
    ----------
    checker : env.CollisionChecker of the scene
    start : (6,) float, radians, a valid configuration
    goals : (K, 6) float, radians, valid goal configurations (the tree of the goal side
        is rooted at all of them)
    rng : numpy Generator
    time_limit_s : float, seconds of wall time

    Returns
    -------
    (M, 6) float, radians, ``start`` first and a goal last, re-checked at
    :data:`WITNESS_RESOLUTION_RAD`; or None when no path was found in time.
    """
    start = np.asarray(start, float)
    goals = np.atleast_2d(np.asarray(goals, float))
    lim = checker.arm.limits_array
    a, b = _Tree(start), _Tree(goals)
    a_is_start = True
    t_end = time.perf_counter() + time_limit_s
    path = None
    for q0 in goals:  # the straight motion first: it often works from a clear start
        if checker.check_motion(start, q0, _EDGE_RESOLUTION_RAD) is None:
            path = np.array([start, q0])
            break
    while path is None and time.perf_counter() < t_end:
        q_rand = rng.uniform(-lim, lim)
        i, _ = _extend(a, q_rand, checker, connect=False)
        if i >= 0:
            j, reached = _extend(b, a.Q[i], checker, connect=True)
            if reached:
                first, second = (a, b) if a_is_start else (b, a)
                ia, ib = (i, j) if a_is_start else (j, i)
                path = np.array(first.branch(ia)[::-1] + second.branch(ib)[1:])
                break
        a, b, a_is_start = b, a, not a_is_start
    if path is None:
        return None
    path = _shortcut(path, checker, rng)
    bad = first_invalid_state(checker, path, WITNESS_RESOLUTION_RAD)
    if bad is not None:  # a state slipped between the RRT's edge checks: not a witness
        log.info("witness candidate failed the re-check at state %d", bad)
        return None
    return path


def first_invalid_state(checker, path, resolution_rad: float) -> int | None:
    """Index of the first state of ``path`` (M, 6) that is invalid or ends an invalid motion
    (:func:`env.paths.check_path`: certified where the checker certifies)."""
    from tentacle.env.paths import check_path

    path = np.atleast_2d(np.asarray(path, float))
    if not checker.is_valid(path[0]):
        return 0
    verdict = check_path(path, checker, resolution_rad)
    if verdict.free:
        return None
    return verdict.index if verdict.fraction is None else verdict.index + 1


def witness_error(checker, scene, target_name: str, path) -> str | None:
    """Why ``path`` is not a witness of ``target_name`` in ``scene``, or None if it is.

    A witness starts at the scene's start, ends at a configuration whose tool pose is the
    target's (position and direction, level 5) and is valid when re-checked
    (``env.path_is_free``).
    """
    arm = checker.arm
    path = np.atleast_2d(np.asarray(path, float))
    if math.dist(path[0], scene.start_array) > WITNESS_START_TOL_RAD:
        return "state 0 is not the scene's start"
    p_base, d_base = scene.target_in_base(target_name)
    p, d = arm.fk(path[-1])
    d_base = d_base / np.linalg.norm(d_base)
    if np.linalg.norm(p - p_base) > WITNESS_POSE_TOL or np.linalg.norm(d - d_base) > WITNESS_POSE_TOL:
        return (f"state {len(path) - 1} (the last) does not reach the target: tool tip "
                f"{1000 * np.linalg.norm(p - p_base):.3g} mm off")
    bad = first_invalid_state(checker, path, WITNESS_RESOLUTION_RAD)
    if bad is None:
        return None
    q = path[bad]
    if not checker.within_limits(q[None])[0]:
        return f"state {bad} is outside the joint limits"
    what = "collides" if not checker.is_valid(q) else f"is reached by a colliding motion from state {bad - 1}"
    return f"state {bad} {what}"


def check_witnesses(scene, checker, source: str = "") -> None:
    """Certify the witnesses of ``scene``'s targets with the caller's ``checker`` (its arm is
    the arm the witnesses must hold for). Raise SceneError naming the target and the first
    bad state of any invalid one; targets without a witness are not checked.

    ``Scene.load`` does not call this: loading reads data, checking needs a collision model.
    """
    from tentacle.env.errors import SceneError

    where = f"{source}: " if source else ""
    for t in scene.targets:
        if t.witness is None:
            continue
        err = witness_error(checker, scene, t.name, t.witness_array)
        if err is not None:
            raise SceneError(f"{where}target '{t.name}': witness {err}")
