"""The compiled collision path of the carved link model: each link is its capsule cover
(``env.cover``), checked with ``env.fastcheck``'s capsule kernels; edges are certified.

Every link also has a bounding capsule along its link x axis, ``[0, a_k]``, that contains its
whole cover (``pack_cover``); its clearance is a lower bound of the cover's, so a link (or a
pair) whose bounding capsule is at least ``COVER_SWITCH_M`` clear is decided on it alone, and
the cover's capsules are placed and measured only otherwise. The conservative advancement is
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
    A_RAD,
    A_SYNC,
    A_T,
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
)
from tentacle.env.links import _link_frames
from tentacle.env.meshphase import MESH_STACK
from tentacle.env.narrowphase import seg_seg_dist
from tentacle.env.tolerances import MESH_CA_SLACK

#: Each link's cover is split along the link into this many groups of capsules, each with
#: its own bounding capsule on the link's x axis: a group clear of the scene is skipped.
N_GROUPS = 4
#: A link (or link pair) whose bounding capsule is at least this clear is decided on it: the
#: cover lies inside it, and measuring the cover's capsules costs tens of capsule checks.
COVER_SWITCH_M = 0.004


def pack_cover(lengths, covers, clearance_m: float):
    """The kernels' view of 7 covers (``env.cover.LinkCover``), link frames.

    Returns
    -------
    cov_f : (E, 7) float, each capsule's axis ends (0:6) and radius thickened by
        ``clearance_m`` (6), link by link, each link's in ``N_GROUPS`` groups along x
    cov_i : (7 N_GROUPS + 1,) int64, group g of link k owns capsules
        ``cov_i[k N_GROUPS + g]`` .. ``cov_i[k N_GROUPS + g + 1] - 1``
    grp_f : (7 N_GROUPS, 3) float, each group's bounding capsule: ``x0, x1`` along link x
        and its radius (every capsule of the group inside it)
    segments : (7, 2) float, the links' bounding capsules ``(0, a_k)`` along link x
    radii : (7,) float, their radii: the farthest cover point (thickened) from the segment
    """
    a = np.asarray(lengths, float)
    rows, starts, radii, groups = [], [0], [], []
    for k, c in enumerate(covers):
        seg = np.asarray(c.segments, float)
        r = np.asarray(c.radii, float) + clearance_m
        order = np.argsort(seg[:, :, 0].mean(axis=1), kind="stable")
        for part in np.array_split(order, N_GROUPS):
            if len(part):
                part = part[np.argsort(-r[part], kind="stable")]  # big capsules first
            P = seg[part].reshape(-1, 3)
            rr = np.repeat(r[part], 2)
            x0 = float(P[:, 0].min()) if len(P) else 0.0
            x1 = float(P[:, 0].max()) if len(P) else 0.0
            x = np.clip(P[:, 0], x0, x1)
            reach = np.sqrt((P[:, 0] - x) ** 2 + P[:, 1] ** 2 + P[:, 2] ** 2) + rr
            groups.append((x0, x1, float(reach.max()) * (1.0 + 1e-12) + 1e-12 if len(P) else 0.0))
            rows.append(np.concatenate([seg[part].reshape(-1, 6), r[part, None]], axis=1))
            starts.append(starts[-1] + len(part))
        P = seg.reshape(-1, 3)
        x = np.clip(P[:, 0], 0.0, a[k])
        reach = np.sqrt((P[:, 0] - x) ** 2 + P[:, 1] ** 2 + P[:, 2] ** 2) + np.repeat(r, 2)
        radii.append(float(reach.max()) * (1.0 + 1e-12) + 1e-12)
    segments = np.stack([np.zeros(N_LINKS), a], axis=1)
    return (np.ascontiguousarray(np.concatenate(rows)), np.asarray(starts, np.int64),
            np.asarray(groups, float), segments, np.asarray(radii))


@numba.njit(cache=True)
def _scratch(n_elem):
    """Scratch of a carved check: bounding capsule ends A, B (7, 3); link frames (1, 7, 4, 4)
    and the state (1, 6) they are of; the cover's world ends EA, EB (E, 3); placed flags (7,);
    the BVH stacks; object-frame points; narrow-phase breaks."""
    n = MESH_STACK_BASE + MESH_STACK
    return (np.empty((7, 3)), np.empty((7, 3)), np.empty((1, 7, 4, 4)), np.empty((1, 6)),
            np.empty((n_elem, 3)), np.empty((n_elem, 3)), np.zeros(N_LINKS + 1, np.int64),
            np.empty(n, np.int64), np.empty(n), np.empty(3), np.empty(3), np.empty(8),
            np.empty((2 * N_GROUPS, 3)), np.empty((2 * N_GROUPS, 3)))


@numba.njit(cache=True, _nrt=False)
def _set_state(q, arm_f, A, B, Q1, placed):
    """Bounding capsules at q; every link's cover marked not yet placed, and the link frames
    not yet computed (``placed[7]``)."""
    endpoints(q, arm_f, A, B)
    for i in range(6):
        Q1[0, i] = q[i]
    for k in range(N_LINKS + 1):
        placed[k] = 0


@numba.njit(cache=True, _nrt=False)
def _place(k, arm_f, cov_f, cov_i, Tl, Q1, EA, EB, placed):
    """World ends of link k's cover capsules at the state of Q1 (once per state)."""
    if placed[k] == 1:
        return
    if placed[N_LINKS] == 0:
        _link_frames(arm_f[A_LEN:A_LEN + 7], Q1, Tl)
        placed[N_LINKS] = 1
    placed[k] = 1
    T = arm_f[A_T:A_T + 16]
    for e in range(cov_i[k * N_GROUPS], cov_i[(k + 1) * N_GROUPS]):
        for end in range(2):
            px, py, pz = cov_f[e, 3 * end], cov_f[e, 3 * end + 1], cov_f[e, 3 * end + 2]
            bx = Tl[0, k, 0, 0] * px + Tl[0, k, 0, 1] * py + Tl[0, k, 0, 2] * pz + Tl[0, k, 0, 3]
            by = Tl[0, k, 1, 0] * px + Tl[0, k, 1, 1] * py + Tl[0, k, 1, 2] * pz + Tl[0, k, 1, 3]
            bz = Tl[0, k, 2, 0] * px + Tl[0, k, 2, 1] * py + Tl[0, k, 2, 2] * pz + Tl[0, k, 2, 3]
            W = EA if end == 0 else EB
            for r in range(3):
                W[e, r] = T[4 * r] * bx + T[4 * r + 1] * by + T[4 * r + 2] * bz + T[4 * r + 3]


