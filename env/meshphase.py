"""The compiled triangle-mesh narrow phase: exact segment-to-mesh clearance and inside tests.

Each scene mesh gets a BVH over its world-frame triangles, built once (compiled) when the
checker packs the scene; a link capsule's axis gets its exact distance to the triangles
through it, and a closed (watertight) mesh is a solid: a point is inside it when a ray from
it crosses the surface an odd number of times. ``env.fastcheck`` calls these kernels for
mesh objects; tests/env/test_meshphase.py holds them against a slow reference and FCL.

Layout (all meshes of a scene concatenated): ``tri_f (T, 17)`` per triangle its vertices
v0, v1, v2 (0:9) and its (unnormalised) normal ``(v1 - v0) x (v2 - v0)`` (9:12), zero for
a degenerate triangle, which is then checked as its three edges (its point set); its
bounding sphere's centre and radius (12:16) and the normal's inverse length (16, 0 when
degenerate), for cheap lower bounds before the exact distance; ``mnode_f (K, 6)``,
``mnode_i (K, 3)`` the nodes as in ``env.bvh`` (left child k + 1, right child
``mnode_i[k, 2]``, a leaf holds ``mnode_i[k, 1]`` triangles from ``mnode_i[k, 0]``).
"""

from __future__ import annotations

import logging
import math

import numba
import numpy as np

from tentacle.env.errors import SceneError
from tentacle.env.narrowphase import seg_point_dist, seg_seg_dist
from tentacle.env.tolerances import DEGENERATE_TRIANGLE_REL, MIN_MESH_AREA_M2

log = logging.getLogger(__name__)

#: The most triangles a scene mesh may have (issue 21): 5M triangles take ~0.8 GB of
#: triangle and node arrays (17 + ~9 floats each) and seconds to pack; decimate larger
#: scans before planning with them.
MAX_MESH_TRIANGLES = 5_000_000

#: Triangles per BVH leaf.
MESH_LEAF_SIZE = 4

#: Below this depth nodes split at the midpoint of their centroids' longest axis; deeper
#: (rare, clustered triangles) they split by count, so a query stack of ``MESH_STACK``
#: entries always suffices (depth <= MAX_SPATIAL_DEPTH + log2(MAX_MESH_TRIANGLES) + 1).
MAX_SPATIAL_DEPTH = 64
MESH_STACK = 128

#: Ray directions of the inside test (skewed off the axes, so that rays through the
#: centres of axis-aligned faces do not run along their diagonals); the next is tried when
#: a ray passes within ``_RAY_EDGE_EPS`` (barycentric) of a triangle's edge.
_RAYS = np.array([[0.8017837257, 0.5345224838, 0.2672612419],
                  [-0.3015113446, 0.9045340337, -0.3015113446],
                  [0.2357022604, -0.2357022604, 0.9428090416]])
_RAY_EDGE_EPS = 1e-9


# ---------------------------------------------------------------------------------------
# Distances
# ---------------------------------------------------------------------------------------


@numba.njit(cache=True, inline="always", _nrt=False)
def _inside_tri(tri_f, t, px, py, pz):
    """Whether point p (in the triangle's plane or not) projects inside triangle t."""
    nx, ny, nz = tri_f[t, 9], tri_f[t, 10], tri_f[t, 11]
    for e in range(3):
        i = 3 * e
        j = 3 * ((e + 1) % 3)
        ex = tri_f[t, j] - tri_f[t, i]
        ey = tri_f[t, j + 1] - tri_f[t, i + 1]
        ez = tri_f[t, j + 2] - tri_f[t, i + 2]
        wx, wy, wz = px - tri_f[t, i], py - tri_f[t, i + 1], pz - tri_f[t, i + 2]
        # (e x w) . n >= 0 on the inner side of edge e
        cx = ey * wz - ez * wy
        cy = ez * wx - ex * wz
        cz = ex * wy - ey * wx
        if cx * nx + cy * ny + cz * nz < 0.0:
            return False
    return True


