"""Time-parameterisation of a joint-space path with ruckig: exact (rest to rest) or blended.

Issue 5 part 1, issue 17. ``exact`` moves along each straight joint-space segment the
planner validated (one jerk-limited ruckig profile of the path parameter per segment, from
rest to rest: exactly straight), as fast as the tightest motor allows along the segment's
direction; ``blended`` runs ruckig on the motor coordinates ``phi = C q`` through the inner
waypoints without stopping, maps back through the exact inverse of the transmission, and
re-checks the timed motion densely in joint space (position limits and free space), falling
back to ``exact`` for the segments that leave it. ``space="joint"`` keeps the old timing
under a fixed per-joint box (each joint's share of the motors).

ruckig's community edition sends ``intermediate_positions`` to a cloud service; this module
never sets that field: every ruckig call is a single state-to-state segment
(:mod:`driver.ruckig_input`).
"""

from __future__ import annotations

import bisect
import dataclasses
import functools
import logging
import time
from dataclasses import dataclass
from typing import Callable

import numpy as np
import ruckig

from tentacle.core.profiles import straight_line_time_s
from tentacle.driver.errors import DriverError
from tentacle.driver.limits import JointLimits
from tentacle.driver.ruckig_input import (OK, SPACES, VELOCITY_MARGIN, TimingSpace, _readonly,
                                 ruckig_input)

log = logging.getLogger(__name__)

MODES = ("exact", "blended")
DEFAULT_RATE_HZ = 100.0
# Fraction of the slower neighbouring segment's cruise velocity kept at an inner waypoint.
BLEND_FACTOR = 1.0
# Scales of the heuristic waypoint velocity tried by the local search of the blended mode.
BLEND_SCALES = (1.0, 0.6, 0.3, 0.0)
# Coordinate-descent sweeps of that local search.
BLEND_SWEEPS = 2
# Joint-space distance between two samples of the dense collision re-check (radians).
CHECK_RESOLUTION_RAD = 0.01
# Consecutive waypoints closer than this are one waypoint (radians).
DUPLICATE_TOL_RAD = 1e-9
#: Default coordinates of the timing: the motors, where the servos' limits hold.
DEFAULT_SPACE = "motor"

__all__ = ["BLEND_FACTOR", "DEFAULT_SPACE", "MODES", "SPACES", "VELOCITY_MARGIN", "Trajectory",
           "blend_velocities", "segment_optimum_times_s", "time_parameterize"]


def _as_path(path) -> np.ndarray:
    P = np.asarray(path, dtype=float)
    if P.ndim != 2 or P.shape[1] != 6 or P.shape[0] < 2:
        raise ValueError(f"path must have shape (K, 6) with K >= 2, got {P.shape}")
    if not np.all(np.isfinite(P)):
        raise ValueError("path contains non-finite values")
    return P


@dataclass(frozen=True, eq=False)
class Trajectory:
    """A timed joint trajectory: one ruckig segment per path segment.

    Attributes
    ----------
    mode : str
        ``"exact"`` or ``"blended"`` (what was asked; see ``segment_blended``).
    rate_hz : float
        Control rate. In exact mode every segment lasts a whole number of control periods,
        so the control grid :attr:`times_s` hits every waypoint time exactly; in blended
        mode the whole motion does (the inner waypoint times are continuous).
    waypoints : (K, 6) float, radians
    waypoint_times_s : (K,) float, seconds
    waypoint_velocities : (K, 6) float, rad/s (all zero in exact mode)
    segment_blended : (K-1,) bool
        True where the segment starts or ends with a nonzero velocity.
    fallback_segments : tuple of int
        Segments the blended mode had to time exactly (collision re-check or ruckig failure).
    calculation_times_s : (K-1,) float, seconds of ruckig computation per segment (last pass)
    limits : JointLimits
    space : {"motor", "joint"}, the coordinates it was timed in (see
        :class:`driver.ruckig_input.TimingSpace`; ``TimingSpace.of(limits, space)``)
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
    space: str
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
        if single:  # one time (a control cycle): the same steps without the batch's arrays
            x = min(max(float(ts), 0.0), self.duration_s)
            starts = self._starts
            k = min(max(bisect.bisect_right(starts, x) - 1, 0), self.n_segments - 1)
            seg = self._segments[k]
            out = seg.at_times(np.array([min(max(x - starts[k], 0.0), seg.duration)]))
            return out[0, 0], out[1, 0], out[2, 0]
        ts = np.clip(np.atleast_1d(ts), 0.0, self.duration_s)
        starts = self.waypoint_times_s[:-1]
        idx = np.clip(np.searchsorted(starts, ts, side="right") - 1, 0, self.n_segments - 1)
        out = np.empty((3, ts.shape[0], 6))
        for k in np.unique(idx):
            seg = self._segments[k]
            sel = idx == k
            out[:, sel] = seg.at_times(np.clip(ts[sel] - starts[k], 0.0, seg.duration))
        if single:
            return out[0, 0], out[1, 0], out[2, 0]
        return out[0], out[1], out[2]

    @functools.cached_property
    def _starts(self) -> list:
        """The segments' start times as floats (for one time's bisection)."""
        return [float(v) for v in self.waypoint_times_s[:-1]]

    def samples(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The trajectory at the control rate: ``(t (M,), q (M, 6), qd (M, 6), qdd (M, 6))``."""
        t = self.times_s
        q, qd, qdd = self.sample(t)
        return t, q, qd, qdd


