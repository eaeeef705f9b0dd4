"""Frames and angles: the angle between two directions, the IK's horizontal direction of L,
rigid point transforms and the world <-> base conversion (paper section III, figure 3).

Every package imports these; a compiled kernel may keep a compiled copy (``ik.kernel.horizontal``,
``ik.degrade._angle``), tested against the function here.
"""

from __future__ import annotations

import math

import numpy as np

HORIZONTAL_EPS = 1e-12
"""Below this norm (metres, or unitless for a direction) the horizontal part is taken as zero."""


def angle_between(a, b) -> float:
    """Angle between two unit directions, radians in [0, pi].

    The atan2 form ``atan2(|a x b|, a . b)``: accurate near 0 and near pi, where ``acos`` of
    the dot product loses half the digits.

    Parameters
    ----------
    a, b : (3,) float, unit vectors

    Returns
    -------
    float, radians
    """
    ax, ay, az = float(a[0]), float(a[1]), float(a[2])
    bx, by, bz = float(b[0]), float(b[1]), float(b[2])
    cx, cy, cz = ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx
    return math.atan2(math.sqrt(cx * cx + cy * cy + cz * cz), ax * bx + ay * by + az * bz)


def horizontal(position, direction) -> np.ndarray:
    """Unit horizontal direction h of the IK's line L (paper III).

    The horizontal part of ``direction``; for a vertical direction, the direction from the
    base z-axis to the target's foot; for a target on the axis, +x.

    Parameters
    ----------
    position : (3,) or (2,) float, metres, base frame
    direction : (3,) or (2,) float, base frame

    Returns
    -------
    h : (2,) float, unit, in the base plane
    """
    for v in (direction, position):
        n = math.hypot(float(v[0]), float(v[1]))
        if n > HORIZONTAL_EPS:
            return np.array([float(v[0]) / n, float(v[1]) / n])
    return np.array([1.0, 0.0])


def _transform(T) -> np.ndarray:
    T = np.asarray(T, dtype=float)
    if T.shape != (4, 4):
        raise ValueError(f"transform must have shape (4, 4), got {T.shape}")
    return T


def _vec3(x, what: str) -> np.ndarray:
    arr = np.asarray(x, dtype=float)
    if arr.shape[-1:] != (3,):
        raise ValueError(f"{what} must have shape (..., 3), got {arr.shape}")
    return arr


def apply_transform(T, points) -> np.ndarray:
    """Points mapped by a rigid transform: ``p' = R p + t``.

    Parameters
    ----------
    T : (4, 4) float, rigid transform
    points : (..., 3) float

    Returns
    -------
    (..., 3) float
    """
    T = _transform(T)
    return _vec3(points, "points") @ T[:3, :3].T + T[:3, 3]


def rotate(T, directions) -> np.ndarray:
    """Directions (free vectors) mapped by the rotation of ``T``: ``d' = R d``.

    Parameters
    ----------
    T : (4, 4) float, rigid transform
    directions : (..., 3) float

    Returns
    -------
    (..., 3) float
    """
    return _vec3(directions, "directions") @ _transform(T)[:3, :3].T


def base_from_world(T_world_base, p_world) -> np.ndarray:
    """Points in the base frame from points in the world: ``p_base = R^T (p_world - t)``.

    Parameters
    ----------
    T_world_base : (4, 4) float, pose of the base in the world
    p_world : (..., 3) float, metres

    Returns
    -------
    p_base : (..., 3) float, metres
    """
    T = _transform(T_world_base)
    return (_vec3(p_world, "p_world") - T[:3, 3]) @ T[:3, :3]


def directions_base_from_world(T_world_base, d_world) -> np.ndarray:
    """Directions in the base frame from directions in the world: ``d_base = R^T d_world``.

    Parameters
    ----------
    T_world_base : (4, 4) float
    d_world : (..., 3) float

    Returns
    -------
    d_base : (..., 3) float
    """
    return _vec3(d_world, "d_world") @ _transform(T_world_base)[:3, :3]


def world_from_base(T_world_base, p_base) -> np.ndarray:
    """Points in the world from points in the base frame (:func:`apply_transform`).

    Parameters
    ----------
    T_world_base : (4, 4) float
    p_base : (..., 3) float, metres

    Returns
    -------
    p_world : (..., 3) float, metres
    """
    return apply_transform(T_world_base, p_base)


def pose_base_from_world(T_world_base, p_world, d_world) -> tuple[np.ndarray, np.ndarray]:
    """A pose (position, direction) in the base frame from the same pose in the world.

    Parameters
    ----------
    T_world_base : (4, 4) float
    p_world : (3,) float, metres
    d_world : (3,) float

    Returns
    -------
    p_base : (3,) float, metres
    d_base : (3,) float
    """
    return base_from_world(T_world_base, p_world), directions_base_from_world(T_world_base, d_world)
