"""Exact fibres of the reachable directions at a fixed position (paper III-D), in numba.

At a fixed position a configuration is fixed by joint 4's place ``s`` on l3's line and two
angles: ``alpha``, the azimuth of l3 (``u = (cos alpha, sin alpha, 0)``), and ``phi``, the
angle of l6 in the tip plane (``d = cos(phi) u + sin(phi) z``). Problem B depends on
(alpha, s) only; problem E on (phi, s) only (in its plane J4 is at (s, 0) and the tip at
(0, pz)). The reachable directions are therefore the union over s of ``A(s) x Phi(s)``:
the valid l3 azimuths with J4 at s, and the valid tip angles with J4 at s.

With s fixed, turning alpha (or phi) moves the planar sub-problem of ``ik.planar`` rigidly
about a fixed centre (the target's foot F in problem B's frame, the tool tip in problem
E's), so validity changes only at closed-form events, the same constraints as III-A seen
from the other side: a point on a circle about the centre meets a circle (reach, the
middle-joint limit, the first-joint limits, the last-joint limits) or the fixed link's
line; link c's line passes through a joint; and the two contacts without a closed form
(III-A.7 and the free end of the fixed link touching link b), here degree-6 polynomials
in tan(angle / 2). ``rotation_arcs`` classifies the arcs between events by their midpoints
(III-B), as ``planar_ranges`` does for intervals of s: an arc is found however narrow.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from tentacle.ik.planar import TOL_POINT, _mul2, _mul42, sort_events, valid_both, wrap_angle
from tentacle.ik.poly import real_roots

MAX_ROT_EVENTS = 96
MAX_ARCS = 32
_TWO_PI = 2.0 * math.pi
_MERGE_RAD = 1e-12  # events closer than this are one (a possible single valid angle)
_TANGENT = 1e-10  # |cos| or |sin| this close to 1: a tangency, where one angle may be valid


@njit(cache=True, error_model="numpy")
def _push(ev, n, x, special):
    if n < ev.shape[1]:
        ev[0, n] = wrap_angle(x)
        ev[1, n] = special
        n += 1
    return n


@njit(cache=True, error_model="numpy")
def _on_circle(ev, n, cx, cy, rx, ry, zx, zy, radius):
    """Angles where ``C + R(angle) r`` lies on the circle of ``radius`` about Z."""
    ddx = cx - zx
    ddy = cy - zy
    dn = math.hypot(ddx, ddy)
    rho = math.hypot(rx, ry)
    if dn * rho < 1e-14:
        return n  # the point keeps its distance to Z: no event
    c = (radius * radius - dn * dn - rho * rho) / (2.0 * dn * rho)
    if c > 1.0 + 1e-12 or c < -1.0 - 1e-12:
        return n
    c = min(1.0, max(-1.0, c))
    sp = 1.0 if abs(c) > 1.0 - _TANGENT else 0.0
    a = math.acos(c)
    base = math.atan2(ddy, ddx) - math.atan2(ry, rx)
    n = _push(ev, n, base + a, sp)
    return _push(ev, n, base - a, sp)


@njit(cache=True, error_model="numpy")
def _on_fixed_link(ev, n, cx, cy, rx, ry, af):
    """Angles where ``C + R(angle) r`` crosses the fixed link (y = 0, -af <= x <= 0)."""
    rho = math.hypot(rx, ry)
    if rho < 1e-14:
        return n
    k = -cy / rho
    if k > 1.0 + 1e-12 or k < -1.0 - 1e-12:
        return n
    k = min(1.0, max(-1.0, k))
    sp = 1.0 if abs(k) > 1.0 - _TANGENT else 0.0
    b = math.atan2(ry, rx)
    a = math.asin(k)
    for x in (a - b, math.pi - a - b):
        xx = cx + rho * math.cos(x + b)
        if -af - 1e-9 <= xx <= 1e-9:
            n = _push(ev, n, x, sp)
    return n


@njit(cache=True, error_model="numpy")
def _line_through(ev, n, cx, cy, rx, ry, w0x, w0y, qx, qy):
    """Angles where link c's line (through ``C + R r`` along ``R w0``) passes through Q."""
    dqx = qx - cx
    dqy = qy - cy
    dq = math.hypot(dqx, dqy)
    if dq < 1e-14:
        return n  # Q is the centre: its distance to the line never changes
    k = (rx * w0y - ry * w0x) / dq
    if k > 1.0 + 1e-12 or k < -1.0 - 1e-12:
        return n
    k = min(1.0, max(-1.0, k))
    a = math.asin(k)
    shift = math.atan2(dqy, dqx) - math.atan2(w0y, w0x)
    n = _push(ev, n, a + shift, 0.0)
    return _push(ev, n, math.pi - a + shift, 0.0)


