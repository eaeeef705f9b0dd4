"""Rigid transforms (URDF roll-pitch-yaw) and analytic distances between simple shapes.

The distances are the reference the FCL checker is tested against and the exact pieces of
the vectorised pre-filter; every function broadcasts over leading axes.
"""

from __future__ import annotations

import numpy as np

from tentacle.core.frames import apply_transform  # noqa: F401  (the one point transform, re-exported)
from tentacle.env.tolerances import PARALLEL_EPS


def _vec3(x, what: str) -> np.ndarray:
    arr = np.asarray(x, dtype=float)
    if arr.shape[-1:] != (3,):
        raise ValueError(f"{what} must have shape (..., 3), got {arr.shape}")
    return arr


def rotation_from_rpy(rpy) -> np.ndarray:
    """Rotation matrix of URDF roll-pitch-yaw angles, ``R = Rz(yaw) Ry(pitch) Rx(roll)``.

    Parameters
    ----------
    rpy : (3,) or (..., 3) float, radians

    Returns
    -------
    R : (3, 3) or (..., 3, 3) float
    """
    rpy = _vec3(rpy, "rpy")
    r, p, y = rpy[..., 0], rpy[..., 1], rpy[..., 2]
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    R = np.empty(rpy.shape[:-1] + (3, 3))
    R[..., 0, 0] = cy * cp
    R[..., 0, 1] = cy * sp * sr - sy * cr
    R[..., 0, 2] = cy * sp * cr + sy * sr
    R[..., 1, 0] = sy * cp
    R[..., 1, 1] = sy * sp * sr + cy * cr
    R[..., 1, 2] = sy * sp * cr - cy * sr
    R[..., 2, 0] = -sp
    R[..., 2, 1] = cp * sr
    R[..., 2, 2] = cp * cr
    return R


def rpy_from_rotation(R) -> np.ndarray:
    """URDF roll-pitch-yaw angles of a rotation matrix (inverse of :func:`rotation_from_rpy`).

    Parameters
    ----------
    R : (3, 3) float, a rotation matrix

    Returns
    -------
    rpy : (3,) float, radians; pitch in [-pi/2, pi/2], roll set to 0 at the singularity
    """
    R = np.asarray(R, dtype=float)
    if R.shape != (3, 3):
        raise ValueError(f"R must have shape (3, 3), got {R.shape}")
    sp = -R[2, 0]
    pitch = float(np.arcsin(np.clip(sp, -1.0, 1.0)))
    if abs(sp) > 1.0 - 1e-12:
        # Gimbal lock: only yaw - roll (or yaw + roll) is defined; put it all in yaw.
        roll = 0.0
        yaw = float(np.arctan2(-R[0, 1], R[1, 1]))
    else:
        roll = float(np.arctan2(R[2, 1], R[2, 2]))
        yaw = float(np.arctan2(R[1, 0], R[0, 0]))
    return np.array([roll, pitch, yaw])


def transform_from_pose(position, rpy=(0.0, 0.0, 0.0)) -> np.ndarray:
    """(4, 4) rigid transform of a position (metres) and URDF rpy (radians)."""
    T = np.eye(4)
    T[:3, :3] = rotation_from_rpy(np.asarray(rpy, dtype=float))
    T[:3, 3] = _vec3(position, "position")
    return T


def invert_transform(T) -> np.ndarray:
    """Inverse of a (..., 4, 4) rigid transform."""
    T = np.asarray(T, dtype=float)
    R = T[..., :3, :3]
    t = T[..., :3, 3]
    Ti = np.zeros_like(T)
    Rt = np.swapaxes(R, -1, -2)
    Ti[..., :3, :3] = Rt
    Ti[..., :3, 3] = -np.einsum("...ij,...j->...i", Rt, t)
    Ti[..., 3, 3] = 1.0
    return Ti


