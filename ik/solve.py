"""The analytic all-branch 5-DoF IK with graceful degradation (paper III).

``solve(arm, position, direction)`` returns every solution range of the pose (III-C) or,
when there is none, the degraded pose of III-D (see ``ik.degrade``) with its ranges.
``solve_many`` runs the compiled kernel over a batch in one call.
"""

from __future__ import annotations

import functools
import gc
import logging
import math

import numpy as np

from tentacle.core.frames import angle_between
from tentacle.ik import degrade, kernel
from tentacle.ik.arm import Arm
from tentacle.ik.errors import IKInputError
from tentacle.ik.result import IKResult

# Largest |coordinate| of a target (metres): far beyond any reach, small enough that squared
# distances stay finite (a 1e300 m target would overflow to inf and then NaN).
MAX_POSITION_M = 1e6

log = logging.getLogger(__name__)

_EMPTY_Q = np.zeros((0, 6))


@functools.lru_cache(maxsize=64)
def _params(lengths: tuple, limits: tuple) -> tuple[np.ndarray, np.ndarray, float]:
    """Normalised lengths (so the kernel works with O(1) numbers), limits, scale (m)."""
    scale = max(lengths)
    L = np.array(lengths) / scale
    L.setflags(write=False)
    M = np.array(limits)
    M.setflags(write=False)
    return L, M, scale


def kernel_params(arm: Arm) -> tuple[np.ndarray, np.ndarray, float]:
    """What the compiled kernels take for ``arm``: (L (7,) lengths / scale, M (6,) limits
    in radians, scale in metres), read-only and cached."""
    return _params(arm.lengths, arm.limits)


def _check_pose(position, direction) -> tuple[np.ndarray, np.ndarray]:
    p = np.asarray(position, dtype=float)
    d = np.asarray(direction, dtype=float)
    if p.shape != (3,):
        raise IKInputError(f"position must have shape (3,), got {p.shape}")
    if d.shape != (3,):
        raise IKInputError(f"direction must have shape (3,), got {d.shape}")
    if not np.all(np.isfinite(p)):
        raise IKInputError(f"position must be finite, got {p.tolist()}")
    if np.max(np.abs(p)) > MAX_POSITION_M:
        raise IKInputError(f"position must lie within {MAX_POSITION_M:g} m of the base, got {p.tolist()}")
    if not np.all(np.isfinite(d)):
        raise IKInputError(f"direction must be finite, got {d.tolist()}")
    n = float(np.linalg.norm(d / max(np.max(np.abs(d)), 1e-300)))  # scaled: no overflow at 1e300
    n *= float(np.max(np.abs(d)))
    if not n >= 1e-12:
        raise IKInputError(f"direction must be non-zero, got {d.tolist()}")
    return p, d / n


def _check_batch(positions, directions) -> tuple[np.ndarray, np.ndarray]:
    P = np.asarray(positions, dtype=float)
    D = np.asarray(directions, dtype=float)
    if P.ndim != 2 or P.shape[1] != 3:
        raise IKInputError(f"positions must have shape (N, 3), got {P.shape}")
    if D.shape != P.shape:
        raise IKInputError(f"directions must have shape {P.shape}, got {D.shape}")
    bad = ~(np.all(np.isfinite(P), axis=1) & np.all(np.isfinite(D), axis=1))
    if bad.any():
        raise IKInputError(f"positions/directions must be finite; row {int(np.argmax(bad))} is not")
    far = np.max(np.abs(P), axis=1) > MAX_POSITION_M
    if far.any():
        raise IKInputError(f"positions must lie within {MAX_POSITION_M:g} m of the base; "
                           f"row {int(np.argmax(far))} does not")
    big = np.max(np.abs(D), axis=1)
    n = np.linalg.norm(D / np.where(big > 0, big, 1.0)[:, None], axis=1) * big  # no overflow
    if np.any(n < 1e-12):
        raise IKInputError(f"directions must be non-zero; row {int(np.argmax(n < 1e-12))} is zero")
    return P, D / n[:, None]


def _result(arm: Arm, level: int, rows: np.ndarray, Q: np.ndarray, p_n: np.ndarray,
            d: np.ndarray, p_req: np.ndarray, d_req: np.ndarray) -> IKResult:
    arm_params = _params(arm.lengths, arm.limits)
    scale = arm_params[2]
    table = rows.copy()
    table[:, 3:] *= scale
    if level == 5:  # the requested pose itself
        return IKResult(5, Q, p_req, d_req, 0.0, 0.0, p_req, d_req, table, arm_params)
    p = p_n * scale
    return IKResult(level, Q, p, d, math.dist(p, p_req), angle_between(d, d_req), p_req, d_req, table,
                    arm_params)


_NO_RANGES = np.zeros((0, kernel.RANGE_FIELDS))
_CHUNK = 4096  # poses per kernel call in solve_many (bounds the scratch memory)


def _ranges_of(L, M, p_n, d):
    out = np.empty((kernel.MAX_SOLUTIONS, kernel.RANGE_FIELDS))
    qout = np.empty((kernel.MAX_SOLUTIONS, 6))
    n = kernel.solve_pose(L, M, p_n[0], p_n[1], p_n[2], d[0], d[1], d[2], out, qout, False)
    if n < 0:
        raise RuntimeError(f"more than {kernel.MAX_SOLUTIONS} solution ranges for one pose")
    return out[:n].copy(), qout[:n].copy()


