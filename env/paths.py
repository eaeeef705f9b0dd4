"""Is a joint path free? The one check of a whole path, used by ``plan()``'s re-check, the
witnesses of a scene and the executor's pre-flight alike (issue 21, item 5).

A path is free when every straight motion between two consecutive waypoints stays within
the joint limits and is collision-free. The motions go through
``checker.check_motions``: a checker that certifies edges (the compiled capsule checker,
conservative advancement) proves each motion whole; the others sample it at
``resolution_rad``. :func:`edges_certified` says which a checker does.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from tentacle.env.tolerances import WITNESS_RESOLUTION_RAD

#: How a path is checked: ``"motions"`` (whole edges, certified where the checker
#: certifies) or ``"states"`` (every state of the path densified at the resolution: the
#: previous rule, kept as a baseline).
METHODS = ("motions", "states")
#: Default sampling resolution (radians) where a checker cannot certify an edge.
DEFAULT_RESOLUTION_RAD = WITNESS_RESOLUTION_RAD


def edges_certified(checker) -> bool:
    """Whether ``checker.check_motions`` certifies whole edges (True) or samples them.

    ``checker.certified`` when the checker says so; otherwise the rule of the checkers that
    predate it: the compiled back-end with exact primitives and no mesh pairs certifies.
    """
    certified = getattr(checker, "certified", None)
    if certified is not None:
        return bool(certified)
    return (getattr(checker, "backend", None) == "compiled"
            and getattr(checker, "_exact", None) is not None
            and getattr(checker, "_mesh", None) is None)


def edges_label(checker) -> str:
    """``"certified"`` or ``"sampled"``: how a path's edges checked by ``checker`` were checked."""
    return "certified" if edges_certified(checker) else "sampled"


@dataclass(frozen=True)
class PathCheck:
    """The verdict on a path.

    Attributes
    ----------
    free : bool
    index : int or None
        The first edge ``Q[index] -> Q[index + 1]`` found invalid (``fraction`` along it);
        with ``method="states"`` the edge holding the first invalid dense state; 0 for a
        one-state path that is invalid; None when free.
    fraction : float or None
        Where along edge ``index`` the first invalid (or unproven) point is, in [0, 1];
        None with ``method="states"`` or when free.
    reason : str
        One line when not free ("" when free).
    """

    free: bool
    index: int | None = None
    fraction: float | None = None
    reason: str = ""


def check_path(Q, checker, resolution_rad: float = DEFAULT_RESOLUTION_RAD, *,
               method: str = "motions") -> PathCheck:
    """Check the path ``Q`` (K, 6) radians with ``checker``: every straight motion between
    consecutive waypoints, limits and collisions as the checker's ``check_motions`` decides
    them (a motion is valid when it stays within the joint limits and is collision-free;
    the limits are a box, so a straight motion between two states inside it stays inside).

    Parameters
    ----------
    Q : (K, 6) float, radians, K >= 1 (one state: that state alone)
    checker : env.CollisionChecker, or anything with its ``check_motions`` and
        ``is_valid_many``
    resolution_rad : float, radians, the sampling step where edges are not certified
    method : {"motions", "states"}
        ``"motions"``: each edge whole through ``check_motions`` (certified where the checker
        certifies, :func:`edges_certified`). ``"states"``: every state of
        ``core.motion.densify(Q, resolution_rad)`` through ``is_valid_many`` (the baseline).

    Returns
    -------
    PathCheck
    """
    if method not in METHODS:
        raise ValueError(f"path check method must be one of {METHODS}, got {method!r}")
    if isinstance(resolution_rad, bool) or not isinstance(resolution_rad, (int, float)) \
            or not (resolution_rad > 0 and math.isfinite(resolution_rad)):
        raise ValueError(f"resolution_rad must be a positive finite angle, got {resolution_rad!r}")
    Q = np.atleast_2d(np.asarray(Q, dtype=float))
    if Q.ndim != 2 or Q.shape[1] != 6 or len(Q) == 0:
        raise ValueError(f"Q must have shape (K, 6) with K >= 1, got {Q.shape}")
    if len(Q) == 1:
        ok = bool(np.asarray(checker.is_valid_many(Q), dtype=bool)[0])
        return PathCheck(True) if ok else PathCheck(False, 0, 0.0, "waypoint 0 is not valid")
    if method == "states":
        return _check_states(Q, checker, resolution_rad)
    s = np.asarray(checker.check_motions(Q[:-1], Q[1:], resolution_rad), dtype=float)
    if s.shape != (len(Q) - 1,):
        raise ValueError(f"check_motions must return shape ({len(Q) - 1},), got {s.shape}")
    hit = np.flatnonzero(~np.isnan(s))
    if hit.size == 0:
        return PathCheck(True)
    k = int(hit[0])
    return PathCheck(False, k, float(s[k]), f"the motion from waypoint {k} to {k + 1} is not "
                                            f"valid at {s[k]:.3f} of its length")


def _check_states(Q: np.ndarray, checker, resolution_rad: float) -> PathCheck:
    from tentacle.core.motion import densify, motion_fractions

    ok = np.asarray(checker.is_valid_many(densify(Q, resolution_rad)), dtype=bool)
    if np.all(ok):
        return PathCheck(True)
    i = int(np.flatnonzero(~ok)[0])
    # densify: Q[0], then each edge's samples after its first; the edge of dense state i
    ends = np.cumsum([len(motion_fractions(a, b, resolution_rad)) - 1 for a, b in zip(Q[:-1], Q[1:])])
    k = min(int(np.searchsorted(ends, max(i, 1))), len(Q) - 2)
    return PathCheck(False, k, None, f"a state between waypoints {k} and {k + 1} collides")


def path_is_free(Q, checker, resolution_rad: float = DEFAULT_RESOLUTION_RAD, *,
                 method: str = "motions") -> bool:
    """Whether the path ``Q`` (K, 6) stays within the limits and collision-free between its
    states (:func:`check_path`; certified by default where the checker certifies edges)."""
    return check_path(Q, checker, resolution_rad, method=method).free
