"""An independent, slow reference for the IK tests: plain numpy, dense sampling of s.

It re-derives every configuration on a branch from the convention alone (two 2-link
IKs and the arm's FK) and checks limits and the paper's planar self-collision pairs with
a generic 3-D segment distance, so it shares no code with the kernel under test.
"""

from __future__ import annotations

import numpy as np

SELF_PAIRS = [(0, 2), (0, 3), (1, 3), (6, 4), (6, 3), (5, 3)]  # link indices l0..l6


def horizontal(p, d):
    if np.hypot(d[0], d[1]) > 1e-12:
        h = d[:2] / np.hypot(d[0], d[1])
    elif np.hypot(p[0], p[1]) > 1e-12:
        h = p[:2] / np.hypot(p[0], p[1])
    else:
        h = np.array([1.0, 0.0])
    return h


def _wrap(a):
    return (a + np.pi) % (2 * np.pi) - np.pi


def seg_dist(p1, q1, p2, q2):
    """Distance between 3-D segments [p1, q1] and [p2, q2] (Ericson, RTCD 5.1.9)."""
    d1, d2, r = q1 - p1, q2 - p2, p1 - p2
    a, e, f = d1 @ d1, d2 @ d2, d2 @ r
    c, b = d1 @ r, d1 @ d2
    denom = a * e - b * b
    s = np.clip((b * f - c * e) / denom, 0, 1) if denom > 1e-18 else 0.0
    t = (b * s + f) / e
    if t < 0:
        t, s = 0.0, np.clip(-c / a, 0, 1)
    elif t > 1:
        t, s = 1.0, np.clip((b - c) / a, 0, 1)
    return float(np.linalg.norm(p1 + d1 * s - (p2 + d2 * t)))


def planar_collision_free(arm, q, eps=1e-12):
    pts = arm.joint_points(q)
    return all(seg_dist(pts[i], pts[i + 1], pts[j], pts[j + 1]) > eps for i, j in SELF_PAIRS)


def q_on_branch(arm, p, d, l3_sign, base_elbow, tip_elbow, s):
    """Configuration of a branch at s, or None where the 2-link sub-IKs have no answer."""
    a = arm.lengths
    u2 = l3_sign * horizontal(p, d)
    u = np.array([u2[0], u2[1], 0.0])
    foot = np.array([p[0], p[1], 0.0])
    j4 = foot + s * u
    j3 = j4 - a[3] * u
    r2 = j3[0] ** 2 + j3[1] ** 2
    c2 = (r2 - a[1] ** 2 - a[2] ** 2) / (2 * a[1] * a[2])
    if abs(c2) > 1:
        return None
    q2 = base_elbow * np.arccos(c2)
    q1 = np.arctan2(j3[1], j3[0]) - np.arctan2(a[2] * np.sin(q2), a[1] + a[2] * np.cos(q2))
    psi = np.arctan2(u[1], u[0])
    q3 = psi - q1 - q2
    j6 = p - a[6] * d
    x, z = (j6 - j4) @ u, j6[2]
    c5 = (x * x + z * z - a[4] ** 2 - a[5] ** 2) / (2 * a[4] * a[5])
    if abs(c5) > 1:
        return None
    q5 = tip_elbow * np.arccos(c5)
    q4 = np.arctan2(z, x) - np.arctan2(a[5] * np.sin(q5), a[4] + a[5] * np.cos(q5))
    phi6 = np.arctan2(d[2], d @ u)
    q6 = phi6 - q4 - q5
    return _wrap(np.array([q1, q2, q3, q4, q5, q6]))


def valid(arm, q, p, d, tol=1e-9):
    if q is None or np.any(np.abs(q) > np.array(arm.limits)):
        return False
    P, D = arm.fk(q)
    if np.abs(P - p).max() > tol or np.abs(D - d).max() > tol:
        return False
    return planar_collision_free(arm, q)


BRANCHES = [(ls, be, te) for ls in (1, -1) for be in (1, -1) for te in (1, -1)]


def dense_valid(arm, p, d, n=4000):
    """{branch: (s grid, valid mask)} sampled over the whole possible span of s."""
    span = sum(arm.lengths)
    S = np.linspace(-span, span, n)
    return {br: (S, np.array([valid(arm, q_on_branch(arm, p, d, *br, s), p, d) for s in S]))
            for br in BRANCHES}