def point_segment_distance(p, a, b) -> np.ndarray:
    """Distance from points ``p`` to segments ``a``-``b``; all (..., 3), broadcast; metres."""
    p, a, b = np.asarray(p, float), np.asarray(a, float), np.asarray(b, float)
    ab = b - a
    denom = np.einsum("...i,...i->...", ab, ab)
    t = np.einsum("...i,...i->...", p - a, ab) / np.where(denom > PARALLEL_EPS, denom, 1.0)
    t = np.clip(np.where(denom > PARALLEL_EPS, t, 0.0), 0.0, 1.0)
    closest = a + t[..., None] * ab
    return np.linalg.norm(p - closest, axis=-1)


def segment_segment_distance(p0, p1, q0, q1) -> np.ndarray:
    """Distance between segments ``p0``-``p1`` and ``q0``-``q1``; all (..., 3), broadcast.

    Closed form of Ericson, *Real-Time Collision Detection* 5.1.9, vectorised, with the
    degenerate (point) and parallel cases handled.
    """
    p0, p1, q0, q1 = np.broadcast_arrays(*(np.asarray(x, float) for x in (p0, p1, q0, q1)))
    d1 = p1 - p0
    d2 = q1 - q0
    r = p0 - q0
    a = np.einsum("...i,...i->...", d1, d1)
    e = np.einsum("...i,...i->...", d2, d2)
    f = np.einsum("...i,...i->...", d2, r)
    c = np.einsum("...i,...i->...", d1, r)
    b = np.einsum("...i,...i->...", d1, d2)
    a_ok = a > PARALLEL_EPS
    e_ok = e > PARALLEL_EPS
    a_safe = np.where(a_ok, a, 1.0)
    e_safe = np.where(e_ok, e, 1.0)
    # General case; parallel segments (denom ~ 0) take s = 0 and clamp t.
    denom = a * e - b * b
    parallel = denom <= PARALLEL_EPS * np.maximum(a * e, PARALLEL_EPS)
    s = np.where(parallel, 0.0,
                 np.clip((b * f - c * e) / np.where(parallel, 1.0, denom), 0.0, 1.0))
    t = (b * s + f) / e_safe
    s = np.where(t < 0.0, np.clip(-c / a_safe, 0.0, 1.0), s)
    s = np.where(t > 1.0, np.clip((b - c) / a_safe, 0.0, 1.0), s)
    t = np.clip(t, 0.0, 1.0)
    # Second segment a point: t = 0, s from projecting it on the first.
    s = np.where(~e_ok, np.clip(-c / a_safe, 0.0, 1.0), s)
    t = np.where(~e_ok, 0.0, t)
    # First segment a point: s = 0, t from projecting it on the second.
    t = np.where(~a_ok, np.where(e_ok, np.clip(f / e_safe, 0.0, 1.0), 0.0), t)
    s = np.where(~a_ok, 0.0, s)
    cp = p0 + s[..., None] * d1
    cq = q0 + t[..., None] * d2
    dist = np.linalg.norm(cp - cq, axis=-1)
    # A degenerate segment was taken as its first end; its other end may be nearer.
    if np.any(~a_ok):
        dist = np.where(~a_ok, np.minimum(dist, point_segment_distance(p1, q0, q1)), dist)
    if np.any(~e_ok):
        dist = np.where(~e_ok, np.minimum(dist, point_segment_distance(q1, p0, p1)), dist)
    return dist


def point_box_distance(p, half_extents) -> np.ndarray:
    """Signed distance from points to a centred axis-aligned box.

    Parameters
    ----------
    p : (..., 3) float, metres, in the box frame
    half_extents : (3,) float, metres

    Returns
    -------
    d : (...,) float, metres; positive outside, negative inside (minus the depth)
    """
    q = np.abs(np.asarray(p, float)) - np.asarray(half_extents, float)
    outside = np.linalg.norm(np.maximum(q, 0.0), axis=-1)
    inside = np.minimum(np.max(q, axis=-1), 0.0)
    return outside + inside


def point_cylinder_distance(p, radius, length) -> np.ndarray:
    """Signed distance from points to a centred cylinder along local z (full length)."""
    p = np.asarray(p, float)
    radial = np.hypot(p[..., 0], p[..., 1]) - radius
    axial = np.abs(p[..., 2]) - 0.5 * length
    outside = np.hypot(np.maximum(radial, 0.0), np.maximum(axial, 0.0))
    inside = np.minimum(np.maximum(radial, axial), 0.0)
    return outside + inside


