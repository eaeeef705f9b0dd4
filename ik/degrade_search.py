"""The level-4 and level-3 searches of graceful degradation (paper III-D) over exact fibres.

Every direction is written (alpha, phi) as in ``ik.sweep``. Keeping the yaw fixes alpha
(to the yaw, or the yaw + pi when l3 points back), so J4 must lie in problem B's valid
s-intervals at that alpha (``planar_ranges``, exact), and for each such s the reachable
tip angles are the exact arcs Phi(s): the answer is the arc end nearest the requested
pitch, minimised over s. Keeping the pitch is the same with the roles swapped. Level 3
minimises over s the exact nearest direction on A(s) x Phi(s) (closed form on arcs).

The minimisation over s samples each interval (its ends included) and refines the best
bracket by golden-section search; the angles themselves are never scanned: every edge is
an event of ``ik.sweep``, so a reachable interval of yaw or pitch is found however narrow.
The answer is checked with the exact level-5 test (``kernel.solve_pose``) and moved deeper
into its arcs (1e-10 rad, up to 1e-5 rad) until the analytic IK reaches it.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from tentacle.ik.kernel import MAX_SOLUTIONS, RANGE_FIELDS, base_ranges, solve_pose, tip_frame
from tentacle.ik.planar import MAX_RANGES, planar_ranges
from tentacle.ik.sweep import MAX_ARCS, base_arcs, nearest_on_arcs, nearest_on_arcs_within, tip_arcs

HALF_PI_INSIDE = 0.5 * math.pi - 1e-9  # exactly vertical, a direction would lose its yaw
INSETS = (1e-10, 1e-8, 1e-6, 1e-5)  # how far an answer is moved into its arcs
# Samples of s per interval (ends included) and golden-section steps on the best bracket
# (its width shrinks to 0.8 %). Against 60-80 samples and 30 steps, over 200 random poses
# per level: level 4 within 2e-5 degree, level 3 within 0.002 degree.
SAMPLES = 7
REFINE = 10
NEAREST_SAMPLES = 12
KEEP_YAW, KEEP_PITCH, NEAREST = 0, 1, 2
_GOLD = 0.3819660112501051


@njit(cache=True, error_model="numpy")
def _union(rows, counts, shift, sgn, out):
    """Sorted union of both elbows' intervals mapped by s = sgn t + shift; returns count."""
    m = 0
    for k in range(2):
        for i in range(counts[k]):
            a = sgn * rows[k, i, 0] + shift
            b = sgn * rows[k, i, 1] + shift
            out[m, 0] = min(a, b)
            out[m, 1] = max(a, b)
            m += 1
    for i in range(1, m):  # insertion sort by start
        a = out[i, 0]
        b = out[i, 1]
        j = i - 1
        while j >= 0 and out[j, 0] > a:
            out[j + 1, 0] = out[j, 0]
            out[j + 1, 1] = out[j, 1]
            j -= 1
        out[j + 1, 0] = a
        out[j + 1, 1] = b
    n = 0
    for i in range(m):
        if n > 0 and out[i, 0] <= out[n - 1, 1]:
            out[n - 1, 1] = max(out[n - 1, 1], out[i, 1])
        else:
            out[n, 0] = out[i, 0]
            out[n, 1] = out[i, 1]
            n += 1
    return n


@njit(cache=True, error_model="numpy")
def base_intervals(L, M, px, py, alpha, out):
    """s-intervals (J4 along u(alpha) from F) where problem B is valid, either elbow."""
    rb = np.empty((2, MAX_RANGES, 2))
    cb = np.zeros(2, dtype=np.int64)
    base_ranges(L, M, px, py, math.cos(alpha), math.sin(alpha), -np.inf, np.inf, rb, cb)
    return _union(rb, cb, L[3], 1.0, out)


@njit(cache=True, error_model="numpy")
def tip_intervals(L, M, pz, phi, out):
    """s-intervals where problem E is valid with l6 at tip-plane angle phi, either elbow."""
    lpx, lpy, wx, wy, ge = tip_frame(L, pz, math.cos(phi), 0.0, math.sin(phi), 1.0, 0.0)
    re = np.empty((2, MAX_RANGES, 2))
    ce = np.zeros(2, dtype=np.int64)
    planar_ranges(L[6], L[5], L[4], L[3], M[5], M[4], M[3], lpx, lpy, wx, wy, ge, -np.inf,
                  np.inf, re, ce)
    return _union(re, ce, 0.0, -1.0, out)


