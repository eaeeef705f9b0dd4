"""Handheld execution: run a timed plan or tour while the hand moves the base, keeping the
tool on its planned path in the world (issue 26; paper I and III-D).

The reference is the planned tool pose in the world: the FK of the timed trajectory at the
plan's base pose, a function of the reference's own clock. Every cycle shares ``track``'s
step (:class:`driver.tracking.TrackingStep`): the IK of the reference pose in the current
base frame with every range, the candidate that continues the plan's branch and the current
range, collision-free with the base where it is, through ruckig's online mode at the motors.
When the reference cannot be held the step degrades as ``track`` does and the reference
clock slows to a pause, waiting for the hand; a pause longer than
``HandheldSettings.replan_after_s`` replans from where the arm is to the remaining goal in
the current base frame (the caller's certified planner).
"""

from __future__ import annotations

import csv
import logging
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Protocol

import numpy as np

from tentacle import ik
from tentacle.core.frames import angle_between, apply_transform, pose_base_from_world, rotate
from tentacle.driver.basefilter import BasePoseFilter
from tentacle.driver.clock import WALL_CLOCK, Clock
from tentacle.driver.errors import DriverError, DriverInputError
from tentacle.driver.guidance import GuidanceSettings
from tentacle.driver.handmotion import BaseMotion
from tentacle.driver.timing import Trajectory, time_parameterize
from tentacle.driver.tracking import (
    LEVELS,
    RECORD_DTYPE,
    TrackSettings,
    TrackingStep,
    _MovedBaseChecker,
    _candidates,
    _percentiles,
)
from tentacle.driver.transmission import Transmission, ticks_from_angle
from tentacle.env.geometry import rpy_from_rotation
from tentacle.ik.branches import branch_of

log = logging.getLogger(__name__)

#: Columns of ``run.csv``, in order (issue 26): one row per control cycle.
RUN_COLUMNS = (("time_s", "ref_time_s", "level") + tuple(f"q_{k}" for k in range(6))
               + tuple(f"base_position_m_{k}" for k in range(3))
               + tuple(f"base_rpy_rad_{k}" for k in range(3))
               + ("tool_error_m", "direction_error_rad", "event"))
#: ``level`` of a cycle without compensation (no IK is solved: the joint path is streamed).
UNCOMPENSATED_LEVEL = -1
#: Handheld execution times the plan under the servo limits scaled by this (velocity,
#: acceleration, jerk), so the online ruckig has the rest to compensate the hand.
TIMING_SCALE = 0.7
#: The run ends once the reference is over, ``settle_s`` has passed and the tool is this
#: close to the goal (metres), or at the time-out.
SETTLED_M = 0.002
#: The first back-off of the aim (metres) when a held arm is pushed into an obstacle.
RETREAT_STEP_M = 0.005
#: Reachability tests of the guidance search per cycle (``track`` runs 12): the guidance is
#: for the person holding the arm, and a search (about 180 tests) still ends within 0.3 s at
#: 200 Hz, while 12 tests a cycle took a quarter of a degraded cycle's compute.
GUIDANCE_TESTS_PER_CYCLE = 3
#: The clock's ramp rate is at least this fraction of ``1 / ramp_s``. The reference goes to
#: the servos as it is (no filter of its own), so its ramps must fit the headroom the
#: reference is given: the first pass's floor of a quarter let the jerk exceed it threefold
#: at the plan's top speed.
MIN_RAMP_FRACTION = 0.05
#: seconds: the low-pass of the tool error the clock's speed bound follows (about 2 Hz,
#: below the 8-12 Hz tremor, which no speed of the clock lets the servos follow)
ERROR_TIME_CONSTANT_S = 0.08
#: Two consecutive waypoints closer than this (radians) with time between them are a dwell.
DWELL_TOL_RAD = 1e-12


def retreat_ladder(max_retreat_m: float) -> tuple:
    """The retreats tried, metres: ``RETREAT_STEP_M`` doubling up to ``max_retreat_m``."""
    out, r = [], RETREAT_STEP_M
    while r <= max_retreat_m * (1.0 + 1e-9):
        out.append(r)
        r *= 2.0
    return tuple(out) or (max_retreat_m,)


class Replanner(Protocol):
    """Plans a collision-free joint path with the base at a given pose (certified checker).

    ``replan(start, T_world_base, position, direction)`` returns a (K, 6) path from ``start``
    to a configuration reaching the world pose, or None when no path was found.
    """

    def __call__(self, start: np.ndarray, T_world_base: np.ndarray, position: np.ndarray,
                 direction: np.ndarray) -> np.ndarray | None: ...


