"""Free lines of sight: is a segment blocked by any triangle of a set (compiled, over a BVH).

Issue 25 (inspection): a surface sample is seen from a camera only when the segment between
them crosses no scene surface. The triangles are every scene object's world-frame
triangles, in the layout of ``env.meshphase.build_mesh_tree`` (one tree); the test is
Moller-Trumbore on the segment, an edge or vertex hit counting as blocked (the
conservative answer). tests/planner/test_inspection.py holds it against a loop over all
triangles.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from tentacle.env.meshphase import MESH_STACK, _slab


@numba.njit(cache=True, _nrt=False)
def _segment_blocked(ax, ay, az, bx, by, bz, tri_f, mnode_f, mnode_i, stack):
    """Whether the segment a -> b (its open interior and b) meets a non-degenerate triangle."""
    dx, dy, dz = bx - ax, by - ay, bz - az
    ix = 1.0 / dx if dx != 0.0 else math.inf
    iy = 1.0 / dy if dy != 0.0 else math.inf
    iz = 1.0 / dz if dz != 0.0 else math.inf
    stack[0] = 0
    top = 1
    while top > 0:
        top -= 1
        nd = stack[top]
        t0, t1 = _slab(mnode_f[nd, 0], mnode_f[nd, 3], ax, ix, 0.0, 1.0)
        t0, t1 = _slab(mnode_f[nd, 1], mnode_f[nd, 4], ay, iy, t0, t1)
        t0, t1 = _slab(mnode_f[nd, 2], mnode_f[nd, 5], az, iz, t0, t1)
        if t0 > t1 * (1.0 + 1e-12) + 1e-15:
            continue
        cnt = mnode_i[nd, 1]
        if cnt == 0:
            stack[top] = nd + 1
            stack[top + 1] = mnode_i[nd, 2]
            top += 2
            continue
        for t in range(mnode_i[nd, 0], mnode_i[nd, 0] + cnt):
            if tri_f[t, 16] == 0.0:
                continue  # degenerate: no area to block with
            v0x, v0y, v0z = tri_f[t, 0], tri_f[t, 1], tri_f[t, 2]
            e1x, e1y, e1z = tri_f[t, 3] - v0x, tri_f[t, 4] - v0y, tri_f[t, 5] - v0z
            e2x, e2y, e2z = tri_f[t, 6] - v0x, tri_f[t, 7] - v0y, tri_f[t, 8] - v0z
            hx = dy * e2z - dz * e2y
            hy = dz * e2x - dx * e2z
            hz = dx * e2y - dy * e2x
            det = e1x * hx + e1y * hy + e1z * hz
            if det == 0.0:
                continue  # parallel to the plane: a segment in it touches no area
            f = 1.0 / det
            sx, sy, sz = ax - v0x, ay - v0y, az - v0z
            uu = f * (sx * hx + sy * hy + sz * hz)
            if uu < 0.0 or uu > 1.0:
                continue
            qx = sy * e1z - sz * e1y
            qy = sz * e1x - sx * e1z
            qz = sx * e1y - sy * e1x
            vv = f * (dx * qx + dy * qy + dz * qz)
            if vv < 0.0 or uu + vv > 1.0:
                continue
            tt = f * (e2x * qx + e2y * qy + e2z * qz)
            if 0.0 < tt <= 1.0:
                return True
    return False


@numba.njit(cache=True)
def segments_blocked_many(A, B, tri_f, mnode_f, mnode_i, out):
    """:func:`_segment_blocked` for segments A[n] -> B[n] (N, 3) into out (N,) bool."""
    stack = np.empty(MESH_STACK, np.int64)
    for n in range(A.shape[0]):
        out[n] = _segment_blocked(A[n, 0], A[n, 1], A[n, 2], B[n, 0], B[n, 1], B[n, 2],
                                  tri_f, mnode_f, mnode_i, stack)


class SightTree:
    """The triangles (T, 3, 3) world, metres, of a set of surfaces, ready for sight tests."""

    def __init__(self, triangles):
        from tentacle.env.meshphase import build_mesh_tree

        tri = np.asarray(triangles, dtype=float).reshape(-1, 3, 3)
        if len(tri) == 0:
            raise ValueError("a sight tree needs at least one triangle")
        self.tri_f, self.mnode_f, self.mnode_i = build_mesh_tree(tri)

    def blocked(self, A, B) -> np.ndarray:
        """(N,) bool: segment A[n] -> B[n] (N, 3) meets a triangle (at b included, not at a)."""
        A = np.ascontiguousarray(np.asarray(A, dtype=float).reshape(-1, 3))
        B = np.ascontiguousarray(np.asarray(B, dtype=float).reshape(-1, 3))
        if A.shape != B.shape:
            raise ValueError(f"A and B must have the same shape (N, 3), got {A.shape}, {B.shape}")
        out = np.zeros(len(A), dtype=bool)
        if len(A):
            segments_blocked_many(A, B, self.tri_f, self.mnode_f, self.mnode_i, out)
        return out
