import numpy as np
import pytest

from tentacle.env import CollisionChecker, NaiveChecker, Scene, Sphere, Box
from tentacle.env.collision import motion_fractions
from tentacle.ik import Arm

from tests.env.helpers import random_scene, random_states

import fcl  # noqa: F401


@pytest.fixture(scope="module")
def arm():
    return Arm()


@pytest.fixture(scope="module")
def scene():
    return random_scene(np.random.default_rng(3), n=40)


@pytest.fixture(scope="module")
def checkers(scene, arm):
    return CollisionChecker(scene, arm), NaiveChecker(scene, arm)


def test_agrees_with_naive_on_random_states(checkers, arm):
    fast, naive = checkers
    Q = random_states(np.random.default_rng(0), arm, 1500)
    a, b = fast.is_valid_many(Q), naive.is_valid_many(Q)
    assert 0.1 < a.mean() < 0.9  # the test means something: both answers occur
    assert np.array_equal(a, b), np.flatnonzero(a != b)


def test_agrees_with_naive_on_near_contact_states(checkers, arm, scene):
    """States whose clearance is tiny are where a bad pre-filter would slip."""
    fast, naive = checkers
    rng = np.random.default_rng(1)
    Q = random_states(rng, arm, 3000, overshoot=0.95)
    # Keep states within 3 mm of some object by their bounding-capsule distance.
    from tentacle.env.broadphase import scene_candidates

    A, B = fast._capsule_endpoints(Q)
    near = scene_candidates(A, B, fast.links.radii + 0.003, fast._bounds).any(axis=(1, 2))
    Qn = Q[near][:800]
    assert np.array_equal(fast.is_valid_many(Qn), naive.is_valid_many(Qn))


def test_fcl_backend_motions_agree_with_naive(scene, arm):
    """The previous (sampled) checker stays selectable and answers exactly as the naive one."""
    old = CollisionChecker(scene, arm, backend="fcl")
    naive = NaiveChecker(scene, arm)
    rng = np.random.default_rng(2)
    lim = arm.limits_array
    Q0 = rng.uniform(-lim, lim, (60, 6))
    Q1 = Q0 + rng.normal(scale=0.4, size=Q0.shape)  # some leave the joint limits
    a = old.check_motions(Q0, Q1, 0.02)
    b = naive.check_motions(Q0, Q1, 0.02)
    assert np.isnan(a).any() and (~np.isnan(a)).any()
    assert np.array_equal(a, b, equal_nan=True)
    Q = random_states(rng, arm, 500)
    assert np.array_equal(old.is_valid_many(Q), naive.is_valid_many(Q))


def test_certified_motions_against_dense_naive(checkers, arm):
    """Certified edges: free only if densely free; a collision no later than the naive one's;
    where it stops, the arm is within the floor of contact or at a joint limit."""
    from tentacle.env.tolerances import CA_FLOOR_M

    fast, naive = checkers
    rng = np.random.default_rng(2)
    lim = arm.limits_array
    Q0 = rng.uniform(-lim, lim, (60, 6))
    Q1 = Q0 + rng.normal(scale=0.4, size=Q0.shape)  # some leave the joint limits
    a = fast.check_motions(Q0, Q1, 0.02)
    b = naive.check_motions(Q0, Q1, 0.002)
    assert np.isnan(a).any() and (~np.isnan(a)).any()
    assert np.all(np.isnan(b[np.isnan(a)]))  # free => densely free
    both = ~np.isnan(b)
    assert np.all(a[both] <= b[both] + 1e-12)  # the collision is found no later
    for m in np.flatnonzero(~np.isnan(a)):
        q = Q0[m] + a[m] * (Q1[m] - Q0[m])
        at_limit = np.any(np.abs(q) >= lim - 1e-9) or not fast.is_valid(Q0[m])
        assert at_limit or fast.clearance(q) <= CA_FLOOR_M + 1e-9, m
    for m in range(10):
        s = fast.check_motion(Q0[m], Q1[m], 0.02)
        assert (s is None) == bool(np.isnan(a[m])) and (s is None or s == a[m])


