"""The numeric IK baseline: scipy least_squares from random starts, bounded by the limits.

This is what a user without the analytic IK would do; it returns one configuration per
converged start (deduplicated), and is what the benchmarks compare against.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from tentacle.ik.arm import Arm
from tentacle.ik.errors import IKInputError
from tentacle.ik.selfcollision import planar_self_collision_free


@dataclass(frozen=True)
class NumericIKResult:
    """Solutions found by ``solve_numeric``.

    Attributes
    ----------
    solutions : (n, 6) float, radians
        Distinct converged configurations (pose error below ``tol``, within limits,
        free of the planar self-collisions).
    starts : int
        Random starts tried.
    evaluations : int
        Residual evaluations, summed over starts.
    """

    solutions: np.ndarray
    starts: int
    evaluations: int


def _residual(q, arm, p, d, scale):
    pos, dirn = arm.fk(q)
    return np.concatenate([(pos - p) / scale, dirn - d])


def converged_solutions(arm: Arm, p: np.ndarray, d: np.ndarray, starts,
                        tol: float = 1e-9, xtol: float = 1e-15, max_nfev: int | None = 200):
    """Yield ``(q, nfev)`` for each start in ``starts``: ``q`` (clipped to the limits) when
    its bounded least-squares run reaches the pose within ``tol`` (metres / direction
    norm), else None. ``xtol`` also sets ftol and gtol; ``max_nfev`` None is scipy's
    default budget."""
    lim = np.array(arm.limits)
    scale = arm.reach_m
    for x0 in starts:
        sol = least_squares(_residual, x0, bounds=(-lim, lim), args=(arm, p, d, scale),
                            xtol=xtol, ftol=xtol, gtol=xtol, max_nfev=max_nfev)
        q = np.clip(sol.x, -lim, lim)
        pos, dirn = arm.fk(q)
        ok = np.linalg.norm(pos - p) <= tol and np.linalg.norm(dirn - d) <= tol
        yield (q if ok else None), sol.nfev


def solve_numeric(arm: Arm, position, direction, *, rng: np.random.Generator,
                  starts: int = 8, tol: float = 1e-9, stop_at_first: bool = False,
                  q0=None) -> NumericIKResult:
    """Numeric 5-DoF IK from random starts (uniform within the limits).

    Parameters
    ----------
    rng : numpy.random.Generator
        Source of the random starts.
    starts : int
        Number of starts (each a bounded trust-region least-squares run).
    tol : float
        Accept a solution when its position error (m) and direction error are below it.
    stop_at_first : bool
        Stop at the first accepted solution (the planner's ``numeric`` strategy).
    q0 : (6,) float, optional
        Tried first, before the random starts.
    """
    p = np.asarray(position, dtype=float)
    d = np.asarray(direction, dtype=float)
    if p.shape != (3,) or d.shape != (3,) or not (np.all(np.isfinite(p)) and np.all(np.isfinite(d))):
        raise IKInputError("position and direction must be finite (3,) vectors")
    n = np.linalg.norm(d)
    if n < 1e-12:
        raise IKInputError("direction must be non-zero")
    d = d / n
    lim = np.array(arm.limits)
    found: list[np.ndarray] = []
    evals = 0
    inits = [] if q0 is None else [np.clip(np.asarray(q0, dtype=float), -lim, lim)]
    inits += [rng.uniform(-lim, lim) for _ in range(starts)]
    for q, nfev in converged_solutions(arm, p, d, inits, tol):
        evals += nfev
        if q is None or not planar_self_collision_free(arm, q):
            continue
        if all(np.linalg.norm(q - f) > 1e-6 for f in found):
            found.append(q)
            if stop_at_first:
                break
    sols = np.array(found) if found else np.zeros((0, 6))
    return NumericIKResult(sols, len(inits), evals)
