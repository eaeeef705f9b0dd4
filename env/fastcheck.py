"""The compiled collision path of the capsule link model: one call per state batch or edge.

Each call runs the link frames' FK, the capsule endpoints, the BVH broad phase
(``env.bvh``) and the exact narrow phase (``env.narrowphase``) for every link against the
scene's primitives and for the self pairs, and stops at the first collision. Edges are
certified by conservative advancement (:func:`edge_kernel`), not sampled.

The bound (tested in tests/env/test_fastcheck.py): along a straight joint motion
``q(s) = q0 + s dq``, a point p fixed to link k moves with velocity
``sum_m dq_m w_m x (p - c_m)`` (joint m's unit axis w_m through the chain point c_m), so
it travels at most ``s * sum_m |dq_m| rho[m, k]`` where ``rho[m, k]`` bounds the distance
of any point of link k from axis m over every configuration. The distance from the axis is
at most that from the chain point c_m, which the chain bounds whatever the angles:
``rho[m, k] = sum_{l=m}^{k-1} a_l + max(|x0_k|, |x1_k|) + r_k`` (links m..k-1, then the
farthest point of link k's capsule from its origin, radius included). A link pair (i, j),
i < j, only moves relative to itself through joints i+1..j; in link i's frame a point of
link j moves at most ``sum_{m=i+1}^{j} |dq_m| rho[m, j]`` and symmetrically in link j's
frame a point of link i moves at most ``sum_m |dq_m| rhoback[m, i]`` with ``rhoback[m, i]
= sum_{l=i+1}^{m-1} a_l + max(|a_i - x0_i|, |x1_i - a_i|) + r_i``; the smaller bound holds.
While those displacements stay below the exact clearance at the last evaluated state,
nothing can touch, so each link (and each pair) advances by clearance / bound, each on its
own frontier (the least frontier's state is evaluated next, with the elements about to
need it, ``SYNC_FRACTION``); an element whose clearance falls to ``CA_FLOOR_M`` at an
evaluated state makes the edge colliding.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from tentacle.env.meshphase import MESH_STACK, point_inside, seg_mesh_dist
from tentacle.env.narrowphase import MESH, object_distance, seg_point_dist, seg_seg_dist
from tentacle.env.tolerances import MESH_CA_SLACK

N_LINKS = 7
N_PAIRS = 15  # links at least two apart
#: Link indices (i, j) of self pair p, the order of env.links.SELF_PAIRS.
PAIR_I = (0, 0, 0, 0, 0, 1, 1, 1, 1, 2, 2, 2, 3, 3, 4)
PAIR_J = (2, 3, 4, 5, 6, 3, 4, 5, 6, 4, 5, 6, 5, 6, 6)
#: In an edge's advancement, an element whose frontier lies ahead of the state evaluated
#: is evaluated there too once it has used up this share of its last certified step
#: (the default of ``pack_arm``; 0 evaluates one element per state, the previous rule):
#: fewer states (FK) per edge for a few more distance evaluations. 0.5 was the fastest of
#: 0-0.75 on recorded cavity and shelf edges (15-20% against evaluating one element a
#: state, benchmarks/RESULTS.md).
SYNC_FRACTION = 0.5

# arm_f layout (floats)
A_LEN = 0  # 7 link lengths
A_LIM = 7  # 6 joint limits
A_X0 = 13  # 7 capsule starts along link x
A_X1 = 20  # 7 capsule ends
A_RAD = 27  # 7 radii
A_T = 34  # 16: T_world_base, row-major
A_RHO = 50  # 6 x 7: rho[m, k], joint m (0-based, at chain point m + 1), link k
A_RHOB = 92  # 6 x 7: rhoback[m, i]
A_FLOOR = 134  # clearance floor of an edge, metres
A_MAXIT = 135  # evaluations allowed per edge before it is declared colliding
A_PRE = 136  # spacing (rad, largest joint step) of the rejection samples; 0: none
A_SYNC = 137  # SYNC_FRACTION of this arm; 0: one element per evaluated state
A_SIZE = 138

FREE = -1.0
BAD_INPUT = -2.0
#: The scene BVH's stack entries come first in a state check's stack; the mesh narrow
#: phase, called inside that traversal, uses the ``MESH_STACK`` entries from here on.
MESH_STACK_BASE = 128
_BELOW_ONE = 1.0 - 2.0 ** -53


def pack_arm(lengths, limits, segments, radii, T_world_base, floor_m: float,
             max_evaluations: int, precheck_rad: float = 0.0,
             sync_fraction: float = SYNC_FRACTION) -> np.ndarray:
    """The arm's data for the kernels (see the layout constants)."""
    a = np.asarray(lengths, float)
    x0, x1 = np.asarray(segments, float).T
    r = np.asarray(radii, float)
    f = np.zeros(A_SIZE)
    f[A_LEN:A_LEN + 7] = a
    f[A_LIM:A_LIM + 6] = limits
    f[A_X0:A_X0 + 7] = x0
    f[A_X1:A_X1 + 7] = x1
    f[A_RAD:A_RAD + 7] = r
    f[A_T:A_T + 16] = np.asarray(T_world_base, float).reshape(16)
    f[A_RHO:A_RHO + 42] = rho_table(a, segments, r).reshape(42)
    f[A_RHOB:A_RHOB + 42] = rho_back_table(a, segments, r).reshape(42)
    f[A_FLOOR] = floor_m
    f[A_MAXIT] = max_evaluations
    f[A_PRE] = precheck_rad
    f[A_SYNC] = sync_fraction
    return f