def test_carved_model_agrees_with_naive(scene, arm, carved_dir):
    """FCL on the exact meshes agrees with naive; the compiled checker (the capsule covers,
    tests/env/test_cover.py) is never free where they collide."""
    fast = CollisionChecker(scene, arm, model="carved", link_meshes=carved_dir, backend="fcl")
    covers = CollisionChecker(scene, arm, model="carved", link_meshes=carved_dir)
    naive = NaiveChecker(scene, arm, model="carved", link_meshes=carved_dir)
    Q = random_states(np.random.default_rng(4), arm, 400)
    assert np.array_equal(fast.is_valid_many(Q), naive.is_valid_many(Q))
    assert not np.any(covers.is_valid_many(Q) & ~naive.is_valid_many(Q))
    rng = np.random.default_rng(5)
    Q0 = random_states(rng, arm, 15, 0.9)
    Q1 = Q0 + rng.normal(scale=0.3, size=Q0.shape)
    assert np.array_equal(fast.check_motions(Q0, Q1, 0.03), naive.check_motions(Q0, Q1, 0.03),
                          equal_nan=True)
    assert not np.any(np.isnan(covers.check_motions(Q0, Q1, 0.03))
                      & ~np.isnan(naive.check_motions(Q0, Q1, 0.03)))
    # The pre-filter's bounding capsules contain every carved vertex.
    from tentacle.env.links import link_transforms

    T = scene.T_world_base @ link_transforms(arm, Q[0])
    A, B = fast._capsule_endpoints(Q[:1])
    from tentacle.env.geometry import point_segment_distance

    for k, (v, _) in enumerate(fast.links.meshes):
        vw = v @ T[k][:3, :3].T + T[k][:3, 3]
        assert point_segment_distance(vw, A[0, k], B[0, k]).max() <= fast.links.radii[k] + 1e-9


def test_joint_limits_are_part_of_validity(arm):
    chk = CollisionChecker(Scene("empty"), arm)
    q = np.zeros(6)
    assert chk.is_valid(q)
    q[1] = arm.limits[1] + 1e-6
    assert not chk.is_valid(q)
    s = chk.check_motion(np.zeros(6), q * 2, resolution=0.01)
    assert s is not None and 0.4 < s < 0.6


def test_check_motion_finds_first_invalid_fraction(arm):
    # A sphere on the path of the tip when joint 1 sweeps from -1 to 1 rad.
    tip = arm.joint_points(np.zeros(6))[7]
    scene = Scene("s", objects=(Sphere("ball", tip, radius=0.01),))
    chk = CollisionChecker(scene, arm)
    q0 = np.array([-1.0, 0, 0, 0, 0, 0])
    q1 = np.array([1.0, 0, 0, 0, 0, 0])
    s = chk.check_motion(q0, q1, resolution=0.005)
    assert s is not None and 0.4 < s < 0.5
    assert chk.check_motion(q0, q0 * 0.5, 0.005) is None
    assert chk.check_motion(q1, q0, 0.005) == pytest.approx(s)  # the sphere sits mid-way
    out = chk.check_motions(np.stack([q0, q0]), np.stack([q1, q0 * 0.5]), 0.005)
    assert out[0] == s and np.isnan(out[1])


def test_motion_fractions():
    f = motion_fractions(np.zeros(6), np.full(6, 0.1), 0.01)
    assert f[0] == 0 and f[-1] == 1 and len(f) == 11
    assert np.all(np.diff(f) * 0.1 <= 0.01 + 1e-12)
    assert len(motion_fractions(np.zeros(6), np.zeros(6), 0.01)) == 2
    with pytest.raises(ValueError):
        motion_fractions(np.zeros(6), np.zeros(6), 0.0)


def test_self_collision_of_links_two_apart(arm):
    chk = CollisionChecker(Scene("empty"), arm)
    folded = np.array([0, arm.limits[1], arm.limits[2], 0, 0, 0])  # l3 folds back onto l1
    assert not chk.is_valid(folded)
    assert chk.clearance(folded) == 0.0
    # Adjacent links touch at every joint and are never tested.
    assert chk.is_valid(np.array([0, 1.0, 0, 0, 0, 0]))


