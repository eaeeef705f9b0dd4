"""Handheld tracking: keep the tool on an inspection pose while the hand moves the base, and
guide the user when the pose leaves the arm's reach (paper I and III-D; issue 8).

Every cycle of :func:`track`: read the base pose, express the target in the base frame,
solve the IK with graceful degradation, pick the configuration nearest the current one on
the same branch, reject collisions (with the base where it is now), and hand it to
ruckig's online mode as the new target; the jerk-limited output goes to the servos or to
the recording.
"""

from __future__ import annotations

import csv
import logging
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np
import ruckig

from tentacle import ik
from tentacle.core.frames import angle_between, horizontal, pose_base_from_world
from tentacle.env.geometry import rpy_from_rotation
from tentacle.driver.clock import WALL_CLOCK, Clock
from tentacle.driver.errors import DriverError
from tentacle.driver.guidance import GuidanceSettings, GuidanceTracker
from tentacle.driver.handmotion import BaseMotion
from tentacle.driver.limits import JointLimits
from tentacle.driver.ruckig_input import OK, TimingSpace, ruckig_input_in
from tentacle.driver.timing import DEFAULT_SPACE
from tentacle.driver.transmission import Transmission, ticks_from_angle
from tentacle.ik.branches import branch_of  # noqa: F401  (re-exported by driver)
from tentacle.ik.damped import damping_at, solve_damped, warm

log = logging.getLogger(__name__)

LEVELS = (5, 4, 3, 2, 0)
#: Corrections (rad) and their rates (rad/s) below this are exactly zero for ruckig.
SNAP_RAD = 1e-9
#: A moving reference's own filter may use this many times the bounds it was timed under.
REFERENCE_MARGIN = 1.15
#: metres: the tool error one unit of direction error is worth in the damped solution
DAMPED_DIRECTION_M = 0.1
#: Fields of one cycle's record (structured dtype of ``TrackingResult.records``).
RECORD_DTYPE = np.dtype([
    ("time_s", "f8"),
    ("level", "i1"),  # level of the IK of this cycle's target (0: nothing reached, held)
    ("position_error_m", "f8"),  # tool tip of the commanded q vs the target
    ("direction_error_rad", "f8"),  # tool direction of the commanded q vs the target
    ("ik_position_error_m", "f8"),  # the IK's achieved pose vs the target (degradation)
    ("ik_direction_error_rad", "f8"),
    ("q", "f8", (6,)),  # commanded (ruckig output), rad
    ("qd", "f8", (6,)),  # rad/s
    ("qdd", "f8", (6,)),  # rad/s^2
    ("q_target", "f8", (6,)),  # the IK configuration given to ruckig, rad
    ("branch", "i1", (3,)),  # (l3_sign, base_elbow, tip_elbow) of q_target; zeros at level 2
    ("branch_kept", "?"),  # the previous cycle's branch was still available
    ("collision_rejected", "i2"),  # candidates rejected by the checker this cycle
    ("held", "?"),  # no valid candidate: the previous target was kept
    ("cycle_compute_s", "f8"),  # wall-clock compute time of the cycle, seconds
    ("cycle_cpu_s", "f8"),  # CPU time of the cycle (this thread), seconds: immune to contention
    ("guidance_m", "f8", (3,)),  # base move to get back to level 5, world frame, metres
    ("base_position_m", "f8", (3,)),  # base origin in the world
    ("base_rpy_rad", "f8", (3,)),  # base orientation in the world (URDF roll-pitch-yaw)
    ("approach", "?"),  # part of the move from the start configuration to the first target
])


@dataclass(frozen=True)
class TrackSettings:
    """How to track.

    Attributes
    ----------
    degrade_to : int, lowest IK level used (2-5); every cycle solves its own target exactly,
        warm-started from the previous cycle's result
    degrade_method : str, the IK's degradation search (``ik.solve``'s ``degrade_method``:
        "events", or the old "scan" to compare)
    candidates_per_range : int, extra s samples per same-branch range tried when the nearest
        candidate collides
    check_collisions : bool, reject colliding targets (needs the checker)
    velocity_feedforward : bool
        Give ruckig the target's joint velocity (finite differences, low-passed with
        ``feedforward_time_constant_s`` and clipped to 90 % of the limits) rather than zero,
        so slow drift is followed without lag (following a moving reference: the rate of the
        correction). Off by default: with the servo-derived limits it made the level-5 error
        worse in every synthetic-hand case we tried, in handheld execution too (the
        low-passed rate of a target jittering with the tremor lags and overshoots).
    feedforward_time_constant_s : float, seconds
    jump_rad : float, radians, a target step above which the feed-forward is reset; and,
        following a moving reference, how far an exact candidate may lie from the damped one
        before it counts as a jump (``damping_m``)
    damping_m : float or None, metres per radian: following a moving reference (handheld
        execution), the target may be the damped least-squares solution about the
        reference's configuration (``ik.damped``, warm-started each cycle), with at most
        this damping near a singular configuration (``ik.damped.damping_at``): exact to
        within micrometres elsewhere, and a bounded correction near one, where the exact
        solution nearest the plan can jump by a radian for a millimetre of hand. It is the
        target when it comes within ``damped_hold_m`` of the pose, or when the exact (or, below
        level 5, the degraded) candidate is more than ``jump_rad`` from it and it comes
        within ``damped_max_m``; when it collides, the exact candidates follow. Below level 5
        (the pose just out of reach, e.g. where the plan crosses a singular configuration)
        it holds the reference only within ``damped_hold_m``. None: always the exact
        solution nearest the reference's configuration (the first pass, kept to compare)
    damped_iterations : int, Gauss-Newton steps of the damped solution a cycle (warm-started)
    damped_hold_m : float, metres: the largest error, ``|dp|^2 + (0.1 m)^2 |dd|^2`` under
        the root, at which a damped target below level 5 still holds the reference
    damped_max_m : float, metres: a damped target further off its pose than this is not
        taken in place of an exact (or degraded) one that is a jump away
    guidance : GuidanceSettings
    """

    degrade_to: int = 2
    degrade_method: str = "events"
    candidates_per_range: int = 4
    check_collisions: bool = True
    velocity_feedforward: bool = False
    feedforward_time_constant_s: float = 0.1
    jump_rad: float = 0.05
    damping_m: float | None = 0.01
    damped_iterations: int = 3
    damped_hold_m: float = 0.001
    damped_max_m: float = 0.01
    guidance: GuidanceSettings = field(default_factory=GuidanceSettings)

    def __post_init__(self):
        if self.degrade_to not in (2, 3, 4, 5):
            raise ValueError(f"degrade_to must be 2, 3, 4 or 5, got {self.degrade_to!r}")
        if self.degrade_method not in ("events", "scan"):
            raise ValueError(
                f"degrade_method must be 'events' or 'scan', got {self.degrade_method!r}")
        if self.candidates_per_range < 0:
            raise ValueError("candidates_per_range must be >= 0")
        if not self.feedforward_time_constant_s > 0.0:
            raise ValueError("feedforward_time_constant_s must be positive")
        if self.damping_m is not None and not (math.isfinite(self.damping_m) and self.damping_m > 0.0):
            raise ValueError(f"damping_m must be positive or None, got {self.damping_m!r}")
        if self.damped_iterations < 1:
            raise ValueError("damped_iterations must be >= 1")


