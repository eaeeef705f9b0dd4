"""The checker front and its back-ends (compiled, fcl, naive), and the clearance margin."""

import numpy as np
import pytest
import trimesh
from hypothesis import given, settings, strategies as st

from tentacle.env import CollisionChecker, Mesh, NaiveChecker, Scene, Sphere, path_clearance
from tentacle.env.checker_backend import CheckerBackend
from tentacle.env.tolerances import CLEARANCE_TOL_M
from tentacle.ik import Arm

from tests.env.helpers import free_path, random_scene, random_states

ARM = Arm()
MARGIN_M = 0.002


@pytest.fixture(scope="module")
def scene():
    return random_scene(np.random.default_rng(21), n=30)


@pytest.fixture(scope="module")
def margin_checkers(scene):
    return {b: CollisionChecker(scene, ARM, backend=b, clearance_m=MARGIN_M)
            for b in ("compiled", "fcl", "naive")}


@pytest.fixture(scope="module")
def mesh_scene(scene):
    """The random scene with a few of its objects replaced by meshes of the same shape."""
    objs = list(scene.objects)
    for i in (0, 1, 4):
        o = objs[i]
        c, h = o.local_bounds()
        box = trimesh.creation.box(extents=2 * np.asarray(h))
        box.apply_translation(c)
        objs[i] = Mesh(o.name, o.position, o.rpy, vertices=box.vertices, faces=box.faces)
    return scene.replace(objects=tuple(objs))


def test_every_backend_implements_the_protocol(scene):
    for b in ("compiled", "fcl", "naive"):
        chk = CollisionChecker(scene, ARM, backend=b)
        assert isinstance(chk._backend, CheckerBackend) and chk.backend == b
    assert isinstance(NaiveChecker(scene, ARM), CollisionChecker)
    assert NaiveChecker(scene, ARM).backend == "naive"


def test_certified_says_which_edges_are_proven(scene, mesh_scene, carved_dir):
    assert CollisionChecker(scene, ARM).certified
    assert CollisionChecker(scene, ARM, clearance_m=0.003).certified
    assert not CollisionChecker(scene, ARM, backend="fcl").certified
    assert not NaiveChecker(scene, ARM).certified
    assert not CollisionChecker(mesh_scene, ARM, backend="fcl").certified
    assert CollisionChecker(mesh_scene, ARM).certified  # scene meshes are certified (h1-mesh)
    # carved links are certified on their capsule covers (tests/env/test_cover.py)
    assert CollisionChecker(scene, ARM, model="carved", link_meshes=carved_dir).certified
    assert not CollisionChecker(scene, ARM, model="carved", link_meshes=carved_dir,
                                backend="fcl").certified


def test_backends_agree_with_a_margin(margin_checkers):
    rng = np.random.default_rng(0)
    Q = random_states(rng, ARM, 600)
    answers = {b: c.is_valid_many(Q) for b, c in margin_checkers.items()}
    assert 0.1 < answers["naive"].mean() < 0.9
    for b in ("compiled", "fcl"):
        assert np.array_equal(answers[b], answers["naive"]), (b, np.flatnonzero(answers[b] != answers["naive"]))
    lim = ARM.limits_array
    Q0 = rng.uniform(-lim, lim, (40, 6)) * 0.9
    Q1 = Q0 + rng.normal(scale=0.3, size=Q0.shape)
    a = margin_checkers["fcl"].check_motions(Q0, Q1, 0.02)
    b = margin_checkers["naive"].check_motions(Q0, Q1, 0.02)
    assert np.isnan(a).any() and (~np.isnan(a)).any()
    assert np.array_equal(a, b, equal_nan=True)


def test_single_and_batched_calls_agree(margin_checkers):
    rng = np.random.default_rng(1)
    Q0 = random_states(rng, ARM, 30, 0.9)
    Q1 = Q0 + rng.normal(scale=0.3, size=Q0.shape)
    for chk in margin_checkers.values():
        s = chk.check_motions(Q0, Q1, 0.02)
        for m in range(len(Q0)):
            one = chk.check_motion(Q0[m], Q1[m], 0.02)
            assert (one is None) == bool(np.isnan(s[m])) and (one is None or one == s[m])
            assert chk.motion_is_valid(Q0[m], Q1[m], 0.02) == (one is None)
        assert [chk.is_valid(q) for q in Q0] == list(chk.is_valid_many(Q0))


def test_a_valid_state_keeps_the_margin(scene, margin_checkers):
    """Valid with the margin => clearance >= margin; clearance > 2 margin => valid (the
    links keep twice the margin from each other)."""
    exact = CollisionChecker(scene, ARM)
    rng = np.random.default_rng(2)
    Q = random_states(rng, ARM, 400, 0.95)
    valid = margin_checkers["compiled"].is_valid_many(Q)
    c = np.array([exact.clearance(q) for q in Q])
    assert np.all(c[valid] >= MARGIN_M - 1e-12)
    assert np.all(valid[c > 2 * MARGIN_M + 1e-12])
    # the margin matters: some exactly-valid states are refused for it
    assert np.any(exact.is_valid_many(Q) & ~valid)
    # clearance is of the true shapes, whatever the margin
    for q in Q[valid][:10]:
        assert margin_checkers["compiled"].clearance(q) == pytest.approx(exact.clearance(q), abs=1e-12)
        assert margin_checkers["naive"].clearance(q) == pytest.approx(exact.clearance(q), abs=1e-12)