def rho_table(lengths, segments, radii) -> np.ndarray:
    """(6, 7) ``rho[m, k]``: bound on the distance of link k's points from joint m's axis.

    Joint m (0-based) sits at chain point m + 1 and moves links m + 1 .. 6; 0 elsewhere.
    """
    a = np.asarray(lengths, float)
    x0, x1 = np.asarray(segments, float).T
    reach = np.maximum(np.abs(x0), np.abs(x1)) + np.asarray(radii, float)
    rho = np.zeros((6, 7))
    for m in range(6):
        for k in range(m + 1, 7):
            rho[m, k] = a[m + 1:k].sum() + reach[k]
    return rho


def rho_back_table(lengths, segments, radii) -> np.ndarray:
    """(6, 7) ``rhoback[m, i]``: bound on the distance of link i's points (i <= m) from
    joint m's axis (chain point m + 1), used in the frame of a link after the joint."""
    a = np.asarray(lengths, float)
    x0, x1 = np.asarray(segments, float).T
    back = np.maximum(np.abs(a - x0), np.abs(x1 - a)) + np.asarray(radii, float)
    rho = np.zeros((6, 7))
    for m in range(6):
        for i in range(0, m + 1):
            rho[m, i] = a[i + 1:m + 1].sum() + back[i]
    return rho


@numba.njit(cache=True, inline="always", _nrt=False)
def _put(arm_f, k, ox, oy, oz, ux, uy, uz, A, B):
    """Write link k's capsule ends (origin o, unit x axis u, base frame) to A, B (world)."""
    T = arm_f[A_T:A_T + 16]
    d0 = arm_f[A_X0 + k]
    d1 = arm_f[A_X1 + k]
    px, py, pz = ox + d0 * ux, oy + d0 * uy, oz + d0 * uz
    A[k, 0] = T[0] * px + T[1] * py + T[2] * pz + T[3]
    A[k, 1] = T[4] * px + T[5] * py + T[6] * pz + T[7]
    A[k, 2] = T[8] * px + T[9] * py + T[10] * pz + T[11]
    px, py, pz = ox + d1 * ux, oy + d1 * uy, oz + d1 * uz
    B[k, 0] = T[0] * px + T[1] * py + T[2] * pz + T[3]
    B[k, 1] = T[4] * px + T[5] * py + T[6] * pz + T[7]
    B[k, 2] = T[8] * px + T[9] * py + T[10] * pz + T[11]


@numba.njit(cache=True, _nrt=False)
def endpoints(q, arm_f, A, B):
    """World endpoints A, B (7, 3) of the link capsules at configuration q (6,).

    The link frames of ``env.links._link_frames`` (origin and x axis only), tested
    against ``link_transforms`` in tests/env/test_fastcheck.py.
    """
    a0 = arm_f[A_LEN]
    _put(arm_f, 0, -a0, 0.0, 0.0, 1.0, 0.0, 0.0, A, B)
    x = 0.0
    y = 0.0
    ang = 0.0
    c = 1.0
    s = 0.0
    for k in range(1, 4):  # l1..l3 in the base plane
        ang += q[k - 1]
        c = math.cos(ang)
        s = math.sin(ang)
        _put(arm_f, k, x, y, 0.0, c, s, 0.0, A, B)
        ak = arm_f[A_LEN + k]
        x += ak * c
        y += ak * s
    cp = c
    sp = s
    z = 0.0
    phi = 0.0
    for k in range(4, 7):  # l4..l6 in the tip plane
        phi += q[k - 1]
        c = math.cos(phi)
        s = math.sin(phi)
        _put(arm_f, k, x, y, z, c * cp, c * sp, s, A, B)
        ak = arm_f[A_LEN + k]
        x += ak * c * cp
        y += ak * c * sp
        z += ak * s


@numba.njit(cache=True, inline="always", _nrt=False)
def _local(obj_f, j, P, k, out):
    """out = R_j^T (P[k] - t_j): point k of P in object j's frame."""
    dx = P[k, 0] - obj_f[j, 9]
    dy = P[k, 1] - obj_f[j, 10]
    dz = P[k, 2] - obj_f[j, 11]
    for i in range(3):
        out[i] = obj_f[j, i] * dx + obj_f[j, 3 + i] * dy + obj_f[j, 6 + i] * dz


@numba.njit(cache=True, _nrt=False)
def _box_gap2(lo0, lo1, lo2, hi0, hi1, hi2, node_f, k):
    """Squared distance between an axis-aligned box and node k's box (0 if they overlap)."""
    g0 = max(node_f[k, 0] - hi0, lo0 - node_f[k, 3], 0.0)
    g1 = max(node_f[k, 1] - hi1, lo1 - node_f[k, 4], 0.0)
    g2 = max(node_f[k, 2] - hi2, lo2 - node_f[k, 5], 0.0)
    return g0 * g0 + g1 * g1 + g2 * g2


@numba.njit(cache=True, inline="always", _nrt=False)
def _segment_box(A, B, k):
    """The box of the segment A[k]-B[k]: lo (3) and hi (3)."""
    return (min(A[k, 0], B[k, 0]), min(A[k, 1], B[k, 1]), min(A[k, 2], B[k, 2]),
            max(A[k, 0], B[k, 0]), max(A[k, 1], B[k, 1]), max(A[k, 2], B[k, 2]))