@dataclass(frozen=True)
class TrackingSummary:
    """Figures of a tracking run.

    Attributes
    ----------
    duration_s : float, seconds tracked: each cycle holds for one period, the last one up to
        the end of the run (so a period longer than the run still reports the run's duration)
    n_cycles : int
    time_at_level_s : dict int -> float, seconds at each IK level (5, 4, 3, 2, 0)
    approach_s : float, seconds of the approach: the move from where the arm started to the
        first target, as ruckig timed it at the first cycle (0 when the arm started on the
        target, as it does in simulated time without ``q0``)
    n_approach_cycles : int, cycles in the approach
    position_error_m, direction_error_rad : dict str -> float
        Percentiles ("p50", "p90", "p99", "max") of the commanded tool's error over the
        cycles after the approach (the tracking error; NaN if the run was all approach).
    approach_position_error_m : dict str -> float, the same over the approach cycles
    position_error_level5_m : dict str -> float, the tracking error at level 5 only (NaN if none)
    branch_switches : int, branch changes between consecutive cycles that both had ranges
    unforced_branch_switches : int, those made while the old branch was still available
        (only when its candidates collided)
    cycle_compute_s : dict str -> float, percentiles of the per-cycle compute time
    cycle_compute_degraded_s : dict str -> float, the same over cycles below level 5
    cycle_cpu_s : dict str -> float, percentiles of the per-cycle CPU time (the machine's
        other load inflates the wall-clock figures, not these)
    n_held : int, cycles with no valid candidate (target kept)
    n_collision_rejected : int, candidates rejected by the checker
    n_late_cycles : int, real-time runs: cycles that started more than half a period late
    """

    duration_s: float
    n_cycles: int
    time_at_level_s: dict
    approach_s: float
    n_approach_cycles: int
    position_error_m: dict
    approach_position_error_m: dict
    direction_error_rad: dict
    position_error_level5_m: dict
    branch_switches: int
    unforced_branch_switches: int
    cycle_compute_s: dict
    cycle_compute_degraded_s: dict
    cycle_cpu_s: dict
    n_held: int
    n_collision_rejected: int
    n_late_cycles: int


def _percentiles(x) -> dict:
    x = np.asarray(x, dtype=float)
    if x.size == 0:
        return {k: math.nan for k in ("p50", "p90", "p99", "max")}
    p = np.percentile(x, [50, 90, 99])
    return {"p50": float(p[0]), "p90": float(p[1]), "p99": float(p[2]), "max": float(x.max())}


def cycle_durations_s(n_cycles: int, rate_hz: float, duration_s: float | None = None) -> np.ndarray:
    """(n_cycles,) seconds each cycle's command holds: one period, the last one cut at
    ``duration_s`` (None: a full period, e.g. a run interrupted between cycles)."""
    w = np.full(n_cycles, 1.0 / rate_hz)
    if n_cycles and duration_s is not None:
        w[-1] = min(w[-1], max(0.0, duration_s - (n_cycles - 1) / rate_hz))
    return w


def summarize(records: np.ndarray, rate_hz: float, n_late: int = 0,
              duration_s: float | None = None) -> TrackingSummary:
    """The :class:`TrackingSummary` of a structured array of ``RECORD_DTYPE`` records.

    ``duration_s`` is the run's length (cycles at ``t0 + k / rate_hz`` up to it); without
    it every cycle counts one full period.
    """
    w = cycle_durations_s(len(records), rate_hz, duration_s)
    lev = records["level"]
    br = records["branch"]
    ranged = np.any(br != 0, axis=1)
    both = ranged[1:] & ranged[:-1]
    changed = np.any(br[1:] != br[:-1], axis=1) & both
    unforced = changed & records["branch_kept"][1:]
    app = records["approach"]
    err, tracking = records["position_error_m"], ~app
    return TrackingSummary(
        duration_s=float(w.sum()),
        n_cycles=len(records),
        time_at_level_s={L: float(w[lev == L].sum()) for L in LEVELS},
        approach_s=float(w[app].sum()),
        n_approach_cycles=int(app.sum()),
        position_error_m=_percentiles(err[tracking]),
        approach_position_error_m=_percentiles(err[app]),
        direction_error_rad=_percentiles(records["direction_error_rad"][tracking]),
        position_error_level5_m=_percentiles(err[tracking & (lev == 5)]),
        branch_switches=int(changed.sum()),
        unforced_branch_switches=int(unforced.sum()),
        cycle_compute_s=_percentiles(records["cycle_compute_s"]),
        cycle_compute_degraded_s=_percentiles(records["cycle_compute_s"][lev != 5]),
        cycle_cpu_s=_percentiles(records["cycle_cpu_s"]),
        n_held=int(records["held"].sum()),
        n_collision_rejected=int(records["collision_rejected"].sum()),
        n_late_cycles=int(n_late),
    )