@njit(cache=True, error_model="numpy")
def _fibre(mode, L, M, px, py, pz, s, t1, t2, t3, inset, arcs, arcs2):
    """Best answer with J4 at s: (value, angle1, angle2), value inf when there is none.

    KEEP_YAW: t1 the wanted phi, [t2, t3] the allowed phi; returns (|phi - t1|, phi, 0).
    KEEP_PITCH: t1 the wanted alpha; returns (circular |alpha - t1|, alpha, 0).
    NEAREST: (t1, t2, t3) the wanted unit direction; returns (angle, alpha, phi).
    """
    if mode == KEEP_YAW:
        n = tip_arcs(L, M, pz, s, arcs)
        v, a = nearest_on_arcs_within(arcs, n, t1, t2, t3, inset)
        return v, a, 0.0
    nb = base_arcs(L, M, px, py, s, arcs)
    if mode == KEEP_PITCH:
        v, a = nearest_on_arcs(arcs, nb, t1, inset)
        return v, a, 0.0
    if nb == 0:
        return np.inf, 0.0, 0.0
    nt = tip_arcs(L, M, pz, s, arcs2)
    if nt == 0:
        return np.inf, 0.0, 0.0
    # d(alpha, phi).d* = cos(phi) K(alpha) + sin(phi) t3, K = rho cos(alpha - psi): the best
    # alpha is the arc point nearest psi (K > 0) or psi + pi (K < 0), whatever phi is; for
    # each, the best phi is the arc point nearest atan2(t3, K).
    rho = math.hypot(t1, t2)
    psi = math.atan2(t2, t1)
    best = -2.0
    ba = 0.0
    bp = 0.0
    for k in range(2):
        _, a = nearest_on_arcs(arcs, nb, psi + k * math.pi, inset)
        K = rho * math.cos(a - psi)
        _, f = nearest_on_arcs(arcs2, nt, math.atan2(t3, K), inset)
        c = math.cos(f) * K + math.sin(f) * t3
        if c > best:
            best = c
            ba = a
            bp = f
    return math.acos(min(1.0, max(-1.0, best))), ba, bp


@njit(cache=True, error_model="numpy")
def _sample(mode, L, M, px, py, pz, t1, t2, t3, ivals, ni, nsamp, arcs, arcs2):
    """Best fibre over nsamp samples of s per interval (ends included):
    (value, s, angle1, angle2, bracket lo, bracket hi)."""
    best = np.inf
    bs = ba = bb = bl = bh = 0.0
    for i in range(ni):
        lo = ivals[i, 0]
        hi = ivals[i, 1]
        k = nsamp if hi - lo > 1e-12 else 1
        step = (hi - lo) / (k - 1) if k > 1 else 0.0
        for j in range(k):
            s = lo + j * step if k > 1 else 0.5 * (lo + hi)
            v, a, b = _fibre(mode, L, M, px, py, pz, s, t1, t2, t3, INSETS[0], arcs, arcs2)
            if v < best:
                best, bs, ba, bb = v, s, a, b
                bl = max(lo, s - step)
                bh = min(hi, s + step)
    return best, bs, ba, bb, bl, bh


@njit(cache=True, error_model="numpy")
def _golden(mode, L, M, px, py, pz, t1, t2, t3, best, bs, ba, bb, bl, bh, niter, arcs, arcs2):
    """Golden-section refinement of the bracket [bl, bh]; keeps the best value seen."""
    if best == np.inf or bh <= bl:
        return best, bs, ba, bb
    x1 = bl + _GOLD * (bh - bl)
    x2 = bh - _GOLD * (bh - bl)
    f1, a1, b1 = _fibre(mode, L, M, px, py, pz, x1, t1, t2, t3, INSETS[0], arcs, arcs2)
    f2, a2, b2 = _fibre(mode, L, M, px, py, pz, x2, t1, t2, t3, INSETS[0], arcs, arcs2)
    for _ in range(niter):
        if f1 < best:
            best, bs, ba, bb = f1, x1, a1, b1
        if f2 < best:
            best, bs, ba, bb = f2, x2, a2, b2
        if f1 <= f2:
            bh = x2
            x2, f2 = x1, f1
            x1 = bl + _GOLD * (bh - bl)
            f1, a1, b1 = _fibre(mode, L, M, px, py, pz, x1, t1, t2, t3, INSETS[0], arcs, arcs2)
        else:
            bl = x1
            x1, f1 = x2, f2
            x2 = bh - _GOLD * (bh - bl)
            f2, a2, b2 = _fibre(mode, L, M, px, py, pz, x2, t1, t2, t3, INSETS[0], arcs, arcs2)
    if f1 < best:
        best, bs, ba, bb = f1, x1, a1, b1
    if f2 < best:
        best, bs, ba, bb = f2, x2, a2, b2
    return best, bs, ba, bb