@numba.njit(cache=True, _nrt=False)
def seg_tri_dist(ax, ay, az, bx, by, bz, tri_f, t):
    """Exact distance from segment a-b to triangle t of ``tri_f`` (0 when they meet).

    Apart, the closest pair joins an end of the segment to the triangle's interior or the
    segment to one of the triangle's edges; a degenerate triangle (zero normal) is its
    edges. Parallel and point segments are handled by ``seg_seg_dist``.
    """
    d = math.inf
    for e in range(3):
        i = 3 * e
        j = 3 * ((e + 1) % 3)
        d = min(d, seg_seg_dist(ax, ay, az, bx, by, bz, tri_f[t, i], tri_f[t, i + 1],
                                tri_f[t, i + 2],
                                tri_f[t, j], tri_f[t, j + 1], tri_f[t, j + 2]))
    nx, ny, nz = tri_f[t, 9], tri_f[t, 10], tri_f[t, 11]
    n2 = nx * nx + ny * ny + nz * nz
    if n2 == 0.0 or d == 0.0:
        return d
    inv = 1.0 / math.sqrt(n2)
    da = ((ax - tri_f[t, 0]) * nx + (ay - tri_f[t, 1]) * ny + (az - tri_f[t, 2]) * nz) * inv
    db = ((bx - tri_f[t, 0]) * nx + (by - tri_f[t, 1]) * ny + (bz - tri_f[t, 2]) * nz) * inv
    if (da <= 0.0 <= db) or (db <= 0.0 <= da):
        if da != db:  # crosses the plane: at the crossing point, inside means touching
            s = da / (da - db)
            if _inside_tri(tri_f, t, ax + s * (bx - ax), ay + s * (by - ay),
                           az + s * (bz - az)):
                return 0.0
    if abs(da) < d and _inside_tri(tri_f, t, ax, ay, az):
        d = abs(da)
    if abs(db) < d and _inside_tri(tri_f, t, bx, by, bz):
        d = abs(db)
    return d


@numba.njit(cache=True, inline="always", _nrt=False)
def _seg_tri_lower(ax, ay, az, bx, by, bz, tri_f, t):
    """A cheap lower bound of the distance from segment a-b to triangle t: the larger of
    the gap to its bounding sphere and, when the segment stays on one side of its plane,
    the nearer end's distance to the plane."""
    lb = seg_point_dist(ax, ay, az, bx, by, bz, tri_f[t, 12], tri_f[t, 13],
                        tri_f[t, 14]) - tri_f[t, 15]
    inv = tri_f[t, 16]
    if inv > 0.0:
        da = ((ax - tri_f[t, 0]) * tri_f[t, 9] + (ay - tri_f[t, 1]) * tri_f[t, 10]
              + (az - tri_f[t, 2]) * tri_f[t, 11]) * inv
        db = ((bx - tri_f[t, 0]) * tri_f[t, 9] + (by - tri_f[t, 1]) * tri_f[t, 10]
              + (bz - tri_f[t, 2]) * tri_f[t, 11]) * inv
        if da * db > 0.0:
            lb = max(lb, min(abs(da), abs(db)))
    return lb


@numba.njit(cache=True, _nrt=False)
def _seg_node_gap(ax, ay, az, bx, by, bz, lo0, lo1, lo2, hi0, hi1, hi2, mnode_f, k):
    """Lower bound of the distance from segment a-b to node k's box: the larger of the gap
    between their boxes and the segment's distance to the box's centre less its
    half-diagonal (cheap, and tight for long oblique segments the box gap misses)."""
    g0 = max(mnode_f[k, 0] - hi0, lo0 - mnode_f[k, 3], 0.0)
    g1 = max(mnode_f[k, 1] - hi1, lo1 - mnode_f[k, 4], 0.0)
    g2 = max(mnode_f[k, 2] - hi2, lo2 - mnode_f[k, 5], 0.0)
    hx = 0.5 * (mnode_f[k, 3] - mnode_f[k, 0])
    hy = 0.5 * (mnode_f[k, 4] - mnode_f[k, 1])
    hz = 0.5 * (mnode_f[k, 5] - mnode_f[k, 2])
    sphere = seg_point_dist(ax, ay, az, bx, by, bz, mnode_f[k, 0] + hx, mnode_f[k, 1] + hy,
                            mnode_f[k, 2] + hz) - math.sqrt(hx * hx + hy * hy + hz * hz)
    return max(math.sqrt(g0 * g0 + g1 * g1 + g2 * g2), sphere)


