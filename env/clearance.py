"""The smallest clearance along a path: a certified lower bound, within a tolerance of it.

The clearance is the checker's certified lower bound at each state (``clearance_bounds``:
exact for capsule links; for carved links that of their capsule covers, which contain
them). Along a straight joint motion ``q(s) = q0 + s dq`` a point of a link moves at most
``s * bound`` (the displacement bounds of ``env.fastcheck.element_bounds``, which hold for
any shape inside the bounding capsules the checker names), so the clearance, a minimum of
link-scene and link-link distances, changes at most ``L = max(bound)`` per unit of s; a
lower bound at each state keeps what follows a lower bound. Between two
states of clearance ``d_a`` and ``d_b``, ``h`` apart in s, it is therefore at least
``(d_a + d_b - L h) / 2``. Intervals are halved, lowest bound first, until the lowest bound
is within ``CLEARANCE_TOL_M`` of the least clearance evaluated.
"""

from __future__ import annotations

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
        link shapes, without its ``clearance_m``) is what is bounded, through its
        ``clearance_bounds``: exact for capsule links, the covers' clearance for carved
        links (at most the covers' excess, twice it between links, below the links')
    resolution : float, radians, largest joint step between the first evaluated states
    tol_m : float, metres, > 0: the bound is within this of the least clearance evaluated
        (FCL's mesh distances are only as exact as FCL: see ``env.collision``)

    Returns
    -------
    float >= 0, metres; 0 when the arm touches something somewhere on the path

    Raises
    ------
    ValueError
        for a bad path, or a checker with no certified clearance (the FCL and naive
        back-ends: FCL's distances may overestimate)
    """
    from tentacle.env import fastcheck as fc

    Q = np.asarray(Q, dtype=float)
    if Q.ndim != 2 or Q.shape[1] != 6 or len(Q) < 1:
        raise ValueError(f"Q must have shape (N, 6) with N >= 1, got {Q.shape}")
    if not np.all(np.isfinite(Q)):
        raise ValueError("Q must be finite")
    if not (tol_m > 0.0 and np.isfinite(tol_m)):
        raise ValueError(f"tol_m must be a positive distance in metres, got {tol_m!r}")
    dQ = Q[1:] - Q[:-1]
    # the first intervals: the samples of ``resolution`` on every edge
    fr = [motion_fractions(Q[m], Q[m + 1], resolution) for m in range(len(dQ))]
    first = (np.concatenate([Q[m] + f[:, None] * dQ[m] for m, f in enumerate(fr)]) if fr
             else Q)
    source = checker.clearance_bounds(first)
    if source is None:
        raise ValueError(f"the {checker.backend!r} back-end with {checker.model!r} links has no "
                         "certified clearance (FCL's distances may overestimate)")
    d, segments, radii = source
    if len(Q) == 1:
        return max(float(d[0]), 0.0)

    def lower(X):
        return checker.clearance_bounds(X)[0]

    arm_f = fc.pack_arm(checker.arm.lengths_array, checker.arm.limits_array, segments, radii,
                        checker.scene.T_world_base, 0.0, 0)
    bounds = np.empty(fc.N_LINKS + fc.N_PAIRS)
    L = np.empty(len(dQ))  # clearance change per unit of s, per edge
    for m, dq in enumerate(dQ):
        fc.element_bounds(dq, arm_f, bounds)
        L[m] = bounds.max()
    edge = np.concatenate([np.full(len(f) - 1, m) for m, f in enumerate(fr)])
    a = np.concatenate([f[:-1] for f in fr])
    b = np.concatenate([f[1:] for f in fr])
    best = float(d.min())
    if best <= 0.0:  # a state touches: the least clearance is 0, exactly
        return 0.0
    starts = np.concatenate([[0], np.cumsum([len(f) for f in fr])])
    ia = np.concatenate([np.arange(starts[m], starts[m + 1] - 1) for m in range(len(fr))])
    da, db = d[ia], d[ia + 1]
    spent = 0
    while True:
        lb = 0.5 * (da + db - L[edge] * (b - a))
        low = lb < best - tol_m
        if not low.any():
            break
        if spent >= MAX_CLEARANCE_EVALUATIONS:
            log.warning("path_clearance: stopped after %d evaluations, bound %.3g m from %.3g m",
                        spent, lb.min(), best)
            break
        e, lo, hi = edge[low], a[low], b[low]
        c = 0.5 * (lo + hi)
        dc = lower(Q[e] + c[:, None] * dQ[e])
        spent += len(c)
        best = min(best, float(dc.min()))
        if best <= 0.0:
            return 0.0
        keep = ~low
        edge = np.concatenate([edge[keep], e, e])
        a = np.concatenate([a[keep], lo, c])
        b = np.concatenate([b[keep], c, hi])
        da, db = (np.concatenate([da[keep], da[low], dc]),
                  np.concatenate([db[keep], dc, db[low]]))
    return max(min(float(lb.min()), best), 0.0)