@numba.njit(cache=True, _nrt=False)
def link_scene_distance(A, B, k, r, limit, obj_f, obj_k, node_f, node_i, tri_f, mnode_f,
                        mnode_i, stack, gstack, al, bl, brk, inside, slack):
    """Clearance of the capsule A[k]-B[k] (radius r) to the nearest scene object.

    Exact when it is at most ``limit``; otherwise a lower bound of it above ``limit``
    (objects and nodes farther than that are not examined). Returns at once at <= 0.
    Nodes are compared by squared box gaps, kept on ``gstack`` beside ``stack`` (entries
    from ``MESH_STACK_BASE`` on are the mesh narrow phase's). A mesh's clearance is that
    to its triangles (``env.meshphase``); when ``inside`` is set, a link whose axis end
    A[k] lies inside a closed mesh also collides (0), whatever its distance to the surface.
    With ``slack`` > 1 a mesh's clearance may be a lower bound down to 1 / slack of it
    (``env.meshphase.seg_mesh_dist``): enough for an advancement step.
    """
    lo0, lo1, lo2, hi0, hi1, hi2 = _segment_box(A, B, k)
    best = limit  # the search radius: shrinks to the nearest clearance found
    found = math.inf  # least clearance (or lower bound) of the objects met
    pruned2 = math.inf  # least squared box gap of the nodes skipped
    stack[0] = 0
    gstack[0] = _box_gap2(lo0, lo1, lo2, hi0, hi1, hi2, node_f, 0)
    top = 1
    while top > 0:
        top -= 1
        nd = stack[top]
        g2 = gstack[top]
        rb = best + r
        if g2 > rb * rb:
            pruned2 = min(pruned2, g2)
            continue
        cnt = node_i[nd, 1]
        if cnt > 0:
            for j in range(node_i[nd, 0], node_i[nd, 0] + cnt):
                d = object_clearance(A, B, k, r, j, best, obj_f, obj_k, tri_f, mnode_f, mnode_i,
                                     stack, gstack, al, bl, brk, inside, slack)
                if d <= 0.0:
                    return d
                found = min(found, d)
                best = min(best, d)
        elif node_i[nd, 2] > 0:
            left = nd + 1
            right = node_i[nd, 2]
            gl = _box_gap2(lo0, lo1, lo2, hi0, hi1, hi2, node_f, left)
            gr = _box_gap2(lo0, lo1, lo2, hi0, hi1, hi2, node_f, right)
            rb2 = rb * rb
            # push the farther child first: the nearer one tightens ``best`` sooner
            first, g_first, second, g_second = right, gr, left, gl
            if gl > gr:
                first, g_first, second, g_second = left, gl, right, gr
            for c, gc in ((first, g_first), (second, g_second)):
                if gc > rb2:
                    pruned2 = min(pruned2, gc)
                else:
                    stack[top] = c
                    gstack[top] = gc
                    top += 1
    return min(found, math.sqrt(pruned2) - r)


@numba.njit(cache=True, inline="always", _nrt=False)
def object_clearance(A, B, k, r, j, best, obj_f, obj_k, tri_f, mnode_f, mnode_i, stack, gstack,
                     al, bl, brk, inside, slack):
    """Clearance of the capsule A[k]-B[k] (radius r) to scene object j: exact when at most
    ``best``, else a lower bound above it (the gap of the object's bounding sphere first);
    <= 0 when they touch. A mesh as in :func:`link_scene_distance`."""
    lb = seg_point_dist(A[k, 0], A[k, 1], A[k, 2], B[k, 0], B[k, 1], B[k, 2],
                        obj_f[j, 9], obj_f[j, 10], obj_f[j, 11]) - obj_f[j, 15] - r
    if lb > best:
        # a mesh is never pruned while the axis end is in its box (lb < 0 there): a link
        # inside a solid is far from its surface
        return lb
    if obj_k[j, 0] == MESH:
        d = seg_mesh_dist(A[k, 0], A[k, 1], A[k, 2], B[k, 0], B[k, 1], B[k, 2], obj_k[j, 2],
                          tri_f, mnode_f, mnode_i, best + r, slack, r, stack, gstack,
                          MESH_STACK_BASE) - r
        if d > 0.0 and inside and obj_k[j, 3] == 1 and point_inside(
                A[k, 0], A[k, 1], A[k, 2], obj_k[j, 2], tri_f, mnode_f, mnode_i, stack,
                MESH_STACK_BASE):
            d = 0.0
        return d
    _local(obj_f, j, A, k, al)
    _local(obj_f, j, B, k, bl)
    return object_distance(obj_k[j, 0], obj_f[j, 12], obj_f[j, 13], obj_f[j, 14], al, bl,
                           best + r, brk) - r


@numba.njit(cache=True, _nrt=False)
def near_objects(A, B, k, r, limit, obj_f, node_f, node_i, stack, gstack, near, base):
    """The scene objects that the capsule A[k]-B[k] (radius r) may be within ``limit`` of,
    by the BVH and their bounding spheres: their indices go to ``near[base:]``. Returns
    their count and a lower bound of the clearance to all the others (> ``limit``; inf when
    there are none)."""
    lo0, lo1, lo2, hi0, hi1, hi2 = _segment_box(A, B, k)
    rb2 = (limit + r) * (limit + r)
    far = math.inf
    pruned2 = math.inf
    n = 0
    stack[0] = 0
    gstack[0] = _box_gap2(lo0, lo1, lo2, hi0, hi1, hi2, node_f, 0)
    top = 1
    while top > 0:
        top -= 1
        nd = stack[top]
        if gstack[top] > rb2:
            pruned2 = min(pruned2, gstack[top])
            continue
        cnt = node_i[nd, 1]
        if cnt > 0:
            for j in range(node_i[nd, 0], node_i[nd, 0] + cnt):
                lb = seg_point_dist(A[k, 0], A[k, 1], A[k, 2], B[k, 0], B[k, 1], B[k, 2],
                                    obj_f[j, 9], obj_f[j, 10], obj_f[j, 11]) - obj_f[j, 15] - r
                if lb > limit:
                    far = min(far, lb)
                else:
                    near[base + n] = j
                    n += 1
        elif node_i[nd, 2] > 0:
            for c in (nd + 1, node_i[nd, 2]):
                stack[top] = c
                gstack[top] = _box_gap2(lo0, lo1, lo2, hi0, hi1, hi2, node_f, c)
                top += 1
    return n, min(far, math.sqrt(pruned2) - r)


