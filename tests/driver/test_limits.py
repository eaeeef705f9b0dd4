import numpy as np
import pytest

from tentacle.driver import JointLimits, MotorLimits, Transmission
from tentacle.ik.arm import Arm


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


def test_servo_limits_remember_the_motors_and_the_routing():
    arm = Arm()
    tr = Transmission.from_pulleys(ratios=np.linspace(0.5, 1.5, 6))
    lim = JointLimits.from_servos(arm, tr)
    assert lim.coupled and lim.motor == MotorLimits.mx64() and lim.transmission == tr
    half = lim.scaled(velocity=0.5, jerk=0.25)
    assert np.allclose(half.motor.velocity_rad_s, np.array(lim.motor.velocity_rad_s) * 0.5)
    assert np.allclose(half.motor.acceleration_rad_s2, lim.motor.acceleration_rad_s2)
    assert np.allclose(half.motor.jerk_rad_s3, np.array(lim.motor.jerk_rad_s3) * 0.25)
    assert half.transmission == tr
    box = JointLimits(lim.position_rad, lim.velocity_rad_s, lim.acceleration_rad_s2, lim.jerk_rad_s3)
    assert not box.coupled and box.scaled(0.5).motor is None
    with pytest.raises(ValueError, match="together"):
        JointLimits(lim.position_rad, lim.velocity_rad_s, lim.acceleration_rad_s2, lim.jerk_rad_s3,
                    motor=MotorLimits.mx64())


def test_samples_are_checked_at_the_motors_with_servo_limits():
    from tentacle.driver import DriverError
    from tentacle.driver.limits import check_joint_samples

    lim = JointLimits.from_servos(Arm())
    t = np.array([0.0, 0.01])
    z = np.zeros((2, 6))
    fast6 = np.zeros((2, 6))
    fast6[:, 5] = 3.0  # joint 6 alone at 3 rad/s: only motor 6 turns, within its 3.30 rad/s
    check_joint_samples(t, z, fast6, z, lim)
    with pytest.raises(DriverError, match="joint 6 velocity") as exc:  # the old box: 0.55 rad/s
        check_joint_samples(t, z, fast6, z, JointLimits(lim.position_rad, lim.velocity_rad_s,
                                                        lim.acceleration_rad_s2, lim.jerk_rad_s3))
    assert exc.value.fault == "joint_limit"
    adding = np.full((2, 6), 0.6)  # motor 6 sees 3.6 rad/s
    with pytest.raises(DriverError, match="motor 6 velocity") as exc:
        check_joint_samples(t, z, adding, z, lim)
    assert exc.value.fault == "motor_limit"
