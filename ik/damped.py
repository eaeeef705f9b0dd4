"""Damped least squares about a configuration: the small correction that keeps a tool pose
near a given configuration when the exact solutions there are far.

Near a singular configuration, or where the analytic solution's range changes, the exact
solution nearest a configuration can lie tenths of a radian away for a millimetre of base
motion. A servo limited to a fraction of a radian per second cannot follow such a jump, and
the tool leaves its pose by centimetres on the way. The damped solution is the minimiser of

    |p(q) - p*|^2 + L^2 |d(q) - d*|^2 + lambda^2 |q - q_ref|^2

near ``q_ref`` (Levenberg-Marquardt with a fixed damping, Gauss-Newton steps): exact up to a
relative residual of about ``lambda^2 / sigma^2`` where the Jacobian's singular values
``sigma`` are large, and a bounded step (at most ``|e| / (2 lambda)`` radians for an error
``e``) where they vanish.

The Jacobian is the arm's own (paper section II's chain), in plain floats for one
configuration: a control cycle evaluates a few.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
from numba import njit

if TYPE_CHECKING:  # the kernels take the arm's arrays; nothing of ik.arm is compiled in
    from tentacle.ik.arm import Arm


def jacobian(arm: Arm, q) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The tool position and direction of ``q`` and their derivatives.

    Parameters
    ----------
    q : (6,) float, radians

    Returns
    -------
    position : (3,) float, metres, base frame
    direction : (3,) float, unit
    J : (6, 6) float, rows 0-2 d position / d q (metres per radian), rows 3-5
        d direction / d q (per radian)
    """
    return _jacobian(arm.lengths_array, np.asarray(q, dtype=float))


def damping_at(arm: Arm, q, *, damping_m: float = 0.01, singular_m: float = 0.02,
               floor_m: float = 0.001, direction_m: float = 0.1) -> float:
    """The damping for a solve about ``q``: ``floor_m`` where the arm is well conditioned,
    rising to ``damping_m`` as the smallest task singular value ``sigma`` (metres per radian,
    the fifth of six: the direction's derivative has rank 2) falls below ``singular_m``:
    ``lambda^2 = floor^2 + (damping^2 - floor^2) (1 - (sigma / singular)^2)`` (Nakamura and
    Hanafusa's damping), so the correction is exact up to about ``(floor / sigma)^2``
    away from singular configurations and bounded near them."""
    sigma = task_singular_value(arm, q, direction_m)
    if sigma >= singular_m:
        return floor_m
    f = 1.0 - (sigma / singular_m) ** 2
    return math.sqrt(floor_m ** 2 + (damping_m ** 2 - floor_m ** 2) * f)


def task_singular_value(arm: Arm, q, direction_m: float = 0.1) -> float:
    """The smallest singular value of the weighted task Jacobian (the fifth of six; the
    sixth is zero: a direction has two degrees of freedom), metres per radian."""
    return float(_sigma5(arm.lengths_array, np.asarray(q, dtype=float), float(direction_m)))


def damped_cost(arm: Arm, q, position, direction, q_ref, damping_m: float, direction_m: float) -> float:
    """The cost :func:`solve_damped` minimises, in square metres."""
    p, d = arm.fk(np.asarray(q, dtype=float))
    return float(np.sum((p - position) ** 2) + direction_m ** 2 * np.sum((d - direction) ** 2)
                 + damping_m ** 2 * np.sum((np.asarray(q) - q_ref) ** 2))


def solve_damped(arm: Arm, position, direction, q_ref, *, q_start=None, damping_m: float = 0.01,
                 direction_m: float = 0.1, iterations: int = 4) -> np.ndarray:
    """The configuration near ``q_ref`` that best reaches the pose (module docstring).

    Parameters
    ----------
    position : (3,) float, metres, base frame
    direction : (3,) float, unit
    q_ref : (6,) float, radians, the configuration to stay near
    q_start : (6,) float, optional, where the iterations start (default ``q_ref``; the last
        cycle's answer converges in fewer steps)
    damping_m : float, metres per radian: ``lambda``, the tool error one radian of joint
        motion is worth
    direction_m : float, metres: ``L``, the tool error a unit of direction error is worth
    iterations : int, Gauss-Newton steps

    Returns
    -------
    q : (6,) float, radians, within the arm's limits
    """
    q_ref = np.asarray(q_ref, dtype=float)
    q0 = q_ref if q_start is None else np.asarray(q_start, dtype=float)
    return _solve(arm.lengths_array, arm.limits_array, np.asarray(position, dtype=float),
                  np.asarray(direction, dtype=float), q_ref, q0.copy(), float(damping_m),
                  float(direction_m), int(iterations))


