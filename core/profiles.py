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
