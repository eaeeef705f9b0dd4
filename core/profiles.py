"""Closed-form time of a jerk-limited rest-to-rest move of one coordinate.

The time-optimal profile from rest to rest over a distance under velocity, acceleration and
jerk bounds (the seven-phase "double S"; what ruckig computes for one degree of freedom) has
a closed-form duration. The driver's exact timing and the tour planner's cost model both use
it: a straight segment timed at the tightest motor's limits along its direction lasts
``rest_to_rest_time_s(1, v, a, j)`` of its path parameter.
"""

from __future__ import annotations

import numpy as np


def rest_to_rest_time_s(distance, velocity, acceleration, jerk):
    """Duration of the fastest jerk-limited move from rest to rest.

    Parameters
    ----------
    distance : float or (N,) float, >= 0 (any unit: metres, radians, a path parameter)
    velocity, acceleration, jerk : float or (N,) float, > 0, the bounds in that unit per
        s, s^2 and s^3 (broadcast against ``distance``)

    Returns
    -------
    duration_s : float, or (N,) float for array input; 0 where the distance is 0

    Raises
    ------
    ValueError
        On a negative or non-finite distance or a bound that is not finite and positive.
    """
    d, v, a, j = np.broadcast_arrays(*(np.asarray(x, dtype=float) for x in
                                       (distance, velocity, acceleration, jerk)))
    scalar = d.ndim == 0
    if not np.all(np.isfinite(d)) or np.any(d < 0.0):
        raise ValueError(f"distance must be finite and >= 0, got {np.asarray(distance).tolist()}")
    for name, x in (("velocity", v), ("acceleration", a), ("jerk", j)):
        if not np.all(np.isfinite(x)) or np.any(x <= 0.0):
            raise ValueError(f"{name} must be finite and > 0, got {x.tolist()}")
    # Reaching the cruise velocity v: acceleration peaks at min(a, sqrt(v j)).
    a_peak = np.minimum(a, np.sqrt(v * j))
    t_to_v = v / a_peak + a_peak / j  # rest to v (jerk up, constant a, jerk down)
    cruise = d >= v * t_to_v  # distance of accelerating to v and braking back
    t_cruise = t_to_v + d / v
    # No cruise: the pure-jerk profile (4 phases of t_j) if its peak acceleration stays <= a,
    # else a trapezoidal acceleration with a constant-acceleration phase t_a.
    t_j = np.cbrt(d / (2.0 * j))
    pure_jerk = j * t_j <= a
    t_a = 0.5 * (-3.0 * a / j + np.sqrt((a / j) ** 2 + 4.0 * d / a))
    t_no_cruise = np.where(pure_jerk, 4.0 * t_j, 4.0 * a / j + 2.0 * t_a)
    out = np.where(cruise, t_cruise, t_no_cruise)
    out = np.where(d > 0.0, out, 0.0)
    return float(out) if scalar else out


def straight_line_time_s(delta, velocity, acceleration, jerk):
    """Duration of the fastest rest-to-rest move along a straight line under per-axis bounds.

    The line ``x0 + s delta`` (s from 0 to 1) keeps every axis within its bounds when the
    path parameter obeys the tightest of them, ``min_i bound_i / |delta_i|`` over the
    moving axes; the move then lasts :func:`rest_to_rest_time_s` of 1 under those. With
    motor coordinates ``delta = C dq`` this is the coupled-tendon arm's straight joint move.

    Parameters
    ----------
    delta : (n,) or (N, n) float, the move(s), in the unit of the bounds
    velocity, acceleration, jerk : (n,) float, > 0, per-axis bounds

    Returns
    -------
    duration_s : float, or (N,) float for (N, n) input; 0 for a move that does not move
    """
    D = np.abs(np.atleast_2d(np.asarray(delta, dtype=float)))
    bounds = [np.asarray(b, dtype=float) for b in (velocity, acceleration, jerk)]
    if D.ndim != 2 or any(b.shape != (D.shape[1],) for b in bounds):
        raise ValueError(f"delta must be (n,) or (N, n) with n = {bounds[0].shape} bounds, got {np.shape(delta)}")
    # The line's length in its largest axis, m, and the direction U = D / m (largest
    # component 1): the move is m of U's parameter, whose bounds min_i b_i / U_i stay
    # finite however short the move (b / D would overflow for a tiny delta).
    m = D.max(axis=1) if D.shape[1] else np.zeros(D.shape[0])
    moving = m > 0.0
    out = np.zeros(D.shape[0])
    if moving.any():
        U = D[moving] / m[moving, None]
        with np.errstate(divide="ignore", over="ignore"):
            v, a, j = (np.min(np.where(U > 0.0, b / U, np.inf), axis=1) for b in bounds)
        out[moving] = rest_to_rest_time_s(m[moving], v, a, j)
    return float(out[0]) if np.ndim(delta) == 1 else out
