"""The one place the driver sets up ruckig: the coordinates in which the rate limits are
per-axis bounds (motors or joints), and the input of one state-to-state move in them.

Issue 17. The servos' limits are boxes on the motor rates ``C qd`` (paper II-A.1), so
ruckig runs on motor coordinates ``x = C q`` by default and the result maps back through
the exact inverse of the transmission; the old per-joint box (``space="joint"``) runs on
``x = q``. ruckig's community edition sends ``intermediate_positions`` to a cloud service:
:func:`ruckig_input` never sets that field (every call is one state-to-state move).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
import ruckig

from tentacle.driver.limits import JointLimits

SPACES = ("motor", "joint")
#: Target velocities are kept this fraction inside the velocity limit: ruckig rejects a
#: target at ``max_velocity + 1 ulp``, which the mapping between spaces can produce.
VELOCITY_MARGIN = 1.0 - 1e-9
#: ruckig results that carry a valid trajectory or output.
OK = (ruckig.Result.Working, ruckig.Result.Finished)


def _readonly(a) -> np.ndarray:
    """A float copy of ``a`` that cannot be written (frozen results' arrays, driver-wide)."""
    a = np.array(a, dtype=float)
    a.setflags(write=False)
    return a


@dataclass(frozen=True, eq=False)
class TimingSpace:
    """Linear coordinates ``x = M q`` in which the rate limits are per-axis bounds.

    Attributes
    ----------
    name : {"motor", "joint"}
    matrix : (6, 6) float, ``M``: the coupling ``C`` (lower triangular) or the identity
    velocity, acceleration, jerk : (6,) float, bounds on ``|xd|``, ``|xdd|``, ``|xddd|``
        (rad/s, rad/s^2, rad/s^3 at the motors or the joints)
    """

    name: str
    matrix: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    jerk: np.ndarray

    @classmethod
    def of(cls, limits: JointLimits, space: str = "motor") -> "TimingSpace":
        """The coordinates to time ``limits`` in.

        ``"motor"`` needs servo-derived limits (``JointLimits.from_servos``); ``"joint"``
        uses the per-joint box.
        """
        if space not in SPACES:
            raise ValueError(f"space must be one of {SPACES}, got {space!r}")
        if space == "joint":
            return cls("joint", _readonly(np.eye(6)), _readonly(limits.velocity_rad_s),
                       _readonly(limits.acceleration_rad_s2), _readonly(limits.jerk_rad_s3))
        if not limits.coupled:
            raise ValueError("timing in motor space needs the motor limits and the transmission: "
                             "use JointLimits.from_servos(...) or space='joint'")
        m = limits.motor
        return cls("motor", _readonly(limits.transmission.C), _readonly(m.velocity_rad_s),
                   _readonly(m.acceleration_rad_s2), _readonly(m.jerk_rad_s3))

    def from_joint(self, q) -> np.ndarray:
        """``x = M q`` for (6,) or (N, 6) joint values (angles or rates; no offset)."""
        return np.asarray(q, dtype=float) @ self.matrix.T

    def joint_from(self, x) -> np.ndarray:
        """``q = M^-1 x`` for (6,) or (N, 6), by forward substitution (exact inverse)."""
        if np.ndim(x) == 1 and len(x) == 6:  # one state (a control cycle): plain floats
            rows, q = self._rows, []
            for i, (r, m) in enumerate(rows):
                acc = float(x[i])
                for j, c in enumerate(r):
                    acc -= q[j] * c
                q.append(acc / m)
            return np.array(q)
        X = np.atleast_2d(np.asarray(x, dtype=float))
        M = self.matrix
        Q = np.zeros_like(X)
        for i in range(6):  # lower triangular: row by row, no matrix inverse
            Q[:, i] = (X[:, i] - Q[:, :i] @ M[i, :i]) / M[i, i]
        return Q[0] if np.ndim(x) == 1 else Q

    @functools.cached_property
    def _rows(self) -> tuple:
        """``((M[i, :i], M[i, i]) for each row i)`` as floats, for one state's substitution."""
        M = self.matrix
        return tuple((tuple(float(v) for v in M[i, :i]), float(M[i, i])) for i in range(6))

    def joint_speed_bound(self) -> float:
        """Largest joint speed (rad/s) any motion within the bounds can reach:
        ``max_j sum_i |M^-1_ji| v_i``."""
        return self._joint_bound(self.velocity)

    def joint_acceleration_bound(self) -> float:
        """Largest joint acceleration (rad/s^2) any motion within the bounds can reach."""
        return self._joint_bound(self.acceleration)

    def _joint_bound(self, axis_bound: np.ndarray) -> float:
        Minv = self.joint_from(np.eye(6)).T  # column i is M^-1 e_i
        return float(np.max(np.abs(Minv) @ axis_bound))

    def path_limits(self, delta_q) -> tuple[float, float, float] | None:
        """Bounds on the path parameter ``s`` of ``q0 + s delta_q`` that keep every axis
        within its bounds: ``min_i bound_i / |(M delta_q)_i|``; None if nothing moves."""
        d = np.abs(self.from_joint(delta_q))
        moving = d > 0.0
        if not moving.any():
            return None
        return tuple(float(np.min(b[moving] / d[moving]))
                     for b in (self.velocity, self.acceleration, self.jerk))


def ruckig_input(
    max_velocity,
    max_acceleration,
    max_jerk,
    position,
    velocity=None,
    acceleration=None,
    *,
    target_position=None,
    target_velocity=None,
    position_limits=None,
    synchronization: ruckig.Synchronization | None = None,
    discrete: bool = False,
    minimum_duration_s: float | None = None,
) -> ruckig.InputParameter:
    """A ruckig input for one move from the current state to a target state.

    Parameters
    ----------
    max_velocity, max_acceleration, max_jerk : (n,) float, per-axis bounds (n = DoF)
    position, velocity, acceleration : (n,) float, the current state (default at rest)
    target_position : (n,) float, optional
        Without it the input is in velocity control: ruckig brings the velocity to
        ``target_velocity`` (default 0: braking).
    target_velocity : (n,) float, optional, default 0; kept within ``VELOCITY_MARGIN`` of
        ``max_velocity``. The target acceleration is always 0.
    position_limits : (n,) float, optional, symmetric bounds ``|x| <= position_limits``
    synchronization : ruckig.Synchronization, optional (ruckig's default: time)
    discrete : bool, round durations up to whole control periods
    minimum_duration_s : float, optional, stretch the move to at least this long (seconds)

    Returns
    -------
    ruckig.InputParameter (``intermediate_positions`` never set)
    """
    vmax = np.asarray(max_velocity, dtype=float)
    n = vmax.shape[0]
    zeros = np.zeros(n)
    inp = ruckig.InputParameter(n)
    inp.max_velocity = list(vmax)
    inp.max_acceleration = list(np.asarray(max_acceleration, dtype=float))
    inp.max_jerk = list(np.asarray(max_jerk, dtype=float))
    inp.current_position = list(np.asarray(position, dtype=float))
    inp.current_velocity = list(zeros if velocity is None else np.asarray(velocity, dtype=float))
    inp.current_acceleration = list(zeros if acceleration is None else np.asarray(acceleration, dtype=float))
    v1 = zeros if target_velocity is None else np.asarray(target_velocity, dtype=float)
    inp.target_velocity = list(np.clip(v1, -vmax * VELOCITY_MARGIN, vmax * VELOCITY_MARGIN))
    inp.target_acceleration = list(zeros)
    if target_position is None:
        inp.control_interface = ruckig.ControlInterface.Velocity
    else:
        inp.target_position = list(np.asarray(target_position, dtype=float))
    if position_limits is not None:
        lim = np.asarray(position_limits, dtype=float)
        inp.max_position, inp.min_position = list(lim), list(-lim)
    if synchronization is not None:
        inp.synchronization = synchronization
    if discrete:
        inp.duration_discretization = ruckig.DurationDiscretization.Discrete
    if minimum_duration_s is not None:
        inp.minimum_duration = float(minimum_duration_s)
    return inp


def ruckig_input_in(space: TimingSpace, q, qd=None, qdd=None, *, q_target=None, qd_target=None,
                    **kwargs) -> ruckig.InputParameter:
    """:func:`ruckig_input` for a joint state, in ``space``'s coordinates and bounds.

    ``q, qd, qdd`` and the targets are joint values (rad, rad/s, rad/s^2); ruckig then works
    on ``x = M q``, so its output maps back with :meth:`TimingSpace.joint_from`. Other keyword
    arguments go to :func:`ruckig_input`.
    """
    def x(v):
        return None if v is None else space.from_joint(v)

    return ruckig_input(space.velocity, space.acceleration, space.jerk, x(q), x(qd), x(qdd),
                        target_position=x(q_target), target_velocity=x(qd_target), **kwargs)
