"""Executing a timed trajectory on the servos: checks first, then a fixed-rate goal stream.

Issue 5 part 3, issue 16 part 1. Before anything is sent the whole motion (including the
approach move to the plan's start) is checked against the joint limits, the motor rate limits
and the servos' tick range, and re-checked against the scene: the swept motion between every
two consecutive control samples, so the blended corners and the approach are covered. Then
goals are streamed with one GroupSyncWrite per control cycle, present positions are read back
at a lower rate, and faults or Ctrl-C stop the motion safely.
"""

from __future__ import annotations

import dataclasses
import logging
import math
from dataclasses import dataclass, field
from typing import Callable, Protocol

import numpy as np
import ruckig

from tentacle.driver.calibration import Calibration
from tentacle.driver.clock import WALL_CLOCK, Clock
from tentacle.driver.errors import DriverError, DriverInputError
from tentacle.driver.limits import MotorLimits
from tentacle.driver.preflight import check_collisions, check_trajectory, preflight  # noqa: F401  (exported)
from tentacle.driver.ruckig_input import OK as RUCKIG_OK
from tentacle.driver.ruckig_input import TimingSpace, ruckig_input_in
from tentacle.driver.timing import Trajectory
from tentacle.driver.transmission import Transmission, angle_from_ticks, ticks_from_angle

log = logging.getLogger(__name__)

REACTIONS = ("hold", "release")


class MotionChecker(Protocol):
    """What the executor needs of a collision checker (``env.CollisionChecker`` is one)."""

    def check_motions(self, Q0, Q1, resolution: float = ...) -> np.ndarray:
        """(M,) first invalid fraction of each straight motion ``Q0[m] -> Q1[m]``, NaN where free."""

    def is_valid_many(self, Q) -> np.ndarray:
        """(N,) bool: each configuration within the limits and collision-free."""


@dataclass(frozen=True)
class ExecuteSettings:
    """How to execute.

    Attributes
    ----------
    read_rate_hz : float, how often present positions are read back (at most the control rate)
    at_end : {"hold", "release"}, torque on (hold the pose) or off when the motion is done
    on_fault : {"hold", "release"}, reaction to a servo fault or Ctrl-C after stopping
    approach : bool, move to the plan's start first if the arm is elsewhere (else refuse)
    start_tolerance_rad : float, largest joint distance counted as "at the start"
    check_resolution_rad : float, largest joint step between two collision checks along the
        swept motion between control samples (approach and trajectory alike)
    require_scene_check : bool, refuse to move without a collision checker (False: move
        unchecked, with a warning in the log)
    max_tracking_error_rad : float or None, largest motor-angle tracking error tolerated
    settle_s : float, wait after the last goal before the final read
    allow_uncalibrated : bool, move with zero offsets when no calibration is given
    motor_limits : MotorLimits, checked on the motor rates ``C qd`` before sending
    """

    read_rate_hz: float = 25.0
    at_end: str = "hold"
    on_fault: str = "hold"
    approach: bool = True
    start_tolerance_rad: float = math.radians(1.0)
    check_resolution_rad: float = 0.01
    require_scene_check: bool = True
    max_tracking_error_rad: float | None = 0.35
    settle_s: float = 0.3
    allow_uncalibrated: bool = False
    motor_limits: MotorLimits = field(default_factory=MotorLimits.mx64)

    def __post_init__(self):
        if self.at_end not in REACTIONS or self.on_fault not in REACTIONS:
            raise DriverInputError(f"at_end and on_fault must be one of {REACTIONS}, "
                                   f"got {self.at_end!r} and {self.on_fault!r}")
        for name, hi in (("read_rate_hz", 1e4), ("start_tolerance_rad", math.pi),
                         ("check_resolution_rad", 0.5), ("settle_s", 60.0)):
            v = getattr(self, name)
            low_ok = v >= 0.0 if name == "settle_s" else v > 0.0
            if not (math.isfinite(v) and low_ok and v <= hi):
                raise DriverInputError(f"{name} must lie in (0, {hi:g}], got {v!r}")
        lim = self.max_tracking_error_rad
        if lim is not None and not (math.isfinite(lim) and lim > 0.0):
            raise DriverInputError(f"max_tracking_error_rad must be positive or None, got {lim!r}")


