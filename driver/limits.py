"""Joint velocity, acceleration and jerk limits derived from the Dynamixel MX-64T servos.

Paper section II-B: six MX-64T servos drive the joints through the coupled tendons, so the
servo's ratings, derated, are mapped to the joints through the transmission ``phi = C q``.

Derating (what we chose and why)
--------------------------------
The MX-64T is rated 63 rpm (6.60 rad/s) with no load at 12 V and 6.0 N m stall torque.
A DC servo's speed falls roughly linearly with load torque, so at half the stall torque it
runs at about half its no-load speed; the tendons add friction, the battery of a handheld
arm sags below 12 V, and the servo's own position loop needs headroom to track a streamed
goal. We therefore allow **50 % of the no-load speed: 31.5 rpm = 3.30 rad/s per motor**.
The datasheet gives no acceleration or jerk; we choose them from time constants:
full speed is reached in 0.4 s (**8.25 rad/s^2**) and full acceleration in 0.2 s
(**41.3 rad/s^3**), gentle enough not to snap the tendons or excite the 3D-printed links.

Which limits apply (issue 17)
-----------------------------
The servos' limits hold at the motors, where they are per-axis bounds on ``C qd``,
``C qdd`` and ``C qddd``; the joints have only their position limits. The trajectory
generator therefore works in motor coordinates by default (``space="motor"`` in
:func:`driver.timing.time_parameterize` and :func:`driver.tracking.track`), where the
allowed joint rates depend on the direction of the motion: a move of joint 6 alone, or of
joint 1 alone (every motor turns by the same amount), may run at the full 3.30 rad/s.

The old timing (``space="joint"``) gives every joint a fixed box, the most restrictive share
over the motors whose tendon crosses it
(:meth:`driver.transmission.Transmission.joint_rate_bound`): with the default equal pulleys
motor 6 sees the sum of all six joints, so each joint gets one sixth: 0.55 rad/s,
1.38 rad/s^2 and 6.9 rad/s^3. That box keeps every motor within its limits in every
direction, so it is also what a joint-space brake may use.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tentacle.core.errors import six_positive

from tentacle.driver.errors import DriverError
from tentacle.driver.transmission import Transmission

MX64_NO_LOAD_RPM_12V = 63.0
SPEED_DERATING = 0.5
TIME_TO_FULL_SPEED_S = 0.4
TIME_TO_FULL_ACCELERATION_S = 0.2

# Relative tolerance when checking sampled trajectories against their limits: ruckig meets
# its limits up to floating-point round-off, never by more.
LIMIT_RTOL = 1e-6
LIMIT_ATOL = 1e-9


@dataclass(frozen=True)
class MotorLimits:
    """Rate limits at the motor shafts (after derating).

    Parameters
    ----------
    velocity_rad_s, acceleration_rad_s2, jerk_rad_s3 : 6 floats each
    """

    velocity_rad_s: tuple[float, ...]
    acceleration_rad_s2: tuple[float, ...]
    jerk_rad_s3: tuple[float, ...]

    def __post_init__(self):
        for name in ("velocity_rad_s", "acceleration_rad_s2", "jerk_rad_s3"):
            object.__setattr__(self, name, six_positive(getattr(self, name), name))

    @classmethod
    def mx64(cls, derating: float = SPEED_DERATING) -> "MotorLimits":
        """The MX-64T's limits with the derating explained in the module docstring."""
        if not 0.0 < derating <= 1.0:
            raise ValueError(f"derating must lie in (0, 1], got {derating}")
        v = MX64_NO_LOAD_RPM_12V * 2.0 * np.pi / 60.0 * derating
        a = v / TIME_TO_FULL_SPEED_S
        j = a / TIME_TO_FULL_ACCELERATION_S
        return cls((v,) * 6, (a,) * 6, (j,) * 6)