@numba.njit(cache=True, _nrt=False)
def link_cover_distance(k, limit, inside, slack, arm_f, cov_f, cov_i, grp_f, obj_f, obj_k,
                        node_f, node_i, tri_f, mnode_f, mnode_i, A, B, Tl, Q1, EA, EB, placed,
                        stack, gstack, al, bl, brk, GA, GB):
    """Clearance of link k's cover to the scene: exact when at most ``limit`` and
    ``COVER_SWITCH_M`` (slack 1), else a lower bound above the smaller; <= 0 when it touches. The link's bounding capsule first,
    then each group's, then the group's capsules: each bounds all it contains from below."""
    db = link_scene_distance(A, B, k, arm_f[A_RAD + k], max(limit, COVER_SWITCH_M), obj_f,
                             obj_k, node_f, node_i, tri_f, mnode_f, mnode_i, stack, gstack, al,
                             bl, brk, inside, slack)
    if db >= COVER_SWITCH_M or db > limit:
        return db
    _place(k, arm_f, cov_f, cov_i, Tl, Q1, EA, EB, placed)
    ak = arm_f[A_LEN + k]
    best = math.inf
    for g in range(k * N_GROUPS, (k + 1) * N_GROUPS):
        if cov_i[g + 1] == cov_i[g]:
            continue
        for i in range(3):  # the group's axis: a piece of the link's [0, a_k] axis
            GA[0, i] = A[k, i] + (grp_f[g, 0] / ak) * (B[k, i] - A[k, i])
            GB[0, i] = A[k, i] + (grp_f[g, 1] / ak) * (B[k, i] - A[k, i])
        # beyond COVER_SWITCH_M a lower bound steps the advancement as well as the exact value
        cut = min(limit, COVER_SWITCH_M, best)
        dg = link_scene_distance(GA, GB, 0, grp_f[g, 2], cut, obj_f, obj_k, node_f, node_i,
                                 tri_f, mnode_f, mnode_i, stack, gstack, al, bl, brk, inside,
                                 slack)
        if dg > cut:  # every capsule of the group is at least this clear
            best = min(best, dg)
            continue
        for e in range(cov_i[g], cov_i[g + 1]):
            d = link_scene_distance(EA, EB, e, cov_f[e, 6], min(limit, COVER_SWITCH_M, best),
                                    obj_f, obj_k,
                                    node_f, node_i, tri_f, mnode_f, mnode_i, stack, gstack, al,
                                    bl, brk, inside, slack)
            if d <= 0.0:
                return d
            best = min(best, d)
    return max(best, db)