@numba.njit(cache=True, inline="always", _nrt=False)
def _pair(p):
    """Link indices (i, j) of self pair p (the order of env.links.SELF_PAIRS)."""
    return PAIR_I[p], PAIR_J[p]


@numba.njit(cache=True, _nrt=False)
def _pair_distance(A, B, arm_f, i, j, cutoff):
    """Clearance of link capsules i and j: exact when at most ``cutoff``, else a lower
    bound above it (the gap of their bounding spheres)."""
    ri = arm_f[A_RAD + i]
    rj = arm_f[A_RAD + j]
    gx = 0.5 * (A[i, 0] + B[i, 0] - A[j, 0] - B[j, 0])
    gy = 0.5 * (A[i, 1] + B[i, 1] - A[j, 1] - B[j, 1])
    gz = 0.5 * (A[i, 2] + B[i, 2] - A[j, 2] - B[j, 2])
    hi = 0.5 * (arm_f[A_X1 + i] - arm_f[A_X0 + i])
    hj = 0.5 * (arm_f[A_X1 + j] - arm_f[A_X0 + j])
    lb = math.sqrt(gx * gx + gy * gy + gz * gz) - hi - hj - ri - rj
    if lb > cutoff:
        return lb
    return (seg_seg_dist(A[i, 0], A[i, 1], A[i, 2], B[i, 0], B[i, 1], B[i, 2],
                         A[j, 0], A[j, 1], A[j, 2], B[j, 0], B[j, 1], B[j, 2])
            - arm_f[A_RAD + i] - arm_f[A_RAD + j])


@numba.njit(cache=True, _nrt=False)
def _state_free(q, arm_f, obj_f, obj_k, node_f, node_i, tri_f, mnode_f, mnode_i, A, B, stack,
                gstack, al, bl, brk):
    endpoints(q, arm_f, A, B)
    for k in range(N_LINKS - 1, -1, -1):  # the tip moves most: test it first
        if link_scene_distance(A, B, k, arm_f[A_RAD + k], 0.0, obj_f, obj_k, node_f,
                               node_i, tri_f, mnode_f, mnode_i, stack, gstack, al, bl, brk,
                               True, 1.0) <= 0.0:
            return False
    for p in range(N_PAIRS):
        i, j = _pair(p)
        if _pair_distance(A, B, arm_f, i, j, 0.0) <= 0.0:
            return False
    return True


@numba.njit(cache=True, _nrt=False)
def _code(q, arm_f):
    """-1 finite and within limits, 1 outside a limit, 2 not finite."""
    for i in range(6):
        if not math.isfinite(q[i]):
            return 2
    for i in range(6):
        if abs(q[i]) > arm_f[A_LIM + i]:
            return 1
    return -1


@numba.njit(cache=True, inline="always")
def _scratch():
    """Scratch arrays of a state check: link capsule ends A, B (7, 3); the BVH stack and
    its squared gaps (then the mesh narrow phase's); two object-frame points; 8 break
    parameters of a narrow phase."""
    n = MESH_STACK_BASE + MESH_STACK
    return (np.empty((7, 3)), np.empty((7, 3)), np.empty(n, np.int64), np.empty(n),
            np.empty(3), np.empty(3), np.empty(8))


@numba.njit(cache=True, inline="always")
def _edge_scratch():
    """Scratch arrays of an edge's advancement: q, dq (6,), the elements' bounds (22,),
    their frontiers and last evaluated fractions (44,)."""
    return (np.empty(6), np.empty(6), np.empty(N_LINKS + N_PAIRS),
            np.empty(2 * (N_LINKS + N_PAIRS)))


@numba.njit(cache=True)
def state_code(q, arm_f, obj_f, obj_k, node_f, node_i, tri_f, mnode_f, mnode_i):
    """0 valid, 1 invalid (limits or collision), 2 not finite, for one (6,) state."""
    c = _code(q, arm_f)
    if c >= 0:
        return c
    A, B, stack, gstack, al, bl, brk = _scratch()
    free = _state_free(q, arm_f, obj_f, obj_k, node_f, node_i, tri_f, mnode_f, mnode_i, A, B,
                       stack, gstack, al, bl, brk)
    return 0 if free else 1


@numba.njit(cache=True, _nrt=False)
def _states_loop(Q, arm_f, obj_f, obj_k, node_f, node_i, tri_f, mnode_f, mnode_i, out, A, B,
                 stack, gstack, al, bl, brk, q):
    for n in range(Q.shape[0]):
        for i in range(6):
            q[i] = Q[n, i]
        c = _code(q, arm_f)
        if c >= 0:
            out[n] = c
        else:
            out[n] = 0 if _state_free(q, arm_f, obj_f, obj_k, node_f, node_i, tri_f, mnode_f,
                                      mnode_i, A, B, stack, gstack,
                                      al, bl, brk) else 1


