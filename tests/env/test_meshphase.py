"""The compiled mesh narrow phase (env.meshphase) against a slow reference, FCL and the checker.

Segment-triangle distances against a golden-section search over the segment of an analytic
point-triangle distance; segment-mesh distances against FCL's exact mesh-mesh distance on
the issue's five mesh types (benchmarks/mesh_audit.py runs 100,000 pairs per type); the
inside test against trimesh; and the checker: solids, surfaces, no tunnelling past a 1 mm
mesh sphere or a 0.5 mm plate's edge, mesh input errors.
"""

import functools
import logging
import math

import numpy as np
import pytest
import trimesh
from hypothesis import example, given, settings
from hypothesis import strategies as st

from tentacle.benchmarks.mesh_audit import (
    CONTACT_BAND_M,
    audit_meshes,
    compiled_distances,
    fcl_distances,
    random_pairs,
)
from tentacle.env import fastcheck as fc
from tentacle.env import meshphase as mp
from tentacle.env.collision import CollisionChecker, NaiveChecker
from tentacle.env.errors import SceneError
from tentacle.env.scene import Mesh, Scene
from tentacle.ik import Arm
from tests.env.helpers import random_states

ARM = Arm()
N_FCL_PAIRS = 1500  # per mesh type here; the audit runs 100,000


# ---------------------------------------------------------------------------------------
# Slow, obviously correct references
# ---------------------------------------------------------------------------------------


def _point_segment(P, a, b):
    d = b - a
    L = d @ d
    t = np.zeros(len(P)) if L == 0 else np.clip((P - a) @ d / L, 0.0, 1.0)
    return np.linalg.norm(P - (a + t[:, None] * d), axis=1)


def _point_triangle(P, tri):
    """Distances of points P (M, 3) to the triangle (3, 3): the plane's distance where the
    projection falls inside (barycentric coordinates >= 0), else the nearest edge."""
    a, b, c = tri
    edges = np.min([_point_segment(P, a, b), _point_segment(P, b, c), _point_segment(P, c, a)],
                   axis=0)
    n = np.cross(b - a, c - a)
    nn = np.linalg.norm(n)
    longest = max(np.linalg.norm(b - a), np.linalg.norm(c - b), np.linalg.norm(a - c))
    if nn <= 1e-9 * longest**2:
        return edges
    n = n / nn
    h = (P - a) @ n
    X = P - h[:, None] * n
    inside = np.ones(len(P), bool)
    for u, v in ((a, b), (b, c), (c, a)):
        inside &= np.cross(v - u, X - u) @ n >= 0.0
    return np.where(inside, np.abs(h), edges)


def _reference_seg_tri(a, b, tri):
    """min over s of the point-triangle distance of a + s (b - a): convex in s, so a dense
    grid then golden-section search on the best bracket finds it."""
    s = np.linspace(0.0, 1.0, 101)
    f = _point_triangle(a + s[:, None] * (b - a), tri)
    k = int(np.argmin(f))
    lo, hi = s[max(k - 1, 0)], s[min(k + 1, 100)]
    g = (math.sqrt(5) - 1) / 2
    for _ in range(60):
        x1 = hi - g * (hi - lo)
        x2 = lo + g * (hi - lo)
        f1, f2 = _point_triangle(a + np.array([[x1], [x2]]) * (b - a), tri)
        if f1 < f2:
            hi = x2
        else:
            lo = x1
    ends = _point_triangle(np.array([a, b, a + lo * (b - a)]), tri)
    return float(min(f.min(), ends.min()))


def _tri_f(tri):
    """The one-triangle record of ``tri`` (3, 3), unsplit."""
    from tentacle.env.tolerances import DEGENERATE_TRIANGLE_REL

    out = np.empty((1, 17))
    mp._triangle_records(np.asarray(tri, float).reshape(1, 9), np.zeros(1, np.int64),
                         DEGENERATE_TRIANGLE_REL, out)
    return out


def _compiled_seg_tri(a, b, tri):
    out = np.empty(1)
    mp.seg_tri_dist_many(np.asarray(a, float)[None], np.asarray(b, float)[None], _tri_f(tri),
                         out)
    return float(out[0])


