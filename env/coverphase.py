"""The compiled collision path of the carved link model: each link is its capsule cover
(``env.cover``), checked with ``env.fastcheck``'s capsule kernels; edges are certified.

Every link also has a bounding capsule along its link x axis, the span of its cover's axis
ends within ``[0, a_k]``, that contains its whole cover (``pack_cover``); its clearance is a
lower bound of the cover's, so a link (or a pair) whose bounding capsule is at least
``COVER_SWITCH_M`` clear is decided on it alone, and the cover's capsules are measured only
otherwise: against the scene, group by group, placed in the world only when a group's
bounding capsule is not clear; between two links, in the first link's frame, each capsule's
ball culled against the other link's group boxes before the capsule pairs are measured
(:func:`pair_cover_distance`). The conservative advancement is
``fastcheck``'s, run on the bounding capsules' motion bounds (every cover point lies in them)
with the covers' clearances, so a certified carved edge is proven free at every point, and
keeps ``clearance_m`` (the capsules are thickened by it) from the scene and twice it between
links. Self pairs are ``env.links.SELF_PAIRS``, as for the capsule model.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from tentacle.env.fastcheck import (
    A_FLOOR,
    A_LEN,
    A_MAXIT,
    A_PRE,
    A_RAD,
    A_SYNC,
    A_T,
    A_X0,
    A_X1,
    BAD_INPUT,
    FREE,
    MESH_STACK_BASE,
    N_LINKS,
    N_PAIRS,
    _code,
    _limit_fraction,
    _pair,
    _pair_distance,
    element_bounds,
    endpoints,
    link_scene_distance,
    local_step,
    near_objects,
    object_clearance,
    sample_count,
    sample_fraction,
)
from tentacle.env.links import _link_frames
from tentacle.env.meshphase import MESH_STACK
from tentacle.env.narrowphase import BOX, seg_seg_dist
from tentacle.env.tolerances import MESH_CA_SLACK

#: Each link's cover is split along the link into this many groups of capsules, each with
#: its own bounding capsule on the link's x axis: a group clear of the scene is skipped.
N_GROUPS = 4
#: Where a state's stack holds the scene objects near a link (after the BVH's and the mesh
#: narrow phase's entries).
NEAR_BASE = MESH_STACK_BASE + MESH_STACK
#: Placed flags of a state: one per group, and the link frames' last.
N_PLACED = N_LINKS * N_GROUPS + 1
#: Padding of the groups' boxes against rounding (the boxes bound capsules from outside).
_PAD_M = 1e-12
#: A link (or link pair) whose bounding capsule is at least this clear is decided on it: the
#: cover lies inside it, and measuring the cover's capsules costs tens of capsule checks.
COVER_SWITCH_M = 0.004


def pack_cover(lengths, covers, clearance_m: float):
    """The kernels' view of 7 covers (``env.cover.LinkCover``), link frames.

    Returns
    -------
    cov_f : (E, 11) float, each capsule's axis ends (0:6), radius thickened by
        ``clearance_m`` (6), axis middle (7:10) and half length (10), link by link, each
        link's in ``N_GROUPS`` groups along x
    cov_i : (7 N_GROUPS + 1,) int64, group g of link k owns capsules
        ``cov_i[k N_GROUPS + g]`` .. ``cov_i[k N_GROUPS + g + 1] - 1``
    grp_f : (7 N_GROUPS, 9) float, each group's bounding capsule: ``x0, x1`` along link x
        and its radius (0:3), and its box in the link frame, ``lo`` (3:6) and ``hi`` (6:9)
        (every capsule of the group inside both)
    segments : (7, 2) float, the links' bounding capsules ``(x0, x1)`` along link x: the
        span of the cover's axis ends within ``[0, a_k]``
    radii : (7,) float, their radii: the farthest cover point (thickened) from the segment
    """
    a = np.asarray(lengths, float)
    rows, starts, radii, groups, spans = [], [0], [], [], []
    for k, c in enumerate(covers):
        seg = np.asarray(c.segments, float)
        r = np.asarray(c.radii, float) + clearance_m
        for part in _groups(seg):
            if len(part):
                part = part[np.argsort(-r[part], kind="stable")]  # big capsules first
            P = seg[part].reshape(-1, 3)
            rr = np.repeat(r[part], 2)
            if len(P):
                x0, x1 = float(P[:, 0].min()), float(P[:, 0].max())
                lo = (P - rr[:, None]).min(axis=0) - _PAD_M
                hi = (P + rr[:, None]).max(axis=0) + _PAD_M
                groups.append((x0, x1, _axis_radius(P, rr, x0, x1), *lo, *hi))
            else:  # no box: every point is infinitely far from it
                groups.append((0.0, 0.0, 0.0, *(3 * [math.inf]), *(3 * [-math.inf])))
            ends = seg[part]
            half = 0.5 * np.linalg.norm(ends[:, 1] - ends[:, 0], axis=1)
            rows.append(np.concatenate([ends.reshape(-1, 6), r[part, None], ends.mean(axis=1),
                                        half[:, None] * (1.0 + 1e-12) + 1e-15], axis=1))
            starts.append(starts[-1] + len(part))
        P = seg.reshape(-1, 3)
        # the axis spans the cover's axis ends (carved links stop short of their joints)
        x0, x1 = float(max(P[:, 0].min(), 0.0)), float(min(P[:, 0].max(), a[k]))
        radii.append(_axis_radius(P, np.repeat(r, 2), x0, x1))
        spans.append((x0, x1))
    segments = np.asarray(spans, float)
    return (np.ascontiguousarray(np.concatenate(rows)), np.asarray(starts, np.int64),
            np.asarray(groups, float), segments, np.asarray(radii))


def _axis_radius(P, rr, x0, x1) -> float:
    """Radius about the x axis segment [x0, x1] of a capsule holding every ball (P (M, 3),
    radii rr (M,)), widened a little against rounding."""
    x = np.clip(P[:, 0], x0, x1)
    reach = np.sqrt((P[:, 0] - x) ** 2 + P[:, 1] ** 2 + P[:, 2] ** 2) + rr
    return float(reach.max()) * (1.0 + 1e-12) + 1e-12


def _groups(seg) -> list[np.ndarray]:
    """Split a link's capsules (E, 2, 3) into ``N_GROUPS`` index groups compact along x:
    the long ones (over a third of the cover's span in x) first, then the rest in equal
    parts by their middle's x."""
    x = seg[:, :, 0]
    long = (x.max(axis=1) - x.min(axis=1)) > (x.max() - x.min()) / 3.0
    short = np.flatnonzero(~long)
    short = short[np.argsort(x[short].mean(axis=1), kind="stable")]
    return [np.flatnonzero(long)] + np.array_split(short, N_GROUPS - 1)


@numba.njit(cache=True)
def _scratch(n_elem, n_obj):
    """Scratch of a carved check: bounding capsule ends A, B (7, 3); link frames (1, 7, 4, 4)
    and the state (1, 6) they are of; the cover's world ends EA, EB (E, 3); placed flags
    (N_PLACED,); the BVH stacks (the first also holds a pair's kept capsules, and from
    ``NEAR_BASE`` the objects near a link: n_obj entries); object-frame
    points; narrow-phase breaks; a group's axis ends, or a pair's kept capsule ends, GA, GB."""
    n = MESH_STACK_BASE + MESH_STACK
    g = max(1, n_elem)  # a group's axis, or a pair's kept capsules in a link frame
    return (np.empty((7, 3)), np.empty((7, 3)), np.empty((1, 7, 4, 4)), np.empty((1, 6)),
            np.empty((n_elem, 3)), np.empty((n_elem, 3)), np.zeros(N_PLACED, np.int64),
            np.empty(max(NEAR_BASE + n_obj, n_elem), np.int64), np.empty(n), np.empty(3),
            np.empty(3), np.empty(8), np.empty((g, 3)), np.empty((g, 3)))


@numba.njit(cache=True, _nrt=False)
def _set_state(q, arm_f, A, B, Q1, placed):
    """Bounding capsules at q; every group's capsules marked not yet placed, and the link
    frames not yet computed (``placed[N_PLACED - 1]``)."""
    endpoints(q, arm_f, A, B)
    for i in range(6):
        Q1[0, i] = q[i]
    for g in range(N_PLACED):
        placed[g] = 0


@numba.njit(cache=True, inline="always", _nrt=False)
def _put_ends(cov_f, e, M, PA, PB, row):
    """Capsule e's axis ends moved by M (3 x 4, row-major: rotation and translation) into
    row ``row`` of PA and PB."""
    for end in range(2):
        px, py, pz = cov_f[e, 3 * end], cov_f[e, 3 * end + 1], cov_f[e, 3 * end + 2]
        P = PA if end == 0 else PB
        P[row, 0] = M[0] * px + M[1] * py + M[2] * pz + M[3]
        P[row, 1] = M[4] * px + M[5] * py + M[6] * pz + M[7]
        P[row, 2] = M[8] * px + M[9] * py + M[10] * pz + M[11]


@numba.njit(cache=True, _nrt=False)
def _place(g, arm_f, cov_f, cov_i, Tl, Q1, EA, EB, placed):
    """World ends of the capsules of group g (link g // N_GROUPS) at the state of Q1, once
    per state: the link frame and the base pose composed first, one transform a point."""
    if placed[g] == 1:
        return
    _frames(arm_f, Q1, Tl, placed)
    placed[g] = 1
    k = g // N_GROUPS
    T = arm_f[A_T:A_T + 16]
    L = Tl[0, k]
    M = (T[0] * L[0, 0] + T[1] * L[1, 0] + T[2] * L[2, 0],
         T[0] * L[0, 1] + T[1] * L[1, 1] + T[2] * L[2, 1],
         T[0] * L[0, 2] + T[1] * L[1, 2] + T[2] * L[2, 2],
         T[0] * L[0, 3] + T[1] * L[1, 3] + T[2] * L[2, 3] + T[3],
         T[4] * L[0, 0] + T[5] * L[1, 0] + T[6] * L[2, 0],
         T[4] * L[0, 1] + T[5] * L[1, 1] + T[6] * L[2, 1],
         T[4] * L[0, 2] + T[5] * L[1, 2] + T[6] * L[2, 2],
         T[4] * L[0, 3] + T[5] * L[1, 3] + T[6] * L[2, 3] + T[7],
         T[8] * L[0, 0] + T[9] * L[1, 0] + T[10] * L[2, 0],
         T[8] * L[0, 1] + T[9] * L[1, 1] + T[10] * L[2, 1],
         T[8] * L[0, 2] + T[9] * L[1, 2] + T[10] * L[2, 2],
         T[8] * L[0, 3] + T[9] * L[1, 3] + T[10] * L[2, 3] + T[11])
    for e in range(cov_i[g], cov_i[g + 1]):
        _put_ends(cov_f, e, M, EA, EB, e)


@numba.njit(cache=True, _nrt=False)
def link_cover_distance(k, limit, inside, slack, arm_f, cov_f, cov_i, grp_f, obj_f, obj_k,
                        node_f, node_i, tri_f, mnode_f, mnode_i, A, B, Tl, Q1, EA, EB, placed,
                        stack, gstack, al, bl, brk, GA, GB):
    """Clearance of link k's cover to the scene: exact when at most ``limit`` and
    ``COVER_SWITCH_M`` (slack 1), else a lower bound above the smaller; <= 0 when it
    touches. The link's bounding capsule first (the BVH); then the objects near it are
    listed once (``fastcheck.near_objects``), and each group's bounding capsule, then the
    group's capsules, are measured against those alone: each bounds all it contains from
    below, and the objects not listed are farther than the smaller from the whole link."""
    db = link_scene_distance(A, B, k, arm_f[A_RAD + k], max(limit, COVER_SWITCH_M), obj_f,
                             obj_k, node_f, node_i, tri_f, mnode_f, mnode_i, stack, gstack, al,
                             bl, brk, inside, slack)
    if db >= COVER_SWITCH_M or db > limit:
        return db
    reach = min(limit, COVER_SWITCH_M)
    n, best = near_objects(A, B, k, arm_f[A_RAD + k], reach, obj_f, node_f, node_i, stack,
                           gstack, stack, NEAR_BASE)
    for g in range(k * N_GROUPS, (k + 1) * N_GROUPS):
        if cov_i[g + 1] == cov_i[g]:
            continue
        _group_axis(k, g, arm_f, grp_f, A, B, GA, GB)
        # beyond COVER_SWITCH_M a lower bound steps the advancement as well as the exact value
        cut = min(reach, best)
        dg = _near_distance(GA, GB, 0, grp_f[g, 2], cut, n, obj_f, obj_k, tri_f, mnode_f,
                            mnode_i, stack, gstack, al, bl, brk, inside, slack)
        if dg > cut:  # every capsule of the group is at least this clear
            best = min(best, dg)
            continue
        _place(g, arm_f, cov_f, cov_i, Tl, Q1, EA, EB, placed)
        for e in range(cov_i[g], cov_i[g + 1]):
            d = _near_distance(EA, EB, e, cov_f[e, 6], min(reach, best), n, obj_f, obj_k, tri_f,
                               mnode_f, mnode_i, stack, gstack, al, bl, brk, inside, slack)
            if d <= 0.0:
                return d
            best = min(best, d)
    return max(best, db)


@numba.njit(cache=True, inline="always", _nrt=False)
def _point_box_gap(obj_f, j, x, y, z):
    """Distance from a world point to box object j (half extents ``obj_f[j, 12:15]``)."""
    dx, dy, dz = x - obj_f[j, 9], y - obj_f[j, 10], z - obj_f[j, 11]
    g2 = 0.0
    for i in range(3):
        u = abs(obj_f[j, i] * dx + obj_f[j, 3 + i] * dy + obj_f[j, 6 + i] * dz) - obj_f[j, 12 + i]
        if u > 0.0:
            g2 += u * u
    return math.sqrt(g2) * (1.0 - 1e-12)


@numba.njit(cache=True, _nrt=False)
def _near_distance(P, Q, row, r, cut, n, obj_f, obj_k, tri_f, mnode_f, mnode_i, stack, gstack,
                   al, bl, brk, inside, slack):
    """Clearance of the capsule P[row]-Q[row] (radius r) to the n objects listed at
    ``stack[NEAR_BASE:]``: exact when at most ``cut``, else a lower bound above it (inf for
    none); <= 0 at the first that touches."""
    best = cut
    low = math.inf
    # the capsule's ball (about its axis middle) first against a box: one point's distance
    cx, cy, cz = 0.5 * (P[row, 0] + Q[row, 0]), 0.5 * (P[row, 1] + Q[row, 1]), 0.5 * (
        P[row, 2] + Q[row, 2])
    ball = 0.5 * math.sqrt((Q[row, 0] - P[row, 0]) ** 2 + (Q[row, 1] - P[row, 1]) ** 2
                           + (Q[row, 2] - P[row, 2]) ** 2) * (1.0 + 1e-12) + r
    for m in range(n):
        j = stack[NEAR_BASE + m]
        if obj_k[j, 0] == BOX:
            lb = _point_box_gap(obj_f, j, cx, cy, cz) - ball
            if lb > best:
                low = min(low, lb)
                continue
        d = object_clearance(P, Q, row, r, j, best, obj_f, obj_k, tri_f,
                             mnode_f, mnode_i, stack, gstack, al, bl, brk, inside, slack)
        if d <= 0.0:
            return d
        low = min(low, d)
        best = min(best, d)
    return low


@numba.njit(cache=True, _nrt=False)
def _group_axis(k, g, arm_f, grp_f, A, B, GA, GB):
    """World axis ends of group g's bounding capsule (link k) into row 0 of GA, GB: a piece
    of the link's bounding capsule axis A[k] (at x0) -> B[k] (at x1)."""
    x0 = arm_f[A_X0 + k]
    span = arm_f[A_X1 + k] - x0
    t0 = (grp_f[g, 0] - x0) / span if span > 0.0 else 0.0
    t1 = (grp_f[g, 1] - x0) / span if span > 0.0 else 0.0
    for i in range(3):
        GA[0, i] = A[k, i] + t0 * (B[k, i] - A[k, i])
        GB[0, i] = A[k, i] + t1 * (B[k, i] - A[k, i])


@numba.njit(cache=True, _nrt=False)
def _frames(arm_f, Q1, Tl, placed):
    """The link frames (base frame) at the state of Q1, once per state."""
    if placed[N_PLACED - 1] == 0:
        _link_frames(arm_f[A_LEN:A_LEN + 7], Q1, Tl)
        placed[N_PLACED - 1] = 1


@numba.njit(cache=True, inline="always", _nrt=False)
def _box_gap(x, y, z, grp_f, k):
    """Distance from a point (link k's frame) to the nearest of link k's group boxes."""
    best = math.inf
    for g in range(k * N_GROUPS, (k + 1) * N_GROUPS):
        dx = max(grp_f[g, 3] - x, 0.0, x - grp_f[g, 6])
        dy = max(grp_f[g, 4] - y, 0.0, y - grp_f[g, 7])
        dz = max(grp_f[g, 5] - z, 0.0, z - grp_f[g, 8])
        best = min(best, dx * dx + dy * dy + dz * dz)
    return math.sqrt(best)


@numba.njit(cache=True, _nrt=False)
def pair_cover_distance(i, j, cutoff, arm_f, cov_f, cov_i, grp_f, A, B, Tl, Q1, placed, kept,
                        PA, PB):
    """Clearance of the covers of links i and j: exact when at most ``cutoff`` (at most
    ``COVER_SWITCH_M``), else a lower bound above it.

    The bounding capsules first; then in link i's frame (no world placement): each group of
    link j, as the ball about its box, then each of its capsules, as the ball about its
    axis middle, against link i's group boxes; those farther than ``cutoff`` are dropped,
    the rest (their ends in link i's frame, PA, PB) listed in ``kept``. Then link i's groups
    and capsules likewise against link j's boxes, and the capsules not farther than
    ``cutoff`` (and the best so far) against the kept ones, exactly.
    Every dropped capsule's bound exceeds ``cutoff``, so the pair that reaches the
    clearance is always measured when the clearance is at most ``cutoff``."""
    db = _pair_distance(A, B, arm_f, i, j, max(cutoff, COVER_SWITCH_M))
    if db >= COVER_SWITCH_M or db > cutoff:
        return db
    _frames(arm_f, Q1, Tl, placed)
    Ti = Tl[0, i]
    Tj = Tl[0, j]
    # link j's frame in link i's: R = Ri^T Rj, t = Ri^T (tj - ti)
    r00 = Ti[0, 0] * Tj[0, 0] + Ti[1, 0] * Tj[1, 0] + Ti[2, 0] * Tj[2, 0]
    r01 = Ti[0, 0] * Tj[0, 1] + Ti[1, 0] * Tj[1, 1] + Ti[2, 0] * Tj[2, 1]
    r02 = Ti[0, 0] * Tj[0, 2] + Ti[1, 0] * Tj[1, 2] + Ti[2, 0] * Tj[2, 2]
    r10 = Ti[0, 1] * Tj[0, 0] + Ti[1, 1] * Tj[1, 0] + Ti[2, 1] * Tj[2, 0]
    r11 = Ti[0, 1] * Tj[0, 1] + Ti[1, 1] * Tj[1, 1] + Ti[2, 1] * Tj[2, 1]
    r12 = Ti[0, 1] * Tj[0, 2] + Ti[1, 1] * Tj[1, 2] + Ti[2, 1] * Tj[2, 2]
    r20 = Ti[0, 2] * Tj[0, 0] + Ti[1, 2] * Tj[1, 0] + Ti[2, 2] * Tj[2, 0]
    r21 = Ti[0, 2] * Tj[0, 1] + Ti[1, 2] * Tj[1, 1] + Ti[2, 2] * Tj[2, 1]
    r22 = Ti[0, 2] * Tj[0, 2] + Ti[1, 2] * Tj[1, 2] + Ti[2, 2] * Tj[2, 2]
    dx, dy, dz = Tj[0, 3] - Ti[0, 3], Tj[1, 3] - Ti[1, 3], Tj[2, 3] - Ti[2, 3]
    t0 = Ti[0, 0] * dx + Ti[1, 0] * dy + Ti[2, 0] * dz
    t1 = Ti[0, 1] * dx + Ti[1, 1] * dy + Ti[2, 1] * dz
    t2 = Ti[0, 2] * dx + Ti[1, 2] * dy + Ti[2, 2] * dz
    best = math.inf
    n = 0
    for g in range(j * N_GROUPS, (j + 1) * N_GROUPS):
        if cov_i[g + 1] == cov_i[g]:
            continue
        cx, cy, cz, h = _box_ball(grp_f, g)
        lb = _box_gap(r00 * cx + r01 * cy + r02 * cz + t0, r10 * cx + r11 * cy + r12 * cz + t1,
                      r20 * cx + r21 * cy + r22 * cz + t2, grp_f, i) - h
        if lb > cutoff:  # the whole group
            best = min(best, lb)
            continue
        n, dropped = _keep_near(g, cutoff, cov_f, cov_i, grp_f, i, r00, r01, r02, r10, r11,
                                r12, r20, r21, r22, t0, t1, t2, kept, PA, PB, n)
        best = min(best, dropped)
    if n == 0:
        return max(best, db)
    for g in range(i * N_GROUPS, (i + 1) * N_GROUPS):
        if cov_i[g + 1] == cov_i[g]:
            continue
        cx, cy, cz, h = _box_ball(grp_f, g)
        cx, cy, cz = cx - t0, cy - t1, cz - t2
        lb = _box_gap(r00 * cx + r10 * cy + r20 * cz, r01 * cx + r11 * cy + r21 * cz,
                      r02 * cx + r12 * cy + r22 * cz, grp_f, j) - h
        if lb > min(cutoff, best):
            best = min(best, lb)
            continue
        for e in range(cov_i[g], cov_i[g + 1]):
            # the middle in link j's frame: R^T (c - t)
            cx, cy, cz = cov_f[e, 7] - t0, cov_f[e, 8] - t1, cov_f[e, 9] - t2
            lb = (_box_gap(r00 * cx + r10 * cy + r20 * cz, r01 * cx + r11 * cy + r21 * cz,
                           r02 * cx + r12 * cy + r22 * cz, grp_f, j)
                  - cov_f[e, 10] - cov_f[e, 6])
            if lb > min(cutoff, best):
                best = min(best, lb)
                continue
            for m in range(n):
                f = kept[m]
                d = (seg_seg_dist(cov_f[e, 0], cov_f[e, 1], cov_f[e, 2], cov_f[e, 3],
                                  cov_f[e, 4], cov_f[e, 5], PA[m, 0], PA[m, 1], PA[m, 2],
                                  PB[m, 0], PB[m, 1], PB[m, 2])
                     - cov_f[e, 6] - cov_f[f, 6])
                if d < best:
                    best = d
                    if best <= 0.0:
                        return best
    return max(best, db)


@numba.njit(cache=True, inline="always", _nrt=False)
def _box_ball(grp_f, g):
    """Centre and radius of the ball about group g's box (its half diagonal)."""
    hx = 0.5 * (grp_f[g, 6] - grp_f[g, 3])
    hy = 0.5 * (grp_f[g, 7] - grp_f[g, 4])
    hz = 0.5 * (grp_f[g, 8] - grp_f[g, 5])
    return (grp_f[g, 3] + hx, grp_f[g, 4] + hy, grp_f[g, 5] + hz,
            math.sqrt(hx * hx + hy * hy + hz * hz) * (1.0 + 1e-12))


@numba.njit(cache=True, _nrt=False)
def _keep_near(g, cutoff, cov_f, cov_i, grp_f, i, r00, r01, r02, r10, r11, r12, r20, r21, r22,
               t0, t1, t2, kept, PA, PB, n):
    """List group g's capsules within ``cutoff`` of link i's boxes (their ends in link i's
    frame) after the n kept so far. Returns the new count and the smallest bound of the
    dropped ones (inf if none)."""
    best = math.inf
    for f in range(cov_i[g], cov_i[g + 1]):
        cx, cy, cz = cov_f[f, 7], cov_f[f, 8], cov_f[f, 9]
        lb = (_box_gap(r00 * cx + r01 * cy + r02 * cz + t0, r10 * cx + r11 * cy + r12 * cz + t1,
                       r20 * cx + r21 * cy + r22 * cz + t2, grp_f, i)
              - cov_f[f, 10] - cov_f[f, 6])
        if lb > cutoff:
            best = min(best, lb)
            continue
        kept[n] = f
        _put_ends(cov_f, f, (r00, r01, r02, t0, r10, r11, r12, t1, r20, r21, r22, t2), PA, PB,
                  n)
        n += 1
    return n, best


@numba.njit(cache=True, _nrt=False)
def _state_free(q, arm_f, cov_f, cov_i, grp_f, obj_f, obj_k, node_f, node_i, tri_f, mnode_f, mnode_i,
                A, B, Tl, Q1, EA, EB, placed, stack, gstack, al, bl, brk, GA, GB):
    _set_state(q, arm_f, A, B, Q1, placed)
    for k in range(N_LINKS - 1, -1, -1):  # the tip moves most: test it first
        if link_cover_distance(k, 0.0, True, 1.0, arm_f, cov_f, cov_i, grp_f, obj_f, obj_k, node_f,
                               node_i, tri_f, mnode_f, mnode_i, A, B, Tl, Q1, EA, EB, placed,
                               stack, gstack, al, bl, brk, GA, GB) <= 0.0:
            return False
    for p in range(N_PAIRS):
        i, j = _pair(p)
        if pair_cover_distance(i, j, 0.0, arm_f, cov_f, cov_i, grp_f, A, B, Tl, Q1, placed,
                               stack, GA, GB) <= 0.0:
            return False
    return True


@numba.njit(cache=True)
def states_codes(Q, arm_f, cov_f, cov_i, grp_f, obj_f, obj_k, node_f, node_i, tri_f, mnode_f,
                 mnode_i, out):
    """Per row of Q (N, 6): 0 valid, 1 invalid (limits or collision), 2 not finite."""
    A, B, Tl, Q1, EA, EB, placed, stack, gstack, al, bl, brk, GA, GB = _scratch(
        cov_f.shape[0], obj_f.shape[0])
    for n in range(Q.shape[0]):
        q = Q[n]
        c = _code(q, arm_f)
        if c >= 0:
            out[n] = c
        else:
            out[n] = 0 if _state_free(q, arm_f, cov_f, cov_i, grp_f, obj_f, obj_k, node_f, node_i,
                                      tri_f, mnode_f, mnode_i, A, B, Tl, Q1, EA, EB, placed,
                                      stack, gstack, al, bl, brk, GA, GB) else 1


@numba.njit(cache=True, _nrt=False)
def _edge(q0, q1, arm_f, cov_f, cov_i, grp_f, obj_f, obj_k, node_f, node_i, tri_f, mnode_f, mnode_i,
          A, B, Tl, Q1, EA, EB, placed, stack, gstack, al, bl, brk, GA, GB, q, dq, bound,
          front, counts):
    """``fastcheck._edge`` on the covers: first fraction of q0 -> q1 not proven valid, FREE
    (-1) if all of it is, BAD_INPUT if not finite; counts[0] += evaluated states."""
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
    for e in range(2 * n_el):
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
        _set_state(q, arm_f, A, B, Q1, placed)
        counts[0] += 1
        for k in range(n_el):
            if k != e and (front[k] >= s_end
                           or front[k] - s > sync * (front[k] - front[n_el + k])):
                continue
            it += 1
            if it > max_it:
                return s  # undecided: colliding, never free
            if k < N_LINKS:
                reach = bound[k] * (s_end - s) + floor
                d = link_cover_distance(k, reach, s == 0.0, MESH_CA_SLACK, arm_f, cov_f, cov_i, grp_f,
                                        obj_f, obj_k, node_f, node_i, tri_f, mnode_f, mnode_i,
                                        A, B, Tl, Q1, EA, EB, placed, stack, gstack, al, bl,
                                        brk, GA, GB)
                if d <= floor and tri_f.shape[0] > 0:
                    # only the exact clearance (slack 1) decides a collision
                    d = link_cover_distance(k, reach, s == 0.0, 1.0, arm_f, cov_f, cov_i, grp_f,
                                            obj_f, obj_k, node_f, node_i, tri_f, mnode_f,
                                            mnode_i, A, B, Tl, Q1, EA, EB, placed, stack,
                                            gstack, al, bl, brk, GA, GB)
            else:
                i, j = _pair(k - N_LINKS)
                d = pair_cover_distance(i, j, COVER_SWITCH_M, arm_f, cov_f, cov_i, grp_f, A, B,
                                        Tl, Q1, placed, stack, GA, GB)
            if d <= floor:
                return s
            front[n_el + k] = s
            front[k] = max(front[k], s + local_step(k, d, A, B, dq, arm_f, bound))
    return FREE if s_end >= 1.0 else s_end


@numba.njit(cache=True)
def edges_kernel(Q0, Q1e, arm_f, cov_f, cov_i, grp_f, obj_f, obj_k, node_f, node_i, tri_f, mnode_f,
                 mnode_i, counts, out):
    """:func:`_edge` of each row pair of Q0, Q1e (M, 6) into out (M,)."""
    A, B, Tl, Q1, EA, EB, placed, stack, gstack, al, bl, brk, GA, GB = _scratch(
        cov_f.shape[0], obj_f.shape[0])
    q = np.empty(6)
    dq = np.empty(6)
    bound = np.empty(N_LINKS + N_PAIRS)
    front = np.empty(2 * (N_LINKS + N_PAIRS))
    for n in range(Q0.shape[0]):
        out[n] = _edge(Q0[n], Q1e[n], arm_f, cov_f, cov_i, grp_f, obj_f, obj_k, node_f, node_i,
                       tri_f, mnode_f, mnode_i, A, B, Tl, Q1, EA, EB, placed, stack, gstack,
                       al, bl, brk, GA, GB, q, dq, bound, front, counts)


@numba.njit(cache=True)
def state_code(q, arm_f, cov_f, cov_i, grp_f, obj_f, obj_k, node_f, node_i, tri_f, mnode_f,
               mnode_i):
    """:func:`states_codes` of one state q (6,): 0 valid, 1 invalid, 2 not finite."""
    A, B, Tl, Q1, EA, EB, placed, stack, gstack, al, bl, brk, GA, GB = _scratch(
        cov_f.shape[0], obj_f.shape[0])
    c = _code(q, arm_f)
    if c >= 0:
        return c
    return 0 if _state_free(q, arm_f, cov_f, cov_i, grp_f, obj_f, obj_k, node_f, node_i, tri_f,
                            mnode_f, mnode_i, A, B, Tl, Q1, EA, EB, placed, stack, gstack, al,
                            bl, brk, GA, GB) else 1


@numba.njit(cache=True, _nrt=False)
def _samples_hit(q0, q1, spacing, arm_f, cov_f, cov_i, grp_f, obj_f, obj_k, node_f, node_i,
                 tri_f, mnode_f, mnode_i, A, B, Tl, Q1, EA, EB, placed, stack, gstack, al, bl,
                 brk, GA, GB, q, counts):
    """``fastcheck._samples_hit`` on the covers: whether one of the rejection samples
    (``fastcheck.sample_count``, coarse to fine) collides."""
    for m in range(1, sample_count(q0, q1, spacing)):
        s = sample_fraction(m)
        for i in range(6):
            q[i] = q0[i] + s * (q1[i] - q0[i])
        counts[0] += 1
        if not _state_free(q, arm_f, cov_f, cov_i, grp_f, obj_f, obj_k, node_f, node_i,
                           tri_f, mnode_f, mnode_i, A, B, Tl, Q1, EA, EB, placed, stack,
                           gstack, al, bl, brk, GA, GB):
            return True
    return False


@numba.njit(cache=True)
def edge_valid_kernel(q0, q1, arm_f, cov_f, cov_i, grp_f, obj_f, obj_k, node_f, node_i, tri_f,
                      mnode_f, mnode_i, counts):
    """``fastcheck.edge_valid_kernel`` on the covers: the end state, then the rejection
    samples at ``arm_f[A_PRE]``, then the certificate (:func:`_edge`). -1 for non-finite
    input, 1 proven valid, 0 not."""
    A, B, Tl, Q1, EA, EB, placed, stack, gstack, al, bl, brk, GA, GB = _scratch(
        cov_f.shape[0], obj_f.shape[0])
    c0 = _code(q0, arm_f)
    c1 = _code(q1, arm_f)
    if c1 == 2 or c0 == 2:
        return -1
    counts[0] += 1
    if c1 == 1 or not _state_free(q1, arm_f, cov_f, cov_i, grp_f, obj_f, obj_k, node_f, node_i,
                                  tri_f, mnode_f, mnode_i, A, B, Tl, Q1, EA, EB, placed, stack,
                                  gstack, al, bl, brk, GA, GB):
        return 0
    q = np.empty(6)
    if arm_f[A_PRE] > 0.0 and c0 < 0 and _samples_hit(
            q0, q1, arm_f[A_PRE], arm_f, cov_f, cov_i, grp_f, obj_f, obj_k, node_f, node_i,
            tri_f, mnode_f, mnode_i, A, B, Tl, Q1, EA, EB, placed, stack, gstack, al, bl, brk,
            GA, GB, q, counts):
        return 0
    dq = np.empty(6)
    bound = np.empty(N_LINKS + N_PAIRS)
    front = np.empty(2 * (N_LINKS + N_PAIRS))
    s = _edge(q0, q1, arm_f, cov_f, cov_i, grp_f, obj_f, obj_k, node_f, node_i, tri_f, mnode_f,
              mnode_i, A, B, Tl, Q1, EA, EB, placed, stack, gstack, al, bl, brk, GA, GB, q, dq,
              bound, front, counts)
    return 1 if s == FREE else 0


@numba.njit(cache=True)
def clearances_kernel(Q, arm_f, cov_f, cov_i, grp_f, obj_f, obj_k, node_f, node_i, tri_f,
                      mnode_f, mnode_i, out):
    """Per row of Q (N, 6), a lower bound of the covers' clearance to the scene and between
    the self pairs (limits ignored), 0 when something touches: exact up to
    ``COVER_SWITCH_M``, the bounding capsules' clearance beyond. The covers contain the
    links, so it bounds the links' clearance from below too."""
    A, B, Tl, Q1, EA, EB, placed, stack, gstack, al, bl, brk, GA, GB = _scratch(
        cov_f.shape[0], obj_f.shape[0])
    for n in range(Q.shape[0]):
        _set_state(Q[n], arm_f, A, B, Q1, placed)
        best = math.inf
        for k in range(N_LINKS):
            best = min(best, link_cover_distance(k, math.inf, True, 1.0, arm_f, cov_f, cov_i,
                                                 grp_f, obj_f, obj_k, node_f, node_i, tri_f,
                                                 mnode_f, mnode_i, A, B, Tl, Q1, EA, EB,
                                                 placed, stack, gstack, al, bl, brk, GA, GB))
        for p in range(N_PAIRS):
            i, j = _pair(p)
            best = min(best, pair_cover_distance(i, j, math.inf, arm_f, cov_f, cov_i, grp_f,
                                                 A, B, Tl, Q1, placed, stack, GA, GB))
        out[n] = max(best, 0.0)