@numba.njit(cache=True, _nrt=False)
def seg_mesh_dist(ax, ay, az, bx, by, bz, root, tri_f, mnode_f, mnode_i, limit, slack, offset,
                  stack, gstack, base):
    """Distance from segment a-b to the triangles of the mesh whose BVH starts at ``root``.

    Exact when it is at most ``limit`` and ``slack`` is 1; otherwise a lower bound of it,
    above ``limit`` (slack 1), or one whose excess over ``offset`` (a capsule's radius) is
    at least 1 / ``slack`` of the exact excess: nodes and triangles are skipped once their
    bound is that close to the nearest triangle found (a certified advancement needs a
    lower bound of the clearance only, and a near one costs far fewer nodes).
    Returns at once at 0. ``stack`` (int) and ``gstack`` hold ``MESH_STACK`` entries from
    ``base`` on (scratch).
    """
    lo0, lo1, lo2 = min(ax, bx), min(ay, by), min(az, bz)
    hi0, hi1, hi2 = max(ax, bx), max(ay, by), max(az, bz)
    best = limit
    thr = offset + (best - offset) / slack  # skip what lies beyond
    found = math.inf
    pruned = math.inf
    stack[base] = root
    gstack[base] = _seg_node_gap(ax, ay, az, bx, by, bz, lo0, lo1, lo2, hi0, hi1, hi2, mnode_f,
                                 root)
    top = base + 1
    while top > base:
        top -= 1
        nd = stack[top]
        g = gstack[top]
        if g > thr:
            pruned = min(pruned, g)
            continue
        cnt = mnode_i[nd, 1]
        if cnt > 0:
            for t in range(mnode_i[nd, 0], mnode_i[nd, 0] + cnt):
                lb = _seg_tri_lower(ax, ay, az, bx, by, bz, tri_f, t)
                if lb > thr:
                    pruned = min(pruned, lb)
                    continue
                d = seg_tri_dist(ax, ay, az, bx, by, bz, tri_f, t)
                if d <= 0.0:
                    return 0.0
                found = min(found, d)
                if d < best:
                    best = d
                    thr = offset + (best - offset) / slack
        else:
            left = nd + 1
            right = mnode_i[nd, 2]
            gl = _seg_node_gap(ax, ay, az, bx, by, bz, lo0, lo1, lo2, hi0, hi1, hi2, mnode_f,
                               left)
            gr = _seg_node_gap(ax, ay, az, bx, by, bz, lo0, lo1, lo2, hi0, hi1, hi2, mnode_f,
                               right)
            # push the farther child first: the nearer one tightens ``best`` sooner
            if gl > gr:
                first, g_first, second, g_second = left, gl, right, gr
            else:
                first, g_first, second, g_second = right, gr, left, gl
            if g_first > thr:
                pruned = min(pruned, g_first)
            else:
                stack[top] = first
                gstack[top] = g_first
                top += 1
            if g_second > thr:
                pruned = min(pruned, g_second)
            else:
                stack[top] = second
                gstack[top] = g_second
                top += 1
    return min(found, pruned)


# ---------------------------------------------------------------------------------------
# Inside test (closed meshes)
# ---------------------------------------------------------------------------------------


@numba.njit(cache=True, inline="always", _nrt=False)
def _slab(lo, hi, o, inv, t0, t1):
    """The ray's parameter interval [t0, t1] cut by the slab lo <= x <= hi on one axis."""
    a = (lo - o) * inv
    b = (hi - o) * inv
    if a != a:  # 0 * inf: the ray runs in the slab's boundary plane
        a = -math.inf
    if b != b:
        b = math.inf
    if a > b:
        a, b = b, a
    return max(t0, a), min(t1, b)