@dataclass(frozen=True)
class ExecutionProgress:
    """Where the execution is, passed to ``execute``'s ``progress`` callback at every read-back.

    Attributes
    ----------
    phase : {"approach", "trajectory"}
    time_s : float, time since the phase began (scheduled, seconds)
    duration_s : float, the phase's duration
    segment : int, index of the path segment being executed (0-based)
    n_segments : int
    tracking_error_rad : float, largest joint error |read - commanded| at this read
    """

    phase: str
    time_s: float
    duration_s: float
    segment: int
    n_segments: int
    tracking_error_rad: float


@dataclass(frozen=True, eq=False)
class ExecutionResult:
    """What happened.

    Attributes
    ----------
    status : {"completed", "interrupted"}
    approach_duration_s : float, 0 when the arm was already at the start
    duration_s : float, the trajectory's duration
    n_cycles : int, goal packets sent
    n_late_cycles : int, cycles sent more than half a period after their deadline
    achieved_rate_hz : float, cycles per second of streaming, on the execution's clock
    jitter_std_s, jitter_max_s : float, send time minus scheduled time (std and max)
    n_reads : int, present-position reads during streaming
    tracking_error_max_rad, tracking_error_rms_rad : (6,) float, joint-space |read - commanded|
    final_error_rad : (6,) float, joint error after settling
    final_q : (6,) float, radians
    handheld : driver.handheld.HandheldResult or None
        With a ``base_motion``: the handheld run (its log is ``run.csv``); None otherwise.
    """

    status: str
    approach_duration_s: float
    duration_s: float
    n_cycles: int
    n_late_cycles: int
    achieved_rate_hz: float
    jitter_std_s: float
    jitter_max_s: float
    n_reads: int
    tracking_error_max_rad: np.ndarray
    tracking_error_rms_rad: np.ndarray
    final_error_rad: np.ndarray
    final_q: np.ndarray
    handheld: object = None


def joint_positions(bus, transmission: Transmission) -> np.ndarray:
    """(6,) float: the arm's joint angles from the servos' present positions."""
    return transmission.joint_from_motor(angle_from_ticks(bus.read_positions()))


def _calibrated(tr: Transmission, calibration: Calibration | None, settings: ExecuteSettings,
                ids) -> Transmission:
    """The transmission with the calibration's offsets (refuses to go without one unless allowed)."""
    if calibration is not None:
        calibration.check_ids(ids)
        return calibration.apply(tr)
    if not settings.allow_uncalibrated:
        raise DriverError(
            "no calibration: hold the arm at its zero pose and run `tentacle calibrate` "
            "(or allow uncalibrated motion explicitly)",
            fault="not_calibrated",
        )
    log.warning("moving UNCALIBRATED: zero encoder offsets assumed")
    return tr.with_offsets(np.zeros(6))


class _Stream:
    """Accumulates the streaming statistics across the approach and the main motion."""

    def __init__(self):
        self.lateness = []
        self.n_late = 0
        self.errors = []
        self.t_first = None
        self.t_last = None
        self.last_cmd = None  # (q, qd, qdd) of the last goal sent
        self.traj = None  # the trajectory being streamed


def _segment(traj: Trajectory, t: float) -> int:
    k = int(np.searchsorted(traj.waypoint_times_s, t, side="right")) - 1
    return min(max(k, 0), traj.n_segments - 1)


def _read_back(bus, tr: Transmission, q_cmd: np.ndarray, limit: float | None, st: _Stream) -> float:
    """Read the present positions, record the joint error, stop on a lagging servo."""
    read = bus.read_positions()
    phi_err = angle_from_ticks(read) - tr.motor_from_joint(q_cmd)
    err = np.abs(tr.joint_from_motor(angle_from_ticks(read)) - q_cmd)
    st.errors.append(err)
    if limit is not None and np.max(np.abs(phi_err)) > limit:
        i = int(np.argmax(np.abs(phi_err)))
        sid = bus.config.ids[i]
        raise DriverError(
            f"servo {sid} lags its goal by {math.degrees(abs(phi_err[i])):.1f} deg "
            f"(limit {math.degrees(limit):.1f}): blocked or stalled?",
            servo_id=sid, fault="tracking",
        )
    return float(np.max(err))


