"""The hand's pose as the arm should compensate it: the slow motion kept, the tremor left out.

Physiological tremor (8-12 Hz, paper I) cannot be followed by the arm: at 10 Hz an amplitude
of 0.25 mm asks the tool for 1 m/s^2, while the servo-derived joint limits give the tool a
few cm/s^2 (``driver.limits``). Chasing it saturates the online filters, which then lag the
slow part of the hand's motion (drift, reaching) by far more than the tremor itself.

:class:`BasePoseFilter` is a type-2 tracking filter on the base pose,

    H(s) = (2 zeta w s + w^2) / (s^2 + 2 zeta w s + w^2),   w = 2 pi cutoff_hz,

run on the position and on the rotation (as a rotation vector in the filtered frame),
discretised exactly for an input held over each cycle. It follows a hand moving at
constant velocity with no steady-state error (a plain low-pass lags it by about
2 zeta / w), and its gain above the cutoff falls as ``2 zeta w / (2 pi f)``. The angular
state is kept in the filtered frame as that frame turns (exact to second order in the
cycle's rotation, which is a few milliradians at most).
"""

from __future__ import annotations

import math

import numpy as np
from scipy.spatial.transform import Rotation

from tentacle.driver.errors import DriverInputError

#: Damping of the filter (about 5 % overshoot on a step).
DAMPING = 0.7


class BasePoseFilter:
    """Filters a stream of ``T_world_base`` (4, 4) poses sampled every ``1 / rate_hz`` s.

    Parameters
    ----------
    cutoff_hz : float, the filter's natural frequency, Hz (well below the tremor band)
    rate_hz : float, the control rate the poses come at
    """

    def __init__(self, cutoff_hz: float, rate_hz: float):
        if not (math.isfinite(cutoff_hz) and cutoff_hz > 0.0):
            raise DriverInputError(f"cutoff_hz must be positive, got {cutoff_hz!r}")
        if not (math.isfinite(rate_hz) and rate_hz > 0.0):
            raise DriverInputError(f"rate_hz must be positive, got {rate_hz!r}")
        self.w = 2.0 * math.pi * float(cutoff_hz)
        self.dt = 1.0 / float(rate_hz)
        if self.w * self.dt > 0.5:
            raise DriverInputError(f"a cutoff of {cutoff_hz:g} Hz is too high for {rate_hz:g} Hz cycles")
        # z = (x_f, v): x_f' = v + k (x - x_f), v' = w^2 (x - x_f); exact over one cycle
        # with x held: z+ = Ad z + Bd x, from the exponential of the augmented system
        k, w2 = 2.0 * DAMPING * self.w, self.w * self.w
        M = np.array([[-k, 1.0, k], [-w2, 0.0, w2], [0.0, 0.0, 0.0]]) * self.dt
        E, term = np.eye(3), np.eye(3)
        for n in range(1, 30):  # |M| < 1: the series is exact to rounding well before 30 terms
            term = term @ M / n
            E = E + term
        self.Ad, self.Bd = E[:2, :2], E[:2, 2]
        self.p = None  # filtered position, m
        self.v = np.zeros(3)  # its velocity state, m/s
        self.R = None  # filtered rotation (3, 3)
        self.omega = np.zeros(3)  # its angular-velocity state (filtered frame), rad/s

    def update(self, T) -> np.ndarray:
        """The filtered pose (4, 4) after the raw pose ``T``: the filter's state one cycle on,
        with ``T`` held over the cycle (the command it aims is where the servos are one
        cycle on); the first call returns ``T``."""
        T = np.asarray(T, dtype=float)
        if self.p is None:
            self.p, self.R = T[:3, 3].copy(), T[:3, :3].copy()
            return T.copy()
        (_, b), (_, d) = self.Ad
        f, g = self.Bd
        # in error form (x_f at 0, x at the error): the step of x_f and the new v
        e = T[:3, 3] - self.p
        self.p, self.v = self.p + b * self.v + f * e, d * self.v + g * e
        e_r = _log(self.R.T @ T[:3, :3])
        step = b * self.omega + f * e_r
        self.omega = d * self.omega + g * e_r
        self.R = self.R @ _exp(step)
        out = np.eye(4)
        out[:3, :3], out[:3, 3] = self.R, self.p
        return out


def _log(R) -> np.ndarray:
    """The rotation vector of ``R`` (3, 3); scipy's near a half turn, where the axis must be
    taken from the symmetric part."""
    w = 0.5 * np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    c = 0.5 * (R[0, 0] + R[1, 1] + R[2, 2] - 1.0)
    if c < -0.9:
        return Rotation.from_matrix(R).as_rotvec()
    s = math.sqrt(float(w @ w))  # sin(angle)
    angle = math.atan2(s, c)
    return w * (angle / s if s > 1e-12 else 1.0)


def _exp(v) -> np.ndarray:
    """The rotation matrix of the rotation vector ``v`` (Rodrigues)."""
    angle = math.sqrt(float(v @ v))
    K = np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])
    if angle < 1e-12:
        return np.eye(3) + K
    a, b = math.sin(angle) / angle, (1.0 - math.cos(angle)) / (angle * angle)
    return np.eye(3) + a * K + b * (K @ K)
