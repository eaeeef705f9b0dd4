"""The one ruckig set-up (issue 17): timing spaces and inputs."""

import numpy as np
import pytest
import ruckig
from hypothesis import given, settings, strategies as st

from tentacle.driver import JointLimits, Transmission
from tentacle.driver.ruckig_input import OK, TimingSpace, ruckig_input, ruckig_input_in
from tentacle.ik.arm import Arm


@st.composite
def routings(draw):
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    return Transmission.from_pulleys(rng.uniform(0.4, 2.5, (6, 6)), rng.choice([-1.0, 1.0], (6, 6)))


@given(tr=routings(), seed=st.integers(0, 2**32 - 1))
@settings(max_examples=50, deadline=None)
def test_motor_space_is_the_transmission_and_its_exact_inverse(tr, seed):
    sp = TimingSpace.of(JointLimits.from_servos(Arm(), tr))
    Q = np.random.default_rng(seed).uniform(-2, 2, (20, 6))
    X = sp.from_joint(Q)
    assert np.allclose(X, tr.motor_from_joint(Q) - tr.offsets, atol=1e-12)
    assert np.allclose(sp.joint_from(X), Q, atol=1e-9)
    assert np.allclose(sp.joint_from(X[0]), Q[0], atol=1e-9) and sp.joint_from(X[0]).shape == (6,)


@given(tr=routings())
@settings(max_examples=30, deadline=None)
def test_joint_speed_bound_is_reached_at_a_corner_of_the_motor_box(tr):
    sp = TimingSpace.of(JointLimits.from_servos(Arm(), tr))
    corners = np.array(np.meshgrid(*[[-1.0, 1.0]] * 6)).reshape(6, -1).T * sp.velocity
    speeds = np.abs(sp.joint_from(corners))
    assert np.max(speeds) == pytest.approx(sp.joint_speed_bound(), rel=1e-12)


def test_joint_space_is_the_per_joint_box():
    lim = JointLimits.from_servos(Arm())
    sp = TimingSpace.of(lim, "joint")
    assert np.array_equal(sp.matrix, np.eye(6)) and np.allclose(sp.velocity, lim.velocity_rad_s)
    with pytest.raises(ValueError, match="space"):
        TimingSpace.of(lim, "tendon")


def test_an_input_without_target_brakes_in_velocity_control():
    sp = TimingSpace.of(JointLimits.from_servos(Arm()))
    q, qd = np.zeros(6), np.r_[0.0, 0.0, 0.0, 0.0, 0.0, 3.0]  # joint 6 at 3 rad/s: motor 6 near its limit
    inp = ruckig_input_in(sp, q, qd)
    assert inp.control_interface == ruckig.ControlInterface.Velocity
    assert len(inp.intermediate_positions) == 0
    otg, out = ruckig.Ruckig(6, 0.01), ruckig.OutputParameter(6)
    for _ in range(500):
        res = otg.update(inp, out)
        assert res in OK
        assert np.all(np.abs(out.new_velocity) <= sp.velocity * (1 + 1e-9))
        out.pass_to_input(inp)
        if res == ruckig.Result.Finished:
            break
    assert res == ruckig.Result.Finished
    assert np.allclose(sp.joint_from(np.array(out.new_velocity)), 0.0, atol=1e-9)


def test_target_velocity_is_kept_inside_the_limit():
    inp = ruckig_input([1.0, 2.0], [1.0, 1.0], [1.0, 1.0], [0.0, 0.0], target_position=[1.0, 1.0],
                       target_velocity=[1.0, -5.0], position_limits=[2.0, 2.0], discrete=True,
                       minimum_duration_s=3.0)
    assert 0.0 < inp.target_velocity[0] < 1.0 and -2.0 < inp.target_velocity[1] < 0.0
    assert inp.max_position == [2.0, 2.0] and inp.min_position == [-2.0, -2.0]
    assert inp.minimum_duration == 3.0
    traj = ruckig.Trajectory(2)
    assert ruckig.Ruckig(2, 0.01).calculate(inp, traj) in OK and traj.duration >= 3.0