@dataclass(frozen=True)
class JointLimits:
    """Everything the time-parameterisation needs, at the joints.

    Parameters
    ----------
    position_rad : 6 floats
        Symmetric position limits ``|q_i| <= position_rad[i]`` (the arm's limits).
    velocity_rad_s, acceleration_rad_s2, jerk_rad_s3 : 6 floats each
        The per-joint box (with :meth:`from_servos`: each joint's share of the motors).
    motor : MotorLimits, optional
        The servos' limits the box was derived from; set by :meth:`from_servos`. With it
        (and ``transmission``) trajectories are timed and checked at the motors.
    transmission : Transmission, optional
        The tendon routing between the two (only its coupling ``C`` is used here).
    """

    position_rad: tuple[float, ...]
    velocity_rad_s: tuple[float, ...]
    acceleration_rad_s2: tuple[float, ...]
    jerk_rad_s3: tuple[float, ...]
    motor: MotorLimits | None = None
    transmission: Transmission | None = None

    def __post_init__(self):
        for name in ("position_rad", "velocity_rad_s", "acceleration_rad_s2", "jerk_rad_s3"):
            object.__setattr__(self, name, six_positive(getattr(self, name), name))
        if (self.motor is None) != (self.transmission is None):
            raise ValueError("motor and transmission must be given together (or neither)")
        if self.motor is not None and not isinstance(self.motor, MotorLimits):
            raise ValueError(f"motor must be a MotorLimits, got {type(self.motor).__name__}")
        if self.transmission is not None and not isinstance(self.transmission, Transmission):
            raise ValueError(f"transmission must be a Transmission, got {type(self.transmission).__name__}")

    @property
    def coupled(self) -> bool:
        """True when the motor limits and the coupling are known (timing in motor space possible)."""
        return self.motor is not None

    @classmethod
    def from_servos(
        cls, arm, transmission: Transmission | None = None, motor: MotorLimits | None = None
    ) -> "JointLimits":
        """Joint limits from the arm's position limits and the servos' rate limits.

        Parameters
        ----------
        arm : ik.arm.Arm
            Gives the position limits (radians).
        transmission : Transmission, optional
            Default: equal pulleys.
        motor : MotorLimits, optional
            Default: :meth:`MotorLimits.mx64`.
        """
        transmission = transmission or Transmission()
        motor = motor or MotorLimits.mx64()
        return cls(
            position_rad=tuple(arm.limits),
            velocity_rad_s=tuple(transmission.joint_rate_bound(motor.velocity_rad_s)),
            acceleration_rad_s2=tuple(transmission.joint_rate_bound(motor.acceleration_rad_s2)),
            jerk_rad_s3=tuple(transmission.joint_rate_bound(motor.jerk_rad_s3)),
            motor=motor,
            transmission=transmission,
        )

    def scaled(self, velocity: float = 1.0, acceleration: float = 1.0, jerk: float = 1.0) -> "JointLimits":
        """The same limits with the rate bounds multiplied by factors in (0, 1]."""
        for f in (velocity, acceleration, jerk):
            if not 0.0 < f <= 1.0:
                raise ValueError(f"scale factors must lie in (0, 1], got {f}")
        motor = None
        if self.motor is not None:
            m = self.motor
            motor = MotorLimits(tuple(np.array(m.velocity_rad_s) * velocity),
                                tuple(np.array(m.acceleration_rad_s2) * acceleration),
                                tuple(np.array(m.jerk_rad_s3) * jerk))
        return JointLimits(
            self.position_rad,
            tuple(np.array(self.velocity_rad_s) * velocity),
            tuple(np.array(self.acceleration_rad_s2) * acceleration),
            tuple(np.array(self.jerk_rad_s3) * jerk),
            motor,
            self.transmission,
        )


def _first_violation(values: np.ndarray, bound: np.ndarray) -> tuple[int, int] | None:
    bad = np.abs(values) > bound * (1.0 + LIMIT_RTOL) + LIMIT_ATOL
    if not bad.any():
        return None
    k, j = np.argwhere(bad)[0]
    return int(k), int(j)