@njit(cache=True, error_model="numpy")
def _squared_roots(X, Y, Z, kappa, out):
    """Angles in [-pi, pi) where ``X^2 Y = kappa Z^2``; X, Y, Z are (3,) trigonometric
    linears ``a + b cos + c sin``. With t = tan(angle / 2) on each half circle this is a
    degree-6 polynomial on [-1, 1]."""
    coef = np.empty(7)
    zz = np.empty(7)
    tmp = np.empty(5)
    roots = np.empty(16)
    m = 0
    for flip in range(2):
        sg = 1.0 - 2.0 * flip  # the second half: angle = angle' + pi
        x2, x1, x0 = X[0] - sg * X[1], 2.0 * sg * X[2], X[0] + sg * X[1]
        y2, y1, y0 = Y[0] - sg * Y[1], 2.0 * sg * Y[2], Y[0] + sg * Y[1]
        z2, z1, z0 = Z[0] - sg * Z[1], 2.0 * sg * Z[2], Z[0] + sg * Z[1]
        _mul2(x2, x1, x0, x2, x1, x0, tmp)
        _mul42(tmp, y2, y1, y0, coef)
        _mul2(z2, z1, z0, z2, z1, z0, tmp)
        _mul42(tmp, 1.0, 0.0, 1.0, zz)
        for i in range(7):
            coef[i] -= kappa * zz[i]
        k = real_roots(coef, -1.0, 1.0, roots, 1e-10)
        for i in range(k):
            if m < out.shape[0]:
                out[m] = 2.0 * math.atan(roots[i]) + math.pi * flip
                m += 1
    return m


@njit(cache=True, error_model="numpy")
def _lin(a, b, c, out):
    out[0] = a
    out[1] = b
    out[2] = c


@njit(cache=True, error_model="numpy")
def rotation_events(af, la, lb, lc, ma, mb, mc, cx, cy, p0x, p0y, w0x, w0y, ev):
    """Sorted events of the rotation angle of ``ik.planar``'s problem, turned rigidly.

    At angle ``a`` the end of link b is ``P = C + R(a) (P0 - C)`` and link c points along
    ``R(a) w0``. ``ev`` is (2, MAX_ROT_EVENTS): angles in [-pi, pi) and a flag (1.0 where a
    single valid angle may stand alone). Returns the count.
    """
    n = 0
    rx = p0x - cx
    ry = p0y - cy
    g0 = math.atan2(w0y, w0x)
    # reach circle and the middle-joint limit circle about joint a
    n = _on_circle(ev, n, cx, cy, rx, ry, 0.0, 0.0, la + lb)
    rb2 = la * la + lb * lb + 2.0 * la * lb * math.cos(mb)
    n = _on_circle(ev, n, cx, cy, rx, ry, 0.0, 0.0, math.sqrt(max(rb2, 0.0)))
    # first joint at +-ma: P on a circle of radius lb about J_b
    ca = la * math.cos(ma)
    sa = la * math.sin(ma)
    n = _on_circle(ev, n, cx, cy, rx, ry, ca, sa, lb)
    n = _on_circle(ev, n, cx, cy, rx, ry, ca, -sa, lb)
    # last joint at +-mc: P - lb dir(gamma -+ mc), which turns rigidly too, at la from joint a
    for sgn in (-1.0, 1.0):
        beta = g0 + sgn * mc
        n = _on_circle(ev, n, cx, cy, rx - lb * math.cos(beta), ry - lb * math.sin(beta),
                       0.0, 0.0, la)
    # P (end of link b) or E (end of link c) on the fixed link
    ex = rx + lc * w0x
    ey = ry + lc * w0y
    n = _on_fixed_link(ev, n, cx, cy, rx, ry, af)
    n = _on_fixed_link(ev, n, cx, cy, ex, ey, af)
    # link c's line through joint a or through the free end A0
    n = _line_through(ev, n, cx, cy, rx, ry, w0x, w0y, 0.0, 0.0)
    n = _line_through(ev, n, cx, cy, rx, ry, w0x, w0y, -af, 0.0)
    X = np.empty(3)
    Y = np.empty(3)
    Z = np.empty(3)
    roots = np.empty(32)
    cc = cx * cx + cy * cy
    cp, xp = cx * rx + cy * ry, rx * cy - ry * cx  # C.p and cross(p, C)
    ce, xe = cx * ex + cy * ey, ex * cy - ey * cx
    pp = rx * rx + ry * ry
    # III-A.7, the end of link c touches link a: K |E| = 2 la E.P with K = la^2 - lb^2 + |P|^2
    _lin(la * la - lb * lb + cc + pp, 2.0 * cp, 2.0 * xp, X)
    _lin(cc + ex * ex + ey * ey, 2.0 * ce, 2.0 * xe, Y)
    _lin(cc + ex * rx + ey * ry, cp + ce, xp + xe, Z)
    # (only where E's circle about C comes within la of joint a)
    rho_e = math.sqrt(ex * ex + ey * ey)
    m = 0
    if abs(math.sqrt(cc) - rho_e) <= la + 1e-9:
        m = _squared_roots(X, Y, Z, 4.0 * la * la, roots)
    for i in range(m):
        c = math.cos(roots[i])
        s = math.sin(roots[i])
        exr = cx + ex * c - ey * s
        eyr = cy + ex * s + ey * c
        if exr * exr + eyr * eyr <= (la + 1e-9) ** 2:
            n = _push(ev, n, roots[i], 1.0)
    # the free end A0 = (-af, 0) touches link b:
    # 2 lb (P.A0 - |P|^2) = -(|P|^2 + lb^2 - la^2) |A0 - P|
    # (only where P's circle about C comes within lb of A0)
    if af < la + lb and abs(math.hypot(cx + af, cy) - math.sqrt(pp)) <= lb + 1e-9:
        a0p, a0x, a0c = -af * rx, af * ry, -af * cx  # A0.p, cross(p, A0), A0.C
        _lin(cc + pp + lb * lb - la * la, 2.0 * cp, 2.0 * xp, X)
        _lin(af * af - 2.0 * a0c + cc + pp, -2.0 * a0p + 2.0 * cp, -2.0 * a0x + 2.0 * xp, Y)
        _lin(a0c - cc - pp, a0p - 2.0 * cp, a0x - 2.0 * xp, Z)
        m = _squared_roots(X, Y, Z, 4.0 * lb * lb, roots)
        for i in range(m):
            c = math.cos(roots[i])
            s = math.sin(roots[i])
            px = cx + rx * c - ry * s
            py = cy + rx * s + ry * c
            if (px + af) ** 2 + py * py <= (lb + 1e-9) ** 2:
                n = _push(ev, n, roots[i], 1.0)
    return _sort_circle(ev, n)


