"""The paper's planar self-collision model, for any configuration (batched numpy).

Links are segments; the pairs checked are (l0, l2), (l0, l3), (l1, l3) in the base
plane and (l6, l4), (l6, l3), (l5, l3) in the tip plane (paper III). The analytic IK
excludes these collisions by construction; this module checks configurations that come
from elsewhere (the numeric baseline, user input).
"""

from __future__ import annotations

import numpy as np

from tentacle.ik.arm import Arm

PLANAR_PAIRS = ((0, 2), (0, 3), (1, 3), (6, 4), (6, 3), (5, 3))
CONTACT_M = 1e-12


def segment_distances(P1, Q1, P2, Q2) -> np.ndarray:
    """Distances between 3-D segments [P1, Q1] and [P2, Q2], each (N, 3) -> (N,)."""
    d1, d2, r = Q1 - P1, Q2 - P2, P1 - P2
    a = np.einsum("ij,ij->i", d1, d1)
    e = np.einsum("ij,ij->i", d2, d2)
    f = np.einsum("ij,ij->i", d2, r)
    c = np.einsum("ij,ij->i", d1, r)
    b = np.einsum("ij,ij->i", d1, d2)
    denom = a * e - b * b
    with np.errstate(divide="ignore", invalid="ignore"):
        s = np.where(denom > 1e-30, np.clip((b * f - c * e) / denom, 0.0, 1.0), 0.0)
        t = (b * s + f) / e
        s = np.where(t < 0.0, np.clip(-c / a, 0.0, 1.0), np.where(t > 1.0, np.clip((b - c) / a, 0.0, 1.0), s))
    t = np.clip(t, 0.0, 1.0)
    return np.linalg.norm(P1 + d1 * s[:, None] - (P2 + d2 * t[:, None]), axis=1)


def planar_self_collision_free(arm: Arm, q) -> np.ndarray | bool:
    """True where no planar link pair of the paper's model touches."""
    Q = np.asarray(q, dtype=float)
    single = Q.ndim == 1
    pts = arm.joint_points(np.atleast_2d(Q))
    ok = np.ones(pts.shape[0], dtype=bool)
    for i, j in PLANAR_PAIRS:
        ok &= segment_distances(pts[:, i], pts[:, i + 1], pts[:, j], pts[:, j + 1]) > CONTACT_M
    return bool(ok[0]) if single else ok
