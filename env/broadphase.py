"""Conservative pre-filter: which link-object and link-link pairs may touch, for many states.

Every link lies inside a bounding capsule; every scene object inside a box in its own
frame and inside a bounding capsule. A pair is skipped only when one of these containers
is provably apart from the link's capsule (with a margin), so the filter can never turn a
collision into "valid". The kernels are numba-compiled loops over states, links, objects.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np

from tentacle.env.narrowphase import seg_seg_dist
from tentacle.env.scene import Capsule, Cylinder, Sphere
from tentacle.env.tolerances import PREFILTER_MARGIN_M


@dataclass(frozen=True)
class ObjectBounds:
    """Bounds of J scene objects.

    Attributes
    ----------
    R : (J, 3, 3) float, object rotations in the world
    t : (J, 3) float, object origins in the world, metres
    centre : (J, 3) float, centre of the bounding box in the object frame
    half : (J, 3) float, its half extents, metres
    cap_a, cap_b : (J, 3) float, world endpoints of each object's bounding capsule
    cap_r : (J,) float, its radius, metres
    """

    R: np.ndarray
    t: np.ndarray
    centre: np.ndarray
    half: np.ndarray
    cap_a: np.ndarray
    cap_b: np.ndarray
    cap_r: np.ndarray

    @classmethod
    def from_objects(cls, objects) -> "ObjectBounds":
        J = len(objects)
        R = np.zeros((J, 3, 3))
        t = np.zeros((J, 3))
        centre = np.zeros((J, 3))
        half = np.zeros((J, 3))
        cap_a = np.zeros((J, 3))
        cap_b = np.zeros((J, 3))
        cap_r = np.zeros(J)
        for j, o in enumerate(objects):
            T = o.T_world_object
            R[j], t[j] = T[:3, :3], T[:3, 3]
            c, h = o.local_bounds()
            centre[j], half[j] = c, h
            if isinstance(o, (Cylinder, Capsule)):
                # A capsule of the object's radius on its full axis contains either shape.
                a_l = np.array([0.0, 0.0, -0.5 * o.length])
                b_l = -a_l
                r = o.radius
            elif isinstance(o, Sphere):
                a_l = b_l = np.zeros(3)
                r = o.radius
            else:  # Box, Mesh: a capsule on the longest axis of the bounding box
                ax = int(np.argmax(h))
                a_l, b_l = c.copy(), c.copy()
                a_l[ax] -= h[ax]
                b_l[ax] += h[ax]
                others = [i for i in range(3) if i != ax]
                r = float(np.hypot(h[others[0]], h[others[1]]))
            cap_a[j] = R[j] @ a_l + t[j]
            cap_b[j] = R[j] @ b_l + t[j]
            cap_r[j] = r
        return cls(R, t, centre, half, cap_a, cap_b, cap_r)


@numba.njit(cache=True)
def _seg_seg_dist2(p0, p1, q0, q1):
    """Squared distance between segments: ``env.narrowphase.seg_seg_dist`` on (3,) arrays."""
    d = seg_seg_dist(p0[0], p0[1], p0[2], p1[0], p1[1], p1[2],
                     q0[0], q0[1], q0[2], q1[0], q1[1], q1[2])
    return d * d


@numba.njit(cache=True)
def _scene_kernel(A, B, r, R, t, centre, half, cap_a, cap_b, cap_r, margin, out):
    N, L = A.shape[0], A.shape[1]
    J = t.shape[0]
    pa = np.empty(3)
    pb = np.empty(3)
    for n in range(N):
        for l in range(L):
            a = A[n, l]
            b = B[n, l]
            rl = r[l]
            # Bounding sphere of the link capsule.
            mx, my, mz = 0.5 * (a[0] + b[0]), 0.5 * (a[1] + b[1]), 0.5 * (a[2] + b[2])
            hl = 0.5 * math.sqrt((b[0] - a[0]) ** 2 + (b[1] - a[1]) ** 2 + (b[2] - a[2]) ** 2)
            for j in range(J):
                ca = cap_a[j]
                cb = cap_b[j]
                # 1. sphere around the link capsule vs sphere around the object capsule.
                ox, oy, oz = 0.5 * (ca[0] + cb[0]), 0.5 * (ca[1] + cb[1]), 0.5 * (ca[2] + cb[2])
                ho = 0.5 * math.sqrt((cb[0] - ca[0]) ** 2 + (cb[1] - ca[1]) ** 2
                                     + (cb[2] - ca[2]) ** 2)
                reach = hl + rl + ho + cap_r[j] + margin
                if (mx - ox) ** 2 + (my - oy) ** 2 + (mz - oz) ** 2 > reach * reach:
                    out[n, l, j] = False
                    continue
                # 2. the link capsule's box in the object frame vs the object's box.
                apart = False
                for i in range(3):
                    # Local coordinate i = column i of R . (p - t).
                    ua = (R[j, 0, i] * (a[0] - t[j, 0]) + R[j, 1, i] * (a[1] - t[j, 1])
                          + R[j, 2, i] * (a[2] - t[j, 2]))
                    ub = (R[j, 0, i] * (b[0] - t[j, 0]) + R[j, 1, i] * (b[1] - t[j, 1])
                          + R[j, 2, i] * (b[2] - t[j, 2]))
                    lo = min(ua, ub) - rl
                    hi = max(ua, ub) + rl
                    if hi < centre[j, i] - half[j, i] - margin or lo > centre[j, i] + half[j, i] + margin:
                        apart = True
                        break
                if apart:
                    out[n, l, j] = False
                    continue
                # 3. link capsule vs object capsule, exact.
                for i in range(3):
                    pa[i] = a[i]
                    pb[i] = b[i]
                lim = rl + cap_r[j] + margin
                out[n, l, j] = _seg_seg_dist2(pa, pb, ca, cb) <= lim * lim


@numba.njit(cache=True)
def _self_kernel(A, B, r, I, Jx, margin, out):
    N = A.shape[0]
    for n in range(N):
        for p in range(I.shape[0]):
            i, j = I[p], Jx[p]
            lim = r[i] + r[j] + margin
            out[n, p] = _seg_seg_dist2(A[n, i], B[n, i], A[n, j], B[n, j]) <= lim * lim


def scene_candidates(A, B, r, bounds: ObjectBounds) -> np.ndarray:
    """Which (state, link, object) triples may be in contact.

    Parameters
    ----------
    A, B : (N, L, 3) float, world endpoints of the links' bounding capsules, metres
    r : (L,) float, their radii, metres
    bounds : ObjectBounds of J objects

    Returns
    -------
    candidates : (N, L, J) bool; False only where the pair is certainly apart
    """
    N, L, _ = A.shape
    out = np.ones((N, L, bounds.t.shape[0]), dtype=np.bool_)
    if bounds.t.shape[0]:
        _scene_kernel(np.ascontiguousarray(A, float), np.ascontiguousarray(B, float),
                      np.ascontiguousarray(r, float), bounds.R, bounds.t, bounds.centre,
                      bounds.half, bounds.cap_a, bounds.cap_b, bounds.cap_r,
                      PREFILTER_MARGIN_M, out)
    return out


def self_candidates(A, B, r, pairs) -> np.ndarray:
    """Which (state, link pair) may be in contact; ``pairs`` a sequence of (i, j).

    Returns
    -------
    candidates : (N, P) bool
    """
    out = np.ones((A.shape[0], len(pairs)), dtype=np.bool_)
    if len(pairs):
        I = np.array([p[0] for p in pairs], dtype=np.int64)
        Jx = np.array([p[1] for p in pairs], dtype=np.int64)
        _self_kernel(np.ascontiguousarray(A, float), np.ascontiguousarray(B, float),
                     np.ascontiguousarray(r, float), I, Jx, PREFILTER_MARGIN_M, out)
    return out
