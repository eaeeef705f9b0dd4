"""A tour's legs as one timed trajectory that holds still at every target for a dwell.

Issue 13: the arm stops at each target for ``dwell_s`` (when the inspection image is taken).
Each leg is timed by :func:`driver.timing.time_parameterize` (from rest to rest, so a leg
ends at rest where the dwell begins); the legs and the holds are spliced into one
:class:`driver.timing.Trajectory` that the executor streams and checks like a plan's.
"""

from __future__ import annotations

import math

import numpy as np

from tentacle.driver.timing import DEFAULT_RATE_HZ, Trajectory, time_parameterize

#: Consecutive legs must meet to within this (radians, per joint).
CHAIN_TOL_RAD = 1e-9


class _Hold:
    """A segment that stays at ``q`` for ``duration`` seconds, at rest."""

    def __init__(self, q, duration: float):
        self.q = np.asarray(q, dtype=float)
        self.duration = float(duration)

    def at_times(self, ts) -> np.ndarray:
        ts = np.atleast_1d(np.asarray(ts, dtype=float))
        out = np.zeros((3, ts.shape[0], 6))
        out[0] = self.q
        return out


def time_tour(paths, limits, mode: str = "exact", rate_hz: float = DEFAULT_RATE_HZ,
              dwell_s: float = 0.5, is_valid_many=None, **timing) -> Trajectory:
    """Time the legs of a tour and hold ``dwell_s`` at the end of each.

    Parameters
    ----------
    paths : sequence of (K_i, 6) float, radians
        The legs in visiting order; each begins where the previous one ends.
    limits : JointLimits
    mode : {"exact", "blended"}
        How each leg is timed (a leg always ends at rest).
    rate_hz : float
    dwell_s : float, seconds, >= 0
        Time held at each target, rounded up to whole control periods.
    is_valid_many : callable, optional
        For the blended mode's re-check (see ``time_parameterize``).
    **timing
        Further arguments of ``time_parameterize`` (``space``, ...).

    Returns
    -------
    Trajectory
        Waypoints: every leg's, with each target repeated once for its hold.

    Raises
    ------
    ValueError
        No legs, legs that do not chain, a negative or non-finite dwell.
    """
    paths = [np.asarray(P, dtype=float) for P in paths]
    if not paths:
        raise ValueError("a tour needs at least one leg")
    if not (math.isfinite(dwell_s) and dwell_s >= 0):
        raise ValueError(f"dwell_s must be a finite number >= 0, got {dwell_s!r}")
    for k in range(1, len(paths)):
        gap = float(np.max(np.abs(paths[k][0] - paths[k - 1][-1])))
        if gap > CHAIN_TOL_RAD:
            raise ValueError(f"leg {k} does not begin where leg {k - 1} ends ({gap:.3g} rad apart)")
    legs = [time_parameterize(P, limits, mode, rate_hz, is_valid_many=is_valid_many, **timing)
            for P in paths]
    hold_s = math.ceil(dwell_s * rate_hz - 1e-9) / rate_hz
    return _splice(legs, hold_s, mode, rate_hz, limits)


def _splice(legs, hold_s: float, mode: str, rate_hz: float, limits) -> Trajectory:
    W, T, V, blended, calc, segments, fallback = [], [], [], [], [], [], []
    t0 = 0.0
    for k, leg in enumerate(legs):
        first = 0 if k == 0 else 1  # a leg's first waypoint is the previous hold's
        n0 = len(segments)
        W.append(leg.waypoints[first:])
        T.append(leg.waypoint_times_s[first:] + t0)
        V.append(leg.waypoint_velocities[first:])
        blended.append(leg.segment_blended)
        calc.append(leg.calculation_times_s)
        segments += list(leg._segments)
        fallback += [n0 + i for i in leg.fallback_segments]
        t0 += leg.duration_s
        if hold_s > 0:
            W.append(leg.waypoints[-1:])
            T.append(np.array([t0 + hold_s]))
            V.append(np.zeros((1, 6)))
            blended.append(np.zeros(1, dtype=bool))
            calc.append(np.zeros(1))
            segments.append(_Hold(leg.waypoints[-1], hold_s))
            t0 += hold_s
    return Trajectory(mode, float(rate_hz), _frozen(np.concatenate(W)), _frozen(np.concatenate(T)),
                      _frozen(np.concatenate(V)), _frozen(np.concatenate(blended)), tuple(fallback),
                      _frozen(np.concatenate(calc)), limits, legs[0].space, tuple(segments))


def _frozen(a: np.ndarray) -> np.ndarray:
    a = np.array(a)
    a.setflags(write=False)
    return a