coord = st.floats(-1.0, 1.0, allow_nan=False, width=64)
point = st.tuples(coord, coord, coord).map(np.array)


@settings(max_examples=150, deadline=None)
@given(a=point, b=point, v0=point, v1=point, v2=point)
@example(a=np.array([0.2, 0.2, 1.0]), b=np.array([0.2, 0.2, -1.0]),  # pierces the face
         v0=np.zeros(3), v1=np.array([1.0, 0, 0]), v2=np.array([0, 1.0, 0]))
@example(a=np.array([-1.0, 0.3, 0.5]), b=np.array([1.0, 0.3, 0.5]),  # parallel to it
         v0=np.zeros(3), v1=np.array([1.0, 0, 0]), v2=np.array([0, 1.0, 0]))
@example(a=np.array([0.1, 0.1, 0.0]), b=np.array([0.3, 0.2, 0.0]),  # in its plane, inside
         v0=np.zeros(3), v1=np.array([1.0, 0, 0]), v2=np.array([0, 1.0, 0]))
@example(a=np.array([0.5, 0.5, 0.5]), b=np.array([0.5, 0.5, 0.5]),  # a point segment
         v0=np.zeros(3), v1=np.array([1.0, 0, 0]), v2=np.array([0, 1.0, 0]))
@example(a=np.array([0.5, 1.0, 0.0]), b=np.array([0.5, -1.0, 0.2]),  # degenerate: a line
         v0=np.zeros(3), v1=np.array([1.0, 0, 0]), v2=np.array([2.0, 0, 0]))
@example(a=np.array([0.5, 1.0, 0.0]), b=np.array([0.5, -1.0, 0.2]),  # degenerate: a point
         v0=np.ones(3), v1=np.ones(3), v2=np.ones(3))
def test_segment_triangle_distance_equals_the_reference(a, b, v0, v1, v2):
    tri = np.array([v0, v1, v2])
    got = _compiled_seg_tri(a, b, tri)
    ref = _reference_seg_tri(a, b, tri)
    assert got >= 0.0
    assert abs(got - ref) <= 1e-9, (got, ref)


@functools.lru_cache(maxsize=None)
def _case(name):
    mesh = audit_meshes()[name]
    A, B = random_pairs(mesh, N_FCL_PAIRS, np.random.default_rng(len(name)))
    return mesh, A, B, compiled_distances(mesh, A, B)


@pytest.mark.parametrize("name", ["box", "icosphere", "cylinder48", "torus50k", "holed_block"])
def test_mesh_distance_agrees_with_fcl_and_never_overestimates(name):
    mesh, A, B, ours = _case(name)
    ref = fcl_distances(mesh, A, B)
    near = (ref > CONTACT_BAND_M) & (ref < 0.004)
    assert near.sum() > 0.2 * len(ref)  # the pairs do test the region near contact
    decided = ref > CONTACT_BAND_M
    assert np.max(np.abs(ours - ref)[decided]) <= 1e-9
    assert np.max(ours - ref) <= 1e-12  # never over-estimated, contact band included
    assert np.array_equal(ours[~decided] <= CONTACT_BAND_M, np.ones((~decided).sum(), bool))


def test_mesh_distance_with_a_limit_is_exact_below_it_and_a_lower_bound_above():
    mesh, A, B, exact = _case("torus50k")
    tri_f, nf, ni = mp.build_mesh_tree(mesh.vertices[mesh.faces])
    n = mp.MESH_STACK
    stack, gstack = np.empty(n, np.int64), np.empty(n)
    e = exact[:300]
    for limit in (0.0, 0.002, 0.01):
        got = np.array([mp.seg_mesh_dist(*A[k], *B[k], 0, tri_f, nf, ni, limit, 1.0, 0.0, stack,
                                         gstack, 0) for k in range(300)])
        low = e <= limit
        assert np.allclose(got[low], e[low], atol=1e-15, rtol=0)
        assert np.all(got[~low] > limit) and np.all(got[~low] <= e[~low] + 1e-15)
    # with slack: a lower bound whose excess over the offset (a link's radius) is within
    # the slack factor of the exact excess (what an advancement step uses)
    for slack in (1.25, 2.0):
        for off in (0.0, 0.004):
            got = np.array([mp.seg_mesh_dist(*A[k], *B[k], 0, tri_f, nf, ni, math.inf, slack,
                                             off, stack, gstack, 0) for k in range(300)])
            assert np.all(got <= e + 1e-15)
            out = e > off
            assert np.all((got - off)[out] * slack >= (e - off)[out] - 1e-15)
            assert np.array_equal(got == 0.0, e == 0.0)


