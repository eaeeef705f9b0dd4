"""The compiled checker's pieces: its FK, the displacement bound of conservative advancement,
no tunnelling between samples, the BVH, and scenes with meshes (FCL on those pairs)."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tentacle.env import Box, CollisionChecker, Mesh, NaiveChecker, Scene, Sphere
from tentacle.env import fastcheck as fc
from tentacle.env.bvh import build_hierarchy
from tentacle.env.geometry import transform_from_pose
from tentacle.env.links import SELF_PAIRS, link_transforms
from tentacle.ik import Arm

from tests.env.helpers import random_scene, random_states

ARM = Arm()
CHECKER = CollisionChecker(Scene("empty"), ARM)


def test_compiled_endpoints_equal_the_link_frames():
    rng = np.random.default_rng(0)
    T = transform_from_pose([0.1, -0.2, 0.3], [0.3, -0.2, 1.0])
    chk = CollisionChecker(Scene("s", base_position=(0.1, -0.2, 0.3), base_rpy=(0.3, -0.2, 1.0)),
                           ARM)
    Q = random_states(rng, ARM, 200)
    A_ref, B_ref = chk._capsule_endpoints(Q, T)
    A = np.empty((7, 3))
    B = np.empty((7, 3))
    for n, q in enumerate(Q):
        fc.endpoints(q, chk._arm_f, A, B)
        np.testing.assert_allclose(A, A_ref[n], atol=1e-12, rtol=0)
        np.testing.assert_allclose(B, B_ref[n], atol=1e-12, rtol=0)


def _bounds(dq) -> np.ndarray:
    out = np.empty(22)
    fc.element_bounds(np.asarray(dq, float), CHECKER._arm_f, out)
    return out


def _link_points(u, k):
    """Points of link k's capsule in its frame from unit-cube draws u (n, 4)."""
    x0, x1 = CHECKER.links.segments[k]
    r = CHECKER.links.radii[k]
    d = u[:, 1:] * 2 - 1
    d /= np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-12)
    return np.column_stack([x0 + u[:, 0] * (x1 - x0), np.zeros((len(u), 2))]) + r * d


def _apply(T, p):
    return p @ T[:3, :3].T + T[:3, 3]


floats = st.floats(-1.0, 1.0, allow_nan=False)


@settings(max_examples=300, deadline=None)
@given(q=st.lists(floats, min_size=6, max_size=6), dq=st.lists(floats, min_size=6, max_size=6),
       scale=st.floats(0.0, 1.0), seed=st.integers(0, 2**31))
def test_displacement_bound_is_never_below_the_true_displacement(q, dq, scale, seed):
    """Every point of every link (surface included) moves at most s * bound for q0 + s dq,
    in the world (links vs the scene) and relative to every self-pair partner."""
    rng = np.random.default_rng(seed)
    q0 = np.asarray(q) * ARM.limits_array
    dq = np.asarray(dq) * scale
    bound = _bounds(dq)
    s = np.concatenate([[1.0], rng.uniform(0, 1, 7)])
    T0 = link_transforms(ARM, q0)
    Ts = link_transforms(ARM, q0 + s[:, None] * dq)
    for k in range(7):
        p = _link_points(rng.uniform(size=(40, 4)), k)
        for m in range(len(s)):
            moved = np.linalg.norm(_apply(Ts[m, k], p) - _apply(T0[k], p), axis=1)
            assert moved.max() <= s[m] * bound[k] + 1e-12
    rho = fc.rho_table(ARM.lengths_array, CHECKER.links.segments, CHECKER.links.radii)
    back = fc.rho_back_table(ARM.lengths_array, CHECKER.links.segments, CHECKER.links.radii)
    for p_idx, (i, j) in enumerate(SELF_PAIRS):
        fwd_b = sum(abs(dq[m]) * rho[m, j] for m in range(i, j))
        back_b = sum(abs(dq[m]) * back[m, i] for m in range(i, j))
        assert bound[7 + p_idx] == pytest.approx(min(fwd_b, back_b), abs=1e-15)
        pj = _link_points(rng.uniform(size=(20, 4)), j)
        pi = _link_points(rng.uniform(size=(20, 4)), i)
        inv = np.linalg.inv
        for m in range(len(s)):
            j_in_i0 = _apply(inv(T0[i]) @ T0[j], pj)
            j_in_is = _apply(inv(Ts[m, i]) @ Ts[m, j], pj)
            assert np.linalg.norm(j_in_is - j_in_i0, axis=1).max() <= s[m] * fwd_b + 1e-12
            i_in_j0 = _apply(inv(T0[j]) @ T0[i], pi)
            i_in_js = _apply(inv(Ts[m, j]) @ Ts[m, i], pi)
            assert np.linalg.norm(i_in_js - i_in_j0, axis=1).max() <= s[m] * back_b + 1e-12