@dataclass(frozen=True, eq=False)
class TrackingResult:
    """What a tracking run did.

    Attributes
    ----------
    status : {"completed", "interrupted"}
    records : structured array of ``RECORD_DTYPE``, one row per cycle
    summary : TrackingSummary
    rate_hz : float
    realtime : bool, cycles were paced by the clock (a bus was driven)
    """

    status: str
    records: np.ndarray
    summary: TrackingSummary
    rate_hz: float
    realtime: bool

    def save_csv(self, path) -> Path:
        """Write the records as a flat CSV (vectors as ``name_0 .. name_k`` columns)."""
        path = Path(path)
        names, cols = [], []
        for name in RECORD_DTYPE.names:
            a = self.records[name]
            if a.ndim == 1:
                names.append(name)
                cols.append(a)
            else:
                for k in range(a.shape[1]):
                    names.append(f"{name}_{k}")
                    cols.append(a[:, k])
        with path.open("w", newline="") as f:
            w = csv.writer(f)
            w.writerow(names)
            for row in zip(*(c.tolist() for c in cols)):
                w.writerow(row)
        log.info("wrote %d tracking records to %s", len(self.records), path)
        return path


# -- configurations, branches and the moving base -----------------------------------------

class _MovedBaseChecker:
    """Checks configurations with the base at a given pose, with one checker built once
    (building one costs the FCL objects of the whole scene)."""

    def __init__(self, checker):
        self.checker = checker

    def is_valid_many(self, Q, T_world_base) -> np.ndarray:
        return self.checker.is_valid_many(Q, T_world_base=T_world_base)


def _candidates(arm, result, q_prev, branch_prev, n_extra: int, full: bool, fine: bool = False):
    """Candidate targets, best first, and whether the previous branch is available.

    Same-branch ranges first, by distance from the current s to the range; with ``full``
    (needed when the first candidate collides, or there is no same-branch range) then a
    few samples along them by |s - s_current| and every other range's nearest point by
    joint distance. Level 2: the single pointing configuration.
    """
    if result.level == 2 or not result.ranges:
        return [(result.solutions[0], (0, 0, 0))], False
    p, d = result.position, result.direction
    h = horizontal(p, d)
    j4 = arm.joint_points(q_prev)[4]
    along = float((j4[:2] - p[:2]) @ h)
    same, other = [], []
    for r in result.ranges:
        s = along * r.l3_sign
        sc = min(max(s, r.s_min), r.s_max)
        (same if r.branch == branch_prev else other).append((abs(s - sc), r, s, sc))
    same.sort(key=lambda x: x[0])
    out = [(_joint_nearest(r, sc, q_prev, refinements=4 if fine else 1), r.branch) for _, r, s, sc in same]
    if out and not full:
        return out, True
    if n_extra and same:
        extra = [(abs(x - s), r, x) for _, r, s, sc in same
                 for x in np.linspace(r.s_min, r.s_max, n_extra)]
        extra.sort(key=lambda e: e[0])
        out.extend((r.at(x), r.branch) for _, r, x in extra)
    others = []
    for _, r, s, sc in other:
        q = r.at(sc)
        others.append((float(np.linalg.norm(q - q_prev)), q, r.branch))
    others.sort(key=lambda x: x[0])
    out.extend((q, b) for _, q, b in others)
    return out, bool(same)


def _joint_nearest(r, s0: float, q_prev, n: int = 17, refinements: int = 1) -> np.ndarray:
    """The configuration of range ``r`` nearest ``q_prev`` in joint space (grid, then
    ``refinements`` finer grids around the best), starting from the nearest-s point ``s0``.

    On a redundant range the nearest s keeps joint 4 still along L but can swing the other
    joints; the joint-nearest point moves the servos least, which is what the jerk- and
    velocity-limited servos can follow.
    """
    if r.s_max - r.s_min <= 1e-9:
        return r.at(s0)
    S = np.append(np.linspace(r.s_min, r.s_max, n), s0)
    Q = r.at_many(S)
    k = int(np.argmin(np.sum((Q - q_prev) ** 2, axis=1)))
    best_s, best_q = S[k], Q[k]
    h = (r.s_max - r.s_min) / (n - 1)
    for _ in range(refinements):
        S2 = np.clip(np.linspace(best_s - h, best_s + h, 9), r.s_min, r.s_max)
        Q2 = r.at_many(S2)
        k2 = int(np.argmin(np.sum((Q2 - q_prev) ** 2, axis=1)))
        if np.sum((Q2[k2] - q_prev) ** 2) < np.sum((best_q - q_prev) ** 2):
            best_s, best_q = S2[k2], Q2[k2]
        h /= 4.0
    return best_q


# -- the loop ------------------------------------------------------------------------------