@numba.njit(cache=True)
def states_codes(Q, arm_f, obj_f, obj_k, node_f, node_i, tri_f, mnode_f, mnode_i, out):
    """:func:`state_code` of every row of Q (N, 6) into out (N,) int8."""
    A, B, stack, gstack, al, bl, brk = _scratch()
    q = np.empty(6)
    _states_loop(Q, arm_f, obj_f, obj_k, node_f, node_i, tri_f, mnode_f, mnode_i, out, A, B,
                 stack, gstack, al, bl, brk, q)


@numba.njit(cache=True, _nrt=False)
def element_bounds(dq, arm_f, out):
    """Displacement bounds per unit of s: out[0:7] links vs the scene, out[7:22] self pairs."""
    for k in range(N_LINKS):
        v = 0.0
        for m in range(6):
            v += abs(dq[m]) * arm_f[A_RHO + 7 * m + k]
        out[k] = v
    for p in range(N_PAIRS):
        i, j = _pair(p)
        fwd = 0.0
        back = 0.0
        for m in range(i, j):  # joints i+1..j (1-based) are 0-based i..j-1
            fwd += abs(dq[m]) * arm_f[A_RHO + 7 * m + j]
            back += abs(dq[m]) * arm_f[A_RHOB + 7 * m + i]
        out[N_LINKS + p] = min(fwd, back)


@numba.njit(cache=True, _nrt=False)
def _axis_distance(A, B, k, arm_f, m, wx, wy, wz):
    """Largest distance of link k's capsule (radius included) from joint m's axis, which
    passes through chain point m + 1 (= A[m + 1]: capsule segments start at the link
    origin) along the unit w; the distance to a line is convex, so an end is farthest."""
    best = 0.0
    for e in range(2):
        if e == 0:
            px, py, pz = A[k, 0] - A[m + 1, 0], A[k, 1] - A[m + 1, 1], A[k, 2] - A[m + 1, 2]
        else:
            px, py, pz = B[k, 0] - A[m + 1, 0], B[k, 1] - A[m + 1, 1], B[k, 2] - A[m + 1, 2]
        t = px * wx + py * wy + pz * wz
        ex, ey, ez = px - t * wx, py - t * wy, pz - t * wz
        best = max(best, math.sqrt(ex * ex + ey * ey + ez * ez))
    return best + arm_f[A_RAD + k]


@numba.njit(cache=True, _nrt=False)
def _joint_axis(A, B, arm_f, m):
    """World unit axis of joint m (0-based): the base z for joints 1-3, u x z for 4-6
    (u the base-plane direction of link l3)."""
    T = arm_f[A_T:A_T + 16]
    zx, zy, zz = T[2], T[6], T[10]
    if m < 3:
        return zx, zy, zz
    a3 = arm_f[A_LEN + 3]
    ux = (B[3, 0] - A[3, 0]) / a3
    uy = (B[3, 1] - A[3, 1]) / a3
    uz = (B[3, 2] - A[3, 2]) / a3
    return uy * zz - uz * zy, uz * zx - ux * zz, ux * zy - uy * zx


@numba.njit(cache=True, _nrt=False)
def _quadratic_step(d, rate, speed, drift):
    """Largest step (in s) certified by displacement <= rate t + speed drift t^2 / 2 < d."""
    c = speed * drift
    if c <= 0.0:
        return math.inf if rate <= 0.0 else d / rate
    return 2.0 * d / (rate + math.sqrt(rate * rate + 2.0 * c * d))


@numba.njit(cache=True, _nrt=False)
def local_step(e, d, A, B, dq, arm_f, bound):
    """A certified step (in s) for element e of clearance d at the state of A, B.

    The global bound uses chain lengths; here each joint's lever is the link's actual
    distance from that joint's axis now, rho_m(0). Over the step it grows at most as
    fast as the link moves relative to the axis, which the global rate G of the element
    bounds: rho_m(t) <= rho_m(0) + G t. So the displacement over a step t is at most
    R t + S G t^2 / 2 (R = sum |dq_m| rho_m(0), S = sum |dq_m|), solved for t below d.
    The larger of this and d / G is returned (both hold).
    """
    G = bound[e]
    step = math.inf if G <= 0.0 else d / G
    if e < N_LINKS:
        k = e
        rate = 0.0
        speed = 0.0
        for m in range(k):  # joint m moves links m + 1 ..
            wx, wy, wz = _joint_axis(A, B, arm_f, m)
            rate += abs(dq[m]) * _axis_distance(A, B, k, arm_f, m, wx, wy, wz)
            speed += abs(dq[m])
        return max(step, _quadratic_step(d, rate, speed, G))
    i, j = _pair(e - N_LINKS)
    fwd = 0.0
    back = 0.0
    speed = 0.0
    g_fwd = 0.0
    g_back = 0.0
    for m in range(i, j):  # joints between the links
        wx, wy, wz = _joint_axis(A, B, arm_f, m)
        fwd += abs(dq[m]) * _axis_distance(A, B, j, arm_f, m, wx, wy, wz)
        back += abs(dq[m]) * _axis_distance(A, B, i, arm_f, m, wx, wy, wz)
        speed += abs(dq[m])
        g_fwd += abs(dq[m]) * arm_f[A_RHO + 7 * m + j]
        g_back += abs(dq[m]) * arm_f[A_RHOB + 7 * m + i]
    return max(step, _quadratic_step(d, fwd, speed, g_fwd), _quadratic_step(d, back, speed,
                                                                            g_back))