@njit(cache=True, error_model="numpy")
def _minimise(mode, L, M, px, py, pz, t1, t2, t3, ivals, ni, nsamp, niter, arcs, arcs2):
    """Smallest fibre value over s in the intervals: (value, s, angle1, angle2)."""
    best, bs, ba, bb, bl, bh = _sample(mode, L, M, px, py, pz, t1, t2, t3, ivals, ni, nsamp,
                                       arcs, arcs2)
    return _golden(mode, L, M, px, py, pz, t1, t2, t3, best, bs, ba, bb, bl, bh, niter, arcs,
                   arcs2)


@njit(cache=True, error_model="numpy")
def _reachable(L, M, px, py, pz, alpha, phi):
    out = np.empty((MAX_SOLUTIONS, RANGE_FIELDS))
    qout = np.empty((MAX_SOLUTIONS, 6))
    c = math.cos(phi)
    return solve_pose(L, M, px, py, pz, c * math.cos(alpha), c * math.sin(alpha),
                      math.sin(phi), out, qout, True) > 0


@njit(cache=True, error_model="numpy")
def _settle(mode, L, M, px, py, pz, s, t1, t2, t3, fixed, a, b, arcs, arcs2):
    """The answer at s moved into its arcs until the level-5 test reaches it:
    (ok, alpha, phi). ``fixed`` is the kept angle (phi for KEEP_PITCH, alpha for KEEP_YAW)."""
    for inset in INSETS:
        if inset != INSETS[0]:
            _, a, b = _fibre(mode, L, M, px, py, pz, s, t1, t2, t3, inset, arcs, arcs2)
        if mode == KEEP_YAW:
            alpha, phi = fixed, a
        elif mode == KEEP_PITCH:
            alpha, phi = a, fixed
        else:
            alpha, phi = a, b
        if _reachable(L, M, px, py, pz, alpha, phi):
            return True, alpha, phi
    return False, 0.0, 0.0


@njit(cache=True, error_model="numpy")
def _keep(mode, L, M, px, py, pz, yaw, pitch, nsamp, niter):
    """Level 4 keeping the yaw (KEEP_YAW) or the pitch (KEEP_PITCH), for both directions
    of l3: (found, change, alpha, phi) of the smallest change."""
    ivals = np.empty((2, 2 * MAX_RANGES, 2))
    arcs = np.empty((MAX_ARCS, 2))
    arcs2 = np.empty((MAX_ARCS, 2))
    res = np.full((2, 6), np.inf)  # per l3 direction: value, s, angle, -, bracket
    tgt = np.zeros((2, 4))  # per l3 direction: t1, t2, t3, the kept angle
    for si in range(2):
        if mode == KEEP_YAW:
            alpha = yaw + si * math.pi
            ni = base_intervals(L, M, px, py, alpha, ivals[si])
            if si == 0:
                tgt[si, 0], tgt[si, 1], tgt[si, 2] = pitch, -HALF_PI_INSIDE, HALF_PI_INSIDE
            else:
                tgt[si, 0] = math.pi - pitch
                tgt[si, 1] = math.pi - HALF_PI_INSIDE
                tgt[si, 2] = math.pi + HALF_PI_INSIDE
            tgt[si, 3] = alpha
        else:
            phi = pitch if si == 0 else math.pi - pitch
            ni = tip_intervals(L, M, pz, phi, ivals[si])
            tgt[si, 0] = yaw + si * math.pi
            tgt[si, 3] = phi
        if ni == 0:
            continue
        v, bs, ba, bb, bl, bh = _sample(mode, L, M, px, py, pz, tgt[si, 0], tgt[si, 1],
                                        tgt[si, 2], ivals[si], ni, nsamp, arcs, arcs2)
        res[si, 0], res[si, 1], res[si, 2], res[si, 3], res[si, 4], res[si, 5] = \
            v, bs, ba, bb, bl, bh
    for si in range(2):
        if res[si, 0] < np.inf:
            v, s, a, b = _golden(mode, L, M, px, py, pz, tgt[si, 0], tgt[si, 1], tgt[si, 2],
                                 res[si, 0], res[si, 1], res[si, 2], res[si, 3], res[si, 4],
                                 res[si, 5], niter, arcs, arcs2)
            res[si, 0], res[si, 1], res[si, 2], res[si, 3] = v, s, a, b
    order = (0, 1) if res[0, 0] <= res[1, 0] else (1, 0)
    for si in order:  # the better direction first; the other only if the first fails
        if res[si, 0] == np.inf:
            continue
        ok, al, ph = _settle(mode, L, M, px, py, pz, res[si, 1], tgt[si, 0], tgt[si, 1],
                             tgt[si, 2], tgt[si, 3], res[si, 2], res[si, 3], arcs, arcs2)
        if ok:
            return True, res[si, 0], al, ph
    return False, np.inf, 0.0, 0.0