class TrackingStep:
    """The per-cycle step shared by ``track`` (one fixed pose) and handheld execution (a pose
    moving along the plan): IK of a world pose in the current base frame, the candidate that
    continues the current branch and range, the collision check with the base where it is,
    and one period of ruckig's online mode in the timing space.

    :meth:`step` fills one ``RECORD_DTYPE`` record; the state (branch, warm start, ruckig's
    input) carries from one call to the next.
    """

    def __init__(self, arm, rate_hz, limits, settings, checker, q0, space=DEFAULT_SPACE,
                 reference_limits=None, filter_reference: bool = False, contact=None):
        self.arm = arm
        self.contact = contact  # the checker without its margin (None: the checker itself)
        self.dt = 1.0 / rate_hz
        self.limits = limits
        self.s = settings
        self.checker = checker
        self.guide = GuidanceTracker(arm, settings.guidance)
        self.q_prev = None if q0 is None else np.asarray(q0, dtype=float)
        self.branch_prev = None
        self.prev_result = None
        self.ff = np.zeros(6)
        self.aff = np.zeros(6)  # target acceleration (a moving reference's; else zero)
        self.corr_prev = None  # last target minus its reference configuration (moving reference)
        self.corr_rate = np.zeros(6)  # its low-passed rate, rad/s
        # ruckig's online mode runs in the timing space (the motors by default, where the
        # servos' limits are per-axis bounds); its output maps back to the joints exactly.
        self.space = TimingSpace.of(limits, space)
        self.otg = ruckig.Ruckig(6, self.dt)
        self.inp = None  # built at the first cycle, from where the arm starts
        self.approach_end_s = None  # when ruckig's first move (start -> first target) ends
        self.out = ruckig.OutputParameter(6)
        self.qmax = np.array(limits.position_rad)
        self.split = None if reference_limits is None else _SplitFilter(
            TimingSpace.of(reference_limits, space), self.space, self.dt, filter_reference)
        if self.split is not None and settings.damping_m is not None:
            warm(arm)  # before the loop: loading the damped solve's kernels takes 0.2 s
        self.q_near = None  # this cycle's configuration to stay near (None: the previous target)
        self.q_cmd_prev = None  # the last command (the split filter's safety stop holds it)
        self.stopped = False  # this cycle's command is a safety stop (the filters were reset to rest)
        self.damped_corr = np.zeros(6)  # the last damped target minus its reference configuration
        self.damped = False  # this cycle's target is the damped solution
        self.holding = False  # ...and it holds the reference (level 5, or within damped_hold_m)

    def _solve(self, p, d):
        r = ik.solve(self.arm, p, d, degrade_to=self.s.degrade_to, warm_start=self.prev_result,
                     degrade_method=self.s.degrade_method)
        return r, r.level, r.direction_error

    def _ruckig_step(self, q_t, t: float):
        """One control period of ruckig's online mode toward ``q_t``: the commanded q, qd, qdd."""
        sp = self.space
        if self.inp is None:
            self.inp = ruckig_input_in(sp, q_t if self.q_prev is None else self.q_prev, q_target=q_t)
        self.inp.target_position = list(sp.from_joint(q_t))
        vff = sp.from_joint(self.ff)
        self.inp.target_velocity = list(np.clip(vff, -0.9 * sp.velocity, 0.9 * sp.velocity))
        aff = sp.from_joint(self.aff)
        self.inp.target_acceleration = list(np.clip(aff, -0.9 * sp.acceleration, 0.9 * sp.acceleration))
        res = self.otg.update(self.inp, self.out)
        if res not in OK:
            raise DriverError(f"ruckig failed ({res}) at t = {t:.3f} s", fault="trajectory")
        self.out.pass_to_input(self.inp)
        return tuple(sp.joint_from(np.array(x)) for x in
                     (self.out.new_position, self.out.new_velocity, self.out.new_acceleration))

    def _choose(self, result, T):
        """The candidate to track (or None: all collide), the checker's rejections and
        whether the previous branch was available."""
        q_ref = self.q_near if self.q_near is not None else (
            self.q_prev if self.q_prev is not None else np.zeros(6))
        first = self.q_prev is None
        along = self.q_near is not None
        cands, kept = _candidates(self.arm, result, q_ref, self.branch_prev,
                                  self.s.candidates_per_range, full=first, fine=along)
        q_d, err = self._damped(result, q_ref) if along and not first else (None, math.inf)
        close = err <= self.s.damped_hold_m
        # the damped target also where the exact (or degraded) one is a jump away, unless it
        # is far off the pose itself (a local minimum, e.g. after the hand was out of reach)
        jump = q_d is not None and float(np.max(np.abs(cands[0][0] - q_d))) > self.s.jump_rad
        self.damped = q_d is not None and (close or (jump and err <= self.s.damped_max_m))
        self.holding = self.damped and (result.level == 5 or close)
        if self.damped:
            cands = [(q_d, self.branch_prev or cands[0][1])] + cands
        elif q_d is not None:
            self.damped_corr = cands[0][0] - q_ref  # the next damped solve starts from the exact one
        if first:  # first cycle: nearest to the initial guess, any branch
            cands.sort(key=lambda c: float(np.linalg.norm(c[0] - q_ref)))
        if self.checker is None or self.checker.is_valid_many(cands[0][0][None], T)[0]:
            return cands[0], 0, kept
        self.damped = self.holding = False  # the first candidate collides: the exact ones follow
        if not first:
            cands, kept = _candidates(self.arm, result, q_ref, self.branch_prev,
                                      self.s.candidates_per_range, full=True, fine=along)
        Q = np.array([c[0] for c in cands[1:]]).reshape(-1, 6)
        ok = self.checker.is_valid_many(Q, T) if len(Q) else np.zeros(0, bool)
        if ok.any():
            return cands[1 + int(np.argmax(ok))], 1 + int(np.argmax(ok)), kept
        return None, 1 + len(Q), kept

    def _damped(self, result, q_ref):
        """The damped least-squares solution about ``q_ref`` of the requested pose, warm-started
        from the last cycle's correction, and its error (metres, ``|dp|^2 + (0.1 m)^2 |dd|^2``
        under the root); (None, inf) when off."""
        if self.s.damping_m is None:
            return None, math.inf
        p, d = result.requested_position, result.requested_direction
        lam = damping_at(self.arm, q_ref, damping_m=self.s.damping_m, direction_m=DAMPED_DIRECTION_M)
        q = solve_damped(self.arm, p, d, q_ref,
                         q_start=np.clip(q_ref + self.damped_corr, -self.qmax, self.qmax),
                         damping_m=lam, direction_m=DAMPED_DIRECTION_M,
                         iterations=self.s.damped_iterations)
        self.damped_corr = q - q_ref
        p_q, d_q = self.arm.fk(q)
        return q, math.sqrt(float(np.sum((p_q - p) ** 2) + DAMPED_DIRECTION_M ** 2 * np.sum((d_q - d) ** 2)))

    def _feedforward(self, q_t, held: bool) -> None:
        """Update the target's low-passed joint velocity (reset on a jump or a held cycle)."""
        if held:
            self.ff[:] = 0.0
        elif self.q_prev is not None and self.s.velocity_feedforward:
            step = q_t - self.q_prev
            if np.max(np.abs(step)) > self.s.jump_rad:
                self.ff[:] = 0.0
            else:
                a = self.dt / (self.s.feedforward_time_constant_s + self.dt)
                self.ff += a * (step / self.dt - self.ff)

    def _escaping(self, q_cmd, T) -> bool:
        """The command may be sent with the base at ``T``: it is free (keeping the checker's
        margin); or the last command is not, and this one does not touch (``contact``, the
        checker without its margin: the arm moves on toward its free target inside the
        margin, never into contact); or the last command touches (the hand pushed the arm
        in: moving toward a free target is the way out)."""
        Q = np.array([q_cmd, self.q_cmd_prev])
        ok = self.checker.is_valid_many(Q, T)
        if ok[0] or self.contact is None:
            return bool(ok[0] or not ok[1])
        if ok[1]:
            return False
        touch = ~self.contact.is_valid_many(Q, T)
        return bool(touch[1] or not touch[0])

    def _reference_feedforward(self, q_t, held: bool, qd_near, qdd_near) -> None:
        """A moving reference's feed-forward: its own joint velocity and acceleration, plus
        the low-passed rate of the correction ``q_t - q_near`` (the hand's part)."""
        corr = q_t - self.q_near
        if held or self.corr_prev is None or np.max(np.abs(corr - self.corr_prev)) > self.s.jump_rad:
            self.corr_rate[:] = 0.0
        else:
            a = self.dt / (self.s.feedforward_time_constant_s + self.dt)
            self.corr_rate += a * ((corr - self.corr_prev) / self.dt - self.corr_rate)
        self.corr_prev = None if held else corr
        if held:
            self.ff[:] = 0.0
            self.aff[:] = 0.0
        else:
            self.ff = np.asarray(qd_near, dtype=float) + self.corr_rate
            self.aff = np.zeros(6) if qdd_near is None else np.asarray(qdd_near, dtype=float)

    def step(self, t: float, T, p_world, d_world, rec, q_near=None, branch=None,
             qd_near=None, qdd_near=None, T_aim=None) -> None:
        """One cycle at time ``t`` with the base at ``T`` (``T_world_base``, (4, 4)) toward the
        world pose ``p_world, d_world``; fills ``rec``.

        ``q_near`` (6,), optional: the configuration the candidates are chosen nearest to, on
        ``branch`` (e.g. the planned configuration and its branch, so a moving reference
        keeps the plan's range); default the previous cycle's target and branch (a fixed
        pose: the servos move least). ``qd_near, qdd_near`` (6,), optional: its joint
        velocity and acceleration, given to ruckig as the target's (plus the rate of the
        correction), so a moving reference is followed without lag. ``T_aim`` (4, 4),
        optional: the base pose the IK aims from (the hand's pose with its tremor filtered
        out, :class:`driver.basefilter.BasePoseFilter`); collisions are always checked at
        ``T``, where the base is.
        """
        t_start = time.perf_counter()
        cpu_start = time.thread_time()
        self.stopped = self.damped = self.holding = False
        T_aim = T if T_aim is None else T_aim
        p, d = pose_base_from_world(T_aim, p_world, d_world)
        self.q_near = None if q_near is None else np.asarray(q_near, dtype=float)
        if branch is not None:
            self.branch_prev = tuple(branch)
        result, level, ik_dir_err = self._solve(p, d)
        self.prev_result = result
        chosen, rejected, kept = self._choose(result, T) if level else (None, 0, False)
        held = chosen is None
        if held:
            if self.q_prev is None:
                raise DriverError("no collision-free IK solution of the target at the start",
                                  fault="collision")
            q_t, branch = self.q_prev, (self.branch_prev or (0, 0, 0))
        else:
            q_t, branch = chosen
        q_t = np.clip(q_t, -self.qmax, self.qmax)
        if qd_near is not None and self.q_near is not None:
            self._reference_feedforward(q_t, held, qd_near, qdd_near)
        else:
            self._feedforward(q_t, held)
        if self.split is not None and self.q_near is not None and qd_near is not None:
            q_cmd, qd, qdd = self.split.step(self.q_near, qd_near, qdd_near, q_t,
                                             self.corr_rate if self.s.velocity_feedforward else np.zeros(6),
                                             self.q_prev, t)
            q_cmd = np.clip(q_cmd, -self.qmax, self.qmax)
            self.approach_end_s = t if self.approach_end_s is None else self.approach_end_s
            bad = not np.all(np.isfinite(q_cmd))  # ruckig gave up on the relaxed target
            if self.q_cmd_prev is not None and (bad or (
                    self.checker is not None and not self._escaping(q_cmd, T))):
                # the filtered command would collide where the base is now: stop on the last
                # valid command (an abrupt stop, beyond the jerk bound for this cycle)
                q_cmd, qd, qdd = self.q_cmd_prev, np.zeros(6), np.zeros(6)
                self.split.stop(q_cmd, self.q_near)
                held, rejected, self.stopped = True, rejected + 1, True
            self.q_cmd_prev = q_cmd
        else:
            q_cmd, qd, qdd = self._ruckig_step(q_t, t)
        if self.approach_end_s is None:
            self.approach_end_s = t + self.out.trajectory.duration
        pointing = result.requested_position - result.position if level == 2 else None
        guidance = self.guide.update(level, pointing, p, d, T_aim) if level else np.zeros(3)
        p_cmd, d_cmd = self.arm.fk(q_cmd)
        rec["time_s"] = t
        rec["level"] = level
        rec["position_error_m"] = float(np.linalg.norm(p_cmd - p))
        rec["direction_error_rad"] = angle_between(d_cmd, d)
        rec["ik_position_error_m"] = result.position_error
        rec["ik_direction_error_rad"] = ik_dir_err
        rec["q"], rec["qd"], rec["qdd"], rec["q_target"] = q_cmd, qd, qdd, q_t
        rec["branch"] = branch
        rec["branch_kept"] = kept and branch == self.branch_prev
        rec["collision_rejected"] = rejected
        rec["held"] = held
        rec["guidance_m"] = guidance
        rec["base_position_m"] = T[:3, 3]
        rec["base_rpy_rad"] = rpy_from_rotation(T[:3, :3])
        # the command of this cycle is the state one period on: still on the way there?
        rec["approach"] = t + self.dt < self.approach_end_s - 1e-9
        self.q_prev = q_t
        if branch != (0, 0, 0):
            self.branch_prev = branch
        rec["cycle_compute_s"] = time.perf_counter() - t_start
        rec["cycle_cpu_s"] = time.thread_time() - cpu_start


