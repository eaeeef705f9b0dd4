"""Executing a timed trajectory on the servos: checks first, then a fixed-rate goal stream.

Issue 5 part 3. Before anything is sent the whole motion (including the approach move to
the plan's start) is checked against the joint limits, the motor rate limits and the servos'
tick range; then goals are streamed with one GroupSyncWrite per control cycle, present
positions are read back at a lower rate, and faults or Ctrl-C stop the motion safely.
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np
import ruckig

from driver.calibration import Calibration
from driver.errors import DriverError
from driver.limits import MotorLimits, check_joint_samples, check_motor_samples, LIMIT_ATOL, LIMIT_RTOL
from driver.timing import Trajectory, time_parameterize
from driver.transmission import Transmission, angle_from_ticks, ticks_from_angle

log = logging.getLogger(__name__)

REACTIONS = ("hold", "release")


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
    approach_resolution_rad : float, spacing of the collision checks along the approach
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
    approach_resolution_rad: float = 0.01
    max_tracking_error_rad: float | None = 0.35
    settle_s: float = 0.3
    allow_uncalibrated: bool = False
    motor_limits: MotorLimits = field(default_factory=MotorLimits.mx64)

    def __post_init__(self):
        if self.at_end not in REACTIONS or self.on_fault not in REACTIONS:
            raise ValueError(f"at_end and on_fault must be one of {REACTIONS}")
        if self.read_rate_hz <= 0.0:
            raise ValueError("read_rate_hz must be positive")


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
    achieved_rate_hz : float, cycles per second of wall-clock streaming
    jitter_std_s, jitter_max_s : float, send time minus scheduled time (std and max)
    n_reads : int, present-position reads during streaming
    tracking_error_max_rad, tracking_error_rms_rad : (6,) float, joint-space |read - commanded|
    final_error_rad : (6,) float, joint error after settling
    final_q : (6,) float, radians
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


def joint_positions(bus, transmission: Transmission) -> np.ndarray:
    """(6,) float: the arm's joint angles from the servos' present positions."""
    return transmission.joint_from_motor(angle_from_ticks(bus.read_positions()))


def check_trajectory(trajectory: Trajectory, transmission: Transmission, tick_range, servo_ids,
                     motor_limits: MotorLimits | None = None) -> None:
    """Refuse a trajectory that breaks a joint limit, a motor rate limit or the servo range.

    Raises
    ------
    DriverError
        Fault ``"joint_limit"`` or ``"motor_limit"``, naming the joint or the servo.
    """
    t, q, qd, qdd = trajectory.samples()
    check_joint_samples(t, q, qd, qdd, trajectory.limits)
    if motor_limits is not None:
        for vals, bound, what in (
            (transmission.motor_rate_from_joint_rate(qd), motor_limits.velocity_rad_s, "velocity"),
            (transmission.motor_rate_from_joint_rate(qdd), motor_limits.acceleration_rad_s2, "acceleration"),
        ):
            bad = np.abs(vals) > np.asarray(bound) * (1.0 + LIMIT_RTOL) + LIMIT_ATOL
            if bad.any():
                k, i = (int(v) for v in np.argwhere(bad)[0])
                raise DriverError(
                    f"motor {i + 1} (servo {servo_ids[i]}) {what} {vals[k, i]:.3f} exceeds {bound[i]:.3f} "
                    f"at t = {t[k]:.3f} s; nothing was sent",
                    servo_id=int(servo_ids[i]), fault="motor_limit",
                )
    ticks = ticks_from_angle(transmission.motor_from_joint(q))
    check_motor_samples(t, ticks, tick_range[0], tick_range[1], servo_ids)


class _Stream:
    """Accumulates the streaming statistics across the approach and the main motion."""

    def __init__(self):
        self.lateness = []
        self.n_late = 0
        self.errors = []
        self.t_first = None
        self.t_last = None
        self.last_cmd = None  # (q, qd, qdd) of the last goal sent


def _stream(bus, tr: Transmission, traj: Trajectory, settings: ExecuteSettings, st: _Stream) -> None:
    t, q, qd, qdd = traj.samples()
    ticks = ticks_from_angle(tr.motor_from_joint(q))
    period = 1.0 / traj.rate_hz
    read_every = max(1, int(round(traj.rate_hz / settings.read_rate_hz)))
    limit = settings.max_tracking_error_rad
    t0 = time.perf_counter()
    for k in range(t.shape[0]):
        deadline = t0 + k * period
        now = time.perf_counter()
        if deadline > now:
            time.sleep(deadline - now)
        sent = time.perf_counter()
        bus.write_goals(ticks[k])
        st.last_cmd = (q[k], qd[k], qdd[k])
        late = sent - deadline
        st.lateness.append(late)
        st.n_late += late > 0.5 * period
        st.t_first = sent if st.t_first is None else st.t_first
        st.t_last = sent
        if k % read_every == 0 or k == t.shape[0] - 1:
            read = bus.read_positions()
            phi_err = angle_from_ticks(read) - tr.motor_from_joint(q[k])
            q_read = tr.joint_from_motor(angle_from_ticks(read))
            st.errors.append(np.abs(q_read - q[k]))
            if limit is not None and np.max(np.abs(phi_err)) > limit:
                i = int(np.argmax(np.abs(phi_err)))
                sid = bus.config.ids[i]
                raise DriverError(
                    f"servo {sid} lags its goal by {math.degrees(abs(phi_err[i])):.1f} deg "
                    f"(limit {math.degrees(limit):.1f}): blocked or stalled?",
                    servo_id=sid, fault="tracking",
                )


def _brake(bus, tr: Transmission, st: _Stream, traj: Trajectory) -> None:
    """Stop smoothly from the last commanded state with ruckig's online mode (velocity to 0)."""
    if st.last_cmd is None:
        return
    q, qd, qdd = st.last_cmd
    limits = traj.limits
    dt = 1.0 / traj.rate_hz
    otg = ruckig.Ruckig(6, dt)
    inp = ruckig.InputParameter(6)
    out = ruckig.OutputParameter(6)
    inp.current_position, inp.current_velocity, inp.current_acceleration = list(q), list(qd), list(qdd)
    inp.control_interface = ruckig.ControlInterface.Velocity
    inp.target_velocity = [0.0] * 6
    inp.target_acceleration = [0.0] * 6
    inp.max_velocity = list(limits.velocity_rad_s)
    inp.max_acceleration = list(limits.acceleration_rad_s2)
    inp.max_jerk = list(limits.jerk_rad_s3)
    log.info("braking from joint speeds %s rad/s", np.round(qd, 3).tolist())
    t_next = time.perf_counter()
    for _ in range(int(10.0 / dt)):  # bounded: braking from the limits takes well under 10 s
        res = otg.update(inp, out)
        if res not in (ruckig.Result.Working, ruckig.Result.Finished):
            log.warning("ruckig could not brake (%s); holding the last goal", res)
            return
        target = np.clip(np.array(out.new_position), -np.array(limits.position_rad), np.array(limits.position_rad))
        t_next += dt
        time.sleep(max(0.0, t_next - time.perf_counter()))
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
    is_valid_many: Callable[[np.ndarray], np.ndarray] | None = None,
) -> ExecutionResult:
    """Run a trajectory on the servos.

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
    is_valid_many : callable, optional
        ``(N, 6) -> (N,) bool``: needed to check the approach move when the arm is not at
        the start.

    Returns
    -------
    ExecutionResult
        ``status`` is ``"interrupted"`` after Ctrl-C (the arm was braked and held/released).

    Raises
    ------
    DriverError
        Before sending anything: no calibration, a limit broken, the arm away from the start
        with the approach disabled or colliding. While running: a servo fault, after
        stopping the stream and holding or releasing as configured.
    """
    settings = settings or ExecuteSettings()
    tr = transmission or Transmission()
    ids = bus.config.ids
    if calibration is None:
        if not settings.allow_uncalibrated:
            raise DriverError(
                "no calibration: hold the arm at its zero pose and run `tentacle calibrate` "
                "(or allow uncalibrated motion explicitly)",
                fault="not_calibrated",
            )
        log.warning("moving UNCALIBRATED: zero encoder offsets assumed")
        tr = tr.with_offsets(np.zeros(6))
    else:
        calibration.check_ids(ids)
        tr = calibration.apply(tr)
    if not bus.connected:
        bus.connect()
    check_trajectory(trajectory, tr, bus.tick_range, ids, settings.motor_limits)
    start = trajectory.waypoints[0]
    q_now = joint_positions(bus, tr)
    plans = []
    if np.max(np.abs(q_now - start)) > settings.start_tolerance_rad:
        far = np.degrees(np.max(np.abs(q_now - start)))
        if not settings.approach:
            raise DriverError(
                f"the arm is {far:.1f} deg from the plan's start and the approach move is disabled",
                fault="not_at_start",
            )
        if is_valid_many is None:
            raise DriverError(
                f"the arm is {far:.1f} deg from the plan's start and there is no collision checker "
                "to validate the approach move",
                fault="collision",
            )
        lim = np.array(trajectory.limits.position_rad)
        if np.any(np.abs(q_now) > lim):
            j = int(np.argmax(np.abs(q_now) - lim))
            raise DriverError(
                f"the arm is outside joint {j + 1}'s limit ({np.degrees(q_now[j]):.1f} deg): move it by hand",
                fault="joint_limit",
            )
        n = int(math.ceil(np.max(np.abs(start - q_now)) / settings.approach_resolution_rad)) + 1
        Q = q_now + np.linspace(0.0, 1.0, n)[:, None] * (start - q_now)
        ok = np.asarray(is_valid_many(Q), dtype=bool)
        if not ok.all():
            k = int(np.argmin(ok))
            raise DriverError(
                f"the approach move to the start collides at {100.0 * k / (n - 1):.0f}% of the way; "
                "move the arm closer to the start by hand",
                fault="collision",
            )
        approach = time_parameterize(np.vstack([q_now, start]), trajectory.limits, "exact", trajectory.rate_hz)
        check_trajectory(approach, tr, bus.tick_range, ids, settings.motor_limits)
        log.info("approach move of %.1f deg, %.2f s", far, approach.duration_s)
        plans.append(approach)
    plans.append(trajectory)
    st = _Stream()
    status = "completed"
    bus.set_torque(True)
    try:
        for traj in plans:
            _stream(bus, tr, traj, settings, st)
    except KeyboardInterrupt:
        log.warning("interrupted: braking")
        status = "interrupted"
        try:
            _brake(bus, tr, st, trajectory)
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
    final_q = q_now
    final_err = np.full(6, np.nan)
    if status == "completed":
        time.sleep(settings.settle_s)
        final_q = joint_positions(bus, tr)
        final_err = np.abs(final_q - trajectory.waypoints[-1])
        if settings.at_end == "release":
            bus.set_torque(False)
    errs = np.array(st.errors) if st.errors else np.zeros((1, 6))
    late = np.array(st.lateness) if st.lateness else np.zeros(1)
    n = len(st.lateness)
    span = (st.t_last - st.t_first) if n > 1 else 0.0
    return ExecutionResult(
        status=status,
        approach_duration_s=plans[0].duration_s if len(plans) == 2 else 0.0,
        duration_s=trajectory.duration_s,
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
