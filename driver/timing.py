"""Time-parameterisation of a joint-space path with ruckig: exact (rest to rest) or blended.

Issue 5 part 1. ``exact`` moves along each straight joint-space segment the planner validated
(one jerk-limited ruckig profile of the path parameter per segment, from rest to rest: the
phase-synchronised motion, but exactly straight);
``blended`` passes through the inner waypoints without stopping and re-checks the timed
motion densely, falling back to ``exact`` for the segments that leave free space.

ruckig's community edition sends ``intermediate_positions`` to a cloud service; this module
never sets that field: every ruckig call is a single state-to-state segment.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass
from typing import Callable

import numpy as np
import ruckig

from driver.errors import DriverError
from driver.limits import JointLimits

log = logging.getLogger(__name__)

MODES = ("exact", "blended")
DEFAULT_RATE_HZ = 100.0
# Fraction of the slower neighbouring segment's cruise velocity kept at an inner waypoint.
BLEND_FACTOR = 1.0
# Scales of the heuristic waypoint velocity tried by the local search of the blended mode.
BLEND_SCALES = (1.0, 0.6, 0.3, 0.0)
# Joint-space distance between two samples of the dense collision re-check (radians).
CHECK_RESOLUTION_RAD = 0.01
# Consecutive waypoints closer than this are one waypoint (radians).
DUPLICATE_TOL_RAD = 1e-9

# Boundary velocities are kept this fraction inside the velocity limit.
VELOCITY_MARGIN = 1.0 - 1e-9

_OK = (ruckig.Result.Working, ruckig.Result.Finished)


def _as_path(path) -> np.ndarray:
    P = np.asarray(path, dtype=float)
    if P.ndim != 2 or P.shape[1] != 6 or P.shape[0] < 2:
        raise ValueError(f"path must have shape (K, 6) with K >= 2, got {P.shape}")
    if not np.all(np.isfinite(P)):
        raise ValueError("path contains non-finite values")
    return P


def _readonly(a: np.ndarray) -> np.ndarray:
    a = np.array(a, dtype=float)
    a.setflags(write=False)
    return a


@dataclass(frozen=True, eq=False)
class Trajectory:
    """A timed joint trajectory: one ruckig segment per path segment.

    Attributes
    ----------
    mode : str
        ``"exact"`` or ``"blended"`` (what was asked; see ``segment_blended``).
    rate_hz : float
        Control rate; every segment lasts a whole number of control periods, so the control
        grid :attr:`times_s` hits every waypoint time exactly.
    waypoints : (K, 6) float, radians
    waypoint_times_s : (K,) float, seconds
    waypoint_velocities : (K, 6) float, rad/s (all zero in exact mode)
    segment_blended : (K-1,) bool
        True where the segment starts or ends with a nonzero velocity.
    fallback_segments : tuple of int
        Segments the blended mode had to time exactly (collision re-check or ruckig failure).
    calculation_times_s : (K-1,) float, seconds of ruckig computation per segment (last pass)
    limits : JointLimits
    """

    mode: str
    rate_hz: float
    waypoints: np.ndarray
    waypoint_times_s: np.ndarray
    waypoint_velocities: np.ndarray
    segment_blended: np.ndarray
    fallback_segments: tuple[int, ...]
    calculation_times_s: np.ndarray
    limits: JointLimits
    _segments: tuple

    @property
    def duration_s(self) -> float:
        """Total duration in seconds."""
        return float(self.waypoint_times_s[-1])

    @property
    def n_segments(self) -> int:
        return len(self._segments)

    @property
    def times_s(self) -> np.ndarray:
        """(M,) float: the control grid ``0, 1/rate, ..., duration`` (both ends included)."""
        n = int(round(self.duration_s * self.rate_hz))
        return np.arange(n + 1) / self.rate_hz

    def sample(self, t) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Positions, velocities and accelerations at time(s) ``t``.

        Parameters
        ----------
        t : float or (N,) float, seconds; clipped to ``[0, duration_s]``

        Returns
        -------
        q, qd, qdd : (6,) or (N, 6) float (rad, rad/s, rad/s^2)
        """
        ts = np.asarray(t, dtype=float)
        single = ts.ndim == 0
        ts = np.clip(np.atleast_1d(ts), 0.0, self.duration_s)
        starts = self.waypoint_times_s[:-1]
        idx = np.clip(np.searchsorted(starts, ts, side="right") - 1, 0, self.n_segments - 1)
        out = np.empty((3, ts.shape[0], 6))
        for n, (k, tk) in enumerate(zip(idx, ts)):
            seg = self._segments[k]
            local = min(max(tk - starts[k], 0.0), seg.duration)
            p, v, a = seg.at_time(local)
            out[0, n], out[1, n], out[2, n] = p, v, a
        if single:
            return out[0, 0], out[1, 0], out[2, 0]
        return out[0], out[1], out[2]

    def samples(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The trajectory at the control rate: ``(t (M,), q (M, 6), qd (M, 6), qdd (M, 6))``."""
        t = self.times_s
        q, qd, qdd = self.sample(t)
        return t, q, qd, qdd


def _segment_input(q0, v0, q1, v1, limits: JointLimits) -> ruckig.InputParameter:
    vmax = np.array(limits.velocity_rad_s) * VELOCITY_MARGIN  # ruckig rejects |v| == vmax + 1 ulp
    v0 = np.clip(v0, -vmax, vmax)
    v1 = np.clip(v1, -vmax, vmax)
    inp = ruckig.InputParameter(6)
    inp.current_position = list(q0)
    inp.current_velocity = list(v0)
    inp.current_acceleration = [0.0] * 6
    inp.target_position = list(q1)
    inp.target_velocity = list(v1)
    inp.target_acceleration = [0.0] * 6
    inp.max_velocity = list(limits.velocity_rad_s)
    inp.max_acceleration = list(limits.acceleration_rad_s2)
    inp.max_jerk = list(limits.jerk_rad_s3)
    inp.max_position = list(limits.position_rad)
    inp.min_position = [-v for v in limits.position_rad]
    rest_to_rest = not (np.any(v0) or np.any(v1))
    # Phase synchronisation from rest to rest keeps every joint proportional: the motion is
    # the straight segment itself. With boundary velocities only time synchronisation exists.
    inp.synchronization = ruckig.Synchronization.Phase if rest_to_rest else ruckig.Synchronization.Time
    inp.duration_discretization = ruckig.DurationDiscretization.Discrete
    return inp


class _LineSegment:
    """A rest-to-rest straight joint-space segment: a 1-DoF ruckig profile ``s(t)`` in [0, 1]
    mapped to ``q0 + s (q1 - q0)``. Exactly straight, unlike 6-DoF phase synchronisation,
    which ruckig silently relaxes to time synchronisation on some short segments."""

    def __init__(self, q0, q1, profile: ruckig.Trajectory | None):
        self.q0 = np.asarray(q0, dtype=float)
        self.delta = np.asarray(q1, dtype=float) - self.q0
        self.profile = profile
        self.duration = 0.0 if profile is None else profile.duration

    def at_time(self, t: float):
        if self.profile is None:
            return list(self.q0), [0.0] * 6, [0.0] * 6
        (s,), (sd,), (sdd,) = self.profile.at_time(t)
        return list(self.q0 + s * self.delta), list(sd * self.delta), list(sdd * self.delta)


def _solve_line(q0, q1, limits: JointLimits, dt: float) -> tuple[_LineSegment | None, float]:
    delta = np.abs(np.asarray(q1, float) - np.asarray(q0, float))
    if not np.any(delta > 0.0):
        return _LineSegment(q0, q1, None), 0.0
    moving = delta > 0.0

    def scalar(bound) -> float:  # the path-parameter limit that keeps every joint within its own
        return float(np.min(np.asarray(bound)[moving] / delta[moving]))

    inp = ruckig.InputParameter(1)
    inp.current_position, inp.current_velocity, inp.current_acceleration = [0.0], [0.0], [0.0]
    inp.target_position, inp.target_velocity, inp.target_acceleration = [1.0], [0.0], [0.0]
    inp.max_velocity = [scalar(limits.velocity_rad_s)]
    inp.max_acceleration = [scalar(limits.acceleration_rad_s2)]
    inp.max_jerk = [scalar(limits.jerk_rad_s3)]
    inp.duration_discretization = ruckig.DurationDiscretization.Discrete
    traj = ruckig.Trajectory(1)
    t0 = time.perf_counter()
    try:
        result = ruckig.Ruckig(1, dt).calculate(inp, traj)
    except (RuntimeError, ruckig.RuckigError) as exc:
        log.debug("ruckig raised on a straight segment: %s", exc)
        return None, time.perf_counter() - t0
    elapsed = time.perf_counter() - t0
    return (_LineSegment(q0, q1, traj) if result in _OK else None), elapsed


def _solve_segment(otg, q0, v0, q1, v1, limits) -> tuple[ruckig.Trajectory | None, float]:
    if not (np.any(v0) or np.any(v1)):
        return _solve_line(q0, q1, limits, otg.delta_time)
    inp = _segment_input(q0, v0, q1, v1, limits)
    traj = ruckig.Trajectory(6)
    t0 = time.perf_counter()
    try:
        result = otg.calculate(inp, traj)
    except (RuntimeError, ruckig.RuckigError) as exc:  # ruckig raises on inputs it cannot handle
        log.debug("ruckig raised on segment: %s", exc)
        return None, time.perf_counter() - t0
    elapsed = time.perf_counter() - t0
    if result not in _OK:
        log.debug("ruckig returned %s", result)
        return None, elapsed
    return traj, elapsed


def blend_velocities(path: np.ndarray, limits: JointLimits, factor: float = BLEND_FACTOR) -> np.ndarray:
    """Waypoint velocities for the blended mode.

    Each segment gets its cruise velocity ``u = d / T`` with ``T = max_j |d_j| / vmax_j`` (the
    slowest joint at its limit). At an inner waypoint a joint keeps ``factor`` times the
    smaller of its two neighbouring cruise speeds if it moves the same way on both sides,
    and stops otherwise. The end points are at rest.

    Parameters
    ----------
    path : (K, 6) float, radians
    limits : JointLimits
    factor : float in [0, 1]

    Returns
    -------
    velocities : (K, 6) float, rad/s
    """
    P = _as_path(path)
    vmax = np.array(limits.velocity_rad_s)
    D = np.diff(P, axis=0)
    T = np.max(np.abs(D) / vmax, axis=1)
    U = np.divide(D, T[:, None], out=np.zeros_like(D), where=T[:, None] > 0.0)
    V = np.zeros_like(P)
    same = np.sign(U[:-1]) * np.sign(U[1:]) > 0.0
    V[1:-1] = np.where(same, np.sign(U[1:]) * np.minimum(np.abs(U[:-1]), np.abs(U[1:])) * factor, 0.0)
    return V


def _refine_blend(otg, P: np.ndarray, V: np.ndarray, limits: JointLimits) -> np.ndarray:
    """One coordinate-descent sweep over the inner waypoints' velocities.

    For each inner waypoint try the heuristic velocity scaled by :data:`BLEND_SCALES` and
    the faster variant (larger of the two cruise speeds); keep whichever makes the two
    adjacent segments shortest. Cheap: a ruckig segment takes tens of microseconds.
    """
    vmax = np.array(limits.velocity_rad_s)
    D = np.diff(P, axis=0)
    T = np.max(np.abs(D) / vmax, axis=1)
    U = np.divide(D, T[:, None], out=np.zeros_like(D), where=T[:, None] > 0.0)
    same = np.sign(U[:-1]) * np.sign(U[1:]) > 0.0
    fast = np.where(same, np.sign(U[1:]) * np.maximum(np.abs(U[:-1]), np.abs(U[1:])), 0.0)
    V = V.copy()

    def duration(k: int) -> float:
        seg, _ = _solve_segment(otg, P[k], V[k], P[k + 1], V[k + 1], limits)
        return np.inf if seg is None else seg.duration

    for k in range(1, P.shape[0] - 1):
        base = V[k].copy()
        candidates = [base * s for s in BLEND_SCALES] + [fast[k - 1] * s for s in BLEND_SCALES[:2]]
        best_d, best_v = np.inf, np.zeros(6)
        for cand in candidates:
            V[k] = cand
            d = duration(k - 1) + duration(k)
            if d < best_d - 1e-12:
                best_d, best_v = d, cand
        V[k] = best_v
    return V


def _dense_times(seg: ruckig.Trajectory, vmax: float, resolution_rad: float) -> np.ndarray:
    n = max(2, int(np.ceil(seg.duration * vmax / resolution_rad)) + 1)
    return np.linspace(0.0, seg.duration, n)


def time_parameterize(
    path,
    limits: JointLimits,
    mode: str = "exact",
    rate_hz: float = DEFAULT_RATE_HZ,
    is_valid_many: Callable[[np.ndarray], np.ndarray] | None = None,
    check_resolution_rad: float = CHECK_RESOLUTION_RAD,
    blend_factor: float = BLEND_FACTOR,
) -> Trajectory:
    """Time a joint-space path with ruckig.

    Parameters
    ----------
    path : (K, 6) float, radians, K >= 2
        The planner's (simplified) path; every waypoint must lie within ``limits``.
    limits : JointLimits
    mode : {"exact", "blended"}
    rate_hz : float
        Control rate; segment durations are rounded up to whole control periods.
    is_valid_many : callable, optional
        ``(N, 6) -> (N,) bool`` state validity (e.g. ``env.CollisionChecker.is_valid_many``).
        In blended mode every blended segment is sampled every ``check_resolution_rad`` of
        joint motion and timed exactly instead where a sample is invalid. Without it the
        blended motion is not re-checked (logged as a warning).
    check_resolution_rad : float
        Largest joint motion between two re-check samples.
    blend_factor : float in [0, 1]
        See :func:`blend_velocities`; a one-sweep local search then rescales each inner
        waypoint velocity to shorten its two segments.

    Returns
    -------
    Trajectory

    Raises
    ------
    ValueError
        On a bad shape, mode or rate.
    DriverError
        If a waypoint breaks a joint limit (fault ``"joint_limit"``) or ruckig cannot time a
        rest-to-rest segment.
    """
    if mode not in MODES:
        raise ValueError(f"mode must be one of {MODES}, got {mode!r}")
    if not (np.isfinite(rate_hz) and rate_hz > 0.0):
        raise ValueError(f"rate_hz must be positive, got {rate_hz}")
    if check_resolution_rad <= 0.0:
        raise ValueError("check_resolution_rad must be positive")
    P = _as_path(path)
    pos = np.array(limits.position_rad)
    bad = np.argwhere(np.abs(P) > pos)
    if bad.size:
        k, j = (int(v) for v in bad[0])
        raise DriverError(
            f"waypoint {k} joint {j + 1} = {np.degrees(P[k, j]):.2f} deg is outside its limit "
            f"+-{np.degrees(pos[j]):.2f} deg",
            fault="joint_limit",
        )
    keep = np.concatenate([[True], np.max(np.abs(np.diff(P, axis=0)), axis=1) > DUPLICATE_TOL_RAD])
    if not keep.all():
        log.info("dropping %d repeated waypoint(s)", int((~keep).sum()))
    P = P[keep]
    if P.shape[0] < 2:  # the path does not move: one zero-length segment
        P = np.vstack([P[:1], P[:1]])
    K = P.shape[0]
    otg = ruckig.Ruckig(6, 1.0 / rate_hz)
    V = np.zeros_like(P)
    if mode == "blended":
        V = _refine_blend(otg, P, blend_velocities(P, limits, blend_factor), limits)
    segments: list = [None] * (K - 1)
    calc = np.zeros(K - 1)
    fallback: set[int] = set()
    dirty = set(range(K - 1))
    if mode == "blended" and is_valid_many is None:
        log.warning("blended timing without a validity check: the blended corners are not re-checked")
    vmax = float(np.max(limits.velocity_rad_s))
    for _ in range(K + 1):  # each pass zeroes at least one more waypoint velocity
        for k in sorted(dirty):
            seg, elapsed = _solve_segment(otg, P[k], V[k], P[k + 1], V[k + 1], limits)
            calc[k] = elapsed
            if seg is None and (np.any(V[k]) or np.any(V[k + 1])):
                log.info("segment %d: ruckig found no blended profile; timing it exactly", k)
                fallback.add(k)
                V[k] = 0.0
                V[k + 1] = 0.0
                seg, calc[k] = _solve_segment(otg, P[k], V[k], P[k + 1], V[k + 1], limits)
                for n in (k - 1, k + 1):  # neighbours lost a boundary velocity
                    if 0 <= n < K - 1 and n not in dirty:
                        segments[n] = None
            if seg is None:
                raise DriverError(f"ruckig could not time segment {k} from rest to rest", fault="timing")
            segments[k] = seg
        dirty = {k for k in range(K - 1) if segments[k] is None}
        if dirty:
            continue
        if mode != "blended" or is_valid_many is None:
            break
        offending = []
        for k in range(K - 1):
            if not (np.any(V[k]) or np.any(V[k + 1])):
                continue  # a rest-to-rest segment is the planner's straight segment
            ts = _dense_times(segments[k], vmax, check_resolution_rad)
            Q = np.array([segments[k].at_time(float(t))[0] for t in ts])
            ok = np.asarray(is_valid_many(Q), dtype=bool)
            if ok.shape != (Q.shape[0],):
                raise ValueError(f"is_valid_many must return shape ({Q.shape[0]},), got {ok.shape}")
            if not ok.all():
                offending.append(k)
        if not offending:
            break
        log.info("blended segments %s leave free space; timing them exactly", offending)
        for k in offending:
            fallback.add(k)
            V[k] = 0.0
            V[k + 1] = 0.0
        dirty = {n for k in offending for n in (k - 1, k, k + 1) if 0 <= n < K - 1}
    durations = np.array([s.duration for s in segments])
    times = np.concatenate([[0.0], np.cumsum(durations)])
    blended = np.array([bool(np.any(V[k]) or np.any(V[k + 1])) for k in range(K - 1)])
    log.debug(
        "timed %d segments (%s): %.3f s, ruckig %.1f us per segment",
        K - 1, mode, times[-1], 1e6 * calc.mean(),
    )
    return Trajectory(
        mode=mode,
        rate_hz=float(rate_hz),
        waypoints=_readonly(P),
        waypoint_times_s=_readonly(times),
        waypoint_velocities=_readonly(V),
        segment_blended=np.array(blended),
        fallback_segments=tuple(sorted(fallback)),
        calculation_times_s=_readonly(calc),
        limits=limits,
        _segments=tuple(segments),
    )