def _update_relaxed(otg, inp, out):
    """``otg.update``; a target state ruckig finds infeasible (a velocity that its
    acceleration would carry past the bound) is relaxed: first without its acceleration,
    then at rest; None when even that fails (ruckig's own numerical corner cases)."""
    for relax in range(3):
        try:
            return otg.update(inp, out)
        except ruckig.RuckigError:
            inp.target_acceleration = [0.0] * 6
            if relax >= 1:
                inp.target_velocity = [0.0] * 6
    return None  # no profile even to a target at rest: the caller stops


class _SplitFilter:
    """The command as the sum of a moving reference's own state and a correction: the
    correction ``q_t - q_ref`` follows through an online ruckig under what the reference
    leaves of the full bounds. Both parts live in the same linear timing space, so the sum
    keeps every axis within the full bounds, and the reference adds no lag of its own.

    The reference part is the reference's state itself (``filter_reference=False``, the
    default): it was timed under the reference bounds, and the reference clock's ramps stay
    within the headroom this class leaves it (``jerk_room``, see ``driver.handheld``).
    ``filter_reference=True`` is the first pass, kept to compare: a second online ruckig
    chased the reference's state. Against a target that moves on every cycle, ruckig takes
    the target as a fixed state to reach with its velocity: a target just missed was
    reached by a detour of seconds, and that filter left the plan by up to 0.8 rad after a
    short change of the clock's speed.

    While the reference clock is bounded below full speed, :meth:`set_cap` gives the
    correction what the slower reference leaves (:meth:`correction_bounds`)."""

    def __init__(self, reference: TimingSpace, full: TimingSpace, dt: float, filter_reference: bool = False):
        if reference.name != full.name or not np.array_equal(reference.matrix, full.matrix):
            raise DriverError("the reference's timing space differs from the loop's", fault="trajectory")
        rest = [np.asarray(f, float) - np.asarray(r, float) for f, r in
                ((full.velocity, reference.velocity), (full.acceleration, reference.acceleration),
                 (full.jerk, reference.jerk))]
        if min(float(np.min(x)) for x in rest) <= 0.0:
            raise DriverError("the reference uses the full limits: time it under scaled limits to leave "
                              "the correction headroom", fault="trajectory")
        # the reference gets some headroom over the bounds it was timed under: for the
        # clock's ramps (and, filtered, so that a time-optimal reference followed at exactly
        # its own bounds can recover from the least rounding error)
        grown = [np.minimum(REFERENCE_MARGIN * np.asarray(r, float), r + 0.5 * x) for r, x in
                 zip((reference.velocity, reference.acceleration, reference.jerk), rest)]
        self.ref_space = TimingSpace(full.name, full.matrix, *grown)
        #: per axis, the jerk the reference may have beyond its own bound (the clock's ramps)
        self.jerk_room = grown[2] - np.asarray(reference.jerk, float)
        self.corr_space = TimingSpace(full.name, full.matrix,
                                      *(np.asarray(f, float) - g for f, g in
                                        zip((full.velocity, full.acceleration, full.jerk), grown)))
        self._full = [np.asarray(f, float) for f in (full.velocity, full.acceleration, full.jerk)]
        self._own = [np.asarray(r, float) for r in (reference.velocity, reference.acceleration, reference.jerk)]
        self._reserve = [g - r for g, r in zip(grown, self._own)]  # the clock's ramps
        self.cap = 1.0  # the reference clock's speed bound the correction's bounds are for
        self.filter_reference = filter_reference
        self.otg = (ruckig.Ruckig(6, dt), ruckig.Ruckig(6, dt))
        self.out = (ruckig.OutputParameter(6), ruckig.OutputParameter(6))
        self.inp = None

    def correction_bounds(self, cap: float) -> list:
        """The correction's velocity, acceleration and jerk bounds (timing space, per axis)
        while the reference clock runs no faster than ``cap`` (<= 1): the reference then
        moves at most ``cap`` times as fast, ``cap^2`` as hard and ``cap^3`` as jerkily as
        it was timed, plus the reserve for the clock's ramps; the correction gets the rest."""
        return [f - (cap ** k * o + r) for k, (f, o, r) in enumerate(zip(self._full, self._own, self._reserve), 1)]

    def reference_bounds(self, cap: float) -> list:
        """What the reference may use (timing space, per axis) while its clock runs no
        faster than ``cap``: the complement of :meth:`correction_bounds`."""
        return [cap ** k * o + r for k, (o, r) in enumerate(zip(self._own, self._reserve), 1)]

    def set_cap(self, cap: float) -> None:
        """Give the correction the bounds of :meth:`correction_bounds` at ``cap``."""
        self.cap = float(cap)
        if self.inp is not None:
            v, a, j = self.correction_bounds(self.cap)
            ic = self.inp[1]
            ic.max_velocity, ic.max_acceleration, ic.max_jerk = list(v), list(a), list(j)

    def fits(self, cap: float) -> bool:
        """Whether the correction's state is within its bounds at ``cap`` (the cap may rise)."""
        if self.inp is None:
            return True
        v, a, _ = self.correction_bounds(cap)
        ic = self.inp[1]
        return bool(np.all(np.abs(ic.current_velocity) <= v) and np.all(np.abs(ic.current_acceleration) <= a))

    def stop(self, q_cmd, q_ref) -> None:
        """Both parts at rest, summing to ``q_cmd`` (the reference part on ``q_ref``)."""
        self.inp = (ruckig_input_in(self.ref_space, q_ref, q_target=q_ref),
                    ruckig_input_in(self.corr_space, q_cmd - q_ref, q_target=q_cmd - q_ref))
        self.set_cap(self.cap)

    def step(self, q_ref, qd_ref, qdd_ref, q_t, corr_rate, q_prev, t: float):
        sp_r, sp_c = self.ref_space, self.corr_space
        corr = q_t - q_ref
        # rounding noise around a zero correction trips ruckig's profile search: snap it
        corr = np.where(np.abs(corr) < SNAP_RAD, 0.0, corr)
        corr_rate = np.where(np.abs(corr_rate) < SNAP_RAD, 0.0, corr_rate)
        if self.inp is None:
            start = q_ref if q_prev is None else q_prev
            self.inp = (ruckig_input_in(sp_r, q_ref, q_target=q_ref),
                        ruckig_input_in(sp_c, start - q_ref, q_target=corr))
            self.set_cap(self.cap)
        ir, ic = self.inp
        ic.target_position = list(sp_c.from_joint(corr))
        vc = np.array(ic.max_velocity)
        ic.target_velocity = list(np.clip(sp_c.from_joint(corr_rate), -0.9 * vc, 0.9 * vc))
        if self.filter_reference:  # the first pass: the reference's state chased by its own ruckig
            ir.target_position = list(sp_r.from_joint(q_ref))
            ir.target_velocity = list(np.clip(sp_r.from_joint(qd_ref), -sp_r.velocity, sp_r.velocity))
            ir.target_acceleration = list(np.clip(sp_r.from_joint(qdd_ref), -sp_r.acceleration,
                                                  sp_r.acceleration))
            parts = ((self.otg[0], ir, self.out[0], sp_r), (self.otg[1], ic, self.out[1], sp_c))
            x = np.zeros((3, 6))
        else:  # the reference's own state, as it is
            parts = ((self.otg[1], ic, self.out[1], sp_c),)
            x = np.array([q_ref, qd_ref, qdd_ref], dtype=float)
        for otg, inp, out, sp in parts:
            res = _update_relaxed(otg, inp, out)
            if res is None:
                return np.full(6, np.nan), np.zeros(6), np.zeros(6)  # the step holds and stops
            if res not in OK:
                raise DriverError(f"ruckig failed ({res}) at t = {t:.3f} s", fault="trajectory")
            out.pass_to_input(inp)
            x += [sp.joint_from(np.array(v)) for v in (out.new_position, out.new_velocity, out.new_acceleration)]
        return x[0], x[1], x[2]


