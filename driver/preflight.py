"""The one pre-flight check of a timed motion, for the dry run and the real run alike.

Issue 22, item 1. Before anything is sent the whole motion (including the approach move from
where the arm is to the start) is checked against the joint limits, the motor rate limits and
the servos' tick range, and re-checked against the scene as a joint path
(``env.check_path``, the one "is this path free" function): the swept motion between every
two consecutive control samples, so the blended corners and the approach are covered.
``tentacle execute --dry-run`` calls :func:`preflight` without the arm's position; the real
run (:func:`driver.execute`) with it.
"""

from __future__ import annotations

import logging
import math
from typing import TYPE_CHECKING, Callable

import numpy as np

from tentacle.driver.errors import DriverError, DriverInputError
from tentacle.driver.limits import (LIMIT_ATOL, LIMIT_RTOL, MotorLimits, check_joint_samples,
                                    check_motor_samples)
from tentacle.driver.timing import Trajectory, time_parameterize
from tentacle.driver.transmission import Transmission, ticks_from_angle

if TYPE_CHECKING:
    from tentacle.driver.execute import ExecuteSettings, MotionChecker

log = logging.getLogger(__name__)


def preflight(trajectory: Trajectory, transmission: Transmission, tick_range, servo_ids,
              settings: "ExecuteSettings", checker: "MotionChecker | None" = None, *,
              read_position: Callable[[], np.ndarray] | None = None) -> tuple:
    """Check a timed motion before anything moves; returns what is to run.

    Parameters
    ----------
    trajectory : Trajectory, starting at the plan's start
    transmission : Transmission, with the calibration's offsets
    tick_range : (lo, hi) int, the servos' position range in ticks
    servo_ids : sequence of 6 int, named in the errors
    settings : driver.ExecuteSettings
        Motor limits, the approach rules, the collision check's resolution, whether a
        checker is required.
    checker : MotionChecker or None
        The plan scene's checker; None refuses unless ``settings.require_scene_check`` is
        False (then the log warns).
    read_position : callable, optional
        Returns where the arm is, (6,) float radians; called once, after the trajectory
        itself passed (a refused trajectory sends nothing, not even a read). The approach
        move from there to the start is checked too. None (the dry run): the arm is taken
        to be at the start.

    Returns
    -------
    tuple of (phase, Trajectory)
        ``("approach", ...)`` first when the arm must move to the start, then
        ``("trajectory", trajectory)``.

    Raises
    ------
    DriverError
        Fault ``"joint_limit"``, ``"motor_limit"``, ``"not_at_start"`` or ``"collision"``,
        naming the joint, the servo or the colliding time; nothing was sent.
    """
    check_trajectory(trajectory, transmission, tick_range, servo_ids, settings.motor_limits)
    motions = [("trajectory", trajectory)]
    if read_position is not None:
        approach = approach_move(trajectory, np.asarray(read_position(), dtype=float), settings)
        if approach is not None:
            check_trajectory(approach, transmission, tick_range, servo_ids, settings.motor_limits)
            motions.insert(0, ("approach", approach))
    check_scene(motions, checker, settings)
    return tuple(motions)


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


def check_collisions(trajectory: Trajectory, checker: MotionChecker,
                     resolution_rad: float = 0.01, what: str = "the trajectory") -> None:
    """Refuse a trajectory whose swept motion touches an obstacle (or the arm itself).

    The control samples are a joint path, and it is checked as every path is
    (``env.check_path``): every straight joint motion between two consecutive samples,
    which is what the servos move through, certified where the checker certifies edges;
    blended corners and approach moves are therefore covered, not only the waypoints.

    Parameters
    ----------
    trajectory : Trajectory
    checker : MotionChecker, e.g. ``env.CollisionChecker`` of the plan's scene
    resolution_rad : float, largest joint step between two checked configurations
    what : str, named in the error ("the trajectory", "the approach move")

    Raises
    ------
    DriverError
        Fault ``"collision"``, naming the first colliding time and configuration.
    """
    from tentacle.env.paths import check_path

    t, q, _, _ = trajectory.samples()
    try:
        verdict = check_path(q, checker, resolution_rad)
    except ValueError as exc:
        raise DriverInputError(str(exc)) from None
    if verdict.free:
        return
    k = int(verdict.index)
    s = float(verdict.fraction)
    dt = (t[k + 1] - t[k]) if len(t) > 1 else 0.0
    q_hit = q[k] + s * (q[min(k + 1, len(q) - 1)] - q[k])
    deg = ", ".join(f"{v:.1f}" for v in np.degrees(q_hit))
    raise DriverError(
        f"{what} collides at t = {t[k] + s * dt:.3f} s, q = ({deg}) deg; nothing was sent",
        fault="collision",
    )


def approach_move(trajectory: Trajectory, q_now: np.ndarray, settings: "ExecuteSettings") -> Trajectory | None:
    """The straight rest-to-rest move from where the arm is to the start, or None if it is there."""
    start = trajectory.waypoints[0]
    far = float(np.max(np.abs(q_now - start)))
    if far <= settings.start_tolerance_rad:
        return None
    if not settings.approach:
        raise DriverError(
            f"the arm is {math.degrees(far):.1f} deg from the plan's start and the approach move is disabled",
            fault="not_at_start",
        )
    lim = np.array(trajectory.limits.position_rad)
    if np.any(np.abs(q_now) > lim):
        j = int(np.argmax(np.abs(q_now) - lim))
        raise DriverError(
            f"the arm is outside joint {j + 1}'s limit ({math.degrees(q_now[j]):.1f} deg): move it by hand",
            fault="joint_limit",
        )
    approach = time_parameterize(np.vstack([q_now, start]), trajectory.limits, "exact", trajectory.rate_hz,
                                 space=trajectory.space)
    log.info("approach move of %.1f deg, %.2f s", math.degrees(far), approach.duration_s)
    return approach


def check_scene(motions: list, checker: MotionChecker | None, settings: "ExecuteSettings") -> None:
    if checker is None:
        if settings.require_scene_check:
            raise DriverError(
                "no collision checker: the motion cannot be re-checked against the scene "
                "(pass the scene's checker, or disable the scene check explicitly)",
                fault="collision",
            )
        log.warning("executing WITHOUT a collision check of the motion against the scene")
        return
    for phase, traj in motions:
        what = "the approach move to the start" if phase == "approach" else "the trajectory"
        check_collisions(traj, checker, settings.check_resolution_rad, what)


