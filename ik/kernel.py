"""The 5-DoF composition of the paper's IK (section III, III-C), in numba.

Given a pose (position p, unit direction d) in the base frame, L is the horizontal line
through the target's foot ``F = (px, py, 0)`` along ``h``, the horizontal part of d
(for a vertical d, the direction from the base z-axis to the target, or +x on the axis).
For each direction of l3 along L (``u = l3_sign * h``) the planar sub-problem is solved
in the base plane (problem B) and in the tip plane (problem E); every overlap of a B
interval and an E interval, per base elbow and tip elbow, is a solution range.

The range parameter ``s`` is the signed position of joint 4 along L from F, positive
along l3. All lengths are normalised by the caller; ``L`` is the (7,) array of
normalised link lengths and ``M`` the (6,) joint limits.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from tentacle.ik.planar import MAX_RANGES, TOL_POINT, config, planar_ranges, valid_at, wrap_angle

MAX_SOLUTIONS = 64  # far above the 24 the paper bounds; the kernel never writes past it
RANGE_FIELDS = 5  # l3_sign, base_elbow, tip_elbow, s_min, s_max


@njit(cache=True, error_model="numpy")
def horizontal(px, py, dx, dy):
    """Unit horizontal direction h of L: the compiled copy of ``core.frames.horizontal``
    (the two are tested to agree in tests/core/test_frames.py)."""
    n = math.hypot(dx, dy)
    if n > 1e-12:
        return dx / n, dy / n
    n = math.hypot(px, py)
    if n > 1e-12:
        return px / n, py / n
    return 1.0, 0.0


@njit(cache=True, error_model="numpy")
def tip_frame(L, pz, dx, dy, dz, ux, uy):
    """Canonical frame of problem E: returns (lpx, lpy, wx, wy, gamma).

    Tip-plane coordinates are (along u, z) with origin at F, so T = (0, pz). The
    canonical frame has J6 at the origin and +x along T -> J6 (i.e. along -d).
    """
    du = dx * ux + dy * uy
    j6x = -L[6] * du
    j6y = pz - L[6] * dz
    ex = -du
    ey = -dz
    vx = -j6x
    vy = -j6y
    lpx = vx * ex + vy * ey
    lpy = -vx * ey + vy * ex
    wx = -ex
    wy = ey
    return lpx, lpy, wx, wy, math.atan2(wy, wx)


@njit(cache=True, error_model="numpy")
def q_at(L, M, px, py, pz, dx, dy, dz, l3_sign, base_elbow, tip_elbow, s, q, tol):
    """Write the configuration of branch (l3_sign, base_elbow, tip_elbow) at s into q.

    Returns True when both planar sub-configurations are valid (limits within ``tol``,
    no planar self-collision); q is then clipped onto the limits.
    """
    hx, hy = horizontal(px, py, dx, dy)
    ux = l3_sign * hx
    uy = l3_sign * hy
    gb = math.atan2(uy, ux)
    tb = s - L[3]
    okb, q1, q2, q3 = config(L[1], L[2], px + tb * ux, py + tb * uy, gb, base_elbow, 1e-7)
    lpx, lpy, wx, wy, ge = tip_frame(L, pz, dx, dy, dz, ux, uy)
    te = -s
    oke, a6, a5, a4 = config(L[5], L[4], lpx + te * wx, lpy + te * wy, ge, -tip_elbow, 1e-7)
    q[0] = q1
    q[1] = q2
    q[2] = q3
    q[3] = -a4
    q[4] = -a5
    q[5] = -a6
    if not (okb and oke):
        return False
    good = valid_at(L[0], L[1], L[2], L[3], M[0], M[1], M[2], px, py, ux, uy, gb, tb,
                    base_elbow, tol)
    good = good and valid_at(L[6], L[5], L[4], L[3], M[5], M[4], M[3], lpx, lpy, wx, wy, ge,
                             te, -tip_elbow, tol)
    for i in range(6):
        if q[i] > M[i]:
            q[i] = M[i]
        elif q[i] < -M[i]:
            q[i] = -M[i]
    return good


@njit(cache=True, error_model="numpy")
def tip_window(L, pz, dx, dy, dz, ux, uy):
    """Where J4 can be at all for the tip section: its reach circle about J6 cut with L.

    Returns (ok, s0, s1) in s (metres along L from F, normalised).
    """
    lpx, lpy, wx, wy, _ = tip_frame(L, pz, dx, dy, dz, ux, uy)
    bq = wx * lpx + wy * lpy
    disc = bq * bq - (lpx * lpx + lpy * lpy - (L[4] + L[5]) ** 2)
    if disc < -1e-12:
        return False, 0.0, 0.0
    sq = math.sqrt(max(disc, 0.0))
    return True, bq - sq, bq + sq  # s = -t_E


@njit(cache=True, error_model="numpy")
def base_ranges(L, M, px, py, ux, uy, s0, s1, rb, cb):
    """Problem B for l3 along u, within s in [s0, s1]; intervals are written in t = s - a3."""
    planar_ranges(L[0], L[1], L[2], L[3], M[0], M[1], M[2], px, py, ux, uy, math.atan2(uy, ux),
                  s0 - L[3] - 1e-12, s1 - L[3] + 1e-12, rb, cb)


@njit(cache=True, error_model="numpy")
def merge_sign(L, M, px, py, pz, dx, dy, dz, sign, rb, cb, out, qout, count, first_only):
    """Solve problem E within the hull of B's intervals and merge (III-C) for one l3 sign.

    Appends the overlaps to out/qout from row ``count``; returns the new count, or -1
    when more than MAX_SOLUTIONS would be needed.
    """
    if cb[0] + cb[1] == 0:
        return count
    hx, hy = horizontal(px, py, dx, dy)
    ux = sign * hx
    uy = sign * hy
    smin = np.inf
    smax = -np.inf
    for ebi in range(2):
        for i in range(cb[ebi]):
            smin = min(smin, rb[ebi, i, 0] + L[3])
            smax = max(smax, rb[ebi, i, 1] + L[3])
    lpx, lpy, wx, wy, ge = tip_frame(L, pz, dx, dy, dz, ux, uy)
    re = np.empty((2, MAX_RANGES, 2))
    ce = np.zeros(2, dtype=np.int64)
    planar_ranges(L[6], L[5], L[4], L[3], M[5], M[4], M[3], lpx, lpy, wx, wy, ge,
                  -smax - 1e-12, -smin + 1e-12, re, ce)
    q = np.empty(6)
    for ebi in range(2):
        eb = 1.0 - 2.0 * ebi
        for eti in range(2):
            et = 1.0 - 2.0 * eti
            sei = 1 - eti  # tip elbow +1 means q5 > 0, i.e. the canonical tb < 0
            for i in range(cb[ebi]):
                b0 = rb[ebi, i, 0] + L[3]
                b1 = rb[ebi, i, 1] + L[3]
                for j in range(ce[sei]):
                    e0 = -re[sei, j, 1]
                    e1 = -re[sei, j, 0]
                    lo = max(b0, e0)
                    hi = min(b1, e1)
                    if hi < lo - 1e-10:
                        continue
                    s = 0.5 * (lo + hi)
                    if hi < lo:  # touching ends: a single point, kept if it is valid
                        lo = s
                        hi = s
                    if not q_at(L, M, px, py, pz, dx, dy, dz, sign, eb, et, s, q, TOL_POINT):
                        continue
                    if count >= MAX_SOLUTIONS:
                        return -1
                    out[count, 0] = sign
                    out[count, 1] = eb
                    out[count, 2] = et
                    out[count, 3] = lo
                    out[count, 4] = hi
                    for k in range(6):
                        qout[count, k] = q[k]
                    count += 1
                    if first_only:
                        return count
    return count


@njit(cache=True, error_model="numpy")
def solve_pose(L, M, px, py, pz, dx, dy, dz, out, qout, first_only):
    """All solution ranges of one pose; returns their count (-1: more than MAX_SOLUTIONS).

    out : (MAX_SOLUTIONS, 5) rows (l3_sign, base_elbow, tip_elbow, s_min, s_max)
    qout : (MAX_SOLUTIONS, 6) midpoint configurations
    first_only : stop at the first valid range (a fast reachability test)
    """
    hx, hy = horizontal(px, py, dx, dy)
    rb = np.empty((2, MAX_RANGES, 2))
    cb = np.zeros(2, dtype=np.int64)
    count = 0
    for si in range(2):
        sign = 1.0 - 2.0 * si
        ux = sign * hx
        uy = sign * hy
        # The tip section's reach bounds problem B; B's valid hull then bounds problem E.
        ok, s0, s1 = tip_window(L, pz, dx, dy, dz, ux, uy)
        if not ok:
            continue
        base_ranges(L, M, px, py, ux, uy, s0, s1, rb, cb)
        count = merge_sign(L, M, px, py, pz, dx, dy, dz, sign, rb, cb, out, qout, count,
                           first_only)
        if count < 0 or (first_only and count > 0):
            return count
    return count


@njit(cache=True, error_model="numpy")
def reachable_with_base(L, M, px, py, pz, dx, dy, dz, rbs, cbs):
    """Level-5 test reusing problem B's intervals (rbs (2 signs, ...), cbs (2, 2)),
    valid for every direction of the same yaw (B does not depend on the pitch)."""
    out = np.empty((1, RANGE_FIELDS))
    qout = np.empty((1, 6))
    for si in range(2):
        sign = 1.0 - 2.0 * si
        if merge_sign(L, M, px, py, pz, dx, dy, dz, sign, rbs[si], cbs[si], out, qout, 0,
                      True) > 0:
            return True
    return False


@njit(cache=True, error_model="numpy")
def base_ranges_of_yaw(L, M, px, py, hx, hy, rbs, cbs):
    """Problem B for both l3 signs along h, over the whole line (for reachable_with_base)."""
    for si in range(2):
        sign = 1.0 - 2.0 * si
        base_ranges(L, M, px, py, sign * hx, sign * hy, -np.inf, np.inf, rbs[si], cbs[si])


@njit(cache=True, error_model="numpy")
def solve_batch(L, M, P, D, out, qout, counts):
    """solve_pose over (N, 3) positions and directions (one core)."""
    for i in range(P.shape[0]):
        counts[i] = solve_pose(L, M, P[i, 0], P[i, 1], P[i, 2], D[i, 0], D[i, 1], D[i, 2],
                               out[i], qout[i], False)


@njit(cache=True, error_model="numpy")
def q_at_many(L, M, px, py, pz, dx, dy, dz, l3_sign, base_elbow, tip_elbow, S, Q):
    """q_at over an array of s; returns a (len(S),) bool validity mask."""
    ok = np.empty(S.shape[0], dtype=np.bool_)
    for i in range(S.shape[0]):
        ok[i] = q_at(L, M, px, py, pz, dx, dy, dz, l3_sign, base_elbow, tip_elbow, S[i], Q[i],
                     TOL_POINT)
    return ok


@njit(cache=True, error_model="numpy")
def fk_tip(L, q):
    """Tool-tip position and direction (normalised units) of one configuration."""
    a1 = q[0]
    a2 = a1 + q[1]
    psi = a2 + q[2]
    x = L[1] * math.cos(a1) + L[2] * math.cos(a2) + L[3] * math.cos(psi)
    y = L[1] * math.sin(a1) + L[2] * math.sin(a2) + L[3] * math.sin(psi)
    ux = math.cos(psi)
    uy = math.sin(psi)
    p4 = q[3]
    p5 = p4 + q[4]
    p6 = p5 + q[5]
    r = L[4] * math.cos(p4) + L[5] * math.cos(p5) + L[6] * math.cos(p6)
    z = L[4] * math.sin(p4) + L[5] * math.sin(p5) + L[6] * math.sin(p6)
    return (x + r * ux, y + r * uy, z,
            math.cos(p6) * ux, math.cos(p6) * uy, math.sin(p6))


__all__ = ["solve_pose", "solve_batch", "q_at", "q_at_many", "horizontal", "tip_frame",
           "fk_tip", "wrap_angle", "MAX_SOLUTIONS", "RANGE_FIELDS"]
