"""Graceful degradation of the IK (paper III-D), defined precisely.

With yaw(d) = atan2(dy, dx) and pitch(d) = asin(dz) in the base frame (for a vertical d
the yaw is taken as the azimuth of the target, matching the tip plane used by the IK):

* level 4: the position is reached and one of yaw or pitch is kept exactly; the other
  is moved by the smallest amount that makes the pose reachable; of the two options
  the one with the smaller change (radians) wins.
* level 3: the position is reached; the direction is the reachable direction nearest
  the requested one.
* level 2: the position is not reachable: q = (q1, 0, 0, q4, 0, 0) with q1, q4 within
  limits minimising the distance from the tip to the target (closed form).

Two methods, chosen by ``method=``:

* ``"events"`` (default): ``ik.degrade_search`` over the exact fibres of ``ik.sweep``.
  Every edge of a reachable yaw or pitch interval is a closed-form boundary event, so no
  interval is missed however narrow; only J4's place along l3 is sampled and refined.
* ``"scan"`` (the previous search, kept to measure against): scans at ``SCAN_STEP_RAD``
  followed by bisection of the boundary to ``BOUNDARY_TOL_RAD``, so a reachable interval
  narrower than the scan step can be missed; level 3 refines coarse candidates by a
  pattern search along the reachable boundary.

Every degraded answer passes the exact level-5 test (``kernel.solve_pose``).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from tentacle.ik import degrade_search, kernel

SCAN_STEP_RAD = math.radians(0.5)
BOUNDARY_TOL_RAD = 1e-10
LEVEL3_GRID = (48, 24)  # yaw x pitch cells of the coarse level-3 search (7.5 degrees)
LEVEL3_FINAL_STEP_RAD = math.radians(0.05)
LEVEL3_WARM_STEP_RAD = math.radians(0.5)  # first probe radius around a warm start
SINGULAR_PROBE_RAD = 1e-7  # the yaw or pitch step of _singular_neighbour


@njit(cache=True, error_model="numpy")
def _dir(yaw, pitch):
    c = math.cos(pitch)
    return c * math.cos(yaw), c * math.sin(yaw), math.sin(pitch)


@njit(cache=True, error_model="numpy")
def reachable(L, M, px, py, pz, dx, dy, dz):
    """True when the pose has at least one solution range (the level-5 test)."""
    out = np.empty((kernel.MAX_SOLUTIONS, kernel.RANGE_FIELDS))
    qout = np.empty((kernel.MAX_SOLUTIONS, 6))
    return kernel.solve_pose(L, M, px, py, pz, dx, dy, dz, out, qout, True) != 0


@njit(cache=True, error_model="numpy")
def _reach_yp(L, M, px, py, pz, yaw, pitch):
    dx, dy, dz = _dir(yaw, pitch)
    return reachable(L, M, px, py, pz, dx, dy, dz)


@njit(cache=True, error_model="numpy")
def position_possible(L, px, py, pz):
    """A necessary condition for reaching p with any direction: J4 lies in the base
    plane within a1 + a2 + a3 of J1, and T within a4 + a5 + a6 of J4."""
    r_tip = L[4] + L[5] + L[6]
    if abs(pz) > r_tip:
        return False
    return math.hypot(px, py) <= L[1] + L[2] + L[3] + math.sqrt(r_tip * r_tip - pz * pz)


@njit(cache=True, error_model="numpy")
def _base_of_yaw(L, M, px, py, yaw):
    rbs = np.empty((2, 2, kernel.MAX_RANGES, 2))
    cbs = np.zeros((2, 2), dtype=np.int64)
    kernel.base_ranges_of_yaw(L, M, px, py, math.cos(yaw), math.sin(yaw), rbs, cbs)
    return rbs, cbs


@njit(cache=True, error_model="numpy")
def scan_keep_yaw(L, M, px, py, pz, yaw, pitch0, step, max_change):
    """Smallest |pitch - pitch0| <= max_change reachable with the yaw kept.

    Returns (found, pitch). The pitch stays a hair inside +-pi/2: exactly vertical,
    the direction would lose its yaw (and the IK would use the target's azimuth).
    Problem B depends on the yaw only, so it is solved once for the whole scan.
    """
    half = 0.5 * math.pi - 1e-9
    rbs, cbs = _base_of_yaw(L, M, px, py, yaw)
    if cbs.sum() == 0:
        return False, pitch0
    k = 1
    while k * step <= max_change + step:
        for sgn in (1.0, -1.0):
            prev = pitch0 + sgn * (k - 1) * step
            cand = pitch0 + sgn * k * step
            if cand > half:
                cand = half
            if cand < -half:
                cand = -half
            if abs(cand - pitch0) > max_change or cand == prev:
                continue
            dx, dy, dz = _dir(yaw, cand)
            if kernel.reachable_with_base(L, M, px, py, pz, dx, dy, dz, rbs, cbs):
                lo = prev  # unreachable side
                hi = cand
                while abs(hi - lo) > BOUNDARY_TOL_RAD:
                    mid = 0.5 * (lo + hi)
                    dx, dy, dz = _dir(yaw, mid)
                    if kernel.reachable_with_base(L, M, px, py, pz, dx, dy, dz, rbs, cbs):
                        hi = mid
                    else:
                        lo = mid
                return True, hi
        k += 1
    return False, pitch0


@njit(cache=True, error_model="numpy")
def scan_keep_pitch(L, M, px, py, pz, yaw0, pitch, step, max_change):
    """Smallest |yaw - yaw0| <= min(max_change, pi) reachable with the pitch kept."""
    limit = min(max_change, math.pi)
    k = 1
    while k * step <= limit + step:
        for sgn in (1.0, -1.0):
            ch = min(k * step, limit)
            prev_ch = (k - 1) * step
            if ch <= prev_ch:
                continue
            cand = yaw0 + sgn * ch
            if _reach_yp(L, M, px, py, pz, cand, pitch):
                lo = yaw0 + sgn * prev_ch
                hi = cand
                while abs(hi - lo) > BOUNDARY_TOL_RAD:
                    mid = 0.5 * (lo + hi)
                    if _reach_yp(L, M, px, py, pz, mid, pitch):
                        hi = mid
                    else:
                        lo = mid
                return True, hi
        k += 1
    return False, yaw0


@njit(cache=True, error_model="numpy")
def _slerp(a, b, t):
    """Point at fraction t along the great circle from unit a to unit b."""
    dot = a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
    dot = min(1.0, max(-1.0, dot))
    om = math.acos(dot)
    r = np.empty(3)
    if om < 1e-12:
        for i in range(3):
            r[i] = a[i]
        return r
    so = math.sin(om)
    wa = math.sin((1.0 - t) * om) / so
    wb = math.sin(t * om) / so
    for i in range(3):
        r[i] = wa * a[i] + wb * b[i]
    n = math.sqrt(r[0] * r[0] + r[1] * r[1] + r[2] * r[2])
    for i in range(3):
        r[i] /= n
    return r


@njit(cache=True, error_model="numpy")
def _bisect_arc(L, M, p, c, d, lo, hi, om, tol):
    """Largest reachable fraction in [lo, hi) of the arc c -> d (om rad long), to tol rad;
    the point at fraction lo must be reachable and the one at hi not."""
    while (hi - lo) * om > tol:
        mid = 0.5 * (lo + hi)
        r = _slerp(c, d, mid)
        if reachable(L, M, p[0], p[1], p[2], r[0], r[1], r[2]):
            lo = mid
        else:
            hi = mid
    return _slerp(c, d, lo)


@njit(cache=True, error_model="numpy")
def _toward(L, M, p, c, d, tol):
    """Reachable point nearest d on the arc from reachable c to d (bisection to tol rad)."""
    if reachable(L, M, p[0], p[1], p[2], d[0], d[1], d[2]):
        return d.copy()
    return _bisect_arc(L, M, p, c, d, 0.0, 1.0, _angle(c, d), tol)


@njit(cache=True, error_model="numpy")
def _slide(L, M, p, c, d, near_ang, tol):
    """Like _toward, but first bisects only the stretch of the arc down to ``near_ang``
    from d: a probe next to the current best rarely slides further, and the short
    bisection is what makes the pattern search cheap. When the point at ``near_ang`` is
    reachable too, the whole arc is bisected."""
    ang_c = _angle(c, d)
    if near_ang <= 0.0 or ang_c <= near_ang:
        return _toward(L, M, p, c, d, tol)
    f_near = (ang_c - near_ang) / ang_c
    r = _slerp(c, d, f_near)
    if reachable(L, M, p[0], p[1], p[2], r[0], r[1], r[2]):
        return _toward(L, M, p, r, d, tol)
    return _bisect_arc(L, M, p, c, d, 0.0, f_near, ang_c, tol)


@njit(cache=True, error_model="numpy")
def _angle(a, b):
    dot = a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
    return math.acos(min(1.0, max(-1.0, dot)))


@njit(cache=True, error_model="numpy")
def refine_direction(L, M, p, c, d, step0, final_step):
    """Pattern search for the reachable direction nearest d, from reachable c.

    Slide toward d (bisection), then probe 8 directions at ``step`` around the current
    point, slide from each reachable probe, keep any improvement, halve the step when
    none. Bisections are as fine as the step needs; the last one is to BOUNDARY_TOL_RAD.
    """
    best = _toward(L, M, p, c, d, 0.1 * step0)
    best_ang = _angle(best, d)
    step = step0
    while step > final_step and best_ang > 0.0:
        ax = np.array([0.0, 0.0, 1.0]) if abs(best[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
        t1 = np.cross(best, ax)
        t1 /= np.linalg.norm(t1)
        t2 = np.cross(best, t1)
        improved = False
        for k in range(8):
            a = 2.0 * math.pi * k / 8.0
            cand = best * math.cos(step) + (t1 * math.cos(a) + t2 * math.sin(a)) * math.sin(step)
            cand /= np.linalg.norm(cand)
            if not reachable(L, M, p[0], p[1], p[2], cand[0], cand[1], cand[2]):
                continue
            cand = _slide(L, M, p, cand, d, best_ang - 2.0 * step, 0.1 * step)
            ang = _angle(cand, d)
            if ang < best_ang - 1e-13:
                best = cand
                best_ang = ang
                improved = True
        if not improved:
            step *= 0.5
    return _toward(L, M, p, best, d, BOUNDARY_TOL_RAD)


@njit(cache=True, error_model="numpy")
def coarse_directions(L, M, p, nyaw, npitch):
    """Reachable directions on a yaw x pitch grid (cell centres); (k, 3)."""
    out = np.empty((nyaw * npitch, 3))
    k = 0
    for i in range(nyaw):
        yaw = -math.pi + (i + 0.5) * 2.0 * math.pi / nyaw
        rbs, cbs = _base_of_yaw(L, M, p[0], p[1], yaw)
        if cbs.sum() == 0:
            continue
        for j in range(npitch):
            pitch = -0.5 * math.pi + (j + 0.5) * math.pi / npitch
            dx, dy, dz = _dir(yaw, pitch)
            if kernel.reachable_with_base(L, M, p[0], p[1], p[2], dx, dy, dz, rbs, cbs):
                out[k, 0] = dx
                out[k, 1] = dy
                out[k, 2] = dz
                k += 1
    return out[:k]


def yaw_pitch(p: np.ndarray, d: np.ndarray) -> tuple[float, float]:
    """Yaw and pitch of a unit direction (yaw of a vertical d: the target's azimuth)."""
    pitch = math.asin(max(-1.0, min(1.0, float(d[2]))))
    if math.hypot(d[0], d[1]) > 1e-12:
        yaw = math.atan2(d[1], d[0])
    elif math.hypot(p[0], p[1]) > 1e-12:
        yaw = math.atan2(p[1], p[0])
    else:
        yaw = 0.0
    return yaw, pitch


def direction_from(yaw: float, pitch: float) -> np.ndarray:
    """Unit direction (3,) of a yaw and pitch."""
    return np.array(_dir(yaw, pitch))


METHODS = ("events", "scan")


def _check_method(method: str) -> None:
    if method not in METHODS:
        raise ValueError(f"method must be one of {METHODS}, got {method!r}")


def _direction_of(alpha: float, phi: float) -> np.ndarray:
    """Unit direction (3,) of l3 azimuth alpha and tip-plane angle phi (ik.sweep)."""
    c = math.cos(phi)
    return np.array([c * math.cos(alpha), c * math.sin(alpha), math.sin(phi)])


def level4(L, M, p, d, method: str = "events") -> np.ndarray | None:
    """The level-4 direction, or None when neither yaw nor pitch can be kept.

    L, M : (7,), (6,) normalised lengths and limits; p : (3,) normalised position;
    d : (3,) unit requested direction.
    """
    _check_method(method)
    if not position_possible(L, p[0], p[1], p[2]):
        return None
    yaw, pitch = yaw_pitch(p, d)
    if method == "scan":
        return _level4_scan(L, M, p, yaw, pitch)
    n, k = degrade_search.SAMPLES, degrade_search.REFINE
    ok_y, change_y, ay, fy = degrade_search.keep_yaw(L, M, p[0], p[1], p[2], yaw, pitch, n, k)
    ok_p, change_p, ap, fp = degrade_search.keep_pitch(L, M, p[0], p[1], p[2], yaw, pitch, n, k)
    if not (ok_y or ok_p) or min(change_y, change_p) > SINGULAR_PROBE_RAD:
        near = _singular_neighbour(L, M, p, yaw, pitch)
        if near is not None:
            return near
    if not (ok_y or ok_p):
        return None
    if ok_y != ok_p:
        # one event search found nothing: near degenerate poses it can miss what exists
        # (hypothesis found a request where the kept yaw reaches with a pitch change of
        # 0.019 rad while the search kept the pitch at a yaw change of 0.029), so the
        # other is verified by the scan, bounded by the change found (median 4 us)
        if ok_p:
            found, pitch_y = scan_keep_yaw(L, M, p[0], p[1], p[2], yaw, pitch, SCAN_STEP_RAD, change_p)
            if found and abs(pitch_y - pitch) < change_p:
                return direction_from(yaw, pitch_y)
        else:
            found, yaw_p = scan_keep_pitch(L, M, p[0], p[1], p[2], yaw, pitch, SCAN_STEP_RAD, change_y)
            if found and abs(math.remainder(yaw_p - yaw, 2.0 * math.pi)) < change_y:
                return direction_from(yaw_p, pitch)
    if change_y <= change_p:
        return _direction_of(ay, fy)
    return _direction_of(ap, fp)


def _singular_neighbour(L, M, p, yaw, pitch) -> np.ndarray | None:
    """A direction SINGULAR_PROBE_RAD from the request, keeping its yaw or its pitch, that
    reaches ``p`` exactly; None when there is none.

    The level-5 solver misses some requests on a measure-zero set of singular poses (for
    example a position with y = 0 exactly and a direction in its plane) although the
    directions around them are reachable; the event search, which samples J4's place,
    can then miss the sliver of reachable directions next to the request (found by the
    hypothesis test of tests/ik/test_degrade.py). Four level-5 tests settle it.
    """
    e = SINGULAR_PROBE_RAD
    for y, t in ((yaw, pitch + e), (yaw, pitch - e), (yaw + e, pitch), (yaw - e, pitch)):
        if _reach_yp(L, M, p[0], p[1], p[2], y, t):
            return direction_from(y, t)
    return None


def _level4_scan(L, M, p, yaw, pitch) -> np.ndarray | None:
    ok_y, pitch_y = scan_keep_yaw(L, M, p[0], p[1], p[2], yaw, pitch, SCAN_STEP_RAD, math.pi)
    change_y = abs(pitch_y - pitch) if ok_y else math.inf
    ok_p, yaw_p = scan_keep_pitch(L, M, p[0], p[1], p[2], yaw, pitch, SCAN_STEP_RAD,
                                  min(change_y, math.pi))
    change_p = abs(yaw_p - yaw) if ok_p else math.inf
    if not (ok_y or ok_p):
        return None
    if change_y <= change_p:
        return direction_from(yaw, pitch_y)
    return direction_from(yaw_p, pitch)


def level3(L, M, p, d, warm: np.ndarray | None = None, method: str = "events",
           s_warm: float | None = None) -> np.ndarray | None:
    """The reachable direction nearest d, or None when no direction reaches p.

    warm : (3,) the previous answer's direction (the scan's seed); s_warm : J4's place
    in the previous answer (normalised; the events method refines around it).
    """
    _check_method(method)
    if not position_possible(L, p[0], p[1], p[2]):
        return None
    if method == "events":
        ok, _, alpha, phi = degrade_search.nearest_direction(
            L, M, p[0], p[1], p[2], d[0], d[1], d[2], 0.0 if s_warm is None else s_warm,
            s_warm is not None, degrade_search.NEAREST_SAMPLES, degrade_search.REFINE)
        return _direction_of(alpha, phi) if ok else None
    return _level3_scan(L, M, p, d, warm)


def _level3_scan(L, M, p, d, warm) -> np.ndarray | None:
    candidates = []
    if warm is not None and reachable(L, M, p[0], p[1], p[2], warm[0], warm[1], warm[2]):
        candidates.append(np.asarray(warm, dtype=float))
    if not candidates:
        grid = coarse_directions(L, M, p, *LEVEL3_GRID)
        if grid.shape[0] == 0:
            return None
        # refine the few grid cells nearest d (distinct reachable regions compete)
        order = np.argsort(-(grid @ d))
        candidates = [grid[i] for i in order[:4]]
    step0 = 2.0 * math.pi / LEVEL3_GRID[0]
    if warm is not None and len(candidates) == 1:
        return refine_direction(L, M, p, candidates[0], d, LEVEL3_WARM_STEP_RAD,
                                LEVEL3_FINAL_STEP_RAD)
    if len(candidates) > 1:
        # a coarse slide toward d ranks the candidates; only the best is refined
        slid = [_toward(L, M, p, c, d, 0.05 * step0) for c in candidates]
        candidates = [min(slid, key=lambda v: float(_angle(v, d)))]
    return refine_direction(L, M, p, candidates[0], d, 0.5 * step0, LEVEL3_FINAL_STEP_RAD)


def level2(arm_lengths: np.ndarray, limits: np.ndarray, p: np.ndarray) -> np.ndarray:
    """Pointing configuration q = (q1, 0, 0, q4, 0, 0) with the tip nearest p (closed form).

    With q2 = q3 = q5 = q6 = 0 the tip is (R1 + R2 cos q4) u + R2 sin q4 z with
    R1 = a1 + a2 + a3, R2 = a4 + a5 + a6 and u at azimuth q1. For a fixed q4 the best
    q1 points u toward the target's azimuth (or away, when R1 + R2 cos q4 < 0), clipped
    to the limit; for a fixed q1 the squared distance is a sinusoid in q4, minimised by
    the unconstrained angle clipped to the limit. Both candidates are compared.
    """
    a = arm_lengths
    r1 = a[1] + a[2] + a[3]
    r2 = a[4] + a[5] + a[6]
    m1, m4 = limits[0], limits[3]
    az = math.atan2(p[1], p[0]) if math.hypot(p[0], p[1]) > 0.0 else 0.0

    def clip_circ(angle, m):
        angle = math.atan2(math.sin(angle), math.cos(angle))
        if abs(angle) <= m:
            return angle
        # nearest limit on the circle
        d_pos = abs(math.atan2(math.sin(angle - m), math.cos(angle - m)))
        d_neg = abs(math.atan2(math.sin(angle + m), math.cos(angle + m)))
        return m if d_pos <= d_neg else -m

    best_q, best_d = None, math.inf
    for q1 in {clip_circ(az, m1), clip_circ(az + math.pi, m1)}:
        u = np.array([math.cos(q1), math.sin(q1)])
        rho = float(u @ p[:2])
        q4 = clip_circ(math.atan2(p[2], rho - r1), m4)
        tip = np.array([(r1 + r2 * math.cos(q4)) * u[0], (r1 + r2 * math.cos(q4)) * u[1],
                        r2 * math.sin(q4)])
        dist = float(np.linalg.norm(tip - p))
        if dist < best_d:
            best_q, best_d = np.array([q1, 0.0, 0.0, q4, 0.0, 0.0]), dist
    return best_q