# -- segments --------------------------------------------------------------------------------

class _LineSegment:
    """A rest-to-rest straight joint-space segment: a 1-DoF ruckig profile ``s(t)`` in [0, 1]
    mapped to ``q0 + s (q1 - q0)``. Exactly straight, unlike 6-DoF phase synchronisation,
    which ruckig silently relaxes to time synchronisation on some short segments."""

    def __init__(self, q0, q1, profile: ruckig.Trajectory | None):
        self.q0 = np.asarray(q0, dtype=float)
        self.delta = np.asarray(q1, dtype=float) - self.q0
        self.profile = profile
        self.duration = 0.0 if profile is None else profile.duration

    def at_times(self, ts: np.ndarray) -> np.ndarray:
        """(3, N, 6): q, qd, qdd at the segment's local times ``ts`` (N,)."""
        out = np.zeros((3, len(ts), 6))
        out[0] = self.q0
        if self.profile is None:
            return out
        s = np.array([[x[0] for x in self.profile.at_time(float(t))[:3]] for t in ts]).reshape(-1, 3)
        out[0] += s[:, 0, None] * self.delta
        out[1] = s[:, 1, None] * self.delta
        out[2] = s[:, 2, None] * self.delta
        return out


class _BlendSegment:
    """A 6-DoF ruckig segment in the timing space, mapped back to the joints exactly."""

    def __init__(self, space: TimingSpace, profile: ruckig.Trajectory):
        self.space = space
        self.profile = profile
        self.duration = profile.duration

    def at_times(self, ts: np.ndarray) -> np.ndarray:
        """(3, N, 6): q, qd, qdd at the segment's local times ``ts`` (N,)."""
        x = np.array([self.profile.at_time(float(t))[:3] for t in ts]).reshape(-1, 3, 6)
        q = self.space.joint_from(x.transpose(1, 0, 2).reshape(-1, 6))
        return q.reshape(3, len(ts), 6)


class _Problem:
    """The waypoints of one path in both coordinates, and how to time one segment."""

    def __init__(self, P: np.ndarray, limits: JointLimits, space: str, rate_hz: float, discrete: bool):
        self.P = P
        # Exact mode rounds every segment to whole control periods (the arm rests at each
        # waypoint on the control grid). Blended mode keeps the inner segments' durations
        # continuous (short segments at full speed cannot be rounded without a detour) and
        # stretches only the last one so the whole motion ends on the grid.
        self.discrete = discrete
        self.space = TimingSpace.of(limits, space)
        self.X = self.space.from_joint(P)
        self.dt = 1.0 / rate_hz
        self.otg = ruckig.Ruckig(6, self.dt)
        # In joint space ruckig keeps the blended corners within the position limits itself;
        # in motor space they are a parallelepiped, checked on the samples instead.
        self.position_limits = limits.position_rad if space == "joint" else None

    @property
    def n_segments(self) -> int:
        return self.P.shape[0] - 1

    def segment(self, k: int, V: np.ndarray, minimum_duration_s: float | None = None):
        """Time segment ``k`` with waypoint velocities ``V`` ((K, 6), timing-space units),
        lasting at least ``minimum_duration_s`` if given.

        Returns the segment (or None if ruckig found no profile) and ruckig's time in seconds.
        """
        if not (np.any(V[k]) or np.any(V[k + 1])):
            return self._line(k, minimum_duration_s)
        vmax = self.space.velocity * VELOCITY_MARGIN  # ruckig rejects |v| == vmax + 1 ulp
        inp = ruckig_input(self.space.velocity, self.space.acceleration, self.space.jerk,
                           self.X[k], np.clip(V[k], -vmax, vmax), target_position=self.X[k + 1],
                           target_velocity=np.clip(V[k + 1], -vmax, vmax),
                           position_limits=self.position_limits,
                           synchronization=ruckig.Synchronization.Time, discrete=self.discrete,
                           minimum_duration_s=minimum_duration_s)
        traj, elapsed = self._calculate(self.otg, inp, 6)
        return (None if traj is None else _BlendSegment(self.space, traj)), elapsed

    def _line(self, k: int, minimum_duration_s: float | None):
        q0, q1 = self.P[k], self.P[k + 1]
        bounds = self.space.path_limits(q1 - q0)
        if bounds is None:
            return _LineSegment(q0, q1, None), 0.0
        inp = ruckig_input(*([b] for b in bounds), [0.0], target_position=[1.0], discrete=self.discrete,
                           minimum_duration_s=minimum_duration_s)
        traj, elapsed = self._calculate(ruckig.Ruckig(1, self.dt), inp, 1)
        return (None if traj is None else _LineSegment(q0, q1, traj)), elapsed

    @staticmethod
    def _calculate(otg, inp, dof: int):
        traj = ruckig.Trajectory(dof)
        t0 = time.perf_counter()
        try:
            result = otg.calculate(inp, traj)
        except (RuntimeError, ruckig.RuckigError) as exc:  # ruckig raises on inputs it cannot handle
            log.debug("ruckig raised: %s", exc)
            return None, time.perf_counter() - t0
        elapsed = time.perf_counter() - t0
        if result not in OK:
            log.debug("ruckig returned %s", result)
            return None, elapsed
        return traj, elapsed