@njit(cache=True, error_model="numpy")
def _sort_circle(ev, n):
    sort_events(ev, n)
    if n == 0:
        return 0
    m = 1
    for i in range(1, n):
        if ev[0, i] - ev[0, m - 1] > _MERGE_RAD:
            ev[0, m] = ev[0, i]
            ev[1, m] = ev[1, i]
            m += 1
        else:
            ev[1, m - 1] = 1.0
    if m > 1 and ev[0, 0] + _TWO_PI - ev[0, m - 1] <= _MERGE_RAD:
        ev[1, 0] = 1.0
        m -= 1
    return m


@njit(cache=True, error_model="numpy")
def _valid_rot(af, la, lb, lc, ma, mb, mc, cx, cy, rx, ry, w0x, w0y, g0, a, tol):
    c = math.cos(a)
    s = math.sin(a)
    px = cx + rx * c - ry * s
    py = cy + rx * s + ry * c
    wx = w0x * c - w0y * s
    wy = w0x * s + w0y * c
    v0, v1 = valid_both(af, la, lb, lc, ma, mb, mc, px, py, wx, wy, g0 + a, 0.0, tol)
    return v0 or v1


@njit(cache=True, error_model="numpy")
def rotation_arcs(af, la, lb, lc, ma, mb, mc, cx, cy, p0x, p0y, w0x, w0y, sense, arcs):
    """Arcs of rotation angle where the turned problem is valid (either elbow).

    ``sense`` -1 reports the negated angle. ``arcs`` (MAX_ARCS, 2) receives (lo, hi) with
    lo in [-pi, pi) and lo <= hi <= lo + 2 pi; a whole circle is (-pi, pi). Returns the
    count.
    """
    ev = np.empty((2, MAX_ROT_EVENTS))
    n = rotation_events(af, la, lb, lc, ma, mb, mc, cx, cy, p0x, p0y, w0x, w0y, ev)
    rx = p0x - cx
    ry = p0y - cy
    g0 = math.atan2(w0y, w0x)
    if n == 0:
        if _valid_rot(af, la, lb, lc, ma, mb, mc, cx, cy, rx, ry, w0x, w0y, g0, 0.0, 0.0):
            arcs[0, 0] = -math.pi
            arcs[0, 1] = math.pi
            return 1
        return 0
    gap = np.empty(n, dtype=np.bool_)
    n_valid = 0
    for i in range(n):
        hi = ev[0, i + 1] if i < n - 1 else ev[0, 0] + _TWO_PI
        gap[i] = _valid_rot(af, la, lb, lc, ma, mb, mc, cx, cy, rx, ry, w0x, w0y, g0,
                            0.5 * (ev[0, i] + hi), 0.0)
        n_valid += gap[i]
    if n_valid == n:
        arcs[0, 0] = -math.pi
        arcs[0, 1] = math.pi
        return 1
    j0 = 0  # start at an event whose left gap is invalid, so every run closes
    while gap[(j0 - 1) % n]:
        j0 += 1
    cnt = 0
    start = 0.0
    open_ = False
    for k in range(n):
        i = (j0 + k) % n
        x = ev[0, i] + (_TWO_PI if i < j0 else 0.0)
        left = gap[(i - 1) % n]
        right = gap[i]
        if left or right:
            pv = True
        elif ev[1, i] != 0.0:
            pv = _valid_rot(af, la, lb, lc, ma, mb, mc, cx, cy, rx, ry, w0x, w0y, g0, ev[0, i],
                            TOL_POINT)
        else:
            pv = False
        if pv and not open_:
            start = x
            open_ = True
        if open_ and not right:
            if cnt < arcs.shape[0]:
                lo, hi = (start, x) if sense > 0 else (-x, -start)
                w = wrap_angle(lo)
                arcs[cnt, 0] = w
                arcs[cnt, 1] = w + (hi - lo)
                cnt += 1
            open_ = False
    return cnt