@numba.njit(cache=True, _nrt=False)
def _limit_fraction(q0, q1, arm_f):
    """Largest s in [0, 1) with q(s) within the limits, for q0 within them and q1 outside.

    Below 1 even where the division rounds to 1 (q1 an ulp outside a limit): the end of
    such an edge is invalid, so the edge must never be reported free.
    """
    s = 1.0
    for i in range(6):
        m = arm_f[A_LIM + i]
        if abs(q1[i]) > m:
            d = q1[i] - q0[i]
            side = m if q1[i] > 0.0 else -m
            s = min(s, (side - q0[i]) / d)
    return min(max(s, 0.0), _BELOW_ONE)


@numba.njit(cache=True, _nrt=False)
def _edge(q0, q1, arm_f, obj_f, obj_k, node_f, node_i, tri_f, mnode_f, mnode_i, A, B, stack,
          gstack, al, bl, brk, q,
          dq, bound, front, counts):
    """First fraction of q0 -> q1 not proven valid, FREE (-1) if all of it is, BAD_INPUT
    if not finite; counts[0] += evaluated states."""
    c0 = _code(q0, arm_f)
    c1 = _code(q1, arm_f)
    if c0 == 2 or c1 == 2:
        return BAD_INPUT
    if c0 == 1:
        counts[0] += 1
        return 0.0
    s_end = _limit_fraction(q0, q1, arm_f) if c1 == 1 else 1.0
    floor = arm_f[A_FLOOR]
    max_it = int(arm_f[A_MAXIT])
    for i in range(6):
        dq[i] = q1[i] - q0[i]
    element_bounds(dq, arm_f, bound)
    n_el = N_LINKS + N_PAIRS
    for e in range(2 * n_el):  # front[e]: certified up to; front[n_el + e]: evaluated at
        front[e] = 0.0
    sync = arm_f[A_SYNC]
    it = 0
    while True:
        e = 0
        s = front[0]
        for k in range(1, n_el):
            if front[k] < s:
                s = front[k]
                e = k
        if s >= s_end:
            break
        for i in range(6):
            q[i] = q0[i] + s * dq[i]
        endpoints(q, arm_f, A, B)
        counts[0] += 1
        # Element e's frontier is the least; the others that have used up SYNC_FRACTION of
        # their last step are evaluated at this state too (one FK for several elements).
        # Every frontier is >= s, so [0, front] and [s, s + step] join: still certified.
        for k in range(n_el):
            if k != e and (front[k] >= s_end
                           or front[k] - s > sync * (front[k] - front[n_el + k])):
                continue
            it += 1
            if it > max_it:
                return s  # undecided: colliding, never free
            if k < N_LINKS:
                # Objects beyond what this link can reach in the rest of the edge do not
                # matter.
                reach = bound[k] * (s_end - s) + floor
                # A link outside every solid mesh at s = 0 stays outside while its
                # clearance certifies it (it cannot cross a surface): inside tests at 0 only.
                d = link_scene_distance(A, B, k, arm_f[A_RAD + k], reach, obj_f, obj_k,
                                        node_f, node_i, tri_f, mnode_f, mnode_i, stack,
                                        gstack, al, bl, brk, s == 0.0, MESH_CA_SLACK)
                if d <= floor and tri_f.shape[0] > 0:
                    # a mesh's slack bound may fall below the floor where the exact
                    # clearance does not: only the exact one decides a collision
                    d = link_scene_distance(A, B, k, arm_f[A_RAD + k], reach, obj_f, obj_k,
                                            node_f, node_i, tri_f, mnode_f, mnode_i, stack,
                                            gstack, al, bl, brk, s == 0.0, 1.0)
            else:
                i, j = _pair(k - N_LINKS)
                d = _pair_distance(A, B, arm_f, i, j, math.inf)
            if d <= floor:
                return s
            front[n_el + k] = s
            front[k] = max(front[k], s + local_step(k, d, A, B, dq, arm_f, bound))
    return FREE if s_end >= 1.0 else s_end


@numba.njit(cache=True)
def edge_kernel(q0, q1, arm_f, obj_f, obj_k, node_f, node_i, tri_f, mnode_f, mnode_i, counts):
    """Certified check of one straight joint motion (see the module docstring).

    Returns the first fraction s in [0, 1] not proven valid (collision within the floor,
    a joint limit, or too many steps), FREE (-1.0) when the whole edge is proven valid,
    BAD_INPUT (-2.0) for non-finite input; ``counts[0]`` gains the states evaluated.
    """
    A, B, stack, gstack, al, bl, brk = _scratch()
    q, dq, bound, front = _edge_scratch()
    return _edge(q0, q1, arm_f, obj_f, obj_k, node_f, node_i, tri_f, mnode_f, mnode_i, A, B,
                 stack, gstack, al, bl, brk,
                 q, dq,
                 bound, front, counts)


@numba.njit(cache=True, inline="always", _nrt=False)
def sample_count(q0, q1, spacing):
    """n, a power of two: the rejection samples of q0 -> q1 are its n - 1 interior points
    j / n, no farther apart than ``spacing`` (largest joint step), at most 2^20."""
    span = 0.0
    for i in range(6):
        span = max(span, abs(q1[i] - q0[i]))
    n = 1
    while span > spacing * n and n < 1 << 20:
        n *= 2
    return n


@numba.njit(cache=True, inline="always", _nrt=False)
def sample_fraction(m):
    """The m-th rejection sample (m = 1, 2, ...), coarse to fine: 1/2, then 1/4 and 3/4,
    then 1/8, 3/8, ...: m = 1 .. n - 1 visits every j / n of :func:`sample_count`'s n."""
    level = 1
    while (1 << level) <= m:
        level += 1
    return (2 * (m - (1 << (level - 1))) + 1) / (1 << level)