class _Loop:
    """One tracking run: the shared :class:`TrackingStep` toward one fixed world pose."""

    def __init__(self, arm, target, motion, rate_hz, limits, settings, checker, q0, space=DEFAULT_SPACE):
        self.stepper = TrackingStep(arm, rate_hz, limits, settings, checker, q0, space)
        self.dt = self.stepper.dt
        self.p_world = np.asarray(target.position, dtype=float)
        self.d_world = np.asarray(target.direction, dtype=float)
        self.motion = motion

    def cycle(self, t: float, rec) -> None:
        self.stepper.step(t, self.motion.pose(t), self.p_world, self.d_world, rec)


def track(scene, target, base_motion: BaseMotion, rate_hz: float = 200.0, *,
          duration_s: float | None = None, arm=None, limits: JointLimits | None = None,
          settings: TrackSettings | None = None, checker=None, q0=None,
          bus=None, calibration=None, transmission: Transmission | None = None,
          on_cycle: Callable[[np.void], None] | None = None,
          space: str = DEFAULT_SPACE, clock: Clock = WALL_CLOCK) -> TrackingResult:
    """Keep the tool on ``target`` while the base follows ``base_motion``.

    Parameters
    ----------
    scene : env.Scene
        The obstacles; its base pose is ignored (the motion gives it).
    target : env.Target or str
        The inspection pose (world frame), or its name in the scene.
    base_motion : BaseMotion
        ``T_world_base`` over time (see ``driver.handmotion``); the run starts at its first
        sample.
    rate_hz : float, control rate (default 200 Hz)
    duration_s : float, optional, default the motion's duration
    arm : ik.Arm, optional (default ``ik.Arm()``)
    limits : JointLimits, optional, default ``JointLimits.from_servos(arm, transmission)``
    settings : TrackSettings, optional
    checker : env.CollisionChecker, optional
        Default: one built for ``scene`` and ``arm`` (capsules); it is used with the base
        where the motion puts it.
    q0 : (6,) float, optional
        The arm's configuration at the start (simulated time; default: on the target,
        i.e. the first cycle's chosen solution). With a bus it is read from the servos.
    bus : driver.ServoBus, optional
        When given, the loop runs in real time and streams every commanded q to it.
    calibration : driver.Calibration, optional; needed with a bus
    transmission : Transmission, optional (default equal pulleys)
    on_cycle : callable, optional, called with each cycle's record (e.g. live display)
    space : {"motor", "joint"}
        Where ruckig's online mode runs: at the motors under the servos' limits (default)
        or under the old per-joint box (see :func:`driver.timing.time_parameterize`).
    clock : driver.clock.Clock
        What a run with a bus is paced by: the wall clock (default), or a simulated bus's
        virtual clock (``SimulatedBus.clock()``), which moves the simulation instead of waiting.

    Returns
    -------
    TrackingResult
        ``status`` is ``"interrupted"`` after Ctrl-C (then the records so far).

    Raises
    ------
    DriverError
        No collision-free solution at the start, ruckig failure, a servo fault.
    """
    arm = arm or ik.Arm()
    if isinstance(target, str):
        target = scene.target(target)
    settings = settings or TrackSettings()
    duration_s = _check_track_arguments(base_motion, rate_hz, duration_s)
    limits = limits or JointLimits.from_servos(arm, transmission)
    moved = _moved_checker(scene, arm, settings, checker)
    tr = transmission or Transmission()
    if bus is not None:
        tr, q0 = _connect(bus, calibration, tr)
    loop = _Loop(arm, target, base_motion, rate_hz, limits, settings, moved, q0, space)
    records, status, n_late = _run_cycles(loop, base_motion.start_s, duration_s, rate_hz, bus, tr, on_cycle,
                                          clock)
    summary = summarize(records, rate_hz, n_late, duration_s if status == "completed" else None)
    log.info("tracked %.2f s: %.2f s at level 5, p99 cycle %.2f ms", summary.duration_s,
             summary.time_at_level_s[5], 1e3 * summary.cycle_compute_s["p99"])
    return TrackingResult(status, records, summary, float(rate_hz), bus is not None)