# -- the optimum of the exact mode -------------------------------------------------------------

def segment_optimum_times_s(path, limits: JointLimits, space: str = DEFAULT_SPACE) -> np.ndarray:
    """Fastest rest-to-rest time of each straight segment, in closed form.

    The path parameter of segment ``k`` may move at most as fast as the tightest axis
    allows along its direction (``min_i bound_i / |(M dq)_i|``, see
    :meth:`driver.ruckig_input.TimingSpace.path_limits`); its jerk-limited rest-to-rest time
    over [0, 1] is :func:`core.profiles.straight_line_time_s`. Exact mode reaches it up to
    the rounding of each segment to whole control periods.

    Parameters
    ----------
    path : (K, 6) float, radians
    limits : JointLimits
    space : {"motor", "joint"}

    Returns
    -------
    times_s : (K-1,) float, seconds (0 for a segment that does not move)
    """
    P = _as_path(path)
    sp = TimingSpace.of(limits, space)
    return straight_line_time_s(sp.from_joint(np.diff(P, axis=0)), sp.velocity, sp.acceleration, sp.jerk)


# -- blended waypoint velocities --------------------------------------------------------------

def _cruise_velocities(X: np.ndarray, vmax: np.ndarray) -> np.ndarray:
    """(K-1, 6): each segment's velocity with its slowest axis at its limit."""
    D = np.diff(X, axis=0)
    T = np.max(np.abs(D) / vmax, axis=1)
    return np.divide(D, T[:, None], out=np.zeros_like(D), where=T[:, None] > 0.0)


def _heuristic_velocities(X: np.ndarray, vmax: np.ndarray, factor: float) -> np.ndarray:
    """Per axis: the smaller neighbouring cruise speed where both agree in sign, else 0."""
    U = _cruise_velocities(X, vmax)
    V = np.zeros_like(X)
    same = np.sign(U[:-1]) * np.sign(U[1:]) > 0.0
    V[1:-1] = np.where(same, np.sign(U[1:]) * np.minimum(np.abs(U[:-1]), np.abs(U[1:])) * factor, 0.0)
    return V


def _speed_change_distance(v0: float, v1: float, a: float, j: float) -> float:
    """Distance covered by the fastest jerk-limited change of speed from ``v0`` to ``v1``
    (zero acceleration at both ends; the profile is symmetric, so its mean speed is the
    mean of the two)."""
    dv = abs(v1 - v0)
    t = 2.0 * np.sqrt(dv / j) if dv <= a * a / j else dv / a + a / j
    return 0.5 * (v0 + v1) * t


def _reachable_speed(v0: float, length: float, a: float, j: float) -> float:
    """Largest speed reachable from ``v0`` within ``length`` (bisection on
    :func:`_speed_change_distance`, which grows with the final speed)."""
    lo, hi = v0, v0 + np.sqrt(a * length) + np.cbrt(length * length * j) + 1.0
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if _speed_change_distance(v0, mid, a, j) <= length else (lo, mid)
    return lo


def _tangent_velocities(X: np.ndarray, vmax, amax, jmax, factor: float) -> np.ndarray:
    """Waypoint velocities along the path's tangent, as fast as the axes and the distance
    from the neighbouring waypoints allow.

    In coordinates scaled by the velocity bounds (``y = x / vmax``) the tangent at an inner
    waypoint bisects its two segments' directions (rest where they turn by more than 90
    degrees); its speed is capped by the velocity bounds and, forward then backward along
    the path, by what the acceleration and jerk bounds reach over each segment
    (:func:`_reachable_speed`). Short, nearly collinear segments (a simplified plan) then
    keep a speed the axes can change to, where per-axis cruise speeds would each stop and
    restart, or overshoot and come back.
    """
    Y = X / vmax
    D = np.diff(Y, axis=0)
    length = np.linalg.norm(D, axis=1)
    unit = np.divide(D, length[:, None], out=np.zeros_like(D), where=length[:, None] > 0.0)
    a_y, j_y = float(np.min(amax / vmax)), float(np.min(jmax / vmax))
    tangent = np.zeros_like(Y)
    tangent[1:-1] = unit[:-1] + unit[1:]
    turn_ok = np.einsum("ij,ij->i", unit[:-1], unit[1:]) > 0.0
    tangent[1:-1][~turn_ok] = 0.0
    norm = np.linalg.norm(tangent, axis=1)
    tangent = np.divide(tangent, norm[:, None], out=np.zeros_like(tangent), where=norm[:, None] > 0.0)
    peak = np.max(np.abs(tangent), axis=1)
    speed = np.divide(factor, peak, out=np.zeros_like(peak), where=peak > 0.0)

    for k in range(1, len(Y)):
        speed[k] = min(speed[k], _reachable_speed(speed[k - 1], length[k - 1], a_y, j_y))
    for k in range(len(Y) - 2, -1, -1):
        speed[k] = min(speed[k], _reachable_speed(speed[k + 1], length[k], a_y, j_y))
    return tangent * speed[:, None] * vmax


