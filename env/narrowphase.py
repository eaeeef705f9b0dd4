"""Compiled exact distances from a segment (a link capsule's axis) to the scene's primitives.

Scalar numba kernels, each in the primitive's own frame (box centred and axis-aligned,
cylinder and capsule along local z). ``env.geometry`` holds the vectorised numpy
references they are tested against (tests/env/test_narrowphase.py). Each distance takes a
``cutoff``: it is exact whenever the true distance is at most ``cutoff`` and otherwise
returns some lower bound of it that is greater than ``cutoff`` (enough for "do they touch"
and for nearest-object searches, and far cheaper where shapes are apart).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from tentacle.env.tolerances import PARALLEL_EPS

#: Object type codes of the compiled scene (``env.fastcheck``); MESH objects are decided
#: by ``env.meshphase``, never by :func:`object_distance`.
BOX, SPHERE, CYLINDER, CAPSULE, MESH = 0, 1, 2, 3, 4

_GOLDEN = (math.sqrt(5.0) - 1.0) / 2.0
#: Golden-section steps on the one piece of a segment-cylinder distance with no closed
#: form (segment beyond both the rim's radius and its plane): brackets shrink by 1e-13.
_GOLDEN_STEPS = 64


@numba.njit(cache=True, inline="always", _nrt=False)
def _clamp01(x):
    return 0.0 if x < 0.0 else (1.0 if x > 1.0 else x)


@numba.njit(cache=True, _nrt=False)
def seg_seg_dist(p0x, p0y, p0z, p1x, p1y, p1z, q0x, q0y, q0z, q1x, q1y, q1z):
    """Distance between segments p0-p1 and q0-q1 (Ericson 5.1.9, degenerate cases handled)."""
    d1x, d1y, d1z = p1x - p0x, p1y - p0y, p1z - p0z
    d2x, d2y, d2z = q1x - q0x, q1y - q0y, q1z - q0z
    rx, ry, rz = p0x - q0x, p0y - q0y, p0z - q0z
    a = d1x * d1x + d1y * d1y + d1z * d1z
    e = d2x * d2x + d2y * d2y + d2z * d2z
    f = d2x * rx + d2y * ry + d2z * rz
    if a <= PARALLEL_EPS and e <= PARALLEL_EPS:
        s = 0.0
        t = 0.0
    elif a <= PARALLEL_EPS:
        s = 0.0
        t = _clamp01(f / e)
    else:
        c = d1x * rx + d1y * ry + d1z * rz
        if e <= PARALLEL_EPS:
            t = 0.0
            s = _clamp01(-c / a)
        else:
            b = d1x * d2x + d1y * d2y + d1z * d2z
            denom = a * e - b * b
            if denom > PARALLEL_EPS * max(a * e, PARALLEL_EPS):
                s = _clamp01((b * f - c * e) / denom)
            else:
                s = 0.0
            t = (b * s + f) / e
            if t < 0.0:
                t = 0.0
                s = _clamp01(-c / a)
            elif t > 1.0:
                t = 1.0
                s = _clamp01((b - c) / a)
    dx = rx + d1x * s - d2x * t
    dy = ry + d1y * s - d2y * t
    dz = rz + d1z * s - d2z * t
    return math.sqrt(dx * dx + dy * dy + dz * dz)


@numba.njit(cache=True, _nrt=False)
def seg_point_dist(ax, ay, az, bx, by, bz, px, py, pz):
    """Distance from point p to segment a-b."""
    dx, dy, dz = bx - ax, by - ay, bz - az
    L = dx * dx + dy * dy + dz * dz
    t = 0.0
    if L > PARALLEL_EPS:
        t = _clamp01(((px - ax) * dx + (py - ay) * dy + (pz - az) * dz) / L)
    ex, ey, ez = ax + t * dx - px, ay + t * dy - py, az + t * dz - pz
    return math.sqrt(ex * ex + ey * ey + ez * ez)


@numba.njit(cache=True, _nrt=False)
def _sort_small(v, n):
    for i in range(1, n):
        x = v[i]
        j = i - 1
        while j >= 0 and v[j] > x:
            v[j + 1] = v[j]
            j -= 1
        v[j + 1] = x


@numba.njit(cache=True, _nrt=False)
def seg_box_dist(a, b, hx, hy, hz, cutoff, brk):
    """Distance from segment a-b (box frame, (3,) arrays) to the box of half extents h.

    Exact: the squared distance is piecewise quadratic in the segment parameter, with
    breaks where a coordinate crosses a face plane; each piece is minimised in closed form.
    0 when they meet. ``cutoff`` only allows an early exit (see the module docstring).
    """
    h = (hx, hy, hz)
    # Lower bound: the gap between the segment's bounding box and the box.
    g2 = 0.0
    for i in range(3):
        lo = min(a[i], b[i])
        hi = max(a[i], b[i])
        g = max(lo - h[i], -h[i] - hi, 0.0)
        g2 += g * g
    if g2 > cutoff * cutoff:
        return math.sqrt(g2)
    brk[0] = 0.0
    n = 1
    for i in range(3):
        d = b[i] - a[i]
        if d != 0.0:
            for side in (-1.0, 1.0):
                t = (side * h[i] - a[i]) / d
                if 0.0 < t < 1.0:
                    brk[n] = t
                    n += 1
    brk[n] = 1.0
    n += 1
    _sort_small(brk, n)
    best = math.inf
    for k in range(n - 1):
        t0, t1 = brk[k], brk[k + 1]
        tm = 0.5 * (t0 + t1)
        qa = 0.0
        qb = 0.0
        qc = 0.0
        for i in range(3):
            d = b[i] - a[i]
            x = a[i] + tm * d
            if x > h[i]:
                o = a[i] - h[i]
            elif x < -h[i]:
                o = a[i] + h[i]
            else:
                continue
            qa += d * d
            qb += 2.0 * d * o
            qc += o * o
        t = t0
        if qa > 0.0:
            t = min(max(-qb / (2.0 * qa), t0), t1)
        else:
            t = t0 if qb >= 0.0 else t1
        v = max((qa * t + qb) * t + qc, 0.0)
        if v < best:
            best = v
            if best == 0.0:
                return 0.0
    return math.sqrt(best)


@numba.njit(cache=True, inline="always", _nrt=False)
def _point_cyl_dist(x, y, z, R, H):
    rad = math.sqrt(x * x + y * y) - R
    ax = abs(z) - H
    return math.sqrt(max(rad, 0.0) ** 2 + max(ax, 0.0) ** 2)


@numba.njit(cache=True, _nrt=False)
def seg_cyl_dist(a, b, R, H, cutoff, brk):
    """Distance from segment a-b (cylinder frame) to the solid cylinder radius R, |z| <= H.

    Pieces between the parameters where the segment crosses the planes |z| = H and the
    surface x^2 + y^2 = R^2: inside both (0), beyond the radius only (min of a quadratic),
    beyond a cap plane only (linear), or beyond both: distance to the rim circle, convex
    but with no closed form, minimised by golden section after a cutoff test.
    """
    # The capsule of radius R on the axis |z| <= H contains the cylinder: a lower bound.
    lb = seg_seg_dist(a[0], a[1], a[2], b[0], b[1], b[2], 0.0, 0.0, -H, 0.0, 0.0, H) - R
    if lb > cutoff:
        return lb
    dx, dy, dz = b[0] - a[0], b[1] - a[1], b[2] - a[2]
    # rho^2(t) = qa t^2 + qb t + qc
    qa = dx * dx + dy * dy
    qb = 2.0 * (a[0] * dx + a[1] * dy)
    qc = a[0] * a[0] + a[1] * a[1]
    brk[0] = 0.0
    n = 1
    if dz != 0.0:
        for side in (-1.0, 1.0):
            t = (side * H - a[2]) / dz
            if 0.0 < t < 1.0:
                brk[n] = t
                n += 1
    if qa > 0.0:
        disc = qb * qb - 4.0 * qa * (qc - R * R)
        if disc > 0.0:
            sq = math.sqrt(disc)
            for t in ((-qb - sq) / (2.0 * qa), (-qb + sq) / (2.0 * qa)):
                if 0.0 < t < 1.0:
                    brk[n] = t
                    n += 1
    brk[n] = 1.0
    n += 1
    _sort_small(brk, n)
    best = math.inf
    for k in range(n - 1):
        t0, t1 = brk[k], brk[k + 1]
        tm = 0.5 * (t0 + t1)
        rho_m = math.sqrt(max((qa * tm + qb) * tm + qc, 0.0))
        z_m = a[2] + tm * dz
        out_r = rho_m > R
        out_z = abs(z_m) > H
        if not out_r and not out_z:
            return 0.0
        # radial part: min of rho over [t0, t1]
        tv = t0
        if qa > 0.0:
            tv = min(max(-qb / (2.0 * qa), t0), t1)
        else:
            tv = t0 if qb >= 0.0 else t1
        rad = math.sqrt(max((qa * tv + qb) * tv + qc, 0.0)) - R
        # axial part: |z| is linear on the piece, least at one end
        ax = min(abs(a[2] + t0 * dz), abs(a[2] + t1 * dz)) - H
        if out_r and not out_z:
            v = max(rad, 0.0)
        elif out_z and not out_r:
            v = max(ax, 0.0)
        else:
            lb = math.sqrt(max(rad, 0.0) ** 2 + max(ax, 0.0) ** 2)
            if lb >= best or lb > cutoff:
                v = lb
            else:
                lo, hi = t0, t1
                x1 = hi - _GOLDEN * (hi - lo)
                x2 = lo + _GOLDEN * (hi - lo)
                f1 = _point_cyl_dist(a[0] + x1 * dx, a[1] + x1 * dy, a[2] + x1 * dz, R, H)
                f2 = _point_cyl_dist(a[0] + x2 * dx, a[1] + x2 * dy, a[2] + x2 * dz, R, H)
                for _ in range(_GOLDEN_STEPS):
                    if f1 < f2:
                        hi = x2
                        x2 = x1
                        f2 = f1
                        x1 = hi - _GOLDEN * (hi - lo)
                        f1 = _point_cyl_dist(a[0] + x1 * dx, a[1] + x1 * dy, a[2] + x1 * dz,
                                             R, H)
                    else:
                        lo = x1
                        x1 = x2
                        f1 = f2
                        x2 = lo + _GOLDEN * (hi - lo)
                        f2 = _point_cyl_dist(a[0] + x2 * dx, a[1] + x2 * dy, a[2] + x2 * dz,
                                             R, H)
                e0 = _point_cyl_dist(a[0] + t0 * dx, a[1] + t0 * dy, a[2] + t0 * dz, R, H)
                e1 = _point_cyl_dist(a[0] + t1 * dx, a[1] + t1 * dy, a[2] + t1 * dz, R, H)
                v = min(f1, f2, e0, e1)
        if v < best:
            best = v
    return best


@numba.njit(cache=True, _nrt=False)
def object_distance(kind, p0, p1, p2, a, b, cutoff, brk):
    """Distance from segment a-b (object frame, (3,) arrays) to an object of type ``kind``.

    ``p0, p1, p2`` are the object's parameters: box half extents; sphere radius;
    cylinder radius and half length; capsule radius and half length (cap centres at
    z = +-p1). ``brk`` is scratch space of 8 floats. Exact up to ``cutoff`` (module
    docstring); 0 when they meet, never negative.
    """
    if kind == BOX:
        return seg_box_dist(a, b, p0, p1, p2, cutoff, brk)
    if kind == SPHERE:
        return max(seg_point_dist(a[0], a[1], a[2], b[0], b[1], b[2], 0.0, 0.0, 0.0) - p0, 0.0)
    if kind == CYLINDER:
        return seg_cyl_dist(a, b, p0, p1, cutoff, brk)
    return max(seg_seg_dist(a[0], a[1], a[2], b[0], b[1], b[2],
                            0.0, 0.0, -p1, 0.0, 0.0, p1) - p0, 0.0)


@numba.njit(cache=True)
def object_distance_many(kind, P, A, B, out):
    """Batched :func:`object_distance` with no cutoff (the agreement tests' entry point):
    kind (N,) int, P (N, 3) parameters, A, B (N, 3) segments in the objects' frames."""
    brk = np.empty(8)
    a = np.empty(3)
    b = np.empty(3)
    for n in range(A.shape[0]):
        for i in range(3):
            a[i] = A[n, i]
            b[i] = B[n, i]
        out[n] = object_distance(kind[n], P[n, 0], P[n, 1], P[n, 2], a, b, math.inf, brk)