@dataclass(frozen=True)
class HandheldSettings:
    """How to execute in the hand.

    Attributes
    ----------
    compensate : bool, keep the tool on its planned path in the world (False: stream the
        joint path as planned while the hand moves, the baseline)
    track : TrackSettings, the shared per-cycle step (IK degradation, candidates, collisions);
        its guidance runs :data:`GUIDANCE_TESTS_PER_CYCLE` tests a cycle
    ramp_s : float, seconds for the reference clock to go from full speed to a pause, and
        back, where the plan moves slowly; up to twenty times as long where its speed leaves
        the servos no room to change it faster
    replan_after_s : float, seconds paused before replanning
    max_replans : int, replans in one run
    max_retreat_m : float, metres: how far the aim may back off along the tool axis while
        the hand pushes a held arm into an obstacle
    retreat_return_m_s : float, m/s: how fast the aim returns to the reference afterwards
    settle_s : float, seconds run at least after the reference ended (then until the tool is
        within :data:`SETTLED_M` of the goal)
    max_duration_factor : float, the run stops (status "timeout") after this many times the
        reference's duration plus ``max_wait_s``
    max_wait_s : float, seconds
    max_start_offset_m : float, metres: the hand's first pose may be this far from the plan's base
    max_start_offset_rad : float, radians, the same for its orientation
    min_motion_rate_hz : float, a motion file sampled slower than this is refused
    tremor_cutoff_hz : float or None, Hz: aim the IK from the hand's pose filtered above
        this (:class:`driver.basefilter.BasePoseFilter`), compensating drift and reaching and
        leaving the tremor, which the servos cannot follow; collisions are still checked
        where the base is. None (the default): aim from the raw pose. ``benchmarks.handheld``
        measures both; the filter's gain across the families is within what the trials
        vary by
    slow_above_m : float or None, metres: while the tool is further than this from the
        reference, the reference clock's speed bound falls (to ``min_speed_cap`` at the
        ramp's rate), and the correction gets what the slower reference leaves of the
        servos' bounds (at a bound ``c`` the reference moves ``c`` times as fast, ``c^2`` as
        hard and ``c^3`` as jerkily as timed). None: the bound stays 1 (the first pass)
    resume_below_m : float, metres: below this error the bound rises again, as fast as the
        correction's own motion fits within the smaller bounds it then gets
    min_speed_cap : float, in (0, 1]: the lowest bound of the clock's speed from the error
        (a reference the hand leaves unreachable still pauses)
    """

    compensate: bool = True
    track: TrackSettings = field(default_factory=lambda: TrackSettings(
        guidance=GuidanceSettings(tests_per_cycle=GUIDANCE_TESTS_PER_CYCLE)))
    ramp_s: float = 0.25
    replan_after_s: float = 1.0
    max_replans: int = 3
    settle_s: float = 0.3
    max_retreat_m: float = 0.08
    retreat_return_m_s: float = 0.05
    max_duration_factor: float = 4.0
    max_wait_s: float = 20.0
    max_start_offset_m: float = 0.05
    max_start_offset_rad: float = math.radians(10.0)
    min_motion_rate_hz: float = 50.0
    tremor_cutoff_hz: float | None = None
    slow_above_m: float | None = 0.0015
    resume_below_m: float = 0.00075
    min_speed_cap: float = 0.2

    def __post_init__(self):
        for name in ("ramp_s", "replan_after_s", "max_retreat_m", "retreat_return_m_s", "max_duration_factor", "max_wait_s",
                     "max_start_offset_m", "max_start_offset_rad", "min_motion_rate_hz"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0.0):
                raise DriverInputError(f"{name} must be positive, got {v!r}")
        if self.slow_above_m is not None and not (math.isfinite(self.slow_above_m) and self.slow_above_m > 0.0):
            raise DriverInputError(f"slow_above_m must be positive or None, got {self.slow_above_m!r}")
        if not (0.0 <= self.resume_below_m <= (self.slow_above_m or math.inf)):
            raise DriverInputError("resume_below_m must lie in [0, slow_above_m]")
        if not (0.0 < self.min_speed_cap <= 1.0):
            raise DriverInputError(f"min_speed_cap must lie in (0, 1], got {self.min_speed_cap!r}")
        c = self.tremor_cutoff_hz
        if c is not None and not (math.isfinite(c) and c > 0.0):
            raise DriverInputError(f"tremor_cutoff_hz must be positive or None, got {c!r}")
        if self.settle_s < 0.0 or self.max_replans < 0:
            raise DriverInputError("settle_s and max_replans must be >= 0")


def check_hand_motion(motion: BaseMotion, T_world_base, settings: HandheldSettings | None = None) -> None:
    """Refuse a base motion that cannot drive a plan made at ``T_world_base``.

    Raises
    ------
    DriverError
        Fault ``"motion_file"``: sampled slower than ``min_motion_rate_hz`` (the median
        interval), or starting more than ``max_start_offset_m`` / ``max_start_offset_rad``
        from the plan's base pose.
    """
    s = settings or HandheldSettings()
    dt = float(np.median(np.diff(motion.times_s)))
    if 1.0 / dt < s.min_motion_rate_hz:
        raise DriverError(f"{motion.source}: base motion sampled at {1.0 / dt:.3g} Hz, under "
                          f"{s.min_motion_rate_hz:g} Hz", fault="motion_file")
    T0, T = motion.pose(motion.start_s), np.asarray(T_world_base, dtype=float)
    off_m = float(np.linalg.norm(T0[:3, 3] - T[:3, 3]))
    cos = (np.trace(T[:3, :3].T @ T0[:3, :3]) - 1.0) / 2.0
    off_rad = math.acos(min(1.0, max(-1.0, cos)))
    if off_m > s.max_start_offset_m or off_rad > s.max_start_offset_rad:
        raise DriverError(
            f"{motion.source}: the motion starts {100 * off_m:.1f} cm and {math.degrees(off_rad):.1f} deg "
            f"from the plan's base pose (at most {100 * s.max_start_offset_m:g} cm and "
            f"{math.degrees(s.max_start_offset_rad):g} deg)", fault="motion_file")


# -- the reference ---------------------------------------------------------------------------