def segment_convex_distance(a, b, point_distance, iterations: int = 100) -> float:
    """Distance from segment ``a``-``b`` to a convex set given by its point distance.

    The (unsigned, outside) distance to a convex set is a convex function of the point,
    so along a segment it is convex in the parameter: golden-section search finds it.

    Parameters
    ----------
    a, b : (3,) float, metres
    point_distance : callable mapping (3,) -> float, the signed distance to the set
    iterations : golden-section steps (100 shrinks the bracket by 1e-21)

    Returns
    -------
    d : float, metres; negative when the segment enters the set (the deepest point's
        signed distance, which is then not a penetration depth of the segment as a whole)
    """
    a, b = np.asarray(a, float), np.asarray(b, float)

    def f(t):
        return float(point_distance(a + t * (b - a)))

    lo, hi = 0.0, 1.0
    g = (np.sqrt(5.0) - 1.0) / 2.0
    x1, x2 = hi - g * (hi - lo), lo + g * (hi - lo)
    f1, f2 = f(x1), f(x2)
    for _ in range(iterations):
        if f1 < f2:
            hi, x2, f2 = x2, x1, f1
            x1 = hi - g * (hi - lo)
            f1 = f(x1)
        else:
            lo, x1, f1 = x1, x2, f2
            x2 = lo + g * (hi - lo)
            f2 = f(x2)
    return min(f1, f2, f(0.0), f(1.0))


def golden_section_min(f, shape, iterations: int = 64) -> np.ndarray:
    """Vectorised golden-section minimum over ``t`` in [0, 1] of a batch of convex functions.

    Parameters
    ----------
    f : callable mapping a ``shape`` array of parameters to a ``shape`` array of values
    shape : tuple, the batch shape
    iterations : 64 steps shrink every bracket below 1e-13

    Returns
    -------
    fmin : ``shape`` float, the minimum (endpoints included)
    """
    g = (np.sqrt(5.0) - 1.0) / 2.0
    lo = np.zeros(shape)
    hi = np.ones(shape)
    x1, x2 = hi - g, lo + g
    f1, f2 = f(x1), f(x2)
    for _ in range(iterations):
        left = f1 < f2
        # left: the minimum is in [lo, x2]; otherwise in [x1, hi].
        hi = np.where(left, x2, hi)
        lo = np.where(left, lo, x1)
        nx1 = np.where(left, hi - g * (hi - lo), x2)
        nx2 = np.where(left, x1, lo + g * (hi - lo))
        nf1 = np.where(left, np.nan, f2)
        nf2 = np.where(left, f1, np.nan)
        need1 = left
        x1, x2 = nx1, nx2
        fx = f(np.where(need1, x1, x2))
        f1 = np.where(need1, fx, nf1)
        f2 = np.where(need1, nf2, fx)
    return np.minimum(np.minimum(f1, f2), np.minimum(f(np.zeros(shape)), f(np.ones(shape))))


def segment_box_distance(a, b, half_extents) -> np.ndarray:
    """Distance from segments ``a``-``b`` (box frame, (..., 3)) to centred boxes; 0 if they meet.

    ``half_extents`` (..., 3) broadcasts against the points.
    """
    a, b = np.asarray(a, float), np.asarray(b, float)
    h = np.asarray(half_extents, float)
    shape = np.broadcast_shapes(a.shape, b.shape, h.shape)[:-1]

    def f(t):
        p = a + t[..., None] * (b - a)
        return np.maximum(point_box_distance(p, h), 0.0)

    return golden_section_min(f, shape)


def segment_cylinder_distance(a, b, radius, length) -> np.ndarray:
    """Distance from segments (cylinder frame, (..., 3)) to centred z cylinders; 0 if they meet."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    radius, length = np.asarray(radius, float), np.asarray(length, float)
    shape = np.broadcast_shapes(a.shape[:-1], b.shape[:-1], radius.shape, length.shape)

    def f(t):
        p = a + t[..., None] * (b - a)
        return np.maximum(point_cylinder_distance(p, radius, length), 0.0)

    return golden_section_min(f, shape)
