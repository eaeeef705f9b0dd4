"""The 3-DoF planar sub-problem of the paper's IK (section III-A and III-B), in numba.

One function, applied twice (problem B: l0, l1, l2, l3 with m1, m2, m3; problem E:
l6, l5, l4, l3 with m6, m5, m4). It is posed in a canonical frame:

* the fixed link runs from ``A0 = (-af, 0)`` (its free end) to joint a at the origin;
* link a (length ``la``, angle ``ta``), link b (``lb``, relative angle ``tb``), then link c
  (``lc``, relative angle ``tc``) which must lie on the line ``P(t) = Lp + t w``, starting
  at ``P`` (the end of link b) and pointing along ``w``; ``ta + tb + tc = gamma = atan2(w)``.

For each elbow ``sigma = sign(tb)`` the valid ``t`` form a union of intervals. Validity
changes only at *events*: the closed-form boundaries of III-A (reach circle, the
``tb`` limit circle, ``ta = +-ma``, ``tc = +-mc``, link b / link c meeting the fixed link),
the ones the paper leaves out (the free end ``A0`` touching link b, ``L`` passing
through joint a or through ``A0``) and case 7 (the end of link c touching link a), which
has no closed form and is the real root of a degree-6 polynomial. Every gap between
consecutive events is classified by testing its midpoint (III-B); extra events only
split intervals that are merged again, so the event list may be a superset.

All lengths here are normalised by the caller (O(1) numbers), so tolerances are absolute.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from tentacle.ik.poly import real_roots

MAX_EVENTS = 64
MAX_RANGES = 32
TOL_POINT = 1e-9  # slack on limits/reach when testing an event point (zero-length ranges)
COLLISION_EPS = 1e-12  # segments closer than this (normalised length) collide
_TWO_PI = 2.0 * math.pi


@njit(cache=True, error_model="numpy")
def wrap_angle(a):
    """Wrap an angle to [-pi, pi)."""
    return a - _TWO_PI * math.floor((a + math.pi) / _TWO_PI)


@njit(cache=True, error_model="numpy")
def _pt_seg_d2(px, py, ax, ay, bx, by):
    vx = bx - ax
    vy = by - ay
    l2 = vx * vx + vy * vy
    if l2 <= 0.0:
        dx = px - ax
        dy = py - ay
        return dx * dx + dy * dy
    s = ((px - ax) * vx + (py - ay) * vy) / l2
    if s < 0.0:
        s = 0.0
    elif s > 1.0:
        s = 1.0
    dx = px - ax - s * vx
    dy = py - ay - s * vy
    return dx * dx + dy * dy


@njit(cache=True, error_model="numpy")
def segments_collide(p1x, p1y, p2x, p2y, q1x, q1y, q2x, q2y):
    """True when two closed 2-D segments intersect or come closer than COLLISION_EPS."""
    rx = p2x - p1x
    ry = p2y - p1y
    sx = q2x - q1x
    sy = q2y - q1y
    o1 = rx * (q1y - p1y) - ry * (q1x - p1x)
    o2 = rx * (q2y - p1y) - ry * (q2x - p1x)
    o3 = sx * (p1y - q1y) - sy * (p1x - q1x)
    o4 = sx * (p2y - q1y) - sy * (p2x - q1x)
    if ((o1 > 0.0 and o2 < 0.0) or (o1 < 0.0 and o2 > 0.0)) and (
        (o3 > 0.0 and o4 < 0.0) or (o3 < 0.0 and o4 > 0.0)
    ):
        return True
    e2 = COLLISION_EPS * COLLISION_EPS
    if _pt_seg_d2(p1x, p1y, q1x, q1y, q2x, q2y) < e2:
        return True
    if _pt_seg_d2(p2x, p2y, q1x, q1y, q2x, q2y) < e2:
        return True
    if _pt_seg_d2(q1x, q1y, p1x, p1y, p2x, p2y) < e2:
        return True
    if _pt_seg_d2(q2x, q2y, p1x, p1y, p2x, p2y) < e2:
        return True
    return False


@njit(cache=True, error_model="numpy")
def config(la, lb, px, py, gamma, sigma, tol):
    """Joint angles putting the end of link b at P with elbow sign sigma.

    Returns ``(ok, ta, tb, tc)``; ``ok`` is False when P is out of reach (beyond ``tol``).
    """
    r2 = px * px + py * py
    cb = (r2 - la * la - lb * lb) / (2.0 * la * lb)
    if cb > 1.0 + tol or cb < -1.0 - tol:
        return False, 0.0, 0.0, 0.0
    if cb > 1.0:
        cb = 1.0
    elif cb < -1.0:
        cb = -1.0
    tb = sigma * math.acos(cb)
    ta = wrap_angle(math.atan2(py, px) - math.atan2(lb * math.sin(tb), la + lb * math.cos(tb)))
    tc = wrap_angle(gamma - ta - tb)
    return True, ta, tb, tc


@njit(cache=True, error_model="numpy")
def valid_at(af, la, lb, lc, ma, mb, mc, lpx, lpy, wx, wy, gamma, t, sigma, tol):
    """Is the configuration at line parameter t with elbow sigma valid (limits, collisions)?"""
    px = lpx + t * wx
    py = lpy + t * wy
    ok, ta, tb, tc = config(la, lb, px, py, gamma, sigma, tol)
    if not ok:
        return False
    if abs(ta) > ma + tol or abs(tb) > mb + tol or abs(tc) > mc + tol:
        return False
    return not _collides(af, la, lc, ta, px, py, wx, wy)


@njit(cache=True, error_model="numpy")
def _collides(af, la, lc, ta, px, py, wx, wy):
    jbx = la * math.cos(ta)
    jby = la * math.sin(ta)
    ex = px + lc * wx
    ey = py + lc * wy
    return (
        segments_collide(jbx, jby, px, py, -af, 0.0, 0.0, 0.0)  # link b vs fixed link
        or segments_collide(px, py, ex, ey, -af, 0.0, 0.0, 0.0)  # link c vs fixed link
        or segments_collide(px, py, ex, ey, 0.0, 0.0, jbx, jby)  # link c vs link a
    )


@njit(cache=True, error_model="numpy")
def valid_both(af, la, lb, lc, ma, mb, mc, lpx, lpy, wx, wy, gamma, t, tol):
    """valid_at for both elbows at once (they share the reach and the tb limit)."""
    px = lpx + t * wx
    py = lpy + t * wy
    cb = (px * px + py * py - la * la - lb * lb) / (2.0 * la * lb)
    if cb > 1.0 + tol or cb < -1.0 - tol:
        return False, False
    if cb > 1.0:
        cb = 1.0
    elif cb < -1.0:
        cb = -1.0
    tb = math.acos(cb)
    if tb > mb + tol:
        return False, False
    phi = math.atan2(py, px)
    beta = math.atan2(lb * math.sin(tb), la + lb * math.cos(tb))
    res0 = False
    res1 = False
    for k in range(2):
        sigma = 1.0 - 2.0 * k
        ta = wrap_angle(phi - sigma * beta)
        if abs(ta) > ma + tol:
            continue
        tc = wrap_angle(gamma - ta - sigma * tb)
        if abs(tc) > mc + tol:
            continue
        if _collides(af, la, lc, ta, px, py, wx, wy):
            continue
        if k == 0:
            res0 = True
        else:
            res1 = True
    return res0, res1


@njit(cache=True, error_model="numpy")
def sort_events(ev, n):
    """Sort the first ``n`` columns of the event table ``ev`` (2, N) by ``ev[0]``, in place
    (insertion sort: n is small and nearly sorted)."""
    for i in range(1, n):
        x = ev[0, i]
        f = ev[1, i]
        j = i - 1
        while j >= 0 and ev[0, j] > x:
            ev[0, j + 1] = ev[0, j]
            ev[1, j + 1] = ev[1, j]
            j -= 1
        ev[0, j + 1] = x
        ev[1, j + 1] = f


@njit(cache=True, error_model="numpy")
def _add(ev, n, t, lo, hi, special=False):
    """Append event t if inside (lo, hi). ``special`` marks a tangency, where the
    configuration may be valid at that single point only (a zero-length range)."""
    if lo < t < hi and n < ev.shape[1]:
        ev[0, n] = t
        ev[1, n] = 1.0 if special else 0.0
        n += 1
    return n


@njit(cache=True, error_model="numpy")
def _line_circle(ev, n, lo, hi, lpx, lpy, wx, wy, cx, cy, radius):
    dx = lpx - cx
    dy = lpy - cy
    b = wx * dx + wy * dy
    c = dx * dx + dy * dy - radius * radius
    disc = b * b - c
    if disc > 0.0:
        s = math.sqrt(disc)
        tangent = disc < 1e-12
        n = _add(ev, n, -b - s, lo, hi, tangent)
        n = _add(ev, n, -b + s, lo, hi, tangent)
    elif disc > -1e-12:
        n = _add(ev, n, -b, lo, hi, True)  # tangency: a possible zero-length range
    return n


@njit(cache=True, error_model="numpy")
def _mul2(a0, a1, a2, b0, b1, b2, out):
    """out (5,) = (a0 x^2 + a1 x + a2)(b0 x^2 + b1 x + b2), highest power first."""
    out[0] = a0 * b0
    out[1] = a0 * b1 + a1 * b0
    out[2] = a0 * b2 + a1 * b1 + a2 * b0
    out[3] = a1 * b2 + a2 * b1
    out[4] = a2 * b2


@njit(cache=True, error_model="numpy")
def _mul42(a, b0, b1, b2, out):
    """out (7,) = a (5,) times a quadratic."""
    for i in range(7):
        out[i] = 0.0
    for i in range(5):
        out[i] += a[i] * b0
        out[i + 1] += a[i] * b1
        out[i + 2] += a[i] * b2


@njit(cache=True, error_model="numpy")
def collect_events(af, la, lb, lc, ma, mb, mc, lpx, lpy, wx, wy, gamma, wlo, whi, ev):
    """Sorted, de-duplicated boundary events of the line parameter t.

    ``ev`` is (2, MAX_EVENTS): row 0 the t values, row 1 a flag (1.0 for tangencies
    and coincident events, where a single valid point may stand alone). Returns ``n``;
    ``n == 0`` means L misses the reach circle. ``ev[0, 0]`` and ``ev[0, n-1]`` are the
    reach boundaries (III-A.1), cut to the window ``[wlo, whi]`` (the caller passes the
    part of L the other sub-problem can use at all); every other event lies strictly
    between them.
    """
    # 1) l1 and l2 collinear: the reach circle bounds everything.
    b = wx * lpx + wy * lpy
    c = lpx * lpx + lpy * lpy - (la + lb) * (la + lb)
    disc = b * b - c
    if disc < -1e-12:
        return 0
    if disc < 0.0:
        disc = 0.0
    sq = math.sqrt(disc)
    lo = -b - sq
    hi = -b + sq
    edge = 1.0 if disc < 1e-12 else 0.0
    if wlo > lo:
        lo = wlo
        edge = 1.0
    if whi < hi:
        hi = whi
        edge = 1.0
    if hi < lo:
        return 0
    ev[0, 0] = lo
    ev[1, 0] = edge
    n = 1
    if hi > lo:
        # 3) the tb limit circle. (The inner reach circle |la - lb| lies inside it,
        # since mb < pi, so it is never a boundary.)
        rb2 = la * la + lb * lb + 2.0 * la * lb * math.cos(mb)
        n = _line_circle(ev, n, lo, hi, lpx, lpy, wx, wy, 0.0, 0.0, math.sqrt(max(rb2, 0.0)))
        # 2) ta = +-ma: the end of link b is on a circle of radius lb about J_b.
        ca = la * math.cos(ma)
        sa = la * math.sin(ma)
        n = _line_circle(ev, n, lo, hi, lpx, lpy, wx, wy, ca, sa, lb)
        n = _line_circle(ev, n, lo, hi, lpx, lpy, wx, wy, ca, -sa, lb)
        # 4) tc = +-mc: link b's direction is gamma -+ mc, so P is on a circle of radius
        # la about lb * (cos, sin)(gamma -+ mc).
        for sgn in (-1.0, 1.0):
            beta = gamma + sgn * mc
            n = _line_circle(
                ev, n, lo, hi, lpx, lpy, wx, wy, lb * math.cos(beta), lb * math.sin(beta), la
            )
        # 5, 6) the end of link b (P) or of link c meets the fixed link where L crosses it.
        if abs(wy) > 1e-15:
            tx = -lpy / wy
            xx = lpx + tx * wx
            if -af - 1e-9 <= xx <= 1e-9:
                n = _add(ev, n, tx, lo, hi)
                n = _add(ev, n, tx - lc, lo, hi)
        # L through joint a or through the free end A0 (also the collinear case): link c
        # starts or stops covering that point (not in the paper).
        for qx in (0.0, -af):
            tp = (qx - lpx) * wx + (0.0 - lpy) * wy
            ox = lpx + tp * wx - qx
            oy = lpy + tp * wy
            if ox * ox + oy * oy < 1e-12:
                n = _add(ev, n, tp, lo, hi)
                n = _add(ev, n, tp - lc, lo, hi)
        coef = np.empty(7)
        tmp = np.empty(5)
        roots = np.empty(16)
        # 7) the end of link c touches link a (no closed form): with E = foot + tau w and
        # rho = |E|, the condition |E - lc w - la E / rho| = lb squares to a sextic in tau.
        t0 = -(lpx * wx + lpy * wy)
        fx = lpx + t0 * wx
        fy = lpy + t0 * wy
        d2 = fx * fx + fy * fy
        if d2 < la * la:
            half = math.sqrt(la * la - d2)
            k = d2 + la * la + lc * lc - lb * lb
            _mul2(1.0, -2.0 * lc, k, 1.0, -2.0 * lc, k, tmp)  # A(tau)^2
            _mul42(tmp, 1.0, 0.0, d2, coef)  # (tau^2 + d2) A^2
            _mul2(1.0, -lc, d2, 1.0, -lc, d2, tmp)  # (rho^2 - lc tau)^2
            for i in range(5):
                coef[i + 2] -= 4.0 * la * la * tmp[i]
            tlo = max(-half, lo + lc - t0)
            thi = min(half, hi + lc - t0)
            m = real_roots(coef, tlo, thi, roots, 1e-10)
            for i in range(m):
                n = _add(ev, n, roots[i] - lc + t0, lo, hi, True)
        # 8) the free end A0 of the fixed link touches link b (not in the paper):
        # J_b = P + lb (A0 - P) / |A0 - P| on the circle |J_b| = la squares to a sextic in t.
        ax = -af
        dw = (lpx - ax) * wx + lpy * wy
        dd = (lpx - ax) * (lpx - ax) + lpy * lpy
        disc2 = dw * dw - (dd - lb * lb)  # where |A0 - P| <= lb along L
        if disc2 > 0.0 and af < la + lb:
            pw = lpx * wx + lpy * wy
            pp = lpx * lpx + lpy * lpy
            # G = |P|^2 + lb^2 - la^2 ; H = P.A0 - |P|^2 ; G^2 |A0 - P|^2 = 4 lb^2 H^2
            g0, g1, g2 = 1.0, 2.0 * pw, pp + lb * lb - la * la
            h0, h1, h2 = -1.0, ax * wx - 2.0 * pw, ax * lpx - pp
            _mul2(g0, g1, g2, g0, g1, g2, tmp)
            _mul42(tmp, 1.0, 2.0 * dw, dd, coef)
            _mul2(h0, h1, h2, h0, h1, h2, tmp)
            for i in range(5):
                coef[i + 2] -= 4.0 * lb * lb * tmp[i]
            s2 = math.sqrt(disc2)
            m = real_roots(coef, max(lo, -dw - s2), min(hi, -dw + s2), roots, 1e-10)
            for i in range(m):
                n = _add(ev, n, roots[i], lo, hi, True)
        ev[0, n] = hi
        ev[1, n] = ev[1, 0]
        n += 1
    sort_events(ev, n)  # then merge events closer than 1e-13
    m = 1
    for i in range(1, n):
        if ev[0, i] - ev[0, m - 1] > 1e-13:
            ev[0, m] = ev[0, i]
            ev[1, m] = ev[1, i]
            m += 1
        else:
            ev[1, m - 1] = 1.0  # coincident boundaries can enclose a single valid point
    return m


@njit(cache=True, error_model="numpy")
def planar_ranges(af, la, lb, lc, ma, mb, mc, lpx, lpy, wx, wy, gamma, wlo, whi, out, counts):
    """Valid intervals of t within the window [wlo, whi], for both elbows.

    Parameters
    ----------
    out : (2, MAX_RANGES, 2) float
        ``out[k, i] = (t_lo, t_hi)``; k = 0 is elbow +1 (tb > 0), k = 1 elbow -1.
    counts : (2,) int
        Number of intervals per elbow.
    """
    ev = np.empty((2, MAX_EVENTS))
    n = collect_events(af, la, lb, lc, ma, mb, mc, lpx, lpy, wx, wy, gamma, wlo, whi, ev)
    counts[0] = 0
    counts[1] = 0
    if n == 0:
        return
    gap = np.zeros((2, MAX_EVENTS), dtype=np.bool_)
    for i in range(n - 1):
        v0, v1 = valid_both(af, la, lb, lc, ma, mb, mc, lpx, lpy, wx, wy, gamma,
                            0.5 * (ev[0, i] + ev[0, i + 1]), 0.0)
        gap[0, i] = v0
        gap[1, i] = v1
    for k in range(2):
        sigma = 1.0 - 2.0 * k
        cnt = 0
        start = -1
        for i in range(n):
            left = gap[k, i - 1] if i > 0 else False
            right = gap[k, i] if i < n - 1 else False
            if left or right:
                pv = True
            elif ev[1, i] != 0.0:
                pv = valid_at(af, la, lb, lc, ma, mb, mc, lpx, lpy, wx, wy, gamma,
                              ev[0, i], sigma, TOL_POINT)
            else:
                pv = False
            if pv:
                if start < 0:
                    start = i
                if not right:
                    if cnt < MAX_RANGES:
                        out[k, cnt, 0] = ev[0, start]
                        out[k, cnt, 1] = ev[0, i]
                        cnt += 1
                    start = -1
        counts[k] = cnt