@settings(max_examples=25, deadline=None)
@given(gap=st.floats(0.0002, 0.006), margin=st.floats(0.0, 0.005))
def test_margin_against_one_sphere(gap, margin):
    """A sphere ``gap`` from the tip at q = 0: valid exactly when gap > margin."""
    tip = ARM.joint_points(np.zeros(6))[7]
    r = 0.01
    centre = tip + np.array([0.0, 0.0, 0.008 + r + gap])  # above the tip's capsule
    scene = Scene("s", objects=(Sphere("b", centre, radius=r),))
    for b in ("compiled", "fcl", "naive"):
        chk = CollisionChecker(scene, ARM, backend=b, clearance_m=margin)
        if abs(gap - margin) > 1e-7:
            assert chk.is_valid(np.zeros(6)) == (gap > margin), b
        assert chk.clearance(np.zeros(6)) == pytest.approx(gap, abs=1e-7)


def test_certified_edges_keep_the_margin(scene, margin_checkers):
    """Free edges of the compiled checker are densely free for the naive one with the same
    margin, and their certified least clearance is at least the margin."""
    fast, naive = margin_checkers["compiled"], margin_checkers["naive"]
    exact = CollisionChecker(scene, ARM)
    rng = np.random.default_rng(3)
    Q0 = random_states(rng, ARM, 120, 0.9)
    Q0 = Q0[fast.is_valid_many(Q0)][:40]
    Q1 = Q0 + rng.normal(scale=0.25, size=Q0.shape)
    s = fast.check_motions(Q0, Q1, 0.02)
    free = np.isnan(s)
    assert free.any() and (~free).any()
    assert np.all(np.isnan(naive.check_motions(Q0[free], Q1[free], 0.004)))
    for q0, q1 in zip(Q0[free][:8], Q1[free][:8]):
        assert path_clearance(np.stack([q0, q1]), exact) >= MARGIN_M - 1e-12


def test_mesh_scene_agrees_with_naive_with_a_margin(mesh_scene):
    fast = CollisionChecker(mesh_scene, ARM, clearance_m=MARGIN_M)
    naive = NaiveChecker(mesh_scene, ARM, clearance_m=MARGIN_M)
    Q = random_states(np.random.default_rng(4), ARM, 300)
    assert np.array_equal(fast.is_valid_many(Q), naive.is_valid_many(Q))
    q = Q[fast.is_valid_many(Q)][0]
    assert fast.clearance(q) == pytest.approx(naive.clearance(q), abs=5e-5)  # FCL mesh distance


def test_carved_with_a_margin_agrees_with_naive(scene, carved_dir):
    fast = CollisionChecker(scene, ARM, model="carved", link_meshes=carved_dir, clearance_m=MARGIN_M,
                            backend="fcl")
    covers = CollisionChecker(scene, ARM, model="carved", link_meshes=carved_dir,
                              clearance_m=MARGIN_M)
    naive = NaiveChecker(scene, ARM, model="carved", link_meshes=carved_dir, clearance_m=MARGIN_M)
    exact = CollisionChecker(scene, ARM, model="carved", link_meshes=carved_dir)
    Q = random_states(np.random.default_rng(5), ARM, 150)
    v = fast.is_valid_many(Q)
    assert np.array_equal(v, naive.is_valid_many(Q))
    # the thickened covers keep the margin too: never valid where the exact meshes do not
    assert not np.any(covers.is_valid_many(Q) & ~v)
    for q in Q[covers.is_valid_many(Q)][:5]:
        assert exact.clearance(q) >= MARGIN_M - 5e-5
    assert np.any(exact.is_valid_many(Q) & ~v)
    for q in Q[v][:5]:
        assert exact.clearance(q) >= MARGIN_M - 5e-5  # FCL's mesh distance (GJK)


@pytest.mark.parametrize("bad", [np.nan, -1e-3, 0.0501, np.inf, True, "1"])
def test_bad_margin_is_refused(scene, bad):
    with pytest.raises(ValueError, match="clearance_m"):
        CollisionChecker(scene, ARM, clearance_m=bad)


