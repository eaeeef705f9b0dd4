"""core.frames against slow, obviously correct references, and the compiled copies against it."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tentacle.core.frames import (
    angle_between,
    apply_transform,
    base_from_world,
    directions_base_from_world,
    horizontal,
    pose_base_from_world,
    rotate,
    world_from_base,
)

finite = st.floats(-10.0, 10.0, allow_nan=False)
vec3 = st.lists(finite, min_size=3, max_size=3).map(np.array)
angles = st.floats(-math.pi, math.pi)


def unit(v):
    n = np.linalg.norm(v)
    return v / n if n > 1e-6 else np.array([0.0, 0.0, 1.0])


def rigid(roll, pitch, yaw, t):
    """A rigid transform built from three elementary rotations (reference construction)."""
    def rx(a):
        return np.array([[1, 0, 0], [0, math.cos(a), -math.sin(a)], [0, math.sin(a), math.cos(a)]])

    def ry(a):
        return np.array([[math.cos(a), 0, math.sin(a)], [0, 1, 0], [-math.sin(a), 0, math.cos(a)]])

    def rz(a):
        return np.array([[math.cos(a), -math.sin(a), 0], [math.sin(a), math.cos(a), 0], [0, 0, 1]])

    T = np.eye(4)
    T[:3, :3] = rz(yaw) @ ry(pitch) @ rx(roll)
    T[:3, 3] = t
    return T


transforms = st.builds(rigid, angles, angles, angles, vec3)


@settings(max_examples=200, deadline=None)
@given(a=vec3, b=vec3)
def test_angle_between_matches_acos_away_from_the_ends(a, b):
    a, b = unit(a), unit(b)
    ref = math.acos(max(-1.0, min(1.0, float(a @ b))))
    assert angle_between(a, b) == pytest.approx(ref, abs=1e-6)
    assert angle_between(a, b) == pytest.approx(angle_between(b, a), abs=1e-15)
    assert 0.0 <= angle_between(a, b) <= math.pi


@pytest.mark.parametrize("eps", [1e-9, 1e-7, 1e-5])
def test_angle_between_is_accurate_near_zero_and_pi(eps):
    a = np.array([1.0, 0.0, 0.0])
    b = np.array([math.cos(eps), math.sin(eps), 0.0])
    assert angle_between(a, b) == pytest.approx(eps, rel=1e-9)
    assert angle_between(a, -b) == pytest.approx(math.pi - eps, rel=1e-12)


def horizontal_reference(p, d):
    """The definition in words: the horizontal part of d, else of p, else +x."""
    for v in (np.asarray(d, float)[:2], np.asarray(p, float)[:2]):
        if np.linalg.norm(v) > 1e-12:
            return v / np.linalg.norm(v)
    return np.array([1.0, 0.0])


@settings(max_examples=200, deadline=None)
@given(p=vec3, d=vec3, vertical=st.booleans(), on_axis=st.booleans())
def test_horizontal_and_its_compiled_copy(p, d, vertical, on_axis):
    from tentacle.ik.kernel import horizontal as horizontal_compiled

    d = np.array([0.0, 0.0, 1.0]) if vertical else unit(d)
    if on_axis:
        p = np.array([0.0, 0.0, p[2]])
    h = horizontal(p, d)
    assert np.allclose(h, horizontal_reference(p, d), atol=1e-15)
    assert np.linalg.norm(h) == pytest.approx(1.0, abs=1e-12)
    hc = horizontal_compiled(float(p[0]), float(p[1]), float(d[0]), float(d[1]))
    # numba's hypot may round differently in the last bit
    assert np.max(np.abs(h - np.array(hc))) <= 1e-15


@settings(max_examples=100, deadline=None)
@given(a=vec3, b=vec3)
def test_compiled_angle_copy_in_degrade_agrees(a, b):
    from tentacle.ik.degrade import _angle as angle_compiled

    a, b = unit(a), unit(b)
    # acos loses digits near 0 and pi; away from them the two forms agree closely
    assert angle_compiled(a, b) == pytest.approx(angle_between(a, b), abs=1e-7)


@settings(max_examples=200, deadline=None)
@given(T=transforms, P=st.lists(vec3, min_size=1, max_size=5).map(np.array))
def test_transforms_against_homogeneous_coordinates(T, P):
    ref = (T @ np.c_[P, np.ones(len(P))].T).T[:, :3]
    assert np.allclose(apply_transform(T, P), ref, atol=1e-12)
    assert np.allclose(world_from_base(T, P), ref, atol=1e-12)
    assert np.allclose(rotate(T, P), (T[:3, :3] @ P.T).T, atol=1e-12)
    back = (np.linalg.inv(T) @ np.c_[P, np.ones(len(P))].T).T[:, :3]
    assert np.allclose(base_from_world(T, P), back, atol=1e-9)
    assert np.allclose(base_from_world(T, world_from_base(T, P)), P, atol=1e-9)
    assert np.allclose(directions_base_from_world(T, rotate(T, P)), P, atol=1e-12)


@settings(max_examples=100, deadline=None)
@given(T=transforms, p=vec3, d=vec3)
def test_pose_base_from_world_is_the_scene_formula(T, p, d):
    d = unit(d)
    p_base, d_base = pose_base_from_world(T, p, d)
    R, t = T[:3, :3], T[:3, 3]
    assert np.allclose(p_base, R.T @ (p - t), atol=1e-12)
    assert np.allclose(d_base, R.T @ d, atol=1e-15)
    assert p_base.shape == (3,) and d_base.shape == (3,)


def test_bad_shapes_name_what_is_wrong():
    with pytest.raises(ValueError, match=r"transform must have shape \(4, 4\), got \(3, 3\)"):
        apply_transform(np.eye(3), np.zeros(3))
    with pytest.raises(ValueError, match=r"points must have shape \(\.\.\., 3\), got \(2,\)"):
        apply_transform(np.eye(4), np.zeros(2))
    with pytest.raises(ValueError, match="p_world"):
        base_from_world(np.eye(4), np.zeros((4, 2)))