def _finite_difference_jerk(times_s: np.ndarray, qdd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Jerk between consecutive samples, ``(qdd[k+1] - qdd[k]) / dt``, and its times.

    The acceleration of a jerk-limited profile is continuous, so by the mean value theorem
    each difference quotient is a jerk the profile actually reaches: bounding it is a
    necessary check (it never rejects a trajectory within its limits).
    """
    dt = np.diff(times_s)
    keep = dt > 0.0
    if qdd.shape[0] < 2 or not keep.any():
        return np.zeros((0, qdd.shape[1])), np.zeros(0)
    return np.diff(qdd, axis=0)[keep] / dt[keep, None], times_s[1:][keep]


def check_joint_samples(times_s, q, qd, qdd, limits: JointLimits) -> None:
    """Raise ``DriverError`` at the first sample outside the limits.

    Positions are checked at the joints (fault ``"joint_limit"``). The rates are checked
    where the limits hold: with servo-derived limits (``limits.coupled``) at the motors,
    ``C qd``, ``C qdd`` and the jerk (fault ``"motor_limit"``, naming the motor); otherwise
    against the joint box (fault ``"joint_limit"``). Jerk comes from the accelerations of
    consecutive samples (see :func:`_finite_difference_jerk`).

    Parameters
    ----------
    times_s : (N,) float, seconds, non-decreasing
    q, qd, qdd : (N, 6) float (rad, rad/s, rad/s^2)
    limits : JointLimits
    """
    t = np.asarray(times_s, dtype=float)
    q, qd, qdd = (np.atleast_2d(np.asarray(x, dtype=float)) for x in (q, qd, qdd))
    _raise_first(t, q, limits.position_rad, "joint", "position", "rad", "joint_limit")
    jerk, t_jerk = _finite_difference_jerk(t, qdd)
    if limits.coupled:
        C = limits.transmission.C
        m = limits.motor
        rates = ((qd @ C.T, t, m.velocity_rad_s, "velocity", "rad/s"),
                 (qdd @ C.T, t, m.acceleration_rad_s2, "acceleration", "rad/s^2"),
                 (jerk @ C.T, t_jerk, m.jerk_rad_s3, "jerk", "rad/s^3"))
        who, fault = "motor", "motor_limit"
    else:
        rates = ((qd, t, limits.velocity_rad_s, "velocity", "rad/s"),
                 (qdd, t, limits.acceleration_rad_s2, "acceleration", "rad/s^2"),
                 (jerk, t_jerk, limits.jerk_rad_s3, "jerk", "rad/s^3"))
        who, fault = "joint", "joint_limit"
    for values, times, bound, what, unit in rates:
        _raise_first(times, values, bound, who, what, unit, fault)


def _raise_first(t, values, bound, who: str, what: str, unit: str, fault: str) -> None:
    hit = _first_violation(values, np.asarray(bound))
    if hit is not None:
        k, j = hit
        raise DriverError(
            f"{who} {j + 1} {what} {values[k, j]:.4g} {unit} exceeds its limit {bound[j]:.4g} "
            f"at t = {t[k]:.3f} s; nothing was sent",
            fault=fault,
        )


def check_motor_samples(times_s, ticks, tick_min, tick_max, servo_ids) -> None:
    """Raise ``DriverError`` (fault ``"motor_limit"``) if a goal tick leaves the servo's range.

    Parameters
    ----------
    times_s : (N,) float, seconds
    ticks : (N, 6) int, goal ticks
    tick_min, tick_max : int, the servo's allowed goal range in its operating mode
    servo_ids : 6 ints, for the message
    """
    T = np.asarray(ticks)
    bad = (T < tick_min) | (T > tick_max)
    if bad.any():
        k, i = (int(v) for v in np.argwhere(bad)[0])
        raise DriverError(
            f"servo {servo_ids[i]} (motor {i + 1}) goal {int(T[k, i])} ticks is outside its range "
            f"[{tick_min}, {tick_max}] at t = {float(np.asarray(times_s)[k]):.3f} s; nothing was sent",
            servo_id=int(servo_ids[i]),
            fault="motor_limit",
        )