def test_clearance_matches_naive_and_geometry(checkers, arm):
    fast, naive = checkers
    rng = np.random.default_rng(8)
    Q = random_states(rng, arm, 200, 0.9)
    ok = fast.is_valid_many(Q)
    for q in Q[ok][:10]:
        c = fast.clearance(q)
        assert c > 0 and c == pytest.approx(naive.clearance(q), abs=1e-12)
    # Growing every capsule by less than the clearance keeps the state valid.
    q = Q[ok][0]
    c = fast.clearance(q)
    grown = CollisionChecker(fast.scene, arm, radius_m=0.008 + 0.9 * c)
    shrunk = CollisionChecker(fast.scene, arm, radius_m=0.008 + 1.1 * c)
    assert grown.is_valid(q) and not shrunk.is_valid(q)


def test_per_link_radii(arm):
    tip = arm.joint_points(np.zeros(6))[7]
    scene = Scene("s", objects=(Box("b", tip + [0, 0.02, 0], size=(0.01, 0.01, 0.01)),))
    thin = CollisionChecker(scene, arm, radius_m=0.008)
    fat_tip = CollisionChecker(scene, arm, radius_m=(0.008,) * 6 + (0.02,))
    assert thin.is_valid(np.zeros(6)) and not fat_tip.is_valid(np.zeros(6))
    with pytest.raises(ValueError):
        CollisionChecker(scene, arm, radius_m=-1)


def test_stats_and_input_checks(arm, scene):
    chk = CollisionChecker(scene, arm)
    chk.is_valid_many(random_states(np.random.default_rng(9), arm, 50))
    chk.check_motion(np.zeros(6), np.full(6, 0.05), 0.01)
    st = chk.stats
    assert st.states_checked >= 51 and st.motions_checked == 1 and st.fcl_calls == 0
    chk.reset_stats()
    assert chk.stats.states_checked == 0
    old = CollisionChecker(scene, arm, backend="fcl")
    old.is_valid_many(random_states(np.random.default_rng(9), arm, 50))
    assert old.stats.pairs_skipped > 0
    with pytest.raises(ValueError, match="backend"):
        CollisionChecker(scene, arm, backend="gpu")
    for bad in (np.full(6, np.nan), np.array([0, 0, np.inf, 0, 0, 0])):
        with pytest.raises(ValueError, match="finite"):
            chk.check_motion(np.zeros(6), bad)
        with pytest.raises(ValueError, match="finite"):
            chk.is_valid_many(bad[None])
    with pytest.raises(ValueError):
        chk.is_valid(np.zeros(5))
    with pytest.raises(ValueError):
        chk.is_valid(np.full(6, np.nan))
    with pytest.raises(ValueError):
        chk.check_motions(np.zeros((2, 6)), np.zeros((3, 6)))
    with pytest.raises(ValueError):
        CollisionChecker(scene, arm, model="spheres")


def test_a_moved_base_per_call_agrees_with_a_checker_built_there(scene, arm):
    from tentacle.env.geometry import transform_from_pose

    rng = np.random.default_rng(9)
    checker = CollisionChecker(scene, arm)
    Q = rng.uniform(-1.5, 1.5, (60, 6))
    for _ in range(3):
        pos = np.array(scene.base_position) + rng.normal(0.0, 0.03, 3)
        rpy = np.array(scene.base_rpy) + rng.normal(0.0, 0.2, 3)
        fresh = CollisionChecker(scene.replace(base_position=tuple(pos), base_rpy=tuple(rpy)), arm)
        np.testing.assert_array_equal(
            checker.is_valid_many(Q, T_world_base=transform_from_pose(pos, rpy)),
            fresh.is_valid_many(Q))
    np.testing.assert_array_equal(checker.is_valid_many(Q), CollisionChecker(scene, arm).is_valid_many(Q))
    with pytest.raises(ValueError, match="T_world_base"):
        checker.is_valid_many(Q, T_world_base=np.eye(3))
