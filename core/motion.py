"""The one rule for sampling a straight joint-space motion: evenly spaced states, no joint
stepping more than a resolution (radians). Checkers, planners, the executor and pictures use it.
"""

from __future__ import annotations

import math

import numpy as np

FRACTION_GUARD = 1e-12
"""Slack on ``span / resolution`` so that an edge of exactly k steps (up to rounding) is not
given a (k + 1)-th."""


def _resolution(resolution_rad) -> float:
    if not (resolution_rad > 0.0 and math.isfinite(resolution_rad)):
        raise ValueError(f"resolution must be a positive angle in radians, got {resolution_rad!r}")
    return float(resolution_rad)


def motion_fractions(q0, q1, resolution_rad: float) -> np.ndarray:
    """Fractions ``s`` in [0, 1] at which the straight motion ``q0 -> q1`` is sampled.

    Evenly spaced so that no joint moves more than ``resolution_rad`` between two of them;
    both ends are included, so there are always at least two.

    Parameters
    ----------
    q0, q1 : (6,) float, radians
    resolution_rad : float, radians, > 0

    Returns
    -------
    (n + 1,) float, from 0 to 1, with n = ceil(max |q1 - q0| / resolution_rad) >= 1
    """
    resolution_rad = _resolution(resolution_rad)
    span = float(np.max(np.abs(np.asarray(q1, float) - np.asarray(q0, float))))
    n = max(1, int(math.ceil(span / resolution_rad - FRACTION_GUARD)))
    return np.arange(n + 1) / n


def densify(Q, resolution_rad: float) -> np.ndarray:
    """Configurations along the polyline ``Q``, each edge sampled by :func:`motion_fractions`.

    Parameters
    ----------
    Q : (K, 6) float, radians, the waypoints
    resolution_rad : float, radians, > 0

    Returns
    -------
    (M, 6) float, radians: every waypoint and the interpolated states between them
    (a copy of ``Q`` when it has fewer than two waypoints).
    """
    Q = np.asarray(Q, dtype=float)
    resolution_rad = _resolution(resolution_rad)
    if len(Q) < 2:
        return Q.copy()
    out = [Q[:1]]
    for a, b in zip(Q[:-1], Q[1:]):
        s = motion_fractions(a, b, resolution_rad)[1:, None]
        out.append(a + (b - a) * s)
    return np.concatenate(out)
