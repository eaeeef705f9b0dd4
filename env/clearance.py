"""The smallest clearance along a path: a certified lower bound, within a tolerance of it.

Along a straight joint motion ``q(s) = q0 + s dq`` a point of a link moves at most
``s * bound`` (the displacement bounds of ``env.fastcheck.element_bounds``, which hold for
any shape inside the link's bounding capsule), so the clearance, a minimum of link-scene
and link-link distances, changes at most ``L = max(bound)`` per unit of s. Between two
states of clearance ``d_a`` and ``d_b``, ``h`` apart in s, it is therefore at least
``(d_a + d_b - L h) / 2``. Intervals are halved, lowest bound first, until the lowest bound
is within ``CLEARANCE_TOL_M`` of the least clearance evaluated.
"""

from __future__ import annotations

import heapq
import logging

import numpy as np

from tentacle.core.motion import motion_fractions
from tentacle.env.tolerances import CLEARANCE_TOL_M

log = logging.getLogger(__name__)

#: Clearance evaluations one call may spend; past them the bound reached so far is returned
#: (still a certified lower bound, only looser than the tolerance).
MAX_CLEARANCE_EVALUATIONS = 200_000


def path_clearance(Q, checker, resolution: float = 0.02, tol_m: float = CLEARANCE_TOL_M) -> float:
    """Certified lower bound (m) of the smallest clearance of the arm along path ``Q``.

    Parameters
    ----------
    Q : (N, 6) float, radians, N >= 1; the path is straight in joint space between rows
    checker : env.CollisionChecker of the path's scene and arm; its ``clearance`` (the true
        link shapes, without its ``clearance_m``) is what is bounded
    resolution : float, radians, largest joint step between the first evaluated states
    tol_m : float, metres, > 0: the bound is within this of the least clearance evaluated
        (FCL's mesh distances are only as exact as FCL: see ``env.collision``)

    Returns
    -------
    float >= 0, metres; 0 when the arm touches something somewhere on the path
    """
    from tentacle.env import fastcheck as fc

    Q = np.asarray(Q, dtype=float)
    if Q.ndim != 2 or Q.shape[1] != 6 or len(Q) < 1:
        raise ValueError(f"Q must have shape (N, 6) with N >= 1, got {Q.shape}")
    if not np.all(np.isfinite(Q)):
        raise ValueError("Q must be finite")
    if not (tol_m > 0.0 and np.isfinite(tol_m)):
        raise ValueError(f"tol_m must be a positive distance in metres, got {tol_m!r}")
    links = checker.links
    arm_f = fc.pack_arm(checker.arm.lengths_array, checker.arm.limits_array, links.segments,
                        links.radii, checker.scene.T_world_base, 0.0, 0)
    bounds = np.empty(fc.N_LINKS + fc.N_PAIRS)
    heap = []  # (lower bound, edge, s_a, s_b, d_a, d_b)
    best = checker.clearance(Q[0])
    lipschitz = []
    for m in range(len(Q) - 1):
        dq = Q[m + 1] - Q[m]
        fc.element_bounds(dq, arm_f, bounds)
        L = float(bounds.max())
        lipschitz.append(L)
        s = motion_fractions(Q[m], Q[m + 1], resolution)
        d = np.array([checker.clearance(Q[m] + t * dq) for t in s])
        best = min(best, float(d.min()))
        for i in range(len(s) - 1):
            h = s[i + 1] - s[i]
            heap.append((0.5 * (d[i] + d[i + 1] - L * h), m, s[i], s[i + 1], d[i], d[i + 1]))
    if not heap or best <= 0.0:  # a state touches: the least clearance is 0, exactly
        return max(best, 0.0)
    heapq.heapify(heap)
    spent = 0
    while heap[0][0] < best - tol_m and spent < MAX_CLEARANCE_EVALUATIONS:
        _, m, a, b, da, db = heapq.heappop(heap)
        c = 0.5 * (a + b)
        dc = checker.clearance(Q[m] + c * (Q[m + 1] - Q[m]))
        spent += 1
        best = min(best, dc)
        if best <= 0.0:
            return 0.0
        L = lipschitz[m]
        heapq.heappush(heap, (0.5 * (da + dc - L * (c - a)), m, a, c, da, dc))
        heapq.heappush(heap, (0.5 * (dc + db - L * (b - c)), m, c, b, dc, db))
    if spent >= MAX_CLEARANCE_EVALUATIONS:
        log.warning("path_clearance: stopped after %d evaluations, bound %.3g m from %.3g m",
                    spent, heap[0][0], best)
    return max(min(heap[0][0], best), 0.0)