def _grazing_scene(kind: str):
    """An obstacle that link l6's capsule overlaps only between two 0.02 rad samples.

    Joint 1 turns by 0.02 rad; the tip moves ~7 mm sideways. The obstacle sits beyond the
    tip along l6 at the middle pose, 0.2 mm inside the capsule's end cap, so at both ends
    (3.5 mm to either side) it is clear of the cap.
    """
    q0 = np.array([-0.01, 0.3, -0.2, 0.4, -0.3, 0.2])
    q1 = q0 + np.array([0.02, 0, 0, 0, 0, 0])
    qm = 0.5 * (q0 + q1)
    A, B = CHECKER._capsule_endpoints(qm[None])
    tip, axis = B[0, 6], (B[0, 6] - A[0, 6]) / np.linalg.norm(B[0, 6] - A[0, 6])
    if kind == "sphere":
        obj = Sphere("grain", tip + axis * (0.008 + 0.001 - 0.0002), radius=0.001)
    else:  # a 0.5 mm plate seen edge-on: its face normal is the motion direction
        centre = tip + axis * (0.008 - 0.0002 + 0.01)
        obj = Box("plate", centre, size=(0.02, 0.02, 0.0005))
        z = np.cross(axis, [0.0, 0.0, 1.0])  # the tip moves about the base z axis
        R = np.column_stack([axis, np.cross(z / np.linalg.norm(z), axis),
                             z / np.linalg.norm(z)])
        from tentacle.env.geometry import rpy_from_rotation

        obj = Box("plate", tuple(centre), tuple(rpy_from_rotation(R)), size=(0.02, 0.02, 0.0005))
    return Scene("graze", objects=(obj,)), q0, q1


@pytest.mark.parametrize("kind", ["sphere", "plate"])
def test_no_tunnelling_between_samples(kind):
    scene, q0, q1 = _grazing_scene(kind)
    naive = NaiveChecker(scene, ARM)
    assert naive.is_valid(q0) and naive.is_valid(q1)
    assert naive.check_motion(q0, q1, 0.02) is None  # sampling at 0.02 rad misses it
    assert CollisionChecker(scene, ARM, backend="fcl").check_motion(q0, q1, 0.02) is None
    assert naive.check_motion(q0, q1, 0.0005) is not None  # it is there
    s = CollisionChecker(scene, ARM).check_motion(q0, q1, 0.02)
    assert s is not None and 0.0 < s < 0.5


