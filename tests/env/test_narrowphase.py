"""The compiled narrow phase against the analytic references and against FCL (libccd).

For every primitive type, 100,000 random link-capsule/object pairs, about half of them within
a few millimetres of contact: the compiled distance must equal the analytic one of
``env.geometry`` and the collision answer must equal both the analytic one and FCL's
``collide``; only pairs within 1 um of contact may differ.
"""

import functools

import numpy as np
import pytest

from tentacle.env.geometry import (
    point_segment_distance,
    rotation_from_rpy,
    segment_box_distance,
    segment_cylinder_distance,
    segment_segment_distance,
)
from tentacle.env.narrowphase import BOX, CAPSULE, CYLINDER, SPHERE, object_distance_many

import fcl  # noqa: E402  (a required dependency: missing, the module fails, never skips)

N_PAIRS = 100_000
RADIUS_M = 0.008
CONTACT_BAND_M = 1e-6  # pairs this close to contact may be answered either way
KINDS = {"box": BOX, "sphere": SPHERE, "cylinder": CYLINDER, "capsule": CAPSULE}


@functools.lru_cache(maxsize=None)
def _pairs(kind: str, seed: int, n: int = N_PAIRS):
    """n link segments (object frame) and object parameters, about half within 4 mm of contact.

    Returns A, B (n, 3), P (n, 3) parameters, the analytic signed clearance (n,) of the
    link capsule (radius RADIUS_M), and world poses (R, t) to place them for FCL.
    """
    rng = np.random.default_rng(seed)
    M = 3 * n
    P = rng.uniform(0.002, 0.04, (M, 3))
    A = rng.uniform(-0.07, 0.07, (M, 3))
    B = A + rng.normal(size=(M, 3)) * 0.03
    # Near-contact pairs: slide the segment along a random direction towards a clearance
    # drawn in +-4 mm (the compiled distance only steers; the check uses the references).
    near = rng.uniform(size=M) < 0.8
    shift = rng.normal(size=(M, 3))
    shift /= np.linalg.norm(shift, axis=1, keepdims=True)
    target = rng.uniform(-0.004, 0.004, M)
    for _ in range(20):
        step = np.where(near, _compiled(kind, A, B, P) - RADIUS_M - target, 0.0)
        A = A - step[:, None] * shift
        B = B - step[:, None] * shift
    d = _compiled(kind, A, B, P) - RADIUS_M
    keep = np.flatnonzero(~near | (np.abs(d - target) < 0.002))[:n]
    assert len(keep) == n
    A, B, P = A[keep], B[keep], P[keep]
    ref = _analytic(kind, A, B, P) - RADIUS_M
    R = rotation_from_rpy(rng.uniform(-3, 3, (n, 3)))
    t = rng.uniform(-0.1, 0.1, (n, 3))
    return A, B, P, ref, R, t


def _analytic(kind, A, B, P):
    """Distance from segments A-B to the objects (object frames), numpy references."""
    if kind == "box":
        return segment_box_distance(A, B, P)
    if kind == "sphere":
        return np.maximum(point_segment_distance(np.zeros(3), A, B) - P[:, 0], 0.0)
    if kind == "cylinder":
        return segment_cylinder_distance(A, B, P[:, 0], 2 * P[:, 1])
    h = np.zeros_like(P)
    h[:, 2] = P[:, 1]
    return np.maximum(segment_segment_distance(A, B, -h, h) - P[:, 0], 0.0)


def _compiled(kind, A, B, P):
    out = np.empty(len(A))
    object_distance_many(np.full(len(A), KINDS[kind], np.int64), P, A, B, out)
    return out


@pytest.mark.parametrize("kind", list(KINDS))
def test_compiled_distance_equals_analytic(kind):
    A, B, P, ref, _, _ = _pairs(kind, seed=len(kind))
    d = _compiled(kind, A, B, P) - RADIUS_M
    assert np.mean(np.abs(ref) < 0.004) > 0.4  # many pairs are near contact
    assert 0.2 < np.mean(ref < 0) < 0.8  # and both answers occur
    # Exact methods: equal to far below the contact band (the references converge to 1e-13).
    err = np.abs(d - ref)
    assert err.max() < 1e-9, (err.max(), np.argmax(err))
    decided = np.abs(ref) > CONTACT_BAND_M
    assert np.array_equal((d <= 0)[decided], (ref <= 0)[decided])