@njit(cache=True, error_model="numpy")
def keep_yaw(L, M, px, py, pz, yaw, pitch, nsamp, niter):
    """Level 4 with the yaw kept: (found, pitch change, alpha, phi) of the smallest change."""
    return _keep(KEEP_YAW, L, M, px, py, pz, yaw, pitch, nsamp, niter)


@njit(cache=True, error_model="numpy")
def keep_pitch(L, M, px, py, pz, yaw, pitch, nsamp, niter):
    """Level 4 with the pitch kept: (found, yaw change, alpha, phi) of the smallest change."""
    return _keep(KEEP_PITCH, L, M, px, py, pz, yaw, pitch, nsamp, niter)


@njit(cache=True, error_model="numpy")
def feasible_s(L, px, py, pz, out):
    """Where J4 can be at all (a superset): within a1 + a2 of J1 after l3, and within
    a4 + a5 + a6 of the tip. Returns the number of intervals written to out (<= 2)."""
    r_tip2 = (L[4] + L[5] + L[6]) ** 2 - pz * pz
    if r_tip2 < 0.0:
        return 0
    se = math.sqrt(r_tip2)
    rf = math.hypot(px, py)
    r12 = L[1] + L[2]
    inner = max(0.0, rf - r12)
    outer = rf + r12
    n = 0
    pieces = ((L[3] - outer, L[3] - inner), (L[3] + inner, L[3] + outer))
    if inner == 0.0:
        pieces = ((L[3] - outer, L[3] + outer), (1.0, 0.0))
    for lo, hi in pieces:
        lo = max(lo, -se)
        hi = min(hi, se)
        if hi >= lo:
            out[n, 0] = lo
            out[n, 1] = hi
            n += 1
    return n


@njit(cache=True, error_model="numpy")
def nearest_direction(L, M, px, py, pz, dx, dy, dz, s_warm, has_warm, nsamp, niter):
    """Level 3: (found, angle, alpha, phi) of the reachable direction nearest d.

    With a warm start (J4's place s_warm in the previous answer) the bracket around it is
    refined as well, and its answer kept when it is better."""
    ivals = np.empty((4, 2))
    arcs = np.empty((MAX_ARCS, 2))
    arcs2 = np.empty((MAX_ARCS, 2))
    ni = feasible_s(L, px, py, pz, ivals)
    best, s, a, b = _minimise(NEAREST, L, M, px, py, pz, dx, dy, dz, ivals, ni, nsamp, niter,
                              arcs, arcs2)
    if has_warm:
        for i in range(ni):
            if ivals[i, 0] <= s_warm <= ivals[i, 1]:
                w = 0.02 * (ivals[i, 1] - ivals[i, 0])
                ivals[3, 0] = max(ivals[i, 0], s_warm - w)
                ivals[3, 1] = min(ivals[i, 1], s_warm + w)
                vw, sw, aw, bw = _minimise(NEAREST, L, M, px, py, pz, dx, dy, dz, ivals[3:],
                                           1, 3, niter // 2, arcs, arcs2)
                if vw < best:
                    best, s, a, b = vw, sw, aw, bw
    if best == np.inf:
        return False, np.inf, 0.0, 0.0
    ok, al, ph = _settle(NEAREST, L, M, px, py, pz, s, dx, dy, dz, 0.0, a, b, arcs, arcs2)
    if not ok:
        return False, np.inf, 0.0, 0.0
    c = math.cos(ph)
    ang = math.acos(min(1.0, max(-1.0, c * math.cos(al) * dx + c * math.sin(al) * dy
                                 + math.sin(ph) * dz)))
    return True, ang, al, ph
