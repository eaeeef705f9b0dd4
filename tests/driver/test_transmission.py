import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from hypothesis.extra.numpy import arrays

from tentacle.driver.transmission import (
    Transmission,
    angle_from_ticks,
    coupling_from_pulleys,
    ticks_from_angle,
)

angles = arrays(float, 6, elements=st.floats(-3.0, 3.0))
ratios = arrays(float, (6, 6), elements=st.floats(0.3, 3.0))
signs = arrays(float, (6, 6), elements=st.sampled_from([-1.0, 1.0]))


def test_default_coupling_is_ones_on_and_below_the_diagonal():
    C = Transmission().C
    assert np.array_equal(C, np.tril(np.ones((6, 6))))
    q = np.array([0.1, 0.2, 0.3, 0.4, 0.5, 0.6])
    assert np.allclose(Transmission().motor_from_joint(q), np.cumsum(q))


@given(q=angles, r=ratios, s=signs, off=angles)
@settings(max_examples=60, deadline=None)
def test_round_trip_joint_motor_joint(q, r, s, off):
    tr = Transmission.from_pulleys(r, s, offset_rad=off)
    phi = tr.motor_from_joint(q)
    assert np.allclose(tr.joint_from_motor(phi), q, atol=1e-9)
    assert np.allclose(tr.motor_from_joint(tr.joint_from_motor(phi)), phi, atol=1e-9)


def test_batched_matches_single():
    tr = Transmission(offset_rad=(0.1, -0.2, 0.0, 0.3, 0.0, -0.1))
    Q = np.random.default_rng(0).uniform(-1, 1, (20, 6))
    batch = tr.motor_from_joint(Q)
    assert batch.shape == (20, 6)
    assert np.allclose(batch[7], tr.motor_from_joint(Q[7]))
    assert np.allclose(tr.joint_from_motor(batch), Q)


@given(r=ratios, s=signs, x=arrays(float, 6, elements=st.floats(-1.0, 1.0)))
@settings(max_examples=60, deadline=None)
def test_joint_rate_bound_keeps_every_motor_within_its_bound(r, s, x):
    tr = Transmission.from_pulleys(r, s)
    B = np.array([3.0, 2.0, 3.3, 1.0, 2.5, 3.3])
    b = tr.joint_rate_bound(B)
    motor = tr.motor_rate_from_joint_rate(x * b)  # any rates inside the joint box
    assert np.all(np.abs(motor) <= B * (1 + 1e-12))


def test_joint_rate_bound_is_tight_for_equal_pulleys():
    b = Transmission().joint_rate_bound(np.full(6, 6.0))
    assert np.allclose(b, 1.0)  # motor 6 sees all six joints


def test_ticks_round_trip_and_zero():
    assert ticks_from_angle(0.0) == 2048
    assert ticks_from_angle(np.pi / 2) == 3072
    t = np.arange(-5000, 5000, 37)
    assert np.array_equal(ticks_from_angle(angle_from_ticks(t)), t)


@pytest.mark.parametrize("C", [np.ones((6, 6)), np.tril(np.ones((6, 6))) - np.eye(6)])
def test_rejects_non_lower_triangular_or_singular(C):
    with pytest.raises(ValueError):
        Transmission(coupling=tuple(map(tuple, C)))


def test_rejects_bad_shapes_and_ratios():
    with pytest.raises(ValueError, match="shape"):
        Transmission().motor_from_joint(np.zeros(5))
    with pytest.raises(ValueError, match="positive"):
        coupling_from_pulleys(ratios=-np.ones(6))
    with pytest.raises(ValueError, match="signs"):
        coupling_from_pulleys(signs=np.full(6, 2.0))
