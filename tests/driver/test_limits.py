import numpy as np
import pytest

from driver import JointLimits, MotorLimits, Transmission
from ik.arm import Arm


def test_mx64_derated_limits():
    m = MotorLimits.mx64()
    v = 63.0 * 2 * np.pi / 60 * 0.5
    assert np.allclose(m.velocity_rad_s, v)
    assert np.allclose(m.acceleration_rad_s2, v / 0.4)
    assert np.allclose(m.jerk_rad_s3, v / 0.4 / 0.2)


def test_joint_limits_through_the_default_transmission():
    arm = Arm()
    lim = JointLimits.from_servos(arm)
    m = MotorLimits.mx64()
    assert lim.position_rad == arm.limits
    assert np.allclose(lim.velocity_rad_s, np.array(m.velocity_rad_s) / 6)
    # A gentler routing (motor pulleys twice the joint pulleys) allows faster joints.
    fast = JointLimits.from_servos(arm, Transmission.from_pulleys(ratios=np.full(6, 0.5)))
    assert np.all(np.array(fast.velocity_rad_s) > np.array(lim.velocity_rad_s))


def test_bad_limits_rejected():
    with pytest.raises(ValueError, match="velocity_rad_s"):
        MotorLimits((1.0,) * 5, (1.0,) * 6, (1.0,) * 6)
    with pytest.raises(ValueError, match="derating"):
        MotorLimits.mx64(derating=1.5)
    with pytest.raises(ValueError):
        JointLimits.from_servos(Arm()).scaled(velocity=2.0)
