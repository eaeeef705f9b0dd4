import numpy as np
import pytest
import ruckig
from hypothesis import given, settings, strategies as st

from tentacle.core.profiles import rest_to_rest_time_s, straight_line_time_s


def ruckig_time(d, v, a, j) -> float:
    """The slow reference: ruckig's time-optimal 1-DoF profile, continuous durations."""
    inp = ruckig.InputParameter(1)
    inp.current_position, inp.current_velocity, inp.current_acceleration = [0.0], [0.0], [0.0]
    inp.target_position, inp.target_velocity, inp.target_acceleration = [d], [0.0], [0.0]
    inp.max_velocity, inp.max_acceleration, inp.max_jerk = [v], [a], [j]
    traj = ruckig.Trajectory(1)
    assert ruckig.Ruckig(1).calculate(inp, traj) in (ruckig.Result.Working, ruckig.Result.Finished)
    return traj.duration


log_uniform = st.floats(-3.0, 3.0).map(lambda e: 10.0 ** e)


@given(d=log_uniform, v=log_uniform, a=log_uniform, j=log_uniform)
@settings(max_examples=300, deadline=None)
def test_matches_ruckig(d, v, a, j):
    assert rest_to_rest_time_s(d, v, a, j) == pytest.approx(ruckig_time(d, v, a, j), rel=1e-9)


@pytest.mark.parametrize("d", [1e-4, 0.05, 0.3, 1.0, 3.0, 20.0])
def test_every_regime_of_the_mx64_limits(d):
    # 3.30 rad/s, 8.25 rad/s^2, 41.3 rad/s^3: short moves never reach a or v, long ones cruise.
    v, a, j = 3.2987, 8.2467, 41.234
    assert rest_to_rest_time_s(d, v, a, j) == pytest.approx(ruckig_time(d, v, a, j), rel=1e-9)


def test_batched_equals_scalar_and_zero_distance_is_instant():
    rng = np.random.default_rng(0)
    d, v, a, j = (10.0 ** rng.uniform(-2, 2, 50) for _ in range(4))
    many = rest_to_rest_time_s(d, v, a, j)
    assert many.shape == (50,)
    assert np.allclose(many, [rest_to_rest_time_s(*x) for x in zip(d, v, a, j)], rtol=0, atol=0)
    assert rest_to_rest_time_s(0.0, 1.0, 1.0, 1.0) == 0.0
    assert isinstance(rest_to_rest_time_s(1.0, 1.0, 1.0, 1.0), float)


def test_monotone_in_distance_and_limits():
    d = np.linspace(0.0, 5.0, 400)
    t = rest_to_rest_time_s(d, 1.0, 2.0, 5.0)
    assert np.all(np.diff(t) > 0.0)
    assert rest_to_rest_time_s(1.0, 2.0, 2.0, 5.0) < rest_to_rest_time_s(1.0, 1.0, 2.0, 5.0)


def test_bad_input():
    with pytest.raises(ValueError, match="distance"):
        rest_to_rest_time_s(-1.0, 1.0, 1.0, 1.0)
    with pytest.raises(ValueError, match="jerk"):
        rest_to_rest_time_s(1.0, 1.0, 1.0, 0.0)


def test_straight_line_time_is_the_tightest_axis():
    rng = np.random.default_rng(1)
    vmax, amax, jmax = rng.uniform(1, 4, 3), rng.uniform(5, 10, 3), rng.uniform(30, 50, 3)
    for _ in range(50):
        delta = rng.normal(0, 1.0, 3)
        k = np.argmin(vmax / np.abs(delta))  # scaling the line: each axis bound divides by |delta_i|
        t = straight_line_time_s(delta, vmax, amax, jmax)
        s_v = np.min(vmax / np.abs(delta))
        s_a = np.min(amax / np.abs(delta))
        s_j = np.min(jmax / np.abs(delta))
        assert t == pytest.approx(ruckig_time(1.0, s_v, s_a, s_j), rel=1e-9)
        # no axis goes faster than its limit: the slowest-allowed axis is at it exactly
        assert s_v * abs(delta[k]) == pytest.approx(vmax[k])
    many = straight_line_time_s(np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]]), vmax, amax, jmax)
    assert many[0] == 0.0 and many[1] == pytest.approx(rest_to_rest_time_s(1.0, vmax[0], amax[0], jmax[0]))
    with pytest.raises(ValueError, match="delta"):
        straight_line_time_s(np.zeros(4), vmax, amax, jmax)


def test_straight_line_time_of_a_tiny_move_is_tiny_and_finite():
    """A move of 1e-307 (hypothesis found one in the tour's time model) must not overflow
    its bounds to infinity: it takes the time of the same direction scaled down."""
    vmax, amax, jmax = np.array([5.0, 4.0]), np.array([50.0, 40.0]), np.array([900.0, 800.0])
    tiny = straight_line_time_s(np.array([6e-308, 1e-309]), vmax, amax, jmax)
    assert np.isfinite(tiny) and 0.0 < tiny < 1e-100
    # the same as the cube-root law of the pure-jerk profile: 4 (d / 2j)^(1/3)
    assert tiny == pytest.approx(4.0 * np.cbrt(6e-308 / (2.0 * 900.0)), rel=1e-9)