def test_tree_holds_every_triangle_once_and_boxes_contain_their_children():
    mesh = audit_meshes()["holed_block"]
    tri = mesh.vertices[mesh.faces]
    tri_f, nf, ni = mp.build_mesh_tree(tri)
    key = lambda T: sorted(map(tuple, np.round(T.reshape(len(T), 9), 12)))  # noqa: E731
    assert key(tri_f[:, :9]) == key(tri)
    leaves = ni[:, 1] > 0
    assert ni[leaves, 1].sum() == len(tri) and np.all(ni[leaves, 1] <= mp.MESH_LEAF_SIZE)
    for k in np.flatnonzero(leaves):
        T = tri_f[ni[k, 0]:ni[k, 0] + ni[k, 1], :9].reshape(-1, 3)
        assert np.all(T >= nf[k, :3]) and np.all(T <= nf[k, 3:])
    for k in np.flatnonzero(~leaves):
        for child in (k + 1, ni[k, 2]):
            assert np.all(nf[child, :3] >= nf[k, :3]) and np.all(nf[child, 3:] <= nf[k, 3:])


@pytest.mark.parametrize("name", ["icosphere", "torus50k", "holed_block", "box"])
def test_inside_test_agrees_with_trimesh_off_the_surface(name):
    mesh, A, _, _ = _case(name)
    tri_f, nf, ni = mp.build_mesh_tree(mesh.vertices[mesh.faces])
    d = compiled_distances(mesh, A, A)
    P = A[d > 1e-6]
    got = np.empty(len(P), bool)
    mp.points_inside_many(P, 0, tri_f, nf, ni, got)
    want = mesh.contains(P)
    assert 0.05 < want.mean() < 0.95
    assert np.array_equal(got, want)


def test_closed_is_trimesh_watertight():
    cases = dict(audit_meshes())
    box = cases["box"]
    cases["open_box"] = trimesh.Trimesh(box.vertices, box.faces[2:])
    cases["doubled_face"] = trimesh.Trimesh(box.vertices, np.concatenate([box.faces,
                                                                          box.faces[:1]]))
    cases["two_boxes"] = trimesh.util.concatenate([box, box.copy().apply_translation([1, 0, 0])])
    for name, m in cases.items():
        assert mp.is_closed(m.faces) == m.is_watertight, name
    assert not mp.is_closed(cases["open_box"].faces)


def test_build_is_linear_enough_for_a_million_triangles():
    """Structure, not time (timings are benchmarks): a 1.3M-triangle sphere builds with
    shallow leaves and answers like a brute force over its triangles near one point."""
    big = trimesh.creation.icosphere(subdivisions=6, radius=0.05)  # 81,920 faces
    tri_f, nf, ni = mp.build_mesh_tree(big.vertices[big.faces])
    assert len(nf) < 2 * len(tri_f)
    a, b = np.array([[0.049, 0.0, 0.0]]), np.array([[0.06, 0.01, 0.0]])
    got = np.empty(1)
    mp.seg_mesh_dist_many(a, b, 0, tri_f, nf, ni, got)
    brute = np.empty(len(tri_f))
    mp.seg_tri_dist_many(np.repeat(a, len(tri_f), 0), np.repeat(b, len(tri_f), 0), tri_f, brute)
    assert got[0] == brute.min()


# ---------------------------------------------------------------------------------------
# The checker
# ---------------------------------------------------------------------------------------