@numba.njit(cache=True, _nrt=False)
def _ray_hits(px, py, pz, dx, dy, dz, root, tri_f, mnode_f, mnode_i, stack, base):
    """Crossings of the ray p + t d (t > 0) with the mesh's triangles; -1 when the ray
    passes within ``_RAY_EDGE_EPS`` of an edge or runs in a triangle's plane (ambiguous)."""
    ix = 1.0 / dx if dx != 0.0 else math.inf
    iy = 1.0 / dy if dy != 0.0 else math.inf
    iz = 1.0 / dz if dz != 0.0 else math.inf
    hits = 0
    stack[base] = root
    top = base + 1
    while top > base:
        top -= 1
        nd = stack[top]
        # slab test of the ray against the node's box
        t0, t1 = _slab(mnode_f[nd, 0], mnode_f[nd, 3], px, ix, 0.0, math.inf)
        t0, t1 = _slab(mnode_f[nd, 1], mnode_f[nd, 4], py, iy, t0, t1)
        t0, t1 = _slab(mnode_f[nd, 2], mnode_f[nd, 5], pz, iz, t0, t1)
        if t0 > t1 * (1.0 + 1e-12) + 1e-15:
            continue
        cnt = mnode_i[nd, 1]
        if cnt > 0:
            for t in range(mnode_i[nd, 0], mnode_i[nd, 0] + cnt):
                if tri_f[t, 9] == 0.0 and tri_f[t, 10] == 0.0 and tri_f[t, 11] == 0.0:
                    continue  # degenerate: no area to cross
                v0x, v0y, v0z = tri_f[t, 0], tri_f[t, 1], tri_f[t, 2]
                e1x, e1y, e1z = tri_f[t, 3] - v0x, tri_f[t, 4] - v0y, tri_f[t, 5] - v0z
                e2x, e2y, e2z = tri_f[t, 6] - v0x, tri_f[t, 7] - v0y, tri_f[t, 8] - v0z
                nx, ny, nz = tri_f[t, 9], tri_f[t, 10], tri_f[t, 11]
                hx = dy * e2z - dz * e2y
                hy = dz * e2x - dx * e2z
                hz = dx * e2y - dy * e2x
                det = e1x * hx + e1y * hy + e1z * hz
                scale = math.sqrt(nx * nx + ny * ny + nz * nz)
                if abs(det) <= 1e-12 * scale:
                    # parallel to the plane: ambiguous only if the ray lies in it
                    off = (px - v0x) * nx + (py - v0y) * ny + (pz - v0z) * nz
                    if abs(off) <= 1e-12 * scale * (abs(px) + abs(py) + abs(pz) + 1.0):
                        return -1
                    continue
                f = 1.0 / det
                sx, sy, sz = px - v0x, py - v0y, pz - v0z
                uu = f * (sx * hx + sy * hy + sz * hz)
                if uu < -_RAY_EDGE_EPS or uu > 1.0 + _RAY_EDGE_EPS:
                    continue
                qx = sy * e1z - sz * e1y
                qy = sz * e1x - sx * e1z
                qz = sx * e1y - sy * e1x
                vv = f * (dx * qx + dy * qy + dz * qz)
                if vv < -_RAY_EDGE_EPS or uu + vv > 1.0 + _RAY_EDGE_EPS:
                    continue
                tt = f * (e2x * qx + e2y * qy + e2z * qz)
                if tt <= 0.0:
                    continue
                if (uu < _RAY_EDGE_EPS or vv < _RAY_EDGE_EPS
                        or uu + vv > 1.0 - _RAY_EDGE_EPS):
                    return -1
                hits += 1
        else:
            stack[top] = nd + 1
            stack[top + 1] = mnode_i[nd, 2]
            top += 2
    return hits


@numba.njit(cache=True, _nrt=False)
def point_inside(px, py, pz, root, tri_f, mnode_f, mnode_i, stack, base):
    """Whether point p lies inside the closed mesh at ``root`` (odd crossings of a ray).

    Meant for points off the surface (a link's axis end whose clearance is positive); a
    ray passing an edge is retried along the next of three directions, and if all three
    are ambiguous the point counts as inside (the conservative answer).
    """
    if not (mnode_f[root, 0] <= px <= mnode_f[root, 3] and mnode_f[root, 1] <= py
            <= mnode_f[root, 4] and mnode_f[root, 2] <= pz <= mnode_f[root, 5]):
        return False
    for r in range(3):
        dx, dy, dz = _RAYS[r, 0], _RAYS[r, 1], _RAYS[r, 2]
        # towards the nearer side of the mesh's box on each axis: shorter rays
        if px - mnode_f[root, 0] < mnode_f[root, 3] - px:
            dx = -dx
        if py - mnode_f[root, 1] < mnode_f[root, 4] - py:
            dy = -dy
        if pz - mnode_f[root, 2] < mnode_f[root, 5] - pz:
            dz = -dz
        h = _ray_hits(px, py, pz, dx, dy, dz, root, tri_f, mnode_f, mnode_i, stack, base)
        if h >= 0:
            return h % 2 == 1
    return True