@numba.njit(cache=True, _nrt=False)
def _samples_hit(q0, q1, spacing, arm_f, obj_f, obj_k, node_f, node_i, tri_f, mnode_f, mnode_i,
                 A, B, stack, gstack,
                 al, bl, brk, q, counts):
    """Whether a state of q0 -> q1 collides among the rejection samples no farther apart
    than ``spacing`` (:func:`sample_count`), visited coarse to fine. Only a rejection
    filter: a sample never proves the edge free."""
    for m in range(1, sample_count(q0, q1, spacing)):
        s = sample_fraction(m)
        for i in range(6):
            q[i] = q0[i] + s * (q1[i] - q0[i])
        counts[0] += 1
        if not _state_free(q, arm_f, obj_f, obj_k, node_f, node_i, tri_f, mnode_f, mnode_i,
                           A, B, stack, gstack, al, bl, brk):
            return True
    return False


@numba.njit(cache=True)
def edge_valid_kernel(q0, q1, arm_f, obj_f, obj_k, node_f, node_i, tri_f, mnode_f, mnode_i,
                      counts):
    """Whether the edge q0 -> q1 is proven valid (:func:`edge_kernel` == FREE). A planner's
    rejected extensions mostly collide at their end or well inside, so the end state q1 is
    tested exactly first, then states sampled coarse to fine at ``arm_f[A_PRE]`` spacing
    (none when 0): a collision there rejects the edge without advancement. Only an edge
    that passes them is certified. -1 for non-finite input, 1 valid, 0 not."""
    A, B, stack, gstack, al, bl, brk = _scratch()
    c0 = _code(q0, arm_f)
    c1 = _code(q1, arm_f)
    if c1 == 2 or c0 == 2:
        return -1
    counts[0] += 1
    if c1 == 1 or not _state_free(q1, arm_f, obj_f, obj_k, node_f, node_i, tri_f, mnode_f,
                                  mnode_i, A, B, stack, gstack,
                                  al, bl, brk):
        return 0
    q, dq, bound, front = _edge_scratch()
    if arm_f[A_PRE] > 0.0 and c0 < 0 and _samples_hit(
            q0, q1, arm_f[A_PRE], arm_f, obj_f, obj_k, node_f, node_i, tri_f, mnode_f, mnode_i,
            A, B, stack, gstack, al, bl, brk, q, counts):
        return 0
    s = _edge(q0, q1, arm_f, obj_f, obj_k, node_f, node_i, tri_f, mnode_f, mnode_i, A, B, stack,
              gstack, al, bl, brk,
              q, dq, bound, front, counts)
    return 1 if s == FREE else 0


@numba.njit(cache=True, _nrt=False)
def _edges_loop(Q0, Q1, arm_f, obj_f, obj_k, node_f, node_i, tri_f, mnode_f, mnode_i, counts,
                out, A, B, stack,
                gstack, al, bl, brk, q, dq, bound, front, q0, q1):
    for m in range(Q0.shape[0]):
        for i in range(6):
            q0[i] = Q0[m, i]
            q1[i] = Q1[m, i]
        out[m] = _edge(q0, q1, arm_f, obj_f, obj_k, node_f, node_i, tri_f, mnode_f, mnode_i, A,
                       B, stack, gstack, al, bl,
                       brk,
                       q, dq, bound, front, counts)


@numba.njit(cache=True)
def edges_kernel(Q0, Q1, arm_f, obj_f, obj_k, node_f, node_i, tri_f, mnode_f, mnode_i, counts,
                 out):
    """:func:`edge_kernel` for every row of Q0, Q1 (M, 6) into out (M,)."""
    A, B, stack, gstack, al, bl, brk = _scratch()
    q, dq, bound, front = _edge_scratch()
    q0 = np.empty(6)
    q1 = np.empty(6)
    _edges_loop(Q0, Q1, arm_f, obj_f, obj_k, node_f, node_i, tri_f, mnode_f, mnode_i, counts,
                out, A, B, stack,
                gstack, al, bl, brk, q, dq, bound, front, q0, q1)


@numba.njit(cache=True)
def state_clearance(q, arm_f, obj_f, obj_k, node_f, node_i, tri_f, mnode_f, mnode_i):
    """Smallest clearance (m) of the links to the scene and of the self pairs at q;
    <= 0 when something touches (not a penetration depth)."""
    A, B, stack, gstack, al, bl, brk = _scratch()
    endpoints(q, arm_f, A, B)
    best = math.inf
    for k in range(N_LINKS):
        d = link_scene_distance(A, B, k, arm_f[A_RAD + k], best, obj_f, obj_k, node_f,
                                node_i, tri_f, mnode_f, mnode_i, stack, gstack, al, bl, brk,
                                True, 1.0)
        best = min(best, d)
    for p in range(N_PAIRS):
        i, j = _pair(p)
        best = min(best, _pair_distance(A, B, arm_f, i, j, best))
    return best


