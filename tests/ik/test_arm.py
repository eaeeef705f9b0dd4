"""Arm model: convention, bad input, URDF agreement with a real URDF library."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from tentacle import ik
from tentacle.ik.urdf import urdf_from_arm

ARM = ik.Arm()


def test_defaults_are_the_papers():
    assert ARM.lengths == (0.05,) * 7
    np.testing.assert_allclose(np.degrees(ARM.limits), [135, 150, 135, 125, 150, 150])
    assert ARM.reach_m == pytest.approx(0.30)


def test_zero_pose_is_straight_along_x():
    pts = ARM.joint_points(np.zeros(6))
    np.testing.assert_allclose(pts[:, 0], np.arange(-1, 7) * 0.05, atol=1e-15)
    np.testing.assert_allclose(pts[:, 1:], 0.0, atol=1e-15)
    p, d = ARM.fk(np.zeros(6))
    np.testing.assert_allclose(p, [0.30, 0, 0], atol=1e-15)
    np.testing.assert_allclose(d, [1, 0, 0], atol=1e-15)


def test_tip_section_lifts_toward_z():
    q = np.array([np.pi / 2, 0, 0, np.pi / 2, 0, 0])
    p, d = ARM.fk(q)
    np.testing.assert_allclose(p, [0, 0.15, 0.15], atol=1e-12)
    np.testing.assert_allclose(d, [0, 0, 1], atol=1e-12)


def test_batched_fk_matches_single():
    rng = np.random.default_rng(0)
    Q = rng.uniform(-2, 2, (10, 6))
    P, D = ARM.fk(Q)
    pts = ARM.joint_points(Q)
    assert P.shape == (10, 3) and pts.shape == (10, 8, 3)
    for i in range(10):
        p, d = ARM.fk(Q[i])
        np.testing.assert_allclose(P[i], p)
        np.testing.assert_allclose(D[i], d)


@settings(max_examples=300, deadline=None)
@given(q=st.lists(st.floats(-4.0, 4.0), min_size=6, max_size=6),
       lengths=st.lists(st.floats(0.001, 1.0), min_size=7, max_size=7))
def test_single_configuration_path_is_the_batched_one(q, lengths):
    """One configuration takes a plain-float path (a control cycle's FK) with the same sums
    in the same order as the batched numpy path: bit-identical where numpy's sin and cos
    are the C library's (this machine), within a few ulps where a build uses SIMD ones."""
    arm = ik.Arm(lengths=tuple(lengths))
    q = np.array(q)
    p, d = arm.fk(q)
    P, D = arm.fk(q[None])
    ulps = 4 * np.spacing(sum(lengths))
    np.testing.assert_allclose(p, P[0], rtol=0, atol=ulps)
    np.testing.assert_allclose(d, D[0], rtol=0, atol=4 * np.spacing(1.0))
    np.testing.assert_allclose(arm.joint_points(q), arm.joint_points(q[None])[0], rtol=0, atol=ulps)
    assert p.shape == (3,) and d.shape == (3,) and arm.joint_points(q).shape == (8, 3)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"lengths": (0.05,) * 6}, "7 values"),
        ({"lengths": (0.05,) * 6 + (0.0,)}, "positive"),
        ({"lengths": (0.05,) * 6 + (float("nan"),)}, "positive"),
        ({"limits": (1.0,) * 5}, "6 values"),
        ({"limits": (1.0,) * 5 + (3.2,)}, r"\(0, pi\)"),
        ({"limits": (1.0,) * 5 + (-0.1,)}, r"\(0, pi\)"),
    ],
)
def test_bad_arm(kwargs, match):
    with pytest.raises(ValueError, match=match):
        ik.Arm(**kwargs)


@pytest.mark.parametrize(
    "position, direction, match",
    [
        ([0.1, 0.1], [1, 0, 0], "position must have shape"),
        ([0.1, 0.1, np.nan], [1, 0, 0], "position must be finite"),
        ([0.1, 0.1, 0.1], [1, 0, np.inf], "direction must be finite"),
        ([0.1, 0.1, 0.1], [0, 0, 0], "non-zero"),
        ([0.1, 0.1, 0.1], [[1, 0, 0]], "direction must have shape"),
    ],
)
def test_bad_pose(position, direction, match):
    with pytest.raises(ValueError, match=match):
        ik.solve(ARM, position, direction)


def test_bad_batch():
    with pytest.raises(ValueError, match=r"\(N, 3\)"):
        ik.solve_many(ARM, np.zeros((4, 2)), np.ones((4, 3)))
    with pytest.raises(ValueError, match="row 2"):
        P = np.full((4, 3), 0.1)
        P[2, 0] = np.nan
        ik.solve_many(ARM, P, np.ones((4, 3)))
    with pytest.raises(ValueError, match="q must have shape"):
        ARM.fk(np.zeros(5))


def test_urdf_agrees_with_fk(tmp_path):
    yourdfpy = pytest.importorskip("yourdfpy")
    arm = ik.Arm(lengths=(0.04, 0.06, 0.045, 0.05, 0.07, 0.04, 0.03))
    path = tmp_path / "arm.urdf"
    path.write_text(urdf_from_arm(arm, velocity_rad_s=[0.5] * 6))
    robot = yourdfpy.URDF.load(str(path))
    rng = np.random.default_rng(5)
    for _ in range(25):
        q = rng.uniform(-1, 1, 6) * np.array(arm.limits)
        robot.update_cfg({f"joint{i + 1}": q[i] for i in range(6)})
        T = robot.get_transform("tool", "base_link")
        p, d = arm.fk(q)
        np.testing.assert_allclose(T[:3, 3], p, atol=1e-9)
        np.testing.assert_allclose(T[:3, 0], d, atol=1e-9)
        for k in range(1, 6):  # joints 2..6 sit at J2..J6
            Tk = robot.get_transform(f"link{k + 1}", "base_link")
            np.testing.assert_allclose(Tk[:3, 3], arm.joint_points(q)[k + 1], atol=1e-9)
