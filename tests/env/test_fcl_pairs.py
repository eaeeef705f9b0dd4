"""Every primitive pair the checker meets, against analytic distances, with the chosen settings."""

import numpy as np
import pytest

from tentacle.env import Box, Capsule, Cylinder, Mesh, Scene, Sphere
from tentacle.env.collision import CollisionChecker, _fcl_object_geometry
from tentacle.env.geometry import (
    point_segment_distance,
    rotation_from_rpy,
    segment_box_distance,
    segment_cylinder_distance,
    segment_segment_distance,
)
from tentacle.env.links import capsule_geometry

import fcl
import trimesh

N_CASES = 250
BAND_M = 0.004  # cases are drawn with the true distance mostly within +-4 mm of contact


def _capsule_object(a, b, r):
    z = (b - a) / np.linalg.norm(b - a)
    x = np.cross(z, [1.0, 0, 0])
    if np.linalg.norm(x) < 1e-6:
        x = np.cross(z, [0, 1.0, 0])
    x /= np.linalg.norm(x)
    R = np.stack([x, np.cross(z, x), z], axis=1)
    return fcl.CollisionObject(fcl.Capsule(r, np.linalg.norm(b - a)), fcl.Transform(R, 0.5 * (a + b)))


def _cases(kind, seed, n=N_CASES):
    """(link segment a, b, radius, scene object, analytic signed distance) near contact."""
    rng = np.random.default_rng(seed)
    M = 6 * n
    A = rng.uniform(-0.06, 0.06, (M, 3))
    B = A + rng.normal(size=(M, 3)) * 0.04
    r = 0.008
    RPY = rng.uniform(-3, 3, (M, 3))
    R = rotation_from_rpy(RPY)
    t = rng.uniform(-0.02, 0.02, (M, 3))
    Al = np.einsum("mji,mj->mi", R, A - t)
    Bl = np.einsum("mji,mj->mi", R, B - t)
    H = rng.uniform(0.005, 0.04, (M, 3))
    if kind in ("box", "mesh"):
        ref = segment_box_distance(Al, Bl, H) - r
    elif kind == "sphere":
        ref = point_segment_distance(t, A, B) - r - H[:, 0]
    elif kind == "cylinder":
        ref = segment_cylinder_distance(Al, Bl, H[:, 0], 2 * H[:, 1]) - r
    else:
        hh = np.zeros((M, 3))
        hh[:, 2] = H[:, 1]
        ref = segment_segment_distance(Al, Bl, -hh, hh) - r - H[:, 0]
    # Mostly near contact, some far; never exactly touching (either answer is right there).
    keep = ((np.abs(ref) <= BAND_M) | (rng.uniform(size=M) < 0.2)) & (np.abs(ref) > 1e-7)
    out = []
    for m in np.flatnonzero(keep)[:n]:
        h, rpy, c = H[m], RPY[m], t[m]
        if kind == "box":
            obj = Box("o", c, rpy, size=tuple(2 * h))
        elif kind == "mesh":
            mesh = trimesh.creation.box(extents=2 * h)
            obj = Mesh("o", c, rpy, file="box.stl", vertices=mesh.vertices, faces=mesh.faces)
        elif kind == "sphere":
            obj = Sphere("o", c, radius=h[0])
        elif kind == "cylinder":
            obj = Cylinder("o", c, rpy, radius=h[0], length=2 * h[1])
        else:
            obj = Capsule("o", c, rpy, radius=h[0], length=2 * h[1])
        out.append((A[m], B[m], r, obj, float(ref[m])))
    assert len(out) == n
    return out


@pytest.mark.parametrize("kind", ["box", "sphere", "cylinder", "capsule", "mesh"])
def test_libccd_collide_agrees_with_analytic(kind):
    request = fcl.CollisionRequest(gjk_solver_type=fcl.GJKSolverType.GST_LIBCCD)
    wrong = []
    for a, b, r, obj, ref in _cases(kind, seed=len(kind)):
        T = obj.T_world_object
        o = fcl.CollisionObject(_fcl_object_geometry(obj), fcl.Transform(T[:3, :3], T[:3, 3]))
        hit = fcl.collide(_capsule_object(a, b, r), o, request, fcl.CollisionResult()) > 0
        if hit != (ref < 0):
            wrong.append(ref)
    assert not wrong, f"{kind}: {len(wrong)} wrong answers, signed distances {wrong[:5]}"


@pytest.mark.parametrize("kind", ["box", "sphere", "cylinder", "capsule", "mesh"])
def test_checker_clearance_agrees_with_analytic(kind):
    """The checker's clearance of a single-link-like configuration equals the analytic one."""
    from tentacle.ik import Arm

    arm = Arm()
    geom = capsule_geometry(arm)
    rng = np.random.default_rng(7)
    for a, b, r, obj, ref in _cases(kind, seed=11, n=12):
        # Put the object relative to link l6 of a random valid configuration instead of
        # building a custom link: compare against the analytic distance to l6's capsule.
        q = rng.uniform(-0.5, 0.5, 6)
        chk = CollisionChecker(Scene("s", objects=(obj,)), arm)
        A, B = chk._capsule_endpoints(q[None])
        T = obj.T_world_object
        R, t = T[:3, :3], T[:3, 3]
        al, bl = (A[0] - t) @ R, (B[0] - t) @ R
        if kind in ("box", "mesh"):
            d = segment_box_distance(al, bl, 0.5 * np.asarray(obj.local_bounds()[1]) * 2) - geom.radii
        elif kind == "sphere":
            d = point_segment_distance(np.zeros(3), al, bl) - geom.radii - obj.radius
        elif kind == "cylinder":
            d = segment_cylinder_distance(al, bl, obj.radius, obj.length) - geom.radii
        else:
            hh = np.array([0, 0, 0.5 * obj.length])
            d = segment_segment_distance(al, bl, -hh, hh) - geom.radii - obj.radius
        I = [p[0] for p in chk._pairs]
        J = [p[1] for p in chk._pairs]
        dself = segment_segment_distance(A[0][I], B[0][I], A[0][J], B[0][J]) - 2 * 0.008
        expect = max(min(d.min(), dself.min()), 0.0)
        tol = 5e-5 if kind == "mesh" else 1e-9  # FCL's capsule-triangle distance is GJK
        assert chk.clearance(q) == pytest.approx(expect, abs=tol)