def _stream(bus, tr: Transmission, phase: str, traj: Trajectory, settings: ExecuteSettings, st: _Stream,
            progress: Callable[[ExecutionProgress], None] | None, clock: Clock) -> None:
    t, q, qd, qdd = traj.samples()
    ticks = ticks_from_angle(tr.motor_from_joint(q))
    period = 1.0 / traj.rate_hz
    read_every = max(1, int(round(traj.rate_hz / settings.read_rate_hz)))
    st.traj = traj
    t0 = clock.now()
    for k in range(t.shape[0]):
        deadline = t0 + k * period
        now = clock.now()
        if deadline > now:
            clock.sleep(deadline - now)
        sent = clock.now()
        bus.write_goals(ticks[k])
        st.last_cmd = (q[k], qd[k], qdd[k])
        late = sent - deadline
        st.lateness.append(late)
        st.n_late += late > 0.5 * period
        st.t_first = sent if st.t_first is None else st.t_first
        st.t_last = sent
        if k % read_every == 0 or k == t.shape[0] - 1:
            err = _read_back(bus, tr, q[k], settings.max_tracking_error_rad, st)
            if progress is not None:
                progress(ExecutionProgress(phase, float(t[k]), traj.duration_s, _segment(traj, float(t[k])),
                                           traj.n_segments, err))


def _brake(bus, tr: Transmission, st: _Stream, traj: Trajectory | None, clock: Clock) -> None:
    """Stop smoothly from the last commanded state with ruckig's online mode (velocity to 0),
    in the coordinates the trajectory was timed in (the servos' limits are at the motors)."""
    if st.last_cmd is None or traj is None:
        return
    q, qd, qdd = st.last_cmd
    space = TimingSpace.of(traj.limits, traj.space)
    dt = 1.0 / traj.rate_hz
    otg = ruckig.Ruckig(6, dt)
    inp = ruckig_input_in(space, q, qd, qdd)
    out = ruckig.OutputParameter(6)
    pos = np.array(traj.limits.position_rad)
    log.info("braking from joint speeds %s rad/s", np.round(qd, 3).tolist())
    t_next = clock.now()
    for _ in range(int(10.0 / dt)):  # bounded: braking from the limits takes well under 10 s
        res = otg.update(inp, out)
        if res not in RUCKIG_OK:
            log.warning("ruckig could not brake (%s); holding the last goal", res)
            return
        target = np.clip(space.joint_from(np.array(out.new_position)), -pos, pos)
        t_next += dt
        clock.sleep(t_next - clock.now())
        bus.write_goals(ticks_from_angle(tr.motor_from_joint(target)))
        out.pass_to_input(inp)
        if res == ruckig.Result.Finished:
            return


def _react(bus, how: str) -> None:
    if how == "release":
        failed = bus.release()
        log.warning("torque released%s", f" (servos {failed} did not answer)" if failed else "")
    else:
        log.warning("holding: the servos keep their last goal")