@dataclass(frozen=True, eq=False)
class ReferencePiece:
    """Part of a timed joint path and the base pose it was planned at: reference times
    ``[start_s, end_s)`` map to the trajectory's ``offset_s + (tau - start_s)``."""

    start_s: float
    end_s: float
    offset_s: float
    trajectory: Trajectory
    T_world_base: np.ndarray

    def state(self, tau: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(q, qd, qdd)`` (6,) each: the planned state at reference time ``tau``."""
        x = self.offset_s + (tau - self.start_s)
        return self.trajectory.sample(min(max(x, 0.0), self.trajectory.duration_s))


@dataclass(frozen=True, eq=False)
class WorldReference:
    """The planned tool pose in the world as a function of reference time.

    Attributes
    ----------
    arm : ik.Arm
    pieces : tuple of ReferencePiece, back to back (a replan replaces the rest of a leg)
    goals_s : tuple of float, reference times at which a goal is reached (each tour leg's
        end, the plan's end); a replan heads for the next one
    dwells_s : tuple of (float, float), reference-time intervals held still at a target
    """

    arm: object
    pieces: tuple
    goals_s: tuple
    dwells_s: tuple

    @classmethod
    def of(cls, trajectory: Trajectory, T_world_base, arm) -> "WorldReference":
        """The reference of a timed plan or tour executed at its base pose ``T_world_base``.

        A tour's dwells are the trajectory's still segments (a target repeated); each begins
        at a goal.
        """
        W, t = trajectory.waypoints, trajectory.waypoint_times_s
        still = np.all(np.abs(np.diff(W, axis=0)) <= DWELL_TOL_RAD, axis=1) & (np.diff(t) > 0)
        dwells = tuple((float(t[k]), float(t[k + 1])) for k in np.flatnonzero(still))
        goals = tuple(sorted({a for a, _ in dwells} | {float(t[-1])}))
        T = np.array(T_world_base, dtype=float)
        return cls(arm, (ReferencePiece(0.0, trajectory.duration_s, 0.0, trajectory, T),), goals, dwells)

    @property
    def duration_s(self) -> float:
        return self.pieces[-1].end_s

    def _piece(self, tau: float) -> ReferencePiece:
        for p in self.pieces:
            if tau < p.end_s:
                return p
        return self.pieces[-1]

    def sample(self, tau: float) -> tuple[np.ndarray, np.ndarray, tuple]:
        """``(p_world (3,), d_world (3,), (q, qd, qdd))`` at reference time ``tau``: the tool
        pose, and the planned joint state (in the base frame the piece was planned at)."""
        return self.sample_with_base_pose(tau)[:3]

    def sample_with_base_pose(self, tau: float) -> tuple:
        """:meth:`sample` and the planned tool pose in the base frame it was planned in,
        ``(p_world, d_world, (q, qd, qdd), p_base, d_base)``: one FK for both."""
        piece = self._piece(tau)
        state = piece.state(tau)
        p, d = self.arm.fk(state[0])
        return apply_transform(piece.T_world_base, p), rotate(piece.T_world_base, d), state, p, d

    def pose(self, tau: float) -> tuple[np.ndarray, np.ndarray]:
        """The world tool pose ``(p_world (3,), d_world (3,))`` at reference time ``tau``."""
        p, d, _ = self.sample(tau)
        return p, d

    def in_dwell(self, tau: float) -> bool:
        return any(a <= tau <= b for a, b in self.dwells_s)

    def next_goal_s(self, tau: float) -> float:
        """The first goal time after ``tau`` (the end when none is left)."""
        return next((g for g in self.goals_s if g > tau + 1e-9), self.duration_s)

    def replaced(self, tau: float, trajectory: Trajectory, T_world_base) -> "WorldReference":
        """This reference with ``[tau, next goal)`` replaced by ``trajectory`` (planned at
        ``T_world_base``), and everything after that goal shifted to follow it."""
        goal = self.next_goal_s(tau)
        shift = tau + trajectory.duration_s - goal
        keep = [ReferencePiece(p.start_s, min(p.end_s, tau), p.offset_s, p.trajectory, p.T_world_base)
                for p in self.pieces if p.start_s < tau]
        keep.append(ReferencePiece(tau, tau + trajectory.duration_s, 0.0, trajectory,
                                   np.array(T_world_base, dtype=float)))
        for p in self.pieces:
            if p.end_s > goal + 1e-9:  # what follows the goal, shifted to follow the new path
                a = max(p.start_s, goal)
                keep.append(ReferencePiece(a + shift, p.end_s + shift, p.offset_s + (a - p.start_s),
                                           p.trajectory, p.T_world_base))
        return WorldReference(
            self.arm, tuple(keep),
            tuple(g if g <= tau + 1e-9 else g + shift for g in self.goals_s),
            tuple((a, b) if b <= tau + 1e-9 else (a + shift, b + shift) for a, b in self.dwells_s))


# -- the log -----------------------------------------------------------------------------------

@dataclass(frozen=True, eq=False)
class RunLog:
    """``run.csv``: one row per control cycle of a handheld execution (issue 26).

    Attributes
    ----------
    time_s : (N,) float, seconds, the cycle's time (the base motion's clock)
    ref_time_s : (N,) float, seconds, the reference clock (the timed plan's time)
    level : (N,) int, IK level of the reference (5..2; 0 nothing reached; -1 uncompensated)
    q : (N, 6) float, radians, commanded
    base_position_m : (N, 3) float, metres, world
    base_rpy_rad : (N, 3) float, radians, URDF roll-pitch-yaw of the base in the world
    tool_error_m : (N,) float, metres, commanded tool tip vs the reference, in the world
    direction_error_rad : (N,) float, radians
    event : tuple of str, what happened at the cycle ("" for nothing; several joined by "; ")
    """

    time_s: np.ndarray
    ref_time_s: np.ndarray
    level: np.ndarray
    q: np.ndarray
    base_position_m: np.ndarray
    base_rpy_rad: np.ndarray
    tool_error_m: np.ndarray
    direction_error_rad: np.ndarray
    event: tuple

    def __len__(self) -> int:
        return int(self.time_s.shape[0])

    def T_world_base(self, k: int) -> np.ndarray:
        """(4, 4) the base pose of row ``k``."""
        from tentacle.env.geometry import transform_from_pose

        return transform_from_pose(self.base_position_m[k], self.base_rpy_rad[k])

    def write(self, path) -> Path:
        path = Path(path)
        with path.open("w", newline="") as f:
            w = csv.writer(f)
            w.writerow(RUN_COLUMNS)
            for k in range(len(self)):
                w.writerow([repr(float(self.time_s[k])), repr(float(self.ref_time_s[k])), int(self.level[k]),
                            *(repr(float(v)) for v in self.q[k]),
                            *(repr(float(v)) for v in self.base_position_m[k]),
                            *(repr(float(v)) for v in self.base_rpy_rad[k]),
                            repr(float(self.tool_error_m[k])), repr(float(self.direction_error_rad[k])),
                            self.event[k]])
        log.info("wrote %d cycles to %s", len(self), path)
        return path

    @classmethod
    def read(cls, path) -> "RunLog":
        """Read a ``run.csv``; raises ``DriverError`` (fault ``"run_file"``) naming the row."""
        path = Path(path)

        def fail(msg):
            return DriverError(f"{path}: {msg}", fault="run_file")

        try:
            rows = list(csv.reader(path.read_text().splitlines()))
        except OSError as exc:
            raise fail(f"cannot read: {exc.strerror or exc}") from exc
        if not rows or tuple(h.strip() for h in rows[0]) != RUN_COLUMNS:
            raise fail(f"not a handheld run log: the header must be {','.join(RUN_COLUMNS)}")
        rows = [r for r in rows[1:] if r]
        if not rows:
            raise fail("no cycles")
        data = np.empty((len(rows), len(RUN_COLUMNS) - 1))
        for i, r in enumerate(rows, start=2):
            if len(r) != len(RUN_COLUMNS):
                raise fail(f"row {i} has {len(r)} fields, expected {len(RUN_COLUMNS)}")
            try:
                data[i - 2] = [float(v) for v in r[:-1]]
            except ValueError:
                raise fail(f"row {i}: a field is not a number") from None
        if not np.all(np.isfinite(data[:, :15])):
            raise fail("non-finite time, configuration or base pose")
        return cls(data[:, 0], data[:, 1], data[:, 2].astype(int), data[:, 3:9], data[:, 9:12],
                   data[:, 12:15], data[:, 15], data[:, 16], tuple(r[-1] for r in rows))


# -- results -------------------------------------------------------------------------------------

@dataclass(frozen=True)
class HandheldEvent:
    """Something that happened: ``kind`` is "level" (detail: the new level), "pause",
    "resume", "replan" (detail: the latency, seconds), "replan_failed", "retreat" (the aim
    backs off along the tool axis, out of an obstacle the hand pushes the arm into; detail:
    the retreat, metres), or
    "timeout"."""

    time_s: float
    ref_time_s: float
    kind: str
    detail: float = math.nan

    def text(self) -> str:
        if self.kind == "level":
            return f"level {int(self.detail)}"
        if self.kind in ("replan", "replan_failed"):
            return f"{self.kind} {1e3 * self.detail:.1f} ms"
        if self.kind == "retreat" and math.isfinite(self.detail):
            return f"retreat {1e3 * self.detail:.0f} mm"
        return self.kind


@dataclass(frozen=True)
class HandheldSummary:
    """Figures of a handheld run.

    Attributes
    ----------
    duration_s : float, seconds of the run
    reference_duration_s : float, seconds, the plan's timed duration at a fixed base
    time_at_level_s : dict int -> float, seconds at each level (5, 4, 3, 2, 0; -1 uncompensated)
    fraction_at_level5 : float
    position_error_m, direction_error_rad : dict, percentiles over all cycles
    position_error_level5_m, direction_error_level5_rad : dict, percentiles at level 5
    dwell_position_error_max_m : float, metres, largest tool error while the reference dwells
        (NaN without a dwell)
    n_pauses, n_replans, n_failed_replans : int
    replan_latency_s : tuple of float, seconds
    cycle_compute_s : dict, percentiles of the per-cycle compute time (wall clock)
    n_held : int, cycles with no valid candidate
    n_late_cycles : int
    """

    duration_s: float
    reference_duration_s: float
    time_at_level_s: dict
    fraction_at_level5: float
    position_error_m: dict
    direction_error_rad: dict
    position_error_level5_m: dict
    direction_error_level5_rad: dict
    dwell_position_error_max_m: float
    n_pauses: int
    n_replans: int
    n_failed_replans: int
    replan_latency_s: tuple
    cycle_compute_s: dict
    n_held: int
    n_late_cycles: int


@dataclass(frozen=True, eq=False)
class HandheldResult:
    """What a handheld execution did.

    Attributes
    ----------
    status : {"completed", "interrupted", "timeout"}
    log : RunLog, one row per cycle (``run.csv``)
    events : tuple of HandheldEvent
    summary : HandheldSummary
    records : structured array of ``driver.tracking.RECORD_DTYPE``, the shared step's full
        record of each cycle (None without compensation)
    in_dwell : (N,) bool, the reference was dwelling at a target
    rate_hz : float
    compensated : bool
    """

    status: str
    log: RunLog
    events: tuple
    summary: HandheldSummary
    records: np.ndarray | None
    in_dwell: np.ndarray
    rate_hz: float
    compensated: bool


# -- the loop --------------------------------------------------------------------------------------

class _Rows:
    """Growing per-cycle columns of the run log."""

    def __init__(self):
        self.cols = {k: [] for k in ("time_s", "ref_time_s", "level", "q", "base_position_m",
                                     "base_rpy_rad", "tool_error_m", "direction_error_rad", "event",
                                     "in_dwell", "compute_s", "held")}

    def add(self, **row) -> None:
        for k, v in row.items():
            self.cols[k].append(v)

    def __len__(self):
        return len(self.cols["time_s"])

    def log(self) -> RunLog:
        c = self.cols
        a = {k: np.array(c[k], dtype=float).reshape((len(self), -1) if k in ("q", "base_position_m",
                                                                             "base_rpy_rad") else (len(self),))
             for k in ("time_s", "ref_time_s", "q", "base_position_m", "base_rpy_rad", "tool_error_m",
                       "direction_error_rad")}
        return RunLog(a["time_s"], a["ref_time_s"], np.array(c["level"], dtype=int), a["q"],
                      a["base_position_m"], a["base_rpy_rad"], a["tool_error_m"],
                      a["direction_error_rad"], tuple(c["event"]))


def _smoothstep_inverse(speed: float) -> float:
    """The u in [0, 1] with 3 u^2 - 2 u^3 = ``speed``."""
    return 0.5 - math.sin(math.asin(1.0 - 2.0 * min(max(speed, 0.0), 1.0)) / 3.0)


def _tool_error(arm, q, T, p_world, d_world) -> tuple[float, float]:
    p, d = arm.fk(q)
    return (float(np.linalg.norm(apply_transform(T, p) - p_world)),
            angle_between(rotate(T, d), d_world))


class _Compensated:
    """The compensating loop's state: the reference, its clock, the shared step, the events."""

    settles = True  # the run ends with the tool settled on the goal

    def __init__(self, reference: WorldReference, motion: BaseMotion, stepper: TrackingStep,
                 settings: HandheldSettings, replanner: Replanner | None, limits, rate_hz: float):
        self.ref = reference
        self.motion = motion
        self.step = stepper
        self.s = settings
        self.replanner = replanner
        self.limits = limits
        self.rate_hz = rate_hz
        self.dt = 1.0 / rate_hz
        self.tau = -1.0 / rate_hz  # the first cycle aims at reference time 0
        self.speed = 1.0
        self.go = True  # the last cycle held the reference: the clock may run
        self.u = 1.0  # the clock's ramp parameter (speed = smoothstep(u))
        self.cap = 1.0  # the clock's speed bound from the tool error (slow_above_m)
        self.slow_error_m = 0.0  # the tool error, low-passed (ERROR_TIME_CONSTANT_S)
        self.accel = 0.0  # the clock speed's rate, 1/s
        self.plan_state = None  # (qd, qdd) of the plan at the last reference time
        self.paused_s = 0.0
        self.level = None
        self.retreat_m = 0.0  # the aim backed off along the tool axis (metres)
        self.ladder = retreat_ladder(settings.max_retreat_m)
        self.rung = 0  # the retreat ladder's rung to try next
        self.pending = None  # (time the replan is ready, the replanned reference)
        self.n_replans = 0
        self.events: list[HandheldEvent] = []
        self.records: list = []
        c = settings.tremor_cutoff_hz
        self.filter = None if c is None else BasePoseFilter(c, rate_hz)

    def _event(self, t: float, kind: str, detail: float = math.nan) -> HandheldEvent:
        e = HandheldEvent(float(t), float(self.tau), kind, float(detail))
        self.events.append(e)
        log.info("t = %.3f s (reference %.3f s): %s", t, self.tau, e.text())
        return e

    def cycle(self, t: float, rows: _Rows) -> None:
        """One control cycle at time ``t``: the command sent now is where the servos are one
        period on, so it aims at the reference one (reference-clock) period on."""
        t0 = time.perf_counter()
        ev = []
        if self.pending is not None and t >= self.pending[0]:
            self.ref, self.pending = self.pending[1], None
        self._clock(t, self.go, ev)
        self.tau = min(self.tau + self.speed * self.dt, self.ref.duration_s)
        T = self.motion.pose(t)
        T_aim = T if self.filter is None else self.filter.update(T)
        p, d, (q_plan, qd_plan, qdd_plan), p_b, d_b = self.ref.sample_with_base_pose(self.tau)
        self.plan_state = (qd_plan, qdd_plan)
        rec = np.zeros((), dtype=RECORD_DTYPE)
        # near the planned configuration at the current base: its branch and its range; the
        # plan's velocity and acceleration (at the reference clock's speed) as feed-forward
        self.step.step(t, T, p - self.retreat_m * d, d, rec, q_near=q_plan,
                       branch=branch_of(self.step.arm, q_plan, p_b, d_b)[0],
                       qd_near=self.speed * qd_plan,
                       qdd_near=self.speed ** 2 * qdd_plan + self.accel * qd_plan, T_aim=T_aim)
        self.records.append(rec)
        self._retreat(t, T, T_aim, p, d, q_plan, rec, ev)
        err_p, err_d = _tool_error(self.step.arm, np.array(rec["q"]), T, p, d)
        self._speed_cap(float(rec["position_error_m"]))
        level = int(rec["level"])
        if level != self.level:
            if self.level is not None:
                ev.append(self._event(t, "level", level))
            self.level = level
        # held: at level 5, or below it by a damped target within damped_hold_m of the pose
        ok = (level == 5 or self.step.holding) and not rec["held"]
        self.go = ok
        if self.step.stopped:
            # a safety stop put the reference's filter at rest on this cycle's reference
            # state: the clock stops with it, so the reference resumes from rest as well
            if self.speed > 0.0:
                ev.append(self._event(t, "pause"))
            self.u = self.speed = self.accel = 0.0
        if not self.go and self.speed == 0.0:
            self.paused_s += self.dt
            if self.paused_s >= self.s.replan_after_s and self.pending is None:
                ev.append(self._replan(t, T, np.array(rec["q"])))
        else:
            self.paused_s = 0.0
        rows.add(time_s=t, ref_time_s=self.tau, level=level, q=np.array(rec["q"]),
                 base_position_m=T[:3, 3].copy(), base_rpy_rad=np.array(rec["base_rpy_rad"]),
                 tool_error_m=err_p, direction_error_rad=err_d,
                 event="; ".join(e.text() for e in ev), in_dwell=self.ref.in_dwell(self.tau),
                 compute_s=time.perf_counter() - t0, held=bool(rec["held"]))

    def _retreat(self, t: float, T, T_aim, p, d, q_plan, rec, ev: list) -> None:
        """Back the tool off along its axis while the hand pushes a held arm into an obstacle
        (the held command collides with the base where it is now).

        The aim moves to the shortest retreat on the ladder (``RETREAT_STEP_M``, doubling up
        to ``max_retreat_m``) whose pose the IK reaches exactly with a solution free where
        the base is, so a retreat never backs off to where nothing is reachable. One rung
        is tried per cycle, shortest first (a cycle's compute stays bounded); while none is
        free the aim stays. It returns to the reference at ``retreat_return_m_s`` while the
        arm moves."""
        checker = self.step.checker
        if rec["held"] and checker is not None and not checker.is_valid_many(np.array(rec["q"])[None], T)[0]:
            rung = self.ladder[self.rung % len(self.ladder)]
            r = self._free_retreat(T, T_aim, p, d, q_plan, (rung,))
            self.rung = 0 if r is not None else self.rung + 1
            if r is not None and r != self.retreat_m:
                if self.retreat_m == 0.0:
                    ev.append(self._event(t, "retreat", r))
                self.retreat_m = r
        else:
            self.rung = 0
            if not rec["held"]:
                self.retreat_m = max(0.0, self.retreat_m - self.s.retreat_return_m_s * self.dt)

    def _free_retreat(self, T, T_aim, p, d, q_plan, rungs) -> float | None:
        """The first retreat (metres) of ``rungs`` with a free exact solution, or None."""
        st = self.step
        for r in rungs:
            pb, db = pose_base_from_world(T_aim, p - r * d, d)
            res = ik.solve(st.arm, pb, db, degrade_to=5)
            if res.level == 5:
                cands, _ = _candidates(st.arm, res, q_plan, st.branch_prev, st.s.candidates_per_range, full=True)
                if st.checker.is_valid_many(np.array([c[0] for c in cands]), T).any():
                    return r
        return None

    def _speed_cap(self, error_m: float) -> None:
        """Lower the clock's speed bound while the tool lags its reference by more than
        ``slow_above_m`` (``error_m``: the command against the aim, base frame), raise it
        below ``resume_below_m`` once the correction's motion fits the bounds it then gets;
        and give the correction the headroom of the bound (the clock's speed while it is
        still above a lowered bound)."""
        split = self.step.split
        if self.s.slow_above_m is None or split is None:
            return
        # the error's slow part: the tremor cannot be followed, and slowing would not help it
        a = self.dt / (ERROR_TIME_CONSTANT_S + self.dt)
        self.slow_error_m += a * (error_m - self.slow_error_m)
        error_m = self.slow_error_m
        step = self.dt / self.s.ramp_s
        if error_m > self.s.slow_above_m:
            self.cap = max(self.s.min_speed_cap, self.cap - step)
        elif error_m < self.s.resume_below_m and self.cap < 1.0:
            up = min(1.0, self.cap + step)
            if split.fits(up):
                self.cap = up
        split.set_cap(max(self.cap, self.speed))

    def _clock(self, t: float, go: bool, ev: list) -> None:
        """Run the reference clock up toward its speed bound (``cap``, 1 unless the tool
        lags) while the reference is held, down to a pause when it is not; smoothly
        (smoothstep, over ``ramp_s`` at the fastest), and no faster than keeps the slowed
        reference a state the servos can follow: the acceleration the clock adds,
        ``speed' qd``, fits in what the plan's own ``speed^2 qdd`` leaves of the reference's
        bound at the cap, and the jerk it adds, ``speed'' qd``, in the reference's jerk
        reserve (:meth:`_ramp_rate`)."""
        was = self.speed
        u_to = _smoothstep_inverse(self.cap) if go else 0.0
        if self.u < u_to:
            self.u = min(u_to, self.u + self.dt * self._ramp_rate())
        elif self.u > u_to:
            self.u = max(u_to, self.u - self.dt * self._ramp_rate())
        self.speed = self.u * self.u * (3.0 - 2.0 * self.u)
        self.accel = (self.speed - was) / self.dt  # the speed's rate, for the feed-forward
        if was > 0.0 and self.speed == 0.0:
            ev.append(self._event(t, "pause"))
        elif was == 0.0 and self.speed > 0.0:
            ev.append(self._event(t, "resume"))

    def _ramp_rate(self) -> float:
        """du/dt, 1/s: ``1 / ramp_s``, or less where the plan moves fast (at the last
        reference state, per axis of the timing space), but never under a twentieth of it
        (:data:`MIN_RAMP_FRACTION`: a pause takes at most 5 s)."""
        fastest = 1.0 / self.s.ramp_s
        split = self.step.split
        if split is None or self.plan_state is None:
            return fastest
        qd, qdd = self.plan_state
        sp = split.ref_space
        bound_a = split.reference_bounds(max(self.cap, self.speed))[1]
        v, a = np.abs(sp.from_joint(qd)), np.abs(sp.from_joint(qdd))
        k = 6.0 * self.u * (1.0 - self.u)  # d speed / du of the smoothstep
        k2 = 6.0 * abs(1.0 - 2.0 * self.u)  # |d^2 speed / du^2|
        room = np.maximum(bound_a - self.speed ** 2 * a, 0.0)
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):  # inf: no bound
            r_acc = np.where(k * v > 0.0, room / (k * v), np.inf)
            # the jerk the clock adds, speed'' qd, within the reference's jerk reserve over
            # the plan's own bound
            r_jerk = np.where(k2 * v > 0.0, np.sqrt(split.jerk_room / (k2 * v)), np.inf)
        r = float(min(np.min(r_acc), np.min(r_jerk)))
        return min(fastest, max(MIN_RAMP_FRACTION * fastest, r))

    def _replan(self, t: float, T, q_now) -> HandheldEvent:
        """Plan from ``q_now`` to the next goal with the base at ``T``; the new reference takes
        over once the planning time has passed (the loop keeps cycling meanwhile)."""
        self.paused_s = 0.0
        if self.replanner is None or self.n_replans >= self.s.max_replans:
            self.paused_s = -math.inf  # no more replans: wait for the hand
            return self._event(t, "replan_failed", 0.0)
        self.n_replans += 1
        p_goal, d_goal = self.ref.pose(self.ref.next_goal_s(self.tau))
        t0 = time.perf_counter()
        path = self.replanner(q_now, T, p_goal, d_goal)
        latency = time.perf_counter() - t0
        if path is None:
            return self._event(t, "replan_failed", latency)
        traj = time_parameterize(np.asarray(path, dtype=float), self.limits, "exact", self.rate_hz)
        self.pending = (t + latency, self.ref.replaced(self.tau, traj, T))
        self.speed = 0.0
        return self._event(t, "replan", latency)

    @property
    def done(self) -> bool:
        return self.tau >= self.ref.duration_s and self.pending is None


class _Uncompensated:
    """The baseline: the joint path streamed as planned while the hand moves the base."""

    settles = False  # the tool is where the hand puts it: the run ends after settle_s

    def __init__(self, reference: WorldReference, motion: BaseMotion, rate_hz: float):
        self.ref = reference
        self.motion = motion
        self.dt = 1.0 / rate_hz
        self.tau = 0.0
        self.events: list = []
        self.records = None

    def cycle(self, t: float, rows: _Rows) -> None:
        t0 = time.perf_counter()
        T = self.motion.pose(t)
        p, d, (q, _, _) = self.ref.sample(self.tau)
        e_p, e_d = _tool_error(self.ref.arm, q, T, p, d)
        rows.add(time_s=t, ref_time_s=self.tau, level=UNCOMPENSATED_LEVEL, q=q,
                 base_position_m=T[:3, 3].copy(), base_rpy_rad=rpy_from_rotation(T[:3, :3]),
                 tool_error_m=e_p, direction_error_rad=e_d, event="",
                 in_dwell=self.ref.in_dwell(self.tau), compute_s=time.perf_counter() - t0, held=False)
        self.tau = min(self.tau + self.dt, self.ref.duration_s)

    @property
    def done(self) -> bool:
        return self.tau >= self.ref.duration_s


def run_handheld(trajectory: Trajectory, base_motion: BaseMotion, T_world_base, arm, *,
                 checker=None, replanner: Replanner | None = None,
                 settings: HandheldSettings | None = None, q0=None, bus=None,
                 transmission: Transmission | None = None, limits=None,
                 on_cycle: Callable[[dict], None] | None = None,
                 clock: Clock = WALL_CLOCK) -> HandheldResult:
    """Execute ``trajectory`` (timed at the base pose ``T_world_base``) while the base follows
    ``base_motion``; in simulated time without a bus, else paced by ``clock`` on the bus.

    Parameters
    ----------
    trajectory : Trajectory, the timed plan or tour (its rate is the control rate)
    base_motion : BaseMotion, ``T_world_base`` over time; the run starts at its first sample
    T_world_base : (4, 4) float, the base pose the plan was made at
    arm : ik.Arm
    checker : env.CollisionChecker, optional
        Checks each cycle's candidates with the base where it is (``is_valid_many(Q,
        T_world_base=...)``); None: no collision check (``settings.track.check_collisions``
        must then be False). With a margin (``clearance_m > 0``), a command inside the
        margin may still be sent while it leads on toward a free target without contact
        (the same checker without its margin, ``with_margin(0.0)``, tells).
    replanner : Replanner, optional, called after a long pause (None: wait for the hand)
    settings : HandheldSettings, optional
    q0 : (6,) float, optional, where the arm is (default the trajectory's start)
    bus : driver.ServoBus, optional, connected and calibrated into ``transmission``
    transmission : Transmission, the calibrated transmission when a bus is given
    limits : JointLimits, optional
        What the online ruckig may use (default the trajectory's). Timing the plan under
        scaled limits (``HandheldSettings``-free: the caller's choice, see
        :data:`TIMING_SCALE`) leaves these the headroom to compensate the hand.
    on_cycle : callable, optional, called after each cycle with a dict of its ``run.csv``
        row (progress, live display)
    clock : Clock, what a run with a bus is paced by

    Returns
    -------
    HandheldResult
    """
    s = settings or HandheldSettings()
    if not isinstance(base_motion, BaseMotion):
        raise DriverInputError(f"base_motion must be a driver.BaseMotion, got {type(base_motion).__name__}")
    check_hand_motion(base_motion, T_world_base, s)
    if s.compensate and s.track.check_collisions and checker is None:
        raise DriverInputError("compensated handheld execution needs a collision checker "
                               "(or settings.track.check_collisions=False)")
    ref = WorldReference.of(trajectory, T_world_base, arm)
    rate = trajectory.rate_hz
    q_start = trajectory.waypoints[0] if q0 is None else np.asarray(q0, dtype=float)
    if s.compensate:
        moved = _MovedBaseChecker(checker) if s.track.check_collisions else None
        # with a margin, the contact test beside it: a command may move on inside the margin
        # toward its free target, never into contact
        contact = (_MovedBaseChecker(checker.with_margin(0.0))
                   if moved is not None and getattr(checker, "clearance_m", 0.0) > 0.0 else None)
        limits = limits or trajectory.limits
        stepper = TrackingStep(arm, rate, limits, s.track, moved, q_start, trajectory.space,
                               reference_limits=trajectory.limits, contact=contact)
        loop = _Compensated(ref, base_motion, stepper, s, replanner, trajectory.limits, rate)
    else:
        loop = _Uncompensated(ref, base_motion, rate)
    status, rows, n_late = _run(loop, base_motion.start_s, s, ref.duration_s, rate, bus,
                                transmission or Transmission(), on_cycle, clock)
    return _result(status, rows, loop, ref, trajectory.duration_s, rate, n_late, s.compensate)


def _run(loop, t0: float, s: HandheldSettings, ref_duration_s: float, rate: float, bus,
         tr: Transmission, on_cycle, clock: Clock):
    """Cycle until the reference is done and settled, or the time runs out."""
    rows = _Rows()
    dt = 1.0 / rate
    max_cycles = int(math.ceil((s.max_duration_factor * ref_duration_s + s.max_wait_s) * rate))
    settle = int(math.ceil(s.settle_s * rate))
    status, n_late, after_end = "timeout", 0, 0
    wall0 = clock.now()
    try:
        for k in range(max_cycles):
            t = t0 + k * dt
            if bus is not None:
                deadline = wall0 + k * dt
                now = clock.now()
                if deadline > now:
                    clock.sleep(deadline - now)
                elif now - deadline > 0.5 * dt:
                    n_late += 1
            loop.cycle(t, rows)
            if bus is not None:
                bus.write_goals(ticks_from_angle(tr.motor_from_joint(rows.cols["q"][-1])))
            if on_cycle is not None:
                on_cycle({c: v[-1] for c, v in rows.cols.items()})
            after_end = after_end + 1 if loop.done else 0
            if after_end > settle and (not loop.settles or rows.cols["tool_error_m"][-1] <= SETTLED_M):
                status = "completed"
                break
    except KeyboardInterrupt:
        log.warning("handheld execution interrupted after %d cycles", len(rows))
        status = "interrupted"
    if status == "timeout":
        loop.events.append(HandheldEvent(t0 + len(rows) * dt, loop.tau, "timeout"))
        log.warning("handheld execution stopped: the reference did not finish in time")
    return status, rows, n_late


def _result(status, rows: _Rows, loop, ref: WorldReference, fixed_s: float, rate: float, n_late: int,
            compensated: bool) -> HandheldResult:
    if len(rows) == 0:
        raise DriverError("the handheld execution ran no cycle", fault="handheld")
    lg = rows.log()
    dwell = np.array(rows.cols["in_dwell"], dtype=bool)
    w = np.full(len(lg), 1.0 / rate)
    lev5 = lg.level == 5
    kinds = [e.kind for e in loop.events]
    summary = HandheldSummary(
        duration_s=float(w.sum()),
        reference_duration_s=float(fixed_s),
        time_at_level_s={L: float(w[lg.level == L].sum()) for L in LEVELS + (UNCOMPENSATED_LEVEL,)},
        fraction_at_level5=float(lev5.mean()),
        position_error_m=_percentiles(lg.tool_error_m),
        direction_error_rad=_percentiles(lg.direction_error_rad),
        position_error_level5_m=_percentiles(lg.tool_error_m[lev5]),
        direction_error_level5_rad=_percentiles(lg.direction_error_rad[lev5]),
        dwell_position_error_max_m=float(lg.tool_error_m[dwell].max()) if dwell.any() else math.nan,
        n_pauses=kinds.count("pause"),
        n_replans=kinds.count("replan"),
        n_failed_replans=kinds.count("replan_failed"),
        replan_latency_s=tuple(e.detail for e in loop.events if e.kind == "replan"),
        cycle_compute_s=_percentiles(rows.cols["compute_s"]),
        n_held=int(np.sum(rows.cols["held"])),
        n_late_cycles=int(n_late),
    )
    recs = np.array(loop.records, dtype=RECORD_DTYPE) if loop.records is not None else None
    return HandheldResult(status, lg, tuple(loop.events), summary, recs, dwell, float(rate), compensated)