def blend_velocities(path, limits: JointLimits, factor: float = BLEND_FACTOR,
                     space: str = DEFAULT_SPACE) -> np.ndarray:
    """Per-axis waypoint velocities: one of the blended mode's two starting points (the other
    follows the path's tangent; the shorter one seeds the local search).

    In the timing space's coordinates ``x`` each segment gets its cruise velocity
    ``u = dx / T`` with ``T = max_i |dx_i| / vmax_i`` (the slowest axis at its limit). At an
    inner waypoint an axis keeps ``factor`` times the smaller of its two neighbouring cruise
    speeds if it moves the same way on both sides, and stops otherwise. The end points are
    at rest.

    Parameters
    ----------
    path : (K, 6) float, radians
    limits : JointLimits
    factor : float in [0, 1]
    space : {"motor", "joint"}

    Returns
    -------
    velocities : (K, 6) float, joint rad/s
    """
    P = _as_path(path)
    sp = TimingSpace.of(limits, space)
    return sp.joint_from(_heuristic_velocities(sp.from_joint(P), sp.velocity, factor))


def _blend_candidates(V_k: np.ndarray, u_in: np.ndarray, u_out: np.ndarray) -> list[np.ndarray]:
    """Velocities tried at one inner waypoint: the current one scaled by :data:`BLEND_SCALES`,
    the faster variant (larger of the two cruise speeds where both agree in sign), the mean
    of the two cruise velocities, and half of either."""
    same = np.sign(u_in) * np.sign(u_out) > 0.0
    fast = np.where(same, np.sign(u_out) * np.maximum(np.abs(u_in), np.abs(u_out)), 0.0)
    mean = 0.5 * (u_in + u_out)
    return ([V_k * s for s in BLEND_SCALES] + [fast * s for s in BLEND_SCALES[:2]]
            + [mean, 0.6 * mean, 0.5 * u_in, 0.5 * u_out])


def _initial_blend(prob: _Problem, factor: float) -> np.ndarray:
    """The better (shorter in total) of the per-axis and the tangent waypoint velocities."""
    sp = prob.space
    best, best_d = None, np.inf
    for V in (_heuristic_velocities(prob.X, sp.velocity, factor),
              _tangent_velocities(prob.X, sp.velocity, sp.acceleration, sp.jerk, factor)):
        segs = [prob.segment(k, V)[0] for k in range(prob.n_segments)]
        d = sum(np.inf if s is None else s.duration for s in segs)
        if d < best_d:
            best, best_d = V, d
    return best if best is not None else np.zeros_like(prob.X)


def _refine_blend(prob: _Problem, V: np.ndarray) -> np.ndarray:
    """:data:`BLEND_SWEEPS` coordinate-descent sweeps over the inner waypoints' velocities
    (timing space): at each, keep the candidate of :func:`_blend_candidates` that makes the
    two adjacent segments shortest. Cheap: a ruckig segment takes a few microseconds."""
    U = _cruise_velocities(prob.X, prob.space.velocity)
    V = V.copy()

    def duration(k: int) -> float:
        seg, _ = prob.segment(k, V)
        return np.inf if seg is None else seg.duration

    for _ in range(BLEND_SWEEPS):
        for k in range(1, prob.P.shape[0] - 1):
            best_d, best_v = np.inf, np.zeros(6)
            for cand in _blend_candidates(V[k].copy(), U[k - 1], U[k]):
                V[k] = cand
                d = duration(k - 1) + duration(k)
                if d < best_d - 1e-12:
                    best_d, best_v = d, cand
            V[k] = best_v
    return V


# -- the steps of time_parameterize --------------------------------------------------------------

def _check_arguments(mode: str, space: str, rate_hz: float, check_resolution_rad: float) -> None:
    if mode not in MODES:
        raise ValueError(f"mode must be one of {MODES}, got {mode!r}")
    if space not in SPACES:
        raise ValueError(f"space must be one of {SPACES}, got {space!r}")
    if not (np.isfinite(rate_hz) and rate_hz > 0.0):
        raise ValueError(f"rate_hz must be positive, got {rate_hz}")
    if check_resolution_rad <= 0.0:
        raise ValueError("check_resolution_rad must be positive")