@numba.njit(cache=True)
def candidates_kernel(Q, arm_f, obj_f, obj_k, node_f, node_i, tri_f, mnode_f, mnode_i, margin,
                      ok, sc, pc):
    """Pairs that a narrow phase must decide, for links whose true shapes lie inside
    their capsules (carved meshes) and objects inside their packed shapes (meshes as
    their boxes): ``sc[n, link, object]`` where the capsule comes within ``margin`` of the
    object, ``pc[n, pair]`` likewise for self pairs; ``ok[n]`` within the limits."""
    A, B, stack, gstack, al, bl, brk = _scratch()
    for n in range(Q.shape[0]):
        ok[n] = _code(Q[n], arm_f) < 0
        if not ok[n]:
            continue
        endpoints(Q[n], arm_f, A, B)
        for k in range(N_LINKS):
            r = arm_f[A_RAD + k] + margin
            lo0, lo1, lo2 = min(A[k, 0], B[k, 0]), min(A[k, 1], B[k, 1]), min(A[k, 2], B[k, 2])
            hi0, hi1, hi2 = max(A[k, 0], B[k, 0]), max(A[k, 1], B[k, 1]), max(A[k, 2], B[k, 2])
            stack[0] = 0
            top = 1
            while top > 0:
                top -= 1
                nd = stack[top]
                if _box_gap2(lo0, lo1, lo2, hi0, hi1, hi2, node_f, nd) > r * r:
                    continue
                cnt = node_i[nd, 1]
                if cnt > 0:
                    for j in range(node_i[nd, 0], node_i[nd, 0] + cnt):
                        _local(obj_f, j, A, k, al)
                        _local(obj_f, j, B, k, bl)
                        if object_distance(obj_k[j, 0], obj_f[j, 12], obj_f[j, 13],
                                           obj_f[j, 14], al, bl, r, brk) <= r:
                            sc[n, k, obj_k[j, 1]] = True
                elif node_i[nd, 2] > 0:
                    stack[top] = nd + 1
                    stack[top + 1] = node_i[nd, 2]
                    top += 2
        for p in range(N_PAIRS):
            i, j = _pair(p)
            pc[n, p] = _pair_distance(A, B, arm_f, i, j, margin) <= margin


# ---------------------------------------------------------------------------------------
# Packing a scene for the kernels
# ---------------------------------------------------------------------------------------


def _bounding_radius(kind, p) -> float:
    """Radius of a sphere about the object's origin that contains it."""
    from tentacle.env.narrowphase import BOX, CAPSULE, CYLINDER

    p = np.asarray(p, float)
    if kind == BOX:
        return float(np.linalg.norm(p))
    if kind == CYLINDER:
        return float(np.hypot(p[0], p[1]))
    if kind == CAPSULE:
        return float(p[0] + p[1])
    return float(p[0])


def pack_objects(objects, indices, meshes_as_boxes: bool = False):
    """The kernels' view of ``objects[i] for i in indices``, in BVH order.

    Returns ``(obj_f (J, 16), obj_k (J, 4), node_f (K, 6), node_i (K, 3), tri_f, mnode_f,
    mnode_i)``: per object its world rotation (row-major, 0:9), origin (9:12) and
    parameters (12:15); its type code, index in ``objects``, and for a mesh its BVH root in
    ``mnode_*`` and 1 if it is closed (a solid); its bounding radius (15); the hierarchy
    (``env.bvh``); the meshes' triangles and trees (``env.meshphase.pack_meshes``). A
    mesh is placed as its world box (identity rotation, box half extents as parameters),
    or is that box (``meshes_as_boxes``, for candidate searches).
    """
    from tentacle.env.bvh import build_hierarchy
    from tentacle.env.meshphase import pack_meshes
    from tentacle.env.narrowphase import BOX, CAPSULE, CYLINDER, SPHERE
    from tentacle.env.scene import Box, Capsule, Cylinder, Mesh, Sphere

    J = len(indices)
    obj_f = np.zeros((J, 16))
    obj_k = np.zeros((J, 4), dtype=np.int64)
    lo = np.zeros((J, 3))
    hi = np.zeros((J, 3))
    mesh_at = [n for n, i in enumerate(indices)
               if isinstance(objects[i], Mesh) and not meshes_as_boxes]
    tri_f, mnode_f, mnode_i, info = pack_meshes([objects[indices[n]] for n in mesh_at])
    mesh_info = dict(zip(mesh_at, info))
    for n, i in enumerate(indices):
        o = objects[i]
        T = o.T_world_object
        R, t = T[:3, :3], T[:3, 3].copy()
        c, h = o.local_bounds()
        if n in mesh_info:
            root, closed, mlo, mhi = mesh_info[n]
            R, t, c = np.eye(3), 0.5 * (mlo + mhi), np.zeros(3)
            h = 0.5 * (mhi - mlo)
            kind, p = MESH, h
            obj_k[n, 2:] = (root, int(closed))
        elif isinstance(o, Box):
            kind, p = BOX, 0.5 * np.asarray(o.size)
        elif isinstance(o, Sphere):
            kind, p = SPHERE, (o.radius, 0.0, 0.0)
        elif isinstance(o, Cylinder):
            kind, p = CYLINDER, (o.radius, 0.5 * o.length, 0.0)
        elif isinstance(o, Capsule):
            kind, p = CAPSULE, (o.radius, 0.5 * o.length, 0.0)
        elif isinstance(o, Mesh):
            kind, p = BOX, np.asarray(h)
            t = t + R @ np.asarray(c)
            c = np.zeros(3)
        else:
            raise TypeError(f"object {o.name!r}: no compiled shape for {type(o).__name__}")
        obj_f[n, 0:9] = R.reshape(9)
        obj_f[n, 9:12] = t
        obj_f[n, 12:15] = p
        obj_f[n, 15] = _bounding_radius(BOX if kind == MESH else kind, p)
        obj_k[n, :2] = (kind, i)
        centre = R @ np.asarray(c) + t
        half = np.abs(R) @ np.asarray(h)
        lo[n], hi[n] = centre - half, centre + half
    tree = build_hierarchy(lo, hi)
    order = tree.order
    return (np.ascontiguousarray(obj_f[order]), np.ascontiguousarray(obj_k[order]),
            tree.node_f, tree.node_i, tri_f, mnode_f, mnode_i)
