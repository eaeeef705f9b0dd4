"""core.motion: the edge-sampling rule and densify, against a direct construction."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tentacle.core.motion import densify, motion_fractions

q6 = st.lists(st.floats(-3.0, 3.0, allow_nan=False), min_size=6, max_size=6).map(np.array)
resolutions = st.floats(1e-3, 0.5)


def test_motion_fractions_basics():
    f = motion_fractions(np.zeros(6), np.full(6, 0.1), 0.01)
    assert f[0] == 0 and f[-1] == 1 and len(f) == 11
    assert np.all(np.diff(f) * 0.1 <= 0.01 + 1e-12)
    assert len(motion_fractions(np.zeros(6), np.zeros(6), 0.01)) == 2


@pytest.mark.parametrize("bad", [0.0, -0.1, math.inf, math.nan])
def test_bad_resolution_is_one_clear_error(bad):
    with pytest.raises(ValueError, match="resolution must be a positive angle in radians"):
        motion_fractions(np.zeros(6), np.ones(6), bad)
    with pytest.raises(ValueError, match="resolution must be a positive angle in radians"):
        densify(np.zeros((3, 6)), bad)


def test_guard_keeps_an_exact_multiple_at_k_steps():
    # 0.3 / 0.1 is 2.9999999999999996 in floats, 0.7 / 0.1 is 6.999999999999999
    for span, k in ((0.3, 3), (0.7, 7), (1.0, 10)):
        q1 = np.zeros(6)
        q1[2] = span
        assert len(motion_fractions(np.zeros(6), q1, 0.1)) == k + 1


@settings(max_examples=200, deadline=None)
@given(q0=q6, q1=q6, res=resolutions)
def test_fractions_are_the_fewest_even_steps_within_the_resolution(q0, q1, res):
    f = motion_fractions(q0, q1, res)
    n = len(f) - 1
    span = np.max(np.abs(q1 - q0))
    assert f[0] == 0.0 and f[-1] == 1.0 and np.allclose(np.diff(f), 1.0 / n)
    assert span / n <= res * (1 + 1e-9)
    if n > 1:
        assert span / (n - 1) > res * (1 - 1e-9)  # one step fewer would break the rule


@settings(max_examples=100, deadline=None)
@given(Q=st.lists(q6, min_size=2, max_size=5).map(np.array), res=resolutions)
def test_densify_is_the_concatenation_of_the_edges(Q, res):
    D = densify(Q, res)
    ref = [Q[0]]
    for a, b in zip(Q[:-1], Q[1:]):
        ref += [a + (b - a) * s for s in motion_fractions(a, b, res)[1:]]
    assert np.array_equal(D, np.array(ref))
    assert np.max(np.abs(np.diff(D, axis=0))) <= res * (1 + 1e-9)
    # every waypoint is kept (a + (b - a) * 1.0 may differ from b in the last bit)
    idx = np.cumsum([0] + [len(motion_fractions(a, b, res)) - 1 for a, b in zip(Q[:-1], Q[1:])])
    assert np.allclose(D[idx], Q, rtol=0.0, atol=1e-14)


def test_densify_short_paths_are_copied():
    Q = np.ones((1, 6))
    D = densify(Q, 0.1)
    assert np.array_equal(D, Q) and D is not Q
    assert densify(np.zeros((0, 6)), 0.1).shape == (0, 6)


def test_env_collision_reexports_the_one_rule():
    import tentacle.env.collision as env_collision

    assert env_collision.motion_fractions is motion_fractions