# ---------------------------------------------------------------------------------------
# Building
# ---------------------------------------------------------------------------------------


@numba.njit(cache=True)
def _build_tree(cen, tlo, thi, perm, node_f, node_i, leaf, max_spatial):
    """Fill node_f, node_i (depth-first, see the module docstring) over triangles with
    centroids ``cen`` and boxes ``tlo``, ``thi`` (T, 3); ``perm`` (T,) gets the leaf order.
    Returns the node count."""
    T = cen.shape[0]
    for i in range(T):
        perm[i] = i
    # stack of (start, end, parent, depth); parent -1 for the root or a left child
    st = np.empty((256, 4), np.int64)
    st[0, 0], st[0, 1], st[0, 2], st[0, 3] = 0, T, -1, 0
    top = 1
    k = 0
    clo = np.empty(3)
    chi = np.empty(3)
    while top > 0:
        top -= 1
        a, b, parent, depth = st[top, 0], st[top, 1], st[top, 2], st[top, 3]
        if parent >= 0:
            node_i[parent, 2] = k
        for i in range(3):
            node_f[k, i] = math.inf
            node_f[k, 3 + i] = -math.inf
        for i in range(3):
            clo[i] = math.inf
            chi[i] = -math.inf
        for n in range(a, b):
            t = perm[n]
            for i in range(3):
                node_f[k, i] = min(node_f[k, i], tlo[t, i])
                node_f[k, 3 + i] = max(node_f[k, 3 + i], thi[t, i])
                clo[i] = min(clo[i], cen[t, i])
                chi[i] = max(chi[i], cen[t, i])
        node_i[k, 0] = a
        if b - a <= leaf:
            node_i[k, 1] = b - a
            node_i[k, 2] = -1
            k += 1
            continue
        node_i[k, 1] = 0
        axis = 0
        for i in range(1, 3):
            if chi[i] - clo[i] > chi[axis] - clo[axis]:
                axis = i
        mid = a + (b - a) // 2
        if depth < max_spatial and chi[axis] > clo[axis]:
            split = 0.5 * (clo[axis] + chi[axis])
            i = a
            j = b - 1
            while i <= j:  # partition: centroids below the split first
                if cen[perm[i], axis] < split:
                    i += 1
                else:
                    perm[i], perm[j] = perm[j], perm[i]
                    j -= 1
            if a < i < b:
                mid = i
        st[top, 0], st[top, 1], st[top, 2], st[top, 3] = mid, b, k, depth + 1
        st[top + 1, 0], st[top + 1, 1], st[top + 1, 2], st[top + 1, 3] = a, mid, -1, depth + 1
        top += 2
        k += 1
    return k