def _mesh(name, tm, position=(0.0, 0.0, 0.0)):
    return Mesh(name, position, (0.0, 0.0, 0.0), file=f"{name}.stl",
                vertices=np.asarray(tm.vertices, float), faces=np.asarray(tm.faces))


def _ends(chk, q):
    A = np.empty((7, 3))
    B = np.empty((7, 3))
    fc.endpoints(np.asarray(q, float), chk._arm_f, A, B)
    return A, B


def test_a_link_inside_a_closed_mesh_collides_and_inside_an_open_one_does_not():
    empty = CollisionChecker(Scene("empty"), ARM)
    q = np.zeros(6)
    A, B = _ends(empty, q)
    centre = 0.5 * (A[0] + B[0])
    box = trimesh.creation.box(extents=(0.2, 0.2, 0.2))  # holds link l0, 8 mm from every face
    box.apply_translation(centre)
    assert box.contains(np.array([A[0], B[0]])).all()
    solid = CollisionChecker(Scene("s", objects=(_mesh("box", box),)), ARM)
    assert not solid.is_valid(q)
    assert not solid.is_valid_many(q[None])[0]
    assert solid.clearance(q) <= 0.0
    open_box = trimesh.Trimesh(box.vertices, box.faces[2:])  # one face removed: a surface
    assert not open_box.is_watertight
    surface = CollisionChecker(Scene("s", objects=(_mesh("open", open_box),)), ARM)
    naive = NaiveChecker(Scene("s", objects=(_mesh("open", open_box),)), ARM)
    assert surface.is_valid(q) == naive.is_valid(q)
    # an edge that starts inside the solid is not free either
    assert solid.check_motion(q, q + 0.01) == 0.0


def test_an_edge_into_a_closed_mesh_is_caught_where_it_enters():
    """The tip ends wholly inside a solid box (its surface 5 mm clear of the capsule): the
    end state collides, and the certified edge stops before the tip enters."""
    empty = CollisionChecker(Scene("empty"), ARM)
    q1 = np.array([0.3, 0.4, -0.3, 0.1, 0.3, 0.2])
    q0 = q1 - np.array([0.6, 0, 0, 0, 0, 0])
    A, B = _ends(empty, q1)
    u = (B[6] - A[6]) / np.linalg.norm(B[6] - A[6])
    v = np.cross(u, [0.0, 0.0, 1.0])
    v /= np.linalg.norm(v)
    T = np.eye(4)
    T[:3, :3] = np.stack([u, v, np.cross(u, v)], axis=1)
    T[:3, 3] = 0.5 * (A[6] + B[6])
    pad = 2 * (empty.links.radii[6] + 0.005)
    box = trimesh.creation.box(extents=(np.linalg.norm(B[6] - A[6]) + pad, pad, pad),
                               transform=T)
    chk = CollisionChecker(Scene("s", objects=(_mesh("box", box),)), ARM)
    assert chk.is_valid(q0) and not chk.is_valid(q1)
    assert chk.clearance(q1) <= 0.0
    s = chk.check_motion(q0, q1)
    assert s is not None and s < 1.0
    assert chk.is_valid(q0 + 0.999 * s * (q1 - q0))
    assert not chk.motion_is_valid(q0, q1)


def test_mesh_scene_takes_no_fcl_calls_and_matches_its_primitive_twin():
    """A box as a mesh and as a primitive: same states, certified edges on both."""
    from tentacle.env.scene import Box

    rng = np.random.default_rng(3)
    prim = Scene("p", objects=(Box("b", (0.15, 0.05, 0.02), (0.3, 0.2, 0.1),
                                   size=(0.06, 0.04, 0.03)),))
    tm = trimesh.creation.box(extents=(0.06, 0.04, 0.03),
                              transform=prim.objects[0].T_world_object)
    mesh = Scene("m", objects=(_mesh("b", tm),))
    a = CollisionChecker(prim, ARM)
    b = CollisionChecker(mesh, ARM)
    Q = random_states(rng, ARM, 500)
    assert np.array_equal(a.is_valid_many(Q), b.is_valid_many(Q))
    Q0 = Q[a.is_valid_many(Q)][:150]
    Q1 = Q0 + rng.normal(scale=0.15, size=Q0.shape)
    fa, fb = a.check_motions(Q0, Q1), b.check_motions(Q0, Q1)
    assert np.array_equal(np.isnan(fa), np.isnan(fb))
    assert b.stats.fcl_calls == 0
    assert [b.motion_is_valid(x, y) for x, y in zip(Q0, Q1)] == list(np.isnan(fb))