@pytest.mark.parametrize("kind", list(KINDS))
def test_cutoff_gives_lower_bounds_above_it(kind):
    """With a cutoff the answer is exact up to it and a lower bound above it."""
    from tentacle.env.narrowphase import object_distance

    A, B, P, _, _, _ = _pairs(kind, seed=20 + len(kind), n=3000)
    exact = _compiled(kind, A, B, P)
    brk = np.empty(8)
    for cutoff in (0.0, 0.005, 0.02):
        got = np.array([object_distance(KINDS[kind], *P[n], A[n].copy(), B[n].copy(), cutoff,
                                        brk) for n in range(len(A))])
        low = exact <= cutoff
        assert np.allclose(got[low], exact[low], atol=1e-15, rtol=0)
        assert np.all(got[~low] > cutoff) and np.all(got[~low] <= exact[~low] + 1e-15)


def _fcl_geometry(kind, p):
    if kind == "box":
        return fcl.Box(*(2 * p))
    if kind == "sphere":
        return fcl.Sphere(p[0])
    if kind == "cylinder":
        return fcl.Cylinder(p[0], 2 * p[1])
    return fcl.Capsule(p[0], 2 * p[1])


def _capsule_frames(A, B):
    """Frames of capsules on the world segments A[n]-B[n] (axis z along the segment), for all
    n at once: rotations (N, 3, 3), centres (N, 3), lengths (N,). The per-pair numpy calls
    cost more than FCL itself."""
    L = np.linalg.norm(B - A, axis=1)
    z = (B - A) / L[:, None]
    x = np.cross(z, [1.0, 0, 0])
    near = np.linalg.norm(x, axis=1) < 1e-6
    x[near] = np.cross(z[near], [0, 1.0, 0])
    x /= np.linalg.norm(x, axis=1)[:, None]
    return np.stack([x, np.cross(z, x), z], axis=2), 0.5 * (A + B), L


@pytest.mark.parametrize("kind", list(KINDS))
def test_compiled_collision_agrees_with_fcl(kind):
    """The same 100,000 pairs, placed at random world poses, through FCL's libccd collide."""
    A, B, P, ref, R, t = _pairs(kind, seed=len(kind))
    d = _compiled(kind, A, B, P) - RADIUS_M
    Aw = np.einsum("nij,nj->ni", R, A) + t
    Bw = np.einsum("nij,nj->ni", R, B) + t
    request = fcl.CollisionRequest(gjk_solver_type=fcl.GJKSolverType.GST_LIBCCD)
    wrong = []
    long_enough = np.linalg.norm(B - A, axis=1) >= 1e-9  # FCL capsules need a length
    Rc, c, L = _capsule_frames(Aw[long_enough], Bw[long_enough])
    for m, n in enumerate(np.flatnonzero(long_enough)):
        obj = fcl.CollisionObject(_fcl_geometry(kind, P[n]), fcl.Transform(R[n], t[n]))
        capsule = fcl.CollisionObject(fcl.Capsule(RADIUS_M, L[m]), fcl.Transform(Rc[m], c[m]))
        hit = fcl.collide(capsule, obj, request, fcl.CollisionResult()) > 0
        if hit != (d[n] <= 0) and abs(ref[n]) > CONTACT_BAND_M:
            wrong.append((n, ref[n]))
    assert not wrong, f"{kind}: {len(wrong)} answers differ from FCL, e.g. {wrong[:5]}"


def test_batched_capsule_frames_match_one_by_one():
    rng = np.random.default_rng(3)
    A = rng.normal(size=(50, 3))
    B = A + rng.normal(size=(50, 3))
    B[0] = A[0] + [2.0, 0.0, 0.0]  # along x: the fallback axis
    R, c, L = _capsule_frames(A, B)
    for n in range(len(A)):
        z = (B[n] - A[n]) / np.linalg.norm(B[n] - A[n])
        assert np.allclose(R[n].T @ R[n], np.eye(3), atol=1e-12) and np.isclose(np.linalg.det(R[n]), 1.0)
        assert np.allclose(R[n][:, 2], z, atol=1e-12)
        assert np.allclose(c[n], 0.5 * (A[n] + B[n])) and np.isclose(L[n], np.linalg.norm(B[n] - A[n]))