def _waypoints(path, limits: JointLimits) -> np.ndarray:
    """The path as (K, 6), K >= 2, every waypoint within the position limits, repeats dropped."""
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
    return P


def _is_blended(V: np.ndarray, k: int) -> bool:
    return bool(np.any(V[k]) or np.any(V[k + 1]))


def _solve_dirty(prob: _Problem, V, segments: list, calc, fallback: set, dirty: set) -> None:
    """Time the segments in ``dirty``; a blended one ruckig cannot time becomes exact."""
    K1 = prob.n_segments
    for k in sorted(dirty):
        seg, calc[k] = prob.segment(k, V)
        if seg is None and _is_blended(V, k):
            log.info("segment %d: ruckig found no blended profile; timing it exactly", k)
            fallback.add(k)
            V[k] = 0.0
            V[k + 1] = 0.0
            seg, calc[k] = prob.segment(k, V)
            for n in (k - 1, k + 1):  # neighbours lost a boundary velocity
                if 0 <= n < K1 and n not in dirty:
                    segments[n] = None
        if seg is None:
            raise DriverError(f"ruckig could not time segment {k} from rest to rest", fault="timing")
        segments[k] = seg


def _dense_joint_samples(seg, accel_bound: float, resolution_rad: float, period_s: float) -> tuple[np.ndarray, float]:
    """Samples of a segment no more than ``resolution_rad`` of joint motion apart, and the
    time step between them.

    The joint speed is sampled every control period first; between those samples it rises
    by at most ``accel_bound * period / 2`` above their maximum, which bounds the spacing.
    """
    n0 = max(2, int(np.ceil(seg.duration / period_s)) + 1)
    _, qd, _ = seg.at_times(np.linspace(0.0, seg.duration, n0))
    speed = np.max(np.abs(qd)) + accel_bound * seg.duration / (n0 - 1) / 2.0
    n = max(2, int(np.ceil(seg.duration * speed / resolution_rad)) + 1)
    return seg.at_times(np.linspace(0.0, seg.duration, n))[0], seg.duration / (n - 1)


def _offending_segments(prob: _Problem, V, segments, limits: JointLimits, is_valid_many,
                        resolution_rad: float) -> list[int]:
    """Blended segments whose dense samples leave the position limits or free space.

    A curve whose acceleration is at most ``A`` rises at most ``A h^2 / 8`` above the
    samples ``h`` apart, so the samples are held that far inside the position limits.
    """
    pos = np.array(limits.position_rad)
    accel = prob.space.joint_acceleration_bound()
    out = []
    for k in range(prob.n_segments):
        if not _is_blended(V, k):
            continue  # a rest-to-rest segment is the planner's straight segment
        Q, h = _dense_joint_samples(segments[k], accel, resolution_rad, prob.dt)
        ok = np.all(np.abs(Q) <= pos - accel * h * h / 8.0, axis=1)
        if is_valid_many is not None:
            valid = np.asarray(is_valid_many(Q), dtype=bool)
            if valid.shape != (Q.shape[0],):
                raise ValueError(f"is_valid_many must return shape ({Q.shape[0]},), got {valid.shape}")
            ok &= valid
        if not ok.all():
            out.append(k)
    return out


def _end_on_the_grid(prob: _Problem, V, segments: list, calc) -> None:
    """Stretch the last segment so the whole motion lasts whole control periods."""
    k = prob.n_segments - 1
    before = float(sum(s.duration for s in segments[:k]))
    total = before + segments[k].duration
    end = np.ceil(total / prob.dt - 1e-9) * prob.dt
    if end - total <= 1e-12 or segments[k].duration == 0.0:
        return
    seg, calc[k] = prob.segment(k, V, minimum_duration_s=end - before)
    if seg is None:
        raise DriverError(f"ruckig could not stretch the last segment to {end:.3f} s", fault="timing")
    segments[k] = seg


def _solve_with_fallback(prob: _Problem, V, limits, mode, is_valid_many, resolution_rad):
    """Time every segment; re-check the blended ones and time the offenders exactly until
    none is left. Returns the segments, ruckig's times and the fallback segments."""
    K1 = prob.n_segments
    segments: list = [None] * K1
    calc = np.zeros(K1)
    fallback: set[int] = set()
    dirty = set(range(K1))
    for _ in range(K1 + 2):  # each pass zeroes at least one more waypoint velocity
        _solve_dirty(prob, V, segments, calc, fallback, dirty)
        dirty = {k for k in range(K1) if segments[k] is None}
        if dirty:
            continue
        if mode != "blended":
            break
        _end_on_the_grid(prob, V, segments, calc)
        offending = _offending_segments(prob, V, segments, limits, is_valid_many, resolution_rad)
        if not offending:
            break
        log.info("blended segments %s leave the joint limits or free space; timing them exactly", offending)
        for k in offending:
            fallback.add(k)
            V[k] = 0.0
            V[k + 1] = 0.0
        dirty = {n for k in offending for n in (k - 1, k, k + 1) if 0 <= n < K1}
    else:  # never reached: the passes run out only if a re-check never settles
        raise DriverError("blended timing did not settle on a checked trajectory", fault="timing")
    return segments, calc, fallback