#: Five edges (middle state, joint step): the base joint's step is the largest.
EDGES = [
    ((0.0, 0.3, -0.4, 0.0, 0.3, 0.2), (0.3, 0, 0, 0, 0, 0)),
    ((0.0, 0.3, -0.4, 0.0, 0.3, 0.2), (0.22, 0, 0, 0, 0, 0)),
    ((0.2, 0.1, -0.1, 0.1, -0.2, 0.1), (0.3, 0.02, -0.03, 0.01, 0.02, 0.0)),
    ((-0.4, -0.2, 0.3, -0.2, 0.2, -0.1), (0.26, -0.02, 0.0, 0.03, 0.0, 0.01)),
    ((0.1, 0.0, 0.0, 0.4, 0.0, 0.0), (0.34, 0.0, 0.01, 0.0, -0.02, 0.0)),
]


def _clipped_edge(chk, mid, step, obstacle):
    """An edge q0 -> q1 (``mid`` -+ ``step`` / 2) and the world obstacle mesh that the tip
    capsule's end cap clips 0.2 mm deep half way between two 0.02 rad samples."""
    q0 = np.asarray(mid, float) - 0.5 * np.asarray(step, float)
    q1 = q0 + np.asarray(step, float)
    n = math.ceil(np.abs(q1 - q0).max() / 0.02)
    s_mid = (n // 2 + 0.5) / n  # between samples n // 2 and n // 2 + 1
    A0, B0 = _ends(chk, q0 + s_mid * (q1 - q0))
    A1, B1 = _ends(chk, q0 + (s_mid + 1e-4) * (q1 - q0))
    u = (B0[6] - A0[6]) / np.linalg.norm(B0[6] - A0[6])  # tip axis
    v = B1[6] - B0[6]
    v -= (v @ u) * u
    v /= np.linalg.norm(v)  # direction of motion across the axis
    R = np.stack([u, v, np.cross(u, v)], axis=1)
    r = chk.links.radii[6]
    if obstacle == "sphere":
        tm = trimesh.creation.icosphere(subdivisions=2, radius=0.0005)  # 1 mm across
        centre = B0[6] + u * (r + 0.0005 - 0.0002)
    else:  # a 0.5 mm plate across the motion whose edge faces the tip
        tm = trimesh.creation.box(extents=(0.04, 0.0005, 0.04))
        centre = B0[6] + u * (r - 0.0002 + 0.02)
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = centre
    tm.apply_transform(T)
    return q0, q1, s_mid, tm


@pytest.mark.parametrize("obstacle", ["sphere", "plate"])
@pytest.mark.parametrize("edge", range(len(EDGES)))
def test_no_tunnelling_past_small_mesh_obstacles(obstacle, edge):
    free = CollisionChecker(Scene("empty"), ARM)
    q0, q1, s_mid, tm = _clipped_edge(free, *EDGES[edge], obstacle)
    scene = Scene("tiny", objects=(_mesh(obstacle, tm),))
    chk = CollisionChecker(scene, ARM)
    sampled = CollisionChecker(scene, ARM, backend="fcl")
    assert free.check_motion(q0, q1) is None  # nothing else is in the way
    assert not chk.is_valid(q0 + s_mid * (q1 - q0))  # the clip is real ...
    assert sampled.check_motion(q0, q1, 0.02) is None  # ... and 0.02 rad samples miss it
    s = chk.check_motion(q0, q1, 0.02)
    assert s is not None and s <= s_mid
    assert not chk.motion_is_valid(q0, q1, 0.02)
    assert np.isfinite(chk.check_motions(q0[None], q1[None], 0.02)).all()


def test_an_edge_ending_an_ulp_outside_a_limit_is_not_free():
    chk = CollisionChecker(Scene("empty"), ARM)
    lim = ARM.limits_array
    found = 0
    for k in range(6):
        for q0k in (-lim[k], -0.5 * lim[k], 0.0, 0.37 * lim[k]):
            q0 = np.zeros(6)
            q0[k] = q0k
            q1 = np.zeros(6)
            q1[k] = np.nextafter(lim[k], np.inf)
            found += (lim[k] - q0k) / (q1[k] - q0k) == 1.0  # the division rounds to 1
            assert chk.check_motion(q0, q1) is not None
            assert not chk.motion_is_valid(q0, q1)
            assert np.isfinite(chk.check_motions(q0[None], q1[None])).all()
    assert found > 0  # the case that used to be free does occur


# ---------------------------------------------------------------------------------------
# Bad input
# ---------------------------------------------------------------------------------------


def test_bad_meshes_are_named_in_one_line(tmp_path, monkeypatch):
    V = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1.0]])
    F = np.array([[0, 1, 2], [0, 1, 3], [0, 2, 3], [1, 2, 3]])
    with pytest.raises(SceneError, match=r"^part\.stl: mesh has no triangles$"):
        mp.validate_mesh("part.stl", V, np.zeros((0, 3), int))
    bad = V.copy()
    bad[2, 1] = np.nan
    with pytest.raises(SceneError, match=r"^part\.stl: mesh has NaN"):
        mp.validate_mesh("part.stl", bad, F)
    monkeypatch.setattr(mp, "MAX_MESH_TRIANGLES", 3)
    with pytest.raises(SceneError, match=r"^part\.stl: mesh has 4 triangles, more than "
                                         r"MAX_MESH_TRIANGLES = 3"):
        mp.validate_mesh("part.stl", V, F)
    monkeypatch.undo()
    assert mp.MAX_MESH_TRIANGLES == 5_000_000
    with pytest.raises(SceneError, match="zero area"):
        mp.validate_mesh("part.stl", V, np.array([[0, 1, 1]]))