@njit(cache=True, error_model="numpy")
def base_arcs(L, M, px, py, s, arcs):
    """A(s): the l3 azimuths alpha for which problem B is valid with J4 at F + s u(alpha)."""
    return rotation_arcs(L[0], L[1], L[2], L[3], M[0], M[1], M[2], px, py, px + s - L[3], py,
                         1.0, 0.0, 1.0, arcs)


@njit(cache=True, error_model="numpy")
def tip_arcs(L, M, pz, s, arcs):
    """Phi(s): the tip-plane angles phi of l6 for which problem E is valid with J4 at s.

    In problem E's frame (``kernel.tip_frame``) the tip is fixed at (-a6, 0) and J4 and
    l3 turn about it by -phi; at phi = 0 the frame's line point is F = (-a6, pz)."""
    return rotation_arcs(L[6], L[5], L[4], L[3], M[5], M[4], M[3], -L[6], 0.0, -L[6] - s, pz,
                         1.0, 0.0, -1.0, arcs)


@njit(cache=True, error_model="numpy")
def nearest_on_arcs(arcs, n, x, inset):
    """Nearest angle to x on the arcs (on the circle): (distance, angle). An end point is
    moved ``inset`` into its arc (at most half the arc). Distance inf when n == 0."""
    best = np.inf
    ba = x
    for i in range(n):
        lo = arcs[i, 0]
        w = arcs[i, 1] - lo
        if w >= _TWO_PI - 1e-15:
            return 0.0, x
        o = (x - lo) % _TWO_PI
        if o <= w:
            return 0.0, x
        e = min(inset, 0.5 * w)
        if _TWO_PI - o < best:
            best = _TWO_PI - o
            ba = lo + e
        if o - w < best:
            best = o - w
            ba = lo + w - e
    return best, ba


@njit(cache=True, error_model="numpy")
def nearest_on_arcs_within(arcs, n, x, lo_b, hi_b, inset):
    """Nearest angle to x (lo_b <= x <= hi_b) on the arcs cut to [lo_b, hi_b], on the line."""
    best = np.inf
    ba = x
    for i in range(n):
        w = arcs[i, 1] - arcs[i, 0]
        for k in range(-2, 3):
            a = max(arcs[i, 0] + k * _TWO_PI, lo_b)
            b = min(arcs[i, 0] + w + k * _TWO_PI, hi_b)
            if b < a:
                continue
            if a <= x <= b:
                return 0.0, x
            e = min(inset, 0.5 * (b - a))
            if x < a and a - x < best:
                best = a - x
                ba = a + e
            elif x > b and x - b < best:
                best = x - b
                ba = b - e
    return best, ba