@numba.njit(cache=True, _nrt=False)
def _group_ends(k, slot, arm_f, grp_f, A, B, GA, GB):
    """World axis ends of link k's group capsules into rows slot .. slot + N_GROUPS - 1."""
    ak = arm_f[A_LEN + k]
    for g in range(N_GROUPS):
        for i in range(3):
            GA[slot + g, i] = A[k, i] + (grp_f[k * N_GROUPS + g, 0] / ak) * (B[k, i] - A[k, i])
            GB[slot + g, i] = A[k, i] + (grp_f[k * N_GROUPS + g, 1] / ak) * (B[k, i] - A[k, i])


@numba.njit(cache=True, _nrt=False)
def _seg_dist_rows(P, Q, i, R, S, j):
    return seg_seg_dist(P[i, 0], P[i, 1], P[i, 2], Q[i, 0], Q[i, 1], Q[i, 2],
                        R[j, 0], R[j, 1], R[j, 2], S[j, 0], S[j, 1], S[j, 2])


@numba.njit(cache=True, _nrt=False)
def pair_cover_distance(i, j, cutoff, arm_f, cov_f, cov_i, grp_f, A, B, Tl, Q1, EA, EB, placed,
                        GA, GB):
    """Clearance of the covers of links i and j: exact when at most ``cutoff`` (at most
    ``COVER_SWITCH_M``), else a lower bound above it. Bounding capsules, then group pairs, then capsule pairs."""
    db = _pair_distance(A, B, arm_f, i, j, max(cutoff, COVER_SWITCH_M))
    if db >= COVER_SWITCH_M or db > cutoff:
        return db
    _place(i, arm_f, cov_f, cov_i, Tl, Q1, EA, EB, placed)
    _place(j, arm_f, cov_f, cov_i, Tl, Q1, EA, EB, placed)
    _group_ends(i, 0, arm_f, grp_f, A, B, GA, GB)
    _group_ends(j, N_GROUPS, arm_f, grp_f, A, B, GA, GB)
    best = math.inf
    for gi in range(N_GROUPS):
        ci = i * N_GROUPS + gi
        if cov_i[ci + 1] == cov_i[ci]:
            continue
        for gj in range(N_GROUPS):
            cj = j * N_GROUPS + gj
            if cov_i[cj + 1] == cov_i[cj]:
                continue
            dg = (_seg_dist_rows(GA, GB, gi, GA, GB, N_GROUPS + gj) - grp_f[ci, 2]
                  - grp_f[cj, 2])
            if dg > min(cutoff, best):  # every capsule pair of the two groups is this clear
                best = min(best, dg)
                continue
            for e in range(cov_i[ci], cov_i[ci + 1]):
                lb = _seg_dist_rows(EA, EB, e, GA, GB, N_GROUPS + gj) - cov_f[e, 6] - grp_f[cj, 2]
                if lb > min(cutoff, best):
                    best = min(best, lb)
                    continue
                for f in range(cov_i[cj], cov_i[cj + 1]):
                    d = _seg_dist_rows(EA, EB, e, EA, EB, f) - cov_f[e, 6] - cov_f[f, 6]
                    if d < best:
                        best = d
                        if best <= 0.0:
                            return best
    return max(best, db)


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
        if pair_cover_distance(i, j, 0.0, arm_f, cov_f, cov_i, grp_f, A, B, Tl, Q1, EA, EB,
                               placed, GA, GB) <= 0.0:
            return False
    return True


@numba.njit(cache=True)
def states_codes(Q, arm_f, cov_f, cov_i, grp_f, obj_f, obj_k, node_f, node_i, tri_f, mnode_f,
                 mnode_i, out):
    """Per row of Q (N, 6): 0 valid, 1 invalid (limits or collision), 2 not finite."""
    A, B, Tl, Q1, EA, EB, placed, stack, gstack, al, bl, brk, GA, GB = _scratch(
        cov_f.shape[0])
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
                d = pair_cover_distance(i, j, COVER_SWITCH_M, arm_f, cov_f, cov_i, grp_f, A, B, Tl, Q1,
                                        EA, EB, placed, GA, GB)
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
        cov_f.shape[0])
    q = np.empty(6)
    dq = np.empty(6)
    bound = np.empty(N_LINKS + N_PAIRS)
    front = np.empty(2 * (N_LINKS + N_PAIRS))
    for n in range(Q0.shape[0]):
        out[n] = _edge(Q0[n], Q1e[n], arm_f, cov_f, cov_i, grp_f, obj_f, obj_k, node_f, node_i,
                       tri_f, mnode_f, mnode_i, A, B, Tl, Q1, EA, EB, placed, stack, gstack,
                       al, bl, brk, GA, GB, q, dq, bound, front, counts)