def _check_track_arguments(base_motion, rate_hz: float, duration_s: float | None) -> float:
    """Validate the run's timing; returns the duration (default: the motion's)."""
    if not isinstance(base_motion, BaseMotion):
        raise ValueError(f"base_motion must be a driver.BaseMotion, got {type(base_motion).__name__}")
    if not (math.isfinite(rate_hz) and rate_hz > 0.0):
        raise ValueError(f"rate_hz must be positive, got {rate_hz!r}")
    if duration_s is None:
        duration_s = base_motion.duration_s
    if not (math.isfinite(duration_s) and duration_s > 0.0):
        raise ValueError(f"duration_s must be positive, got {duration_s!r}")
    return duration_s


def _moved_checker(scene, arm, settings: TrackSettings, checker):
    """The collision checker used with the moving base, or None when collisions are not checked."""
    if not settings.check_collisions:
        return None
    if checker is None:
        from tentacle import env

        checker = env.CollisionChecker(scene, arm)
    return _MovedBaseChecker(checker)


def _connect(bus, calibration, tr: Transmission):
    """Calibrated transmission and the arm's configuration read from the servos."""
    from tentacle.driver.execute import joint_positions

    if calibration is None:
        raise DriverError("tracking on servos needs a calibration", fault="not_calibrated")
    calibration.check_ids(bus.config.ids)
    tr = calibration.apply(tr)
    if not bus.connected:
        bus.connect()
    return tr, joint_positions(bus, tr)