def test_edge_whose_clearance_shrinks_below_the_floor_is_colliding():
    """A motion ending a hair's breadth from contact (both ends valid states) is not
    certified: the advancement's steps shrink towards the contact until the clearance at
    an evaluated state is below the floor. A motion ending at the floor itself is
    certified when the bound allows (it is free: the clearance stays positive)."""
    from tentacle.env.tolerances import CA_FLOOR_M

    q0 = np.zeros(6)
    tip = ARM.joint_points(q0)[7]
    chk = CollisionChecker(Scene("s", objects=(Sphere("b", tip + [0.0, 0.05, 0], radius=0.01),)),
                           ARM)

    def turned(a):
        return np.array([a, 0, 0, 0, 0, 0])

    assert chk.check_motion(q0, turned(0.05)) is None
    lo, hi = 0.0, float(np.arctan2(0.05, tip[0]))  # the tip turns towards the ball
    assert chk.clearance(turned(lo)) > CA_FLOOR_M and chk.clearance(turned(hi)) == 0.0
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if chk.clearance(turned(mid)) > 0.0 else (lo, mid)
    end = turned(lo)
    assert chk.is_valid(end) and 0.0 < chk.clearance(end) < 1e-9
    s = chk.check_motion(q0, end)
    assert s is not None and 0.9 < s < 1.0
    q_floor = 0.5 * (q0 + end)
    assert chk.clearance(q_floor) > CA_FLOOR_M and chk.check_motion(q0, q_floor) is None


def test_hierarchy_holds_every_object_once_and_bounds_its_children():
    rng = np.random.default_rng(3)
    for J in (0, 1, 2, 3, 17, 200):
        lo = rng.uniform(-1, 1, (J, 3))
        hi = lo + rng.uniform(0, 0.2, (J, 3))
        h = build_hierarchy(lo, hi)
        assert sorted(h.order.tolist()) == list(range(J))
        for k in range(len(h.node_f)):
            start, count, right = h.node_i[k]
            if count:
                idx = h.order[start:start + count]
                assert np.all(lo[idx] >= h.node_f[k, :3]) and np.all(hi[idx] <= h.node_f[k, 3:])
            elif J:
                for c in (k + 1, right):
                    assert np.all(h.node_f[c, :3] >= h.node_f[k, :3])
                    assert np.all(h.node_f[c, 3:] <= h.node_f[k, 3:])


@pytest.mark.parametrize("n_objects", [1, 10, 300])
def test_many_objects_agree_with_naive(n_objects):
    """The broad phase loses nothing however many objects there are."""
    scene = random_scene(np.random.default_rng(n_objects), n=n_objects)
    fast = CollisionChecker(scene, ARM)
    old = CollisionChecker(scene, ARM, backend="fcl")
    Q = random_states(np.random.default_rng(5), ARM, 600)
    a = fast.is_valid_many(Q)
    assert np.array_equal(a, old.is_valid_many(Q))
    assert np.array_equal(a, [fast.is_valid(q) for q in Q])
    if n_objects <= 10:
        assert np.array_equal(a, NaiveChecker(scene, ARM).is_valid_many(Q))


def test_scene_meshes_are_compiled_and_agree_with_naive():
    import trimesh  # a required dependency: missing, the test fails (never skips)

    base = random_scene(np.random.default_rng(4), n=12)
    ball = trimesh.creation.icosphere(subdivisions=3, radius=0.03)
    mesh = Mesh("part", (0.15, 0.05, 0.05), (0.3, 0.2, 0.1), file="part.stl",
                vertices=np.asarray(ball.vertices), faces=np.asarray(ball.faces))
    scene = base.replace(objects=base.objects + (mesh,))
    fast = CollisionChecker(scene, ARM)
    naive = NaiveChecker(scene, ARM)
    Q = random_states(np.random.default_rng(6), ARM, 400)
    assert np.array_equal(fast.is_valid_many(Q), naive.is_valid_many(Q))
    rng = np.random.default_rng(7)
    Q0 = random_states(rng, ARM, 30, 0.9)
    Q1 = Q0 + rng.normal(scale=0.3, size=Q0.shape)
    a = fast.check_motions(Q0, Q1, 0.02)
    b = naive.check_motions(Q0, Q1, 0.02)
    assert np.isnan(a).any() and (~np.isnan(a)).any()
    assert np.all(np.isnan(b[np.isnan(a)]))
    both = ~np.isnan(b)
    assert np.all(a[both] <= b[both] + 1e-12)
    assert fast.stats.fcl_calls == 0