def execute(
    trajectory: Trajectory,
    bus,
    calibration: Calibration | None,
    *,
    transmission: Transmission | None = None,
    settings: ExecuteSettings | None = None,
    checker: MotionChecker | None = None,
    progress: Callable[[ExecutionProgress], None] | None = None,
    clock: Clock = WALL_CLOCK,
    base_motion=None,
    T_world_base=None,
    arm=None,
    handheld=None,
    replanner=None,
    on_cycle=None,
    hand_limits=None,
) -> ExecutionResult:
    """Run a trajectory on the servos, after checking all of it.

    Parameters
    ----------
    trajectory : Trajectory
        From :func:`driver.timing.time_parameterize`; starts at the plan's start.
    bus : driver.dynamixel.ServoBus
        Opened (connected here if needed).
    calibration : Calibration or None
        Encoder offsets; None refuses unless ``settings.allow_uncalibrated``.
    transmission : Transmission, optional
        The tendon routing (default equal pulleys); its offsets are replaced by the calibration's.
    settings : ExecuteSettings, optional
    checker : MotionChecker, optional
        The plan scene's collision checker: the approach move and the whole timed trajectory
        are re-checked with it before anything moves. Without one the execution is refused
        unless ``settings.require_scene_check`` is False.
    progress : callable, optional
        Called with an :class:`ExecutionProgress` at every read-back (the library never prints).
    clock : driver.clock.Clock
        What the stream is timed by: the wall clock (default), or a simulated bus's clock in
        virtual time (``SimulatedBus.clock()``), which advances the simulation instead of waiting.
    base_motion : driver.BaseMotion, optional
        The hand moving the base (issue 26): the trajectory is executed by
        :func:`driver.handheld.run_handheld`, keeping the tool on its planned path in the
        world (``handheld.compensate``) or streaming the joint path as planned. Needs
        ``T_world_base`` (the plan's base pose) and ``arm``; the checker must take
        ``is_valid_many(Q, T_world_base=...)`` (``env.CollisionChecker``). The motion is
        checked (rate, start near the plan's base) before anything moves.
    T_world_base : (4, 4) float, optional, the base pose the plan was made at
    arm : ik.Arm, optional, with ``base_motion``
    handheld : driver.handheld.HandheldSettings, optional
    replanner : driver.handheld.Replanner, optional, called after a long pause
    on_cycle : callable, optional, each handheld cycle's row (see ``run_handheld``)
    hand_limits : JointLimits, optional, what the handheld loop's online ruckig may use
        (default the trajectory's; time the trajectory under scaled limits to leave headroom)

    Returns
    -------
    ExecutionResult
        ``status`` is ``"interrupted"`` after Ctrl-C (the arm was braked and held/released).

    Raises
    ------
    DriverError
        Before sending anything: no calibration, a limit broken, the arm away from the start
        with the approach disabled, a collision of the approach or the trajectory, no checker.
        While running: a servo fault, after stopping the stream and holding or releasing as
        configured.
    """
    settings = settings or ExecuteSettings()
    if base_motion is not None:
        _check_handheld_arguments(base_motion, T_world_base, arm, handheld)
    tr = _calibrated(transmission or Transmission(), calibration, settings, bus.config.ids)
    if not bus.connected:
        bus.connect()
    motions = preflight(trajectory, tr, bus.tick_range, bus.config.ids, settings, checker,
                        read_position=lambda: joint_positions(bus, tr))
    if base_motion is None:
        return _run(list(motions), bus, tr, settings, progress, clock)
    hand = dict(base_motion=base_motion, T_world_base=T_world_base, arm=arm, checker=checker,
                replanner=replanner, settings=handheld, on_cycle=on_cycle, clock=clock, limits=hand_limits)
    return _run_in_hand(list(motions), bus, tr, settings, progress, clock, hand)


def _check_handheld_arguments(base_motion, T_world_base, arm, handheld) -> None:
    """Everything a handheld run needs, checked before the bus is touched (nothing moves)."""
    from tentacle.driver.handheld import HandheldSettings, check_hand_motion

    if T_world_base is None or arm is None:
        raise DriverInputError("execute with a base_motion needs the plan's T_world_base and arm")
    T = np.asarray(T_world_base, dtype=float)
    if T.shape != (4, 4) or not np.all(np.isfinite(T)):
        raise DriverInputError(f"T_world_base must be a finite (4, 4) transform, got shape {T.shape}")
    check_hand_motion(base_motion, T, handheld or HandheldSettings())