def time_parameterize(
    path,
    limits: JointLimits | None = None,
    mode: str = "exact",
    rate_hz: float = DEFAULT_RATE_HZ,
    is_valid_many: Callable[[np.ndarray], np.ndarray] | None = None,
    check_resolution_rad: float = CHECK_RESOLUTION_RAD,
    blend_factor: float = BLEND_FACTOR,
    space: str = DEFAULT_SPACE,
    approach_start_index: int | None = None,
) -> Trajectory:
    """Time a joint-space path with ruckig.

    Parameters
    ----------
    path : (K, 6) float, radians, K >= 2
        The planner's (simplified) path; every waypoint must lie within ``limits``.
    limits : JointLimits, optional
        Default ``JointLimits.from_servos(ik.Arm())`` (derated MX-64T, equal pulleys).
    mode : {"exact", "blended"}
    rate_hz : float
        Control rate; exact-mode segment durations, and the blended motion's total, are
        rounded up to whole control periods.
    is_valid_many : callable, optional
        ``(N, 6) -> (N,) bool`` state validity (e.g. ``env.CollisionChecker.is_valid_many``).
        In blended mode every blended segment is sampled every ``check_resolution_rad`` of
        joint motion and timed exactly instead where a sample is invalid or outside the
        position limits. Without it the blended motion is checked against the position
        limits only (logged as a warning).
    check_resolution_rad : float
        Largest joint motion between two re-check samples.
    blend_factor : float in [0, 1]
        See :func:`blend_velocities`; a local search (:data:`BLEND_SWEEPS` sweeps) then
        picks each inner waypoint velocity among a few candidates to shorten its two segments.
    space : {"motor", "joint"}
        ``"motor"`` (default): ruckig under the servos' own limits at the motors (needs
        ``limits`` from :meth:`JointLimits.from_servos`); ``"joint"``: the old timing under the
        per-joint box of ``limits``.
    approach_start_index : int, optional
        Where the path's approach begins (``plan.json``'s ``approach_start_index``, strategy
        ``approach``): ``path[:k+1]`` is timed as asked and ends at rest at the stand-off, so
        blending cannot cut the corner into the approach, and ``path[k:]`` is timed as one
        rest-to-rest motion through its samples (see :func:`_approach_pieces`).

    Returns
    -------
    Trajectory

    Raises
    ------
    ValueError
        On a bad shape, mode, space or rate, or motor space without motor limits.
    DriverError
        If a waypoint breaks a joint limit (fault ``"joint_limit"``) or ruckig cannot time a
        rest-to-rest segment.
    """
    _check_arguments(mode, space, rate_hz, check_resolution_rad)
    if limits is None:
        from tentacle import ik

        limits = JointLimits.from_servos(ik.Arm())
    if approach_start_index is not None:  # issue 23: the approach is one motion
        return _with_approach(path, int(approach_start_index), limits, mode, rate_hz, is_valid_many,
                              check_resolution_rad, blend_factor, space)
    prob = _Problem(_waypoints(path, limits), limits, space, rate_hz, discrete=mode == "exact")
    V = np.zeros_like(prob.X)  # waypoint velocities in the timing space
    if mode == "blended":
        V = _refine_blend(prob, _initial_blend(prob, blend_factor))
        V = np.clip(V, -prob.space.velocity * VELOCITY_MARGIN, prob.space.velocity * VELOCITY_MARGIN)
        if is_valid_many is None:
            log.warning("blended timing without a validity check: the blended corners are not re-checked "
                        "for collisions")
    segments, calc, fallback = _solve_with_fallback(prob, V, limits, mode, is_valid_many, check_resolution_rad)
    traj = _assemble(prob, V, segments, calc, fallback, limits, mode, rate_hz)
    if mode == "blended":
        traj = _no_longer_than_exact(traj, path, limits, rate_hz, space)
    return traj


def _no_longer_than_exact(traj: Trajectory, path, limits, rate_hz: float, space: str) -> Trajectory:
    """The blended trajectory, or the exact one (every segment a fallback) if it is shorter."""
    exact = time_parameterize(path, limits, "exact", rate_hz, space=space)
    if traj.duration_s <= exact.duration_s:
        return traj
    log.info("blending made the motion longer (%.2f s vs %.2f s): timing it exactly",
             traj.duration_s, exact.duration_s)
    return dataclasses.replace(exact, mode="blended", fallback_segments=tuple(range(exact.n_segments)))