def build_mesh_tree(tri: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """BVH of triangles ``tri`` (T, 3, 3) world, metres, T >= 1.

    Returns ``(tri_f (T, 17), mnode_f (K, 6), mnode_i (K, 3))`` with the triangles in leaf
    order (see the module docstring); the node indices count from 0. (Splitting long thin
    triangles, e.g. a pipe's sides, for tighter leaves was measured slower on the planning
    families' mesh twins and is not done.)
    """
    tri = np.ascontiguousarray(tri, dtype=float).reshape(-1, 9)
    T = len(tri)
    cen = np.empty((T, 3))
    tlo = np.empty((T, 3))
    thi = np.empty((T, 3))
    _triangle_boxes(tri, cen, tlo, thi)
    node_f = np.empty((2 * T, 6))
    node_i = np.empty((2 * T, 3), np.int64)
    perm = np.empty(T, np.int64)
    K = _build_tree(cen, tlo, thi, perm, node_f, node_i, MESH_LEAF_SIZE, MAX_SPATIAL_DEPTH)
    tri_f = np.empty((T, 17))
    _triangle_records(tri, perm, DEGENERATE_TRIANGLE_REL, tri_f)
    return tri_f, node_f[:K].copy(), node_i[:K].copy()


@numba.njit(cache=True)
def _triangle_boxes(tri, cen, tlo, thi):
    for t in range(tri.shape[0]):
        for i in range(3):
            a, b, c = tri[t, i], tri[t, 3 + i], tri[t, 6 + i]
            cen[t, i] = (a + b + c) / 3.0
            tlo[t, i] = min(a, b, c)
            thi[t, i] = max(a, b, c)


@numba.njit(cache=True)
def _triangle_records(tri, perm, rel, out):
    """out[n] = vertices and normal of triangle perm[n]; a zero normal when degenerate."""
    for n in range(perm.shape[0]):
        t = perm[n]
        for i in range(9):
            out[n, i] = tri[t, i]
        e1x, e1y, e1z = tri[t, 3] - tri[t, 0], tri[t, 4] - tri[t, 1], tri[t, 5] - tri[t, 2]
        e2x, e2y, e2z = tri[t, 6] - tri[t, 0], tri[t, 7] - tri[t, 1], tri[t, 8] - tri[t, 2]
        e3x, e3y, e3z = tri[t, 6] - tri[t, 3], tri[t, 7] - tri[t, 4], tri[t, 8] - tri[t, 5]
        nx = e1y * e2z - e1z * e2y
        ny = e1z * e2x - e1x * e2z
        nz = e1x * e2y - e1y * e2x
        longest2 = max(e1x * e1x + e1y * e1y + e1z * e1z, e2x * e2x + e2y * e2y + e2z * e2z,
                       e3x * e3x + e3y * e3y + e3z * e3z)
        nn = math.sqrt(nx * nx + ny * ny + nz * nz)
        if nn <= rel * longest2:
            nx = ny = nz = nn = 0.0
        out[n, 9], out[n, 10], out[n, 11] = nx, ny, nz
        out[n, 16] = 1.0 / nn if nn > 0.0 else 0.0
        # bounding sphere: the centroid and its farthest vertex
        rad = 0.0
        for i in range(3):
            out[n, 12 + i] = (tri[t, i] + tri[t, 3 + i] + tri[t, 6 + i]) / 3.0
        for v in range(3):
            dx = tri[t, 3 * v] - out[n, 12]
            dy = tri[t, 3 * v + 1] - out[n, 13]
            dz = tri[t, 3 * v + 2] - out[n, 14]
            rad = max(rad, math.sqrt(dx * dx + dy * dy + dz * dz))
        out[n, 15] = rad * (1.0 + 1e-12)  # rounding must not put a vertex outside


def degenerate_triangles(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(F,) bool: the faces the narrow phase treats as their edges (zero area, by the
    ``DEGENERATE_TRIANGLE_REL`` rule of :func:`build_mesh_tree`)."""
    tri = np.asarray(vertices, float)[np.asarray(faces)]
    n = np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    longest2 = np.max([np.sum((tri[:, (i + 1) % 3] - tri[:, i]) ** 2, axis=1)
                       for i in range(3)], axis=0)
    return n <= DEGENERATE_TRIANGLE_REL * longest2


def validate_mesh(path, vertices, faces, warn: bool = True) -> None:
    """Raise ``SceneError`` naming ``path`` and the problem when a mesh cannot be checked.

    Rejected: no triangles, non-finite vertices, face indices out of range, more than
    ``MAX_MESH_TRIANGLES`` triangles, zero total area. Degenerate (zero-area) triangles
    are kept, checked as their edges (the points they cover), and logged (``warn``).
    """
    vertices = np.asarray(vertices)
    faces = np.asarray(faces)
    if faces.ndim != 2 or faces.shape[1] != 3 or len(faces) == 0:
        raise SceneError(f"{path}: mesh has no triangles")
    if vertices.ndim != 2 or vertices.shape[1] != 3 or not np.all(np.isfinite(vertices)):
        raise SceneError(f"{path}: mesh has NaN or infinite vertices")
    if len(faces) > MAX_MESH_TRIANGLES:
        raise SceneError(f"{path}: mesh has {len(faces)} triangles, more than "
                         f"MAX_MESH_TRIANGLES = {MAX_MESH_TRIANGLES}; decimate it")
    if faces.min() < 0 or faces.max() >= len(vertices):
        raise SceneError(f"{path}: mesh faces index missing vertices")
    tri = vertices[faces]
    area = 0.5 * float(np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]),
                                      axis=1).sum())
    if area <= MIN_MESH_AREA_M2:
        raise SceneError(f"{path}: mesh has zero area (every triangle degenerate)")
    bad = int(degenerate_triangles(vertices, faces).sum()) if warn else 0
    if bad:
        log.warning("%s: %d degenerate (zero-area) triangles kept, checked as their edges",
                    path, bad)


def is_closed(faces) -> bool:
    """Whether the mesh is watertight, as trimesh's ``is_watertight`` (every edge is shared
    by exactly two faces): then it is a solid. ``faces`` (F, 3) int over merged vertices.

    Sorting undirected edge keys here is several times faster than trimesh on 1M faces.
    """
    f = np.asarray(faces, np.int64)
    e = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])
    e.sort(axis=1)
    key = np.sort(e[:, 0] * (int(f.max()) + 1) + e[:, 1])
    if len(key) % 2:
        return False
    # exactly two of each: pairs (0, 1), (2, 3), ... equal and each pair unlike the next
    pairs = key.reshape(-1, 2)
    return bool(np.all(pairs[:, 0] == pairs[:, 1]) and np.all(pairs[1:, 0] != pairs[:-1, 0]))


def pack_meshes(meshes) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[tuple]]:
    """The compiled narrow phase's view of scene meshes ``meshes`` (``env.scene.Mesh``).

    Returns ``(tri_f, mnode_f, mnode_i, info)``: every mesh's triangles and BVH nodes
    concatenated (module docstring), and per mesh ``(root node, closed, lo (3,), hi (3,))``
    with its world box. Triangle indices in ``mnode_i`` are global.
    """
    from tentacle.env.geometry import rotation_from_rpy

    tris, nfs, nis, info = [], [], [], []
    n_tri = 0
    n_node = 0
    for m in meshes:
        # meshes built in code skip Scene.load's checks; the kernels need finite triangles
        validate_mesh(m.file or m.name, m.vertices, m.faces, warn=False)
        R = rotation_from_rpy(np.asarray(m.rpy))  # as env.scene.object_rotation
        t = np.asarray(m.position, float)
        V = np.asarray(m.vertices, float) @ R.T + t
        tri_f, nf, ni = build_mesh_tree(V[np.asarray(m.faces)])
        ni = ni.copy()
        ni[:, 0] += n_tri
        ni[ni[:, 1] == 0, 2] += n_node
        info.append((n_node, is_closed(m.faces), nf[0, :3].copy(), nf[0, 3:].copy()))
        tris.append(tri_f)
        nfs.append(nf)
        nis.append(ni)
        n_tri += len(tri_f)
        n_node += len(nf)
    if not tris:
        return np.zeros((0, 17)), np.zeros((0, 6)), np.zeros((0, 3), np.int64), info
    return (np.ascontiguousarray(np.concatenate(tris)), np.ascontiguousarray(np.concatenate(nfs)),
            np.ascontiguousarray(np.concatenate(nis)), info)


@numba.njit(cache=True)
def seg_mesh_dist_many(A, B, root, tri_f, mnode_f, mnode_i, out):
    """:func:`seg_mesh_dist` with no limit for segments A, B (N, 3) into out (N,)."""
    stack = np.empty(MESH_STACK, np.int64)
    gstack = np.empty(MESH_STACK)
    for n in range(A.shape[0]):
        out[n] = seg_mesh_dist(A[n, 0], A[n, 1], A[n, 2], B[n, 0], B[n, 1], B[n, 2], root, tri_f,
                               mnode_f, mnode_i, math.inf, 1.0, 0.0, stack, gstack, 0)


@numba.njit(cache=True)
def seg_tri_dist_many(A, B, tri_f, out):
    """:func:`seg_tri_dist` of segment n against triangle n (the reference tests' entry)."""
    for n in range(A.shape[0]):
        out[n] = seg_tri_dist(A[n, 0], A[n, 1], A[n, 2], B[n, 0], B[n, 1], B[n, 2], tri_f, n)


@numba.njit(cache=True)
def points_inside_many(P, root, tri_f, mnode_f, mnode_i, out):
    """:func:`point_inside` for points P (N, 3) into out (N,) bool."""
    stack = np.empty(MESH_STACK, np.int64)
    for n in range(P.shape[0]):
        out[n] = point_inside(P[n, 0], P[n, 1], P[n, 2], root, tri_f, mnode_f, mnode_i, stack, 0)