def test_path_clearance_is_a_tight_lower_bound(scene):
    """Below every densely sampled clearance, and within the tolerance plus the sampling
    gap of the least of them."""
    from tentacle.env import fastcheck as fc

    exact = CollisionChecker(scene, ARM)
    path = free_path(exact, ARM, np.random.default_rng(6))
    lb = path_clearance(path, exact)
    arm_f = fc.pack_arm(ARM.lengths_array, ARM.limits_array, exact.links.segments,
                        exact.links.radii, scene.T_world_base, 0.0, 0)
    dense_min, gap = np.inf, 0.0
    bounds = np.empty(22)
    for a, b in zip(path[:-1], path[1:]):
        s = np.linspace(0.0, 1.0, 2001)
        d = [exact.clearance(a + t * (b - a)) for t in s]
        dense_min = min(dense_min, min(d))
        fc.element_bounds(b - a, arm_f, bounds)
        gap = max(gap, bounds.max() * (s[1] - s[0]) / 2)
    assert 0.0 < lb <= dense_min + 1e-12
    assert lb >= dense_min - CLEARANCE_TOL_M - gap
    assert path_clearance(path[:1], exact) == pytest.approx(exact.clearance(path[0]))


def test_path_clearance_of_a_touching_path_is_zero(scene):
    exact = CollisionChecker(scene, ARM)
    Q = random_states(np.random.default_rng(7), ARM, 100)
    bad = Q[~exact.is_valid_many(Q) & exact.within_limits(Q)][0]
    assert path_clearance(np.stack([bad, bad + 0.1]), exact) == 0.0
    with pytest.raises(ValueError):
        path_clearance(np.zeros((0, 6)), exact)
    with pytest.raises(ValueError):
        path_clearance(np.full((2, 6), np.nan), exact)


def test_ompl_is_given_motion_is_valid_explicitly():
    from tentacle.planner import ompl_setup as om

    asked = []

    def motion_is_valid(q0, q1, res):
        asked.append((q0.copy(), q1.copy(), res))
        return False

    problem = om.joint_problem(ARM.limits_array, lambda q: True, lambda a, b, r: None, 0.02,
                               motion_is_valid=motion_is_valid)
    assert not problem.si.checkMotion(problem.state(np.zeros(6)), problem.state(np.full(6, 0.1)))
    assert len(asked) == 1 and asked[0][2] == 0.02
    np.testing.assert_array_equal(asked[0][1], np.full(6, 0.1))


@pytest.mark.parametrize("backend", ["compiled", "fcl", "naive"])
def test_every_backend_refuses_the_same_bad_input(scene, backend):
    chk = CollisionChecker(scene, ARM, backend=backend)
    q = np.zeros(6)
    for bad in (0.0, -0.01, np.nan, np.inf, "0.01", True):
        for call in (chk.check_motion, chk.motion_is_valid):
            with pytest.raises(ValueError, match="resolution"):
                call(q, q + 0.1, bad)
        with pytest.raises(ValueError, match="resolution"):
            chk.check_motions(q[None], q[None] + 0.1, bad)
    nan = np.full(6, np.nan)
    for call in (chk.check_motion, chk.motion_is_valid):
        with pytest.raises(ValueError, match="finite"):
            call(q, nan)
        with pytest.raises(ValueError, match=r"shape \(6,\)"):
            call(q, np.zeros(5))
    with pytest.raises(ValueError, match="finite"):
        chk.is_valid(nan)
    with pytest.raises(ValueError, match="finite"):
        chk.clearance(nan)
    before = chk.stats
    chk.is_valid(q)
    chk.motion_is_valid(q, q + 0.05, 0.02)
    after = chk.stats
    assert after.states_checked > before.states_checked
    assert after.motions_checked == before.motions_checked + 1


def test_clearance_many_is_clearance_of_each_row(scene, mesh_scene):
    Q = random_states(np.random.default_rng(8), ARM, 40, 0.9)
    for chk in (CollisionChecker(scene, ARM, clearance_m=0.001), CollisionChecker(mesh_scene, ARM),
                NaiveChecker(scene, ARM)):
        many = chk.clearance_many(Q)
        assert many.shape == (40,) and np.any(many == 0.0) and np.any(many > 0.0)
        np.testing.assert_array_equal(many, [chk.clearance(q) for q in Q])


@pytest.mark.parametrize("backend", ["compiled", "fcl"])
def test_with_margin_is_the_same_checker_with_another_margin(scene, margin_checkers, backend):
    rng = np.random.default_rng(5)
    Q = random_states(rng, ARM, 300, 0.95)
    T = np.eye(4)
    T[:3, 3] = scene.base_position
    T[:3, 3] += [0.004, -0.003, 0.002]  # a moved base, as handheld execution checks
    built = {m: CollisionChecker(scene, ARM, backend=backend, clearance_m=m) for m in (0.0, 0.004)}
    for m, ref in built.items():
        twin = margin_checkers[backend].with_margin(m)
        assert twin.backend == backend and twin.clearance_m == m and twin.model == "capsules"
        np.testing.assert_array_equal(twin.is_valid_many(Q), ref.is_valid_many(Q))
        np.testing.assert_array_equal(twin.is_valid_many(Q, T_world_base=T), ref.is_valid_many(Q, T_world_base=T))
    # the margin matters on these states (the comparison is not of two all-valid answers)
    assert np.any(built[0.0].is_valid_many(Q) != built[0.004].is_valid_many(Q))