def warm(arm: Arm) -> None:
    """Load (or, with a cold cache, compile) the kernels now: their first call from the
    numba cache takes about 0.2 s, which a control loop must not spend in a cycle."""
    q = np.zeros(6)
    p, d = arm.fk(q)
    solve_damped(arm, p, d, q, damping_m=damping_at(arm, q), iterations=1)


# -- compiled kernels ----------------------------------------------------------------------------

@njit(cache=True, error_model="numpy")
def _jacobian(a, q):
    ang0 = q[0]
    ang1 = q[0] + q[1]
    ang2 = (q[0] + q[1]) + q[2]
    ang = (ang0, ang1, ang2)
    ux, uy = math.cos(ang2), math.sin(ang2)
    phi0 = q[3]
    phi1 = q[3] + q[4]
    phi2 = (q[3] + q[4]) + q[5]
    c = np.array([math.cos(phi0), math.cos(phi1), math.cos(phi2)])
    s = np.array([math.sin(phi0), math.sin(phi1), math.sin(phi2)])
    r = a[4] * c[0] + a[5] * c[1] + a[6] * c[2]  # the tip section's reach along u
    z = a[4] * s[0] + a[5] * s[1] + a[6] * s[2]
    x4 = 0.0
    y4 = 0.0
    for k in range(3):
        x4 += a[k + 1] * math.cos(ang[k])
        y4 += a[k + 1] * math.sin(ang[k])
    J = np.zeros((6, 6))
    for j in range(3):  # base-plane joints: the links from j on and the tip section turn
        sx = 0.0
        sy = 0.0
        for k in range(j, 3):
            sx += a[k + 1] * math.sin(ang[k])
            sy += a[k + 1] * math.cos(ang[k])
        J[0, j] = -sx - r * uy
        J[1, j] = sy + r * ux
        J[3, j] = -c[2] * uy
        J[4, j] = c[2] * ux
    for m in range(3):  # tip-plane joints: the links from m on rise in the plane (u, z)
        dr = 0.0
        dz = 0.0
        for k in range(m, 3):
            dr -= a[k + 4] * s[k]
            dz += a[k + 4] * c[k]
        J[0, 3 + m] = dr * ux
        J[1, 3 + m] = dr * uy
        J[2, 3 + m] = dz
        J[3, 3 + m] = -s[2] * ux
        J[4, 3 + m] = -s[2] * uy
        J[5, 3 + m] = c[2]
    p = np.array([x4 + r * ux, y4 + r * uy, z])
    d = np.array([c[2] * ux, c[2] * uy, s[2]])
    return p, d, J


@njit(cache=True, error_model="numpy")
def _weighted(J, L):
    Jw = J.copy()
    for i in range(3, 6):
        for j in range(6):
            Jw[i, j] *= L
    return Jw


@njit(cache=True, error_model="numpy")
def _sigma5(a, q, L):
    _, _, J = _jacobian(a, q)
    Jw = _weighted(J, L)
    ev = np.linalg.eigvalsh(Jw.T @ Jw)  # ascending: ev[0] ~ 0 (the direction's own axis)
    return math.sqrt(max(ev[1], 0.0))


@njit(cache=True, error_model="numpy")
def _solve(a, lim, p_t, d_t, q_ref, q, lam, L, iterations):
    lam2 = lam * lam
    e = np.empty(6)
    for _ in range(iterations):
        p, d, J = _jacobian(a, q)
        Jw = _weighted(J, L)
        for i in range(3):
            e[i] = p_t[i] - p[i]
            e[3 + i] = L * (d_t[i] - d[i])
        A = Jw.T @ Jw
        for i in range(6):
            A[i, i] += lam2
        g = Jw.T @ e - lam2 * (q - q_ref)
        q = q + np.linalg.solve(A, g)
        for i in range(6):
            q[i] = min(max(q[i], -lim[i]), lim[i])
    return q