def _assemble(prob: _Problem, V, segments, calc, fallback, limits, mode, rate_hz) -> Trajectory:
    K1 = prob.n_segments
    times = np.concatenate([[0.0], np.cumsum([s.duration for s in segments])])
    log.debug("timed %d segments (%s, %s space): %.3f s, ruckig %.1f us per segment",
              K1, mode, prob.space.name, times[-1], 1e6 * calc.mean())
    return Trajectory(
        mode=mode,
        rate_hz=float(rate_hz),
        waypoints=_readonly(prob.P),
        waypoint_times_s=_readonly(times),
        waypoint_velocities=_readonly(prob.space.joint_from(V)),
        segment_blended=np.array([_is_blended(V, k) for k in range(K1)]),
        fallback_segments=tuple(sorted(fallback)),
        calculation_times_s=_readonly(calc),
        limits=limits,
        space=prob.space.name,
        _segments=tuple(segments),
    )


# -- the approach move (issue 23) ---------------------------------------------------------------

#: Share of its pieces' bounds the approach's arc length may use: the rest covers the turn of
#: the smooth curve through the samples (its curvature adds ``q'' u'^2`` to the acceleration).
APPROACH_BOUND_SHARE = (0.9, 0.75, 0.6)  # velocity, acceleration, jerk


class _CurvePiece:
    """Piece ``k`` of the approach: the C2 cubic spline ``q(u)`` through the approach's samples
    (u their joint-space arc length), moved along by the one 1-DoF profile ``u(t)``, seen from
    ``t0`` (the piece's start on the profile's clock) for ``duration`` seconds."""

    def __init__(self, curve, profile: ruckig.Trajectory, t0: float, duration: float):
        self.curve, self.profile, self.t0, self.duration = curve, profile, t0, duration

    def at_times(self, ts: np.ndarray) -> np.ndarray:
        """(3, N, 6): q, qd, qdd at the piece's local times ``ts`` (N,)."""
        u = np.array([[x[0] for x in self.profile.at_time(self.t0 + float(t))[:3]] for t in ts]).reshape(-1, 3)
        u0 = np.clip(u[:, 0], self.curve.x[0], self.curve.x[-1])
        d1, d2 = self.curve(u0, 1), self.curve(u0, 2)
        return np.stack([self.curve(u0), d1 * u[:, 1, None],
                         d2 * (u[:, 1] ** 2)[:, None] + d1 * u[:, 2, None]])


def _approach_pieces(P: np.ndarray, limits: JointLimits, space: str, rate_hz: float):
    """The approach ``P`` (K, 6) timed as one rest-to-rest motion.

    The motion follows the C2 cubic spline through every sample (parameterised by the
    polyline's joint-space arc length u: a polyline would turn with a jump of acceleration at
    each sample); u moves under the tightest bounds of the straight pieces, each piece's
    ``path_limits`` scaled by its length, times :data:`APPROACH_BOUND_SHARE`.

    Returns
    -------
    pieces : list of _CurvePiece; times : (K,) seconds from the motion's start;
    velocities : (K, 6) rad/s at the waypoints; calc_s : float, ruckig's time
    """
    from scipy.interpolate import CubicSpline

    sp = TimingSpace.of(limits, space)
    D = np.diff(P, axis=0)
    lengths = np.linalg.norm(D, axis=1)
    bounds = np.array([[b * n for b in sp.path_limits(d)] for d, n in zip(D, lengths)]).min(axis=0)
    u = np.concatenate([[0.0], np.cumsum(lengths)])
    curve = CubicSpline(u, P, axis=0)
    inp = ruckig_input(*([float(b * f)] for b, f in zip(bounds, APPROACH_BOUND_SHARE)), [0.0],
                       target_position=[float(u[-1])], discrete=True)
    profile, calc = _Problem._calculate(ruckig.Ruckig(1, 1.0 / rate_hz), inp, 1)
    if profile is None:
        raise DriverError("ruckig cannot time the approach move", fault="timing")
    times = [0.0]
    for uk in u[1:-1].tolist():
        t = profile.get_first_time_at_position(0, uk)
        times.append(times[-1] if t is None else max(times[-1], float(t)))
    times.append(float(profile.duration))
    speed = np.array([profile.at_time(t)[1][0] for t in times])
    V = curve(u, 1) * speed[:, None]
    V[[0, -1]] = 0.0
    pieces = [_CurvePiece(curve, profile, times[i], times[i + 1] - times[i]) for i in range(len(D))]
    return pieces, np.array(times), V, calc


#: Largest joint-space distance (radians, any joint) the approach's smooth curve may keep from
#: the straight pieces between its samples, which are what the planner certified: at most
#: ~0.3 mm of any point of the arm, inside the default 1 mm clearance.
APPROACH_CURVE_TOL_RAD = 1e-3
#: Points per piece at which the curve is compared with its piece.
APPROACH_CURVE_CHECKS = 16