def _run_cycles(loop: _Loop, t0: float, duration_s: float, rate_hz: float, bus, tr: Transmission,
                on_cycle, clock: Clock):
    """Run the cycles (paced by ``clock`` with a bus); returns the records, the status and
    the number of late cycles."""
    n = int(math.floor(duration_s * rate_hz + 1e-9)) + 1
    records = np.zeros(n, dtype=RECORD_DTYPE)
    status = "completed"
    n_late = 0
    k = 0
    if bus is not None:
        bus.set_torque(True)
    wall0 = clock.now()
    try:
        for k in range(n):
            if bus is not None:
                deadline = wall0 + k * loop.dt
                now = clock.now()
                if deadline > now:
                    clock.sleep(deadline - now)
                elif now - deadline > 0.5 * loop.dt:
                    n_late += 1
                t = t0 + (clock.now() - wall0)
            else:
                t = t0 + k * loop.dt
            loop.cycle(t, records[k])
            if bus is not None:
                bus.write_goals(ticks_from_angle(tr.motor_from_joint(records[k]["q"])))
            if on_cycle is not None:
                on_cycle(records[k])
        k = n
    except KeyboardInterrupt:
        log.warning("tracking interrupted after %d cycles", k)
        status = "interrupted"
    return records[:k], status, n_late
