import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from tentacle.env.geometry import (
    invert_transform,
    point_box_distance,
    point_cylinder_distance,
    point_segment_distance,
    rotation_from_rpy,
    rpy_from_rotation,
    segment_box_distance,
    segment_cylinder_distance,
    segment_segment_distance,
    transform_from_pose,
)

coord = st.floats(-0.2, 0.2, allow_nan=False)
vec = st.tuples(coord, coord, coord).map(np.array)
angle = st.floats(-np.pi, np.pi, allow_nan=False)
rpy = st.tuples(angle, st.floats(-1.5, 1.5), angle).map(np.array)
half = st.tuples(*[st.floats(0.002, 0.1)] * 3).map(np.array)
T_SAMPLES = np.linspace(0.0, 1.0, 2001)


@settings(max_examples=60, deadline=None)
@given(rpy)
def test_rpy_round_trip_and_orthonormal(a):
    R = rotation_from_rpy(a)
    assert np.allclose(R @ R.T, np.eye(3), atol=1e-12)
    assert np.isclose(np.linalg.det(R), 1.0)
    assert np.allclose(rotation_from_rpy(rpy_from_rotation(R)), R, atol=1e-9)


@settings(max_examples=40, deadline=None)
@given(vec, rpy)
def test_invert_transform(p, a):
    T = transform_from_pose(p, a)
    assert np.allclose(T @ invert_transform(T), np.eye(4), atol=1e-12)


@settings(max_examples=80, deadline=None)
@given(vec, vec, vec, vec)
def test_segment_segment_matches_dense_sampling(p0, p1, q0, q1):
    d = float(segment_segment_distance(p0, p1, q0, q1))
    P = p0 + T_SAMPLES[:, None] * (p1 - p0)
    brute = point_segment_distance(P, q0, q1).min()
    assert d <= brute + 1e-12
    # Sampling along p at 1/2000 steps is within half a step of the true minimum.
    assert brute - d <= 0.5 * np.linalg.norm(p1 - p0) / 2000 + 1e-12
    assert np.isclose(d, float(segment_segment_distance(q0, q1, p0, p1)), atol=1e-12)


def test_segment_segment_degenerate_cases():
    z = np.zeros(3)
    x = np.array([1.0, 0, 0])
    assert np.isclose(segment_segment_distance(z, z, x, x), 1.0)
    assert np.isclose(segment_segment_distance(z, x, [0.5, 1, 0], [0.5, 1, 0]), 1.0)
    # parallel, overlapping
    assert np.isclose(segment_segment_distance(z, x, [0.5, 0.2, 0], [1.5, 0.2, 0]), 0.2)
    # parallel, apart along the line
    assert np.isclose(segment_segment_distance(z, x, [2, 0, 0], [3, 0, 0]), 1.0)


@settings(max_examples=80, deadline=None)
@given(vec, half)
def test_point_box_distance_is_exact(p, h):
    d = point_box_distance(p, h)
    inside = np.all(np.abs(p) <= h)
    if inside:
        assert d <= 0 and np.isclose(-d, np.min(h - np.abs(p)))
    else:
        closest = np.clip(p, -h, h)
        assert np.isclose(d, np.linalg.norm(p - closest))


@settings(max_examples=60, deadline=None)
@given(vec, vec, half)
def test_segment_box_matches_sampling(a, b, h):
    d = float(segment_box_distance(a, b, h))
    P = a + T_SAMPLES[:, None] * (b - a)
    brute = np.maximum(point_box_distance(P, h), 0).min()
    assert d <= brute + 1e-12
    assert brute - d <= np.linalg.norm(b - a) / 2000 + 1e-12


@settings(max_examples=60, deadline=None)
@given(vec, vec, st.floats(0.002, 0.1), st.floats(0.002, 0.2))
def test_segment_cylinder_matches_sampling(a, b, r, length):
    d = float(segment_cylinder_distance(a, b, r, length))
    P = a + T_SAMPLES[:, None] * (b - a)
    brute = np.maximum(point_cylinder_distance(P, r, length), 0).min()
    assert d <= brute + 1e-12
    assert brute - d <= np.linalg.norm(b - a) / 2000 + 1e-12


def test_point_cylinder_distance_cases():
    assert np.isclose(point_cylinder_distance([0.3, 0, 0], 0.1, 0.2), 0.2)
    assert np.isclose(point_cylinder_distance([0, 0, 0.3], 0.1, 0.2), 0.2)
    assert np.isclose(point_cylinder_distance([0.4, 0, 0.5], 0.1, 0.2), 0.5)
    assert np.isclose(point_cylinder_distance([0, 0, 0], 0.1, 0.2), -0.1)


def test_link_frames_follow_the_chain():
    from hypothesis import given, settings, strategies as st

    from tentacle import ik
    from tentacle.env.links import link_transforms

    @settings(max_examples=40, deadline=None)
    @given(st.lists(st.floats(-3.0, 3.0), min_size=6, max_size=6),
           st.lists(st.floats(0.02, 0.09), min_size=7, max_size=7))
    def check(q, lengths):
        arm = ik.Arm(lengths=tuple(lengths))
        T = link_transforms(arm, np.array(q))
        pts = arm.joint_points(np.array(q))
        np.testing.assert_allclose(T[:, :3, 3], pts[:7], atol=1e-12)  # origin at point k
        for k in range(7):
            R = T[k, :3, :3]
            np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-12)
            assert np.linalg.det(R) > 0
            # x runs along the link, to the next chain point
            np.testing.assert_allclose(pts[k] + lengths[k] * R[:, 0], pts[k + 1], atol=1e-12)

    check()