def solve(arm: Arm, position, direction, *, degrade_to: int = 2,
          warm_start: IKResult | None = None, degrade_method: str = "events") -> IKResult:
    """All IK solutions of a 5-DoF pose, degrading gracefully when it is out of reach.

    Parameters
    ----------
    arm : Arm
    position : (3,) float, metres, base frame
        Requested tool-tip position.
    direction : (3,) float, base frame
        Requested end-effector direction (normalised here; must be non-zero).
    degrade_to : int
        Lowest level to degrade to, 2 (default) to 5. When the pose is not reached at
        any allowed level the result has level 0 and no solution (``degrade_to=5`` is a
        plain reachability test).
    warm_start : IKResult, optional
        The previous cycle's result (a control loop): its achieved direction (``"scan"``)
        or its joint-4 place (``"events"``) seeds the level-3 search.
    degrade_method : str
        ``"events"`` (default, exact edges) or ``"scan"`` (the previous search, kept for
        comparison); see ``ik.degrade``.

    Returns
    -------
    IKResult
    """
    if not isinstance(arm, Arm):
        raise IKInputError(f"arm must be an ik.Arm, got {type(arm).__name__}")
    if degrade_to not in (2, 3, 4, 5):
        raise IKInputError(f"degrade_to must be 2, 3, 4 or 5, got {degrade_to!r}")
    if degrade_method not in degrade.METHODS:
        raise IKInputError(
            f"degrade_method must be one of {degrade.METHODS}, got {degrade_method!r}")
    p, d = _check_pose(position, direction)
    L, M, scale = _params(arm.lengths, arm.limits)
    p_n = p / scale
    rows, Q = _ranges_of(L, M, p_n, d)
    if rows.shape[0] > 0:
        return _result(arm, 5, rows, Q, p_n, d, p, d)
    if degrade_to <= 4:
        d4 = degrade.level4(L, M, p_n, d, method=degrade_method)
        if d4 is not None:
            rows, Q = _ranges_of(L, M, p_n, d4)
            if rows.shape[0]:
                return _result(arm, 4, rows, Q, p_n, d4, p, d)
            log.warning("level-4 direction lost its ranges on re-solve; degrading further")
    if degrade_to <= 3:
        warm, s_warm = None, None
        if warm_start is not None and warm_start.level in (3, 4, 5):
            warm = np.asarray(warm_start.direction, dtype=float)
            if warm_start.ranges:
                r0 = warm_start.ranges[0]
                s_warm = 0.5 * (r0.s_min + r0.s_max) / scale
        d3 = degrade.level3(L, M, p_n, d, warm, method=degrade_method, s_warm=s_warm)
        if d3 is not None:
            rows, Q = _ranges_of(L, M, p_n, d3)
            if rows.shape[0]:
                return _result(arm, 3, rows, Q, p_n, d3, p, d)
    if degrade_to > 2:
        # Not reached at any allowed level: level 0, no solution, achieved = requested.
        return IKResult(0, _EMPTY_Q, p, d, 0.0, 0.0, p, d, _NO_RANGES)
    q = degrade.level2(np.array(arm.lengths), M, p)
    pos, dirn = arm.fk(q)
    return IKResult(2, q[None, :], pos, dirn, float(np.linalg.norm(pos - p)),
                    angle_between(dirn, d), p, d, _NO_RANGES)


def solve_many(arm: Arm, positions, directions, *, degrade_to: int = 2) -> list[IKResult]:
    """``solve`` over a batch: (N, 3) positions and directions, one compiled call.

    Poses that are out of reach are degraded one by one (as ``solve`` does).
    """
    if not isinstance(arm, Arm):
        raise IKInputError(f"arm must be an ik.Arm, got {type(arm).__name__}")
    P, D = _check_batch(positions, directions)
    L, M, scale = _params(arm.lengths, arm.limits)
    Pn = np.ascontiguousarray(P / scale)
    D = np.ascontiguousarray(D)
    results = []
    append = results.append
    # Building N result objects (no reference cycles among them) would otherwise trigger
    # the cyclic garbage collector over and over, each pass scanning all of them.
    gc_was_enabled = gc.isenabled()
    gc.disable()
    try:
        _fill(arm, P, D, Pn, L, M, scale, degrade_to, append)
    finally:
        if gc_was_enabled:
            gc.enable()
    return results


def _fill(arm, P, D, Pn, L, M, scale, degrade_to, append) -> None:
    for c0 in range(0, P.shape[0], _CHUNK):
        c1 = min(c0 + _CHUNK, P.shape[0])
        out = np.empty((c1 - c0, kernel.MAX_SOLUTIONS, kernel.RANGE_FIELDS))
        qout = np.empty((c1 - c0, kernel.MAX_SOLUTIONS, 6))
        counts = np.empty(c1 - c0, dtype=np.int64)
        kernel.solve_batch(L, M, Pn[c0:c1], D[c0:c1], out, qout, counts)
        if np.any(counts < 0):
            raise RuntimeError(f"more than {kernel.MAX_SOLUTIONS} solution ranges for one pose")
        with np.errstate(invalid="ignore", over="ignore"):  # rows past a pose's count are
            out[:, : counts.max(initial=0), 3:] *= scale  # scratch (np.empty), never read
        arm_params = (L, M, scale)
        for k, n in enumerate(counts.tolist()):
            i = c0 + k
            p, d = P[i], D[i]
            if n > 0:
                append(IKResult(5, qout[k, :n], p, d, 0.0, 0.0, p, d, out[k, :n], arm_params))
            else:
                append(solve(arm, p, d, degrade_to=degrade_to))