def test_is_valid_many_with_a_base_pose_leaves_the_checker_alone():
    scene = random_scene(np.random.default_rng(8), n=30)
    chk = CollisionChecker(scene, ARM)
    Q = random_states(np.random.default_rng(9), ARM, 300)
    before = chk.is_valid_many(Q)
    T = transform_from_pose([0.05, 0.0, -0.02], [0.0, 0.2, 0.5])
    moved = chk.is_valid_many(Q, T_world_base=T)
    assert not np.array_equal(before, moved)
    assert np.array_equal(chk.is_valid_many(Q), before)
    assert np.array_equal([chk.is_valid(q) for q in Q], before)


@settings(max_examples=200, deadline=None)
@given(q=st.lists(floats, min_size=6, max_size=6), dq=st.lists(floats, min_size=6, max_size=6),
       scale=st.floats(0.01, 1.0), d=st.floats(1e-4, 0.05), seed=st.integers(0, 2**31))
def test_local_step_keeps_every_point_within_the_clearance(q, dq, scale, d, seed):
    """Over the step that conservative advancement takes for an element of clearance d,
    no point of the link (or of a self pair, relative to its partner) moves by d."""
    rng = np.random.default_rng(seed)
    q0 = np.asarray(q) * ARM.limits_array
    dq = np.asarray(dq) * scale
    bound = _bounds(dq)
    A = np.empty((7, 3))
    B = np.empty((7, 3))
    fc.endpoints(q0, CHECKER._arm_f, A, B)
    T0 = link_transforms(ARM, q0)
    inv = np.linalg.inv
    for e in range(22):
        t = fc.local_step(e, d, A, B, dq, CHECKER._arm_f, bound)
        assert not np.isfinite(t) or t * bound[e] >= d * (1 - 1e-12)  # never below d / G
        if not np.isfinite(t):
            continue
        sig = np.concatenate([[min(t, 50.0)], rng.uniform(0, 1, 4) * min(t, 50.0)])
        Ts = link_transforms(ARM, q0 + sig[:, None] * dq)
        if e < 7:
            p = _link_points(rng.uniform(size=(30, 4)), e)
            for m in range(len(sig)):
                moved = np.linalg.norm(_apply(Ts[m, e], p) - _apply(T0[e], p), axis=1)
                assert moved.max() < d * (1 + 1e-9)
        else:
            i, j = SELF_PAIRS[e - 7]
            pj = _link_points(rng.uniform(size=(15, 4)), j)
            pi = _link_points(rng.uniform(size=(15, 4)), i)
            for m in range(len(sig)):
                fwd = np.linalg.norm(_apply(inv(Ts[m, i]) @ Ts[m, j], pj)
                                     - _apply(inv(T0[i]) @ T0[j], pj), axis=1).max()
                back = np.linalg.norm(_apply(inv(Ts[m, j]) @ Ts[m, i], pi)
                                      - _apply(inv(T0[j]) @ T0[i], pi), axis=1).max()
                assert min(fwd, back) < d * (1 + 1e-9)


@pytest.mark.parametrize("precheck_rad", [0.0, 0.05, 0.2, 1.0])
def test_motion_is_valid_is_check_motion_is_none(precheck_rad):
    """The planner's valid-or-not check (end state, rejection samples, then certification)
    gives check_motion's verdict, whatever the spacing of its rejection samples."""
    scene = random_scene(np.random.default_rng(11), n=40)
    chk = CollisionChecker(scene, ARM, precheck_rad=precheck_rad)
    rng = np.random.default_rng(12)
    Q0 = random_states(rng, ARM, 400, 0.95)
    Q1 = np.concatenate([Q0[:200] + rng.normal(scale=0.3, size=(200, 6)),
                         Q0[200:] + rng.normal(scale=1.0, size=(200, 6))])
    want = np.isnan(chk.check_motions(Q0, Q1))
    assert want.any() and (~want).any()
    assert [chk.motion_is_valid(a, b) for a, b in zip(Q0, Q1)] == want.tolist()
    with pytest.raises(ValueError, match="finite"):
        chk.motion_is_valid(np.zeros(6), np.full(6, np.nan))
    old = CollisionChecker(scene, ARM, backend="fcl")
    assert [old.motion_is_valid(a, b, 0.01) for a, b in zip(Q0[:40], Q1[:40])] == \
        np.isnan(old.check_motions(Q0[:40], Q1[:40], 0.01)).tolist()