def test_a_checker_rejects_a_bad_mesh_built_in_code():
    V = np.array([[0, 0, 0], [1, 0, 0], [np.nan, 1, 0]])
    bad = Mesh("m", (0, 0, 0), (0, 0, 0), file="m.stl", vertices=V, faces=np.array([[0, 1, 2]]))
    with pytest.raises(SceneError, match=r"^m\.stl: mesh has NaN"):
        CollisionChecker(Scene("s", objects=(bad,)), ARM)


def test_degenerate_triangles_are_kept_as_edges_and_logged(caplog):
    V = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [2, 0, 0.0]])
    F = np.array([[0, 1, 2], [0, 1, 3]])  # the second is a line from 0 to 2
    with caplog.at_level(logging.WARNING, logger="tentacle.env.meshphase"):
        mp.validate_mesh("part.stl", V, F)
    assert "part.stl: 1 degenerate" in caplog.text and "kept" in caplog.text
    assert list(mp.degenerate_triangles(V, F)) == [False, True]
    tri_f, nf, ni = mp.build_mesh_tree(V[F])
    out = np.empty(1)
    # a segment crossing the degenerate triangle's line beyond the good triangle touches it
    mp.seg_mesh_dist_many(np.array([[1.5, -1, 0.0]]), np.array([[1.5, 1, 0.0]]), 0, tri_f, nf,
                          ni, out)
    assert out[0] == 0.0


def test_scene_load_reports_bad_mesh_files(tmp_path):
    (tmp_path / "nan.obj").write_text("v 0 0 0\nv 1 0 0\nv nan 1 0\nf 1 2 3\n")
    (tmp_path / "junk.ply").write_bytes(b"ply\ngarbage")
    for f, problem in (("nan.obj", "NaN"), ("junk.ply", "cannot read")):
        p = tmp_path / "scene.yaml"
        p.write_text(f"name: a\nobjects:\n  - {{name: m, type: mesh, file: {f}}}\n")
        with pytest.raises(SceneError) as info:
            Scene.load(p)
        msg = str(info.value)
        assert "\n" not in msg and f in msg and "'m'" in msg and problem in msg, msg