def _run_in_hand(motions: list, bus, tr: Transmission, settings: ExecuteSettings, progress,
                 clock: Clock, hand: dict) -> ExecutionResult:
    """The approach (if any) streamed as planned, then the trajectory in the hand; a servo
    fault is reacted to as in :func:`_run`."""
    from tentacle.driver.handheld import run_handheld

    st = _Stream()
    bus.set_torque(True)
    phase, traj = motions[-1]
    try:
        for ph, approach in motions[:-1]:
            _stream(bus, tr, ph, approach, settings, st, progress, clock)
        run = run_handheld(traj, q0=traj.waypoints[0], bus=bus, transmission=tr, **hand)
    except DriverError as exc:
        log.error("stopping: %s", exc)
        try:
            _react(bus, settings.on_fault)
        except DriverError as exc2:
            log.error("reaction failed: %s", exc2)
        raise
    status = "completed" if run.status == "completed" else "interrupted"
    if status == "interrupted":
        _react(bus, settings.on_fault)
    st.last_cmd = (run.log.q[-1], np.zeros(6), np.zeros(6))
    t = run.log.time_s
    st.lateness = [0.0] * len(t)
    st.n_late = run.summary.n_late_cycles
    st.t_first, st.t_last = float(t[0]), float(t[-1])
    final_q, final_err = _final_pose(bus, tr, status, traj, settings, st, clock)
    res = _result(status, motions, st, final_q, final_err)
    return dataclasses.replace(res, duration_s=run.summary.duration_s, handheld=run)


def _run(motions: list, bus, tr: Transmission, settings: ExecuteSettings, progress,
         clock: Clock) -> ExecutionResult:
    """Stream every motion; brake on Ctrl-C, react to a fault; then settle and measure."""
    st = _Stream()
    status = "completed"
    bus.set_torque(True)
    try:
        for phase, traj in motions:
            _stream(bus, tr, phase, traj, settings, st, progress, clock)
    except KeyboardInterrupt:
        log.warning("interrupted: braking")
        status = "interrupted"
        try:
            _brake(bus, tr, st, st.traj, clock)
        except (KeyboardInterrupt, DriverError) as exc:
            log.warning("braking aborted (%s)", type(exc).__name__)
        _react(bus, settings.on_fault)
    except DriverError as exc:
        log.error("stopping: %s", exc)
        try:
            _react(bus, settings.on_fault)
        except DriverError as exc2:  # the bus may be gone altogether
            log.error("reaction failed: %s", exc2)
        raise
    final_q, final_err = _final_pose(bus, tr, status, motions[-1][1], settings, st, clock)
    return _result(status, motions, st, final_q, final_err)


def _final_pose(bus, tr: Transmission, status: str, trajectory: Trajectory, settings: ExecuteSettings,
                st: _Stream, clock: Clock) -> tuple[np.ndarray, np.ndarray]:
    """Where the arm ended (read back) and its error to the goal (NaN when interrupted)."""
    if status != "completed":
        try:
            return joint_positions(bus, tr), np.full(6, np.nan)
        except DriverError as exc:  # the bus may be gone: report the last goal sent
            log.warning("cannot read the final pose (%s): reporting the last goal", exc)
            last = st.last_cmd[0] if st.last_cmd is not None else np.full(6, np.nan)
            return np.array(last, dtype=float), np.full(6, np.nan)
    clock.sleep(settings.settle_s)
    final_q = joint_positions(bus, tr)
    if settings.at_end == "release":
        bus.set_torque(False)
    return final_q, np.abs(final_q - trajectory.waypoints[-1])


def _result(status: str, motions: list, st: _Stream, final_q, final_err) -> ExecutionResult:
    errs = np.array(st.errors) if st.errors else np.zeros((1, 6))
    late = np.array(st.lateness) if st.lateness else np.zeros(1)
    n = len(st.lateness)
    span = (st.t_last - st.t_first) if n > 1 else 0.0
    return ExecutionResult(
        status=status,
        approach_duration_s=sum(t.duration_s for phase, t in motions if phase == "approach"),
        duration_s=motions[-1][1].duration_s,
        n_cycles=n,
        n_late_cycles=int(st.n_late),
        achieved_rate_hz=(n - 1) / span if span > 0 else 0.0,
        jitter_std_s=float(np.std(late)),
        jitter_max_s=float(np.max(late)),
        n_reads=len(st.errors),
        tracking_error_max_rad=errs.max(axis=0),
        tracking_error_rms_rad=np.sqrt((errs ** 2).mean(axis=0)),
        final_error_rad=final_err,
        final_q=final_q,
    )