def test_rejection_samples_save_work_on_edges_colliding_inside():
    """An edge free at both ends and colliding in the middle is rejected by a sample,
    with fewer evaluations than certifying up to the contact takes."""
    # The straight arm (q = 0) lies along x: the sphere sits on it, away from either end.
    scene = Scene("ball", objects=[Sphere("ball", (0.2, 0.0, 0.0), radius=0.01)])
    q0 = np.array([0.9, 0.0, 0.0, 0.0, 0.0, 0.0])
    q1 = -q0
    counts = {}
    for pre in (0.0, 0.2):
        chk = CollisionChecker(scene, ARM, precheck_rad=pre)
        assert chk.is_valid(q0) and chk.is_valid(q1)
        chk.reset_stats()
        assert not chk.motion_is_valid(q0, q1)
        counts[pre] = chk.stats.states_checked
    assert counts[0.2] < counts[0.0]


@pytest.mark.parametrize("bad", [-0.1, float("nan"), float("inf"), "0.2", True])
def test_precheck_spacing_is_checked(bad):
    with pytest.raises(ValueError, match="precheck_rad"):
        CollisionChecker(Scene("empty"), ARM, precheck_rad=bad)


def test_kernel_pair_table_is_the_self_pairs():
    assert list(zip(fc.PAIR_I, fc.PAIR_J)) == [tuple(p) for p in SELF_PAIRS]
    assert len(SELF_PAIRS) == fc.N_PAIRS


@pytest.mark.parametrize("sync", [0.0, 0.5, 1.0])
def test_synchronised_advancement_never_frees_a_colliding_edge(sync):
    """Whatever share of a step lets an element be evaluated early, a free verdict is
    proven: every edge called free is free by the FCL backend sampled at 0.002 rad, and
    the verdicts differ from one element per state only near contact (the floor rule
    meets other states)."""
    scene = random_scene(np.random.default_rng(21), n=40)
    chk = CollisionChecker(scene, ARM, sync_fraction=sync)
    ref = CollisionChecker(scene, ARM, backend="fcl")
    rng = np.random.default_rng(22)
    Q0 = random_states(rng, ARM, 150, 0.95)
    Q1 = Q0 + rng.normal(scale=0.4, size=Q0.shape)
    free = np.isnan(chk.check_motions(Q0, Q1))
    assert free.any() and (~free).any()
    assert np.all(np.isnan(ref.check_motions(Q0[free], Q1[free], 0.002)))
    one = np.isnan(CollisionChecker(scene, ARM, sync_fraction=0.0).check_motions(Q0, Q1))
    for i in np.flatnonzero(free != one):
        assert chk.clearance(Q0[i]) > 0 and np.min([chk.clearance(q) for q in
               np.linspace(Q0[i], Q1[i], 200)]) < 1e-3


def test_synchronised_advancement_evaluates_fewer_states():
    scene = random_scene(np.random.default_rng(23), n=40)
    rng = np.random.default_rng(24)
    Q0 = random_states(rng, ARM, 100, 0.95)
    Q1 = Q0 + rng.normal(scale=0.3, size=Q0.shape)
    states = {}
    for sync in (0.0, 0.5):
        chk = CollisionChecker(scene, ARM, sync_fraction=sync)
        chk.reset_stats()
        chk.check_motions(Q0, Q1)
        states[sync] = chk.stats.states_checked
    assert states[0.5] < 0.7 * states[0.0]


@pytest.mark.parametrize("bad", [-0.1, 1.5, float("nan"), "0.5", True])
def test_sync_fraction_is_checked(bad):
    with pytest.raises(ValueError, match="sync_fraction"):
        CollisionChecker(Scene("empty"), ARM, sync_fraction=bad)