def _curve_stays(curve, P: np.ndarray, limits: JointLimits, is_valid_many) -> bool:
    """Whether the C2 curve through the approach's samples ``P`` (K, 6) stays within
    :data:`APPROACH_CURVE_TOL_RAD` of each straight piece, within the position limits, and
    (with ``is_valid_many``) in free space. A spline overshoots where the samples turn
    sharply, e.g. where the trace clips joint 4 into its range or a joint rests at its limit."""
    u = curve.x
    f = np.linspace(0.0, 1.0, APPROACH_CURVE_CHECKS)
    U = (u[:-1, None] + np.diff(u)[:, None] * f[None, :])  # (K-1, n)
    Q = curve(U.reshape(-1)).reshape(len(u) - 1, len(f), 6)
    lines = P[:-1, None, :] + (P[1:] - P[:-1])[:, None, :] * f[None, :, None]
    if np.max(np.abs(Q - lines)) > APPROACH_CURVE_TOL_RAD:
        return False
    Q = Q.reshape(-1, 6)
    if np.any(np.abs(Q) > np.array(limits.position_rad)):
        return False
    return is_valid_many is None or bool(np.all(np.asarray(is_valid_many(Q), dtype=bool)))


def _approach_runs(P: np.ndarray, limits: JointLimits, space: str, rate_hz: float, is_valid_many):
    """:func:`_approach_pieces` of ``P`` (K, 6) as one motion if its curve stays on the pieces
    (:func:`_curve_stays`), else split at rest at the inner sample where the polyline turns
    most and each side timed the same way (a run of two samples is its certified piece)."""
    pieces, times, V, calc = _approach_pieces(P, limits, space, rate_hz)
    if len(P) == 2 or _curve_stays(pieces[0].curve, P, limits, is_valid_many):
        return pieces, times, V, calc
    D = np.diff(P, axis=0)
    D = D / np.linalg.norm(D, axis=1)[:, None]
    j = 1 + int(np.argmin(np.einsum("ij,ij->i", D[:-1], D[1:])))  # the sharpest turn
    a = _approach_runs(P[: j + 1], limits, space, rate_hz, is_valid_many)
    b = _approach_runs(P[j:], limits, space, rate_hz, is_valid_many)
    return (list(a[0]) + list(b[0]), np.concatenate([a[1], a[1][-1] + b[1][1:]]),
            np.concatenate([a[2], b[2][1:]]), a[3] + b[3])


def _with_approach(path, k: int, limits, mode, rate_hz, is_valid_many, check_resolution_rad,
                   blend_factor, space) -> Trajectory:
    """``path[:k+1]`` timed as asked, then its approach ``path[k:]`` as one motion."""
    P = _as_path(path)
    if not 0 <= k < len(P) - 1:
        raise ValueError(f"approach_start_index must index a waypoint before the last of {len(P)}, got {k}")
    _waypoints(P, limits)  # the limit checks of every waypoint
    if np.any(np.max(np.abs(np.diff(P[k:], axis=0)), axis=1) <= DUPLICATE_TOL_RAD):
        raise ValueError("the approach repeats a waypoint")
    pieces, times, V, calc = _approach_runs(P[k:], limits, space, rate_hz, is_valid_many)
    split = len(pieces) > 1 and bool(np.any(np.all(V[1:-1] == 0.0, axis=1)))
    if split:
        log.info("the approach's smooth curve would leave its certified pieces; it stops at %d "
                 "of its %d inner samples", int(np.sum(np.all(V[1:-1] == 0.0, axis=1))), len(V) - 2)
    if k == 0:
        head = None
    else:
        head = time_parameterize(P[:k + 1], limits, mode, rate_hz, is_valid_many, check_resolution_rad,
                                 blend_factor, space)
    t0 = 0.0 if head is None else head.duration_s
    n_head = 0 if head is None else head.n_segments
    return Trajectory(
        mode=mode, rate_hz=float(rate_hz),
        waypoints=_readonly(P[k:] if head is None else np.concatenate([head.waypoints[:-1], P[k:]])),
        waypoint_times_s=_readonly(np.concatenate([[] if head is None else head.waypoint_times_s[:-1],
                                                   t0 + times])),
        waypoint_velocities=_readonly(np.concatenate([np.zeros((0, 6)) if head is None
                                                      else head.waypoint_velocities[:-1], V])),
        segment_blended=np.concatenate([np.zeros(0, bool) if head is None else head.segment_blended,
                                        np.any(V[:-1] != 0.0, axis=1) | np.any(V[1:] != 0.0, axis=1)]),
        fallback_segments=(() if head is None else head.fallback_segments)
        + (tuple(range(n_head, n_head + len(pieces))) if split else ()),
        calculation_times_s=_readonly(np.concatenate([np.zeros(0) if head is None else head.calculation_times_s,
                                                      np.full(len(pieces), calc / len(pieces))])),
        limits=limits, space=space,
        _segments=(() if head is None else head._segments) + tuple(pieces))
