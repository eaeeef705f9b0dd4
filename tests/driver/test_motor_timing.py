"""Timing in motor space (issue 17): the servos' limits hold at the motors, phi = C q."""

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from tentacle.core.profiles import rest_to_rest_time_s
from tentacle.driver import DriverError, JointLimits, MotorLimits, Transmission, check_trajectory, time_parameterize
from tentacle.driver.limits import LIMIT_ATOL, LIMIT_RTOL, check_joint_samples
from tentacle.driver.ruckig_input import TimingSpace
from tentacle.driver.timing import segment_optimum_times_s
from tentacle.ik.arm import Arm

ARM = Arm()
LIMITS = JointLimits.from_servos(ARM)
POS = np.array(LIMITS.position_rad)
V_MOTOR = LIMITS.motor.velocity_rad_s[0]


def always_valid(Q):
    return np.ones(len(Q), dtype=bool)


@st.composite
def routings(draw):
    """Random pulley ratios (per tendon and joint) and wrapping signs."""
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    ratios = rng.uniform(0.4, 2.5, (6, 6))
    signs = rng.choice([-1.0, 1.0], (6, 6))
    return Transmission.from_pulleys(ratios, signs)


@st.composite
def paths(draw, max_k=6, reach=0.9):
    k = draw(st.integers(2, max_k))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    return rng.uniform(-reach, reach, (k, 6)) * POS * draw(st.floats(0.05, 1.0))


def motor_rates_within(traj, motor: MotorLimits, C):
    """The slow reference check: every motor's v, a and jerk on a grid 4x finer than the
    control rate, against its own limit."""
    t = np.linspace(0.0, traj.duration_s, 4 * len(traj.times_s) + 1)
    q, qd, qdd = traj.sample(t)
    assert np.all(np.abs(q) <= POS * (1 + LIMIT_RTOL) + LIMIT_ATOL)
    jerk = np.diff(qdd, axis=0) / np.diff(t)[:, None] if len(t) > 1 else np.zeros((0, 6))
    for x, bound in ((qd, motor.velocity_rad_s), (qdd, motor.acceleration_rad_s2), (jerk, motor.jerk_rad_s3)):
        phi_rate = x @ C.T
        assert np.all(np.abs(phi_rate) <= np.array(bound) * (1 + LIMIT_RTOL) + LIMIT_ATOL)
    check_joint_samples(t, q, qd, qdd, traj.limits)  # the library's check agrees


@given(tr=routings(), P=paths(), mode=st.sampled_from(["exact", "blended"]))
@settings(max_examples=40, deadline=None)
def test_no_motor_exceeds_its_limits_under_random_pulleys(tr, P, mode):
    limits = JointLimits.from_servos(ARM, tr)
    traj = time_parameterize(P, limits, mode, is_valid_many=always_valid)
    assert traj.space == "motor"
    motor_rates_within(traj, limits.motor, tr.C)
    assert np.allclose(traj.sample(traj.duration_s)[0], P[-1], atol=1e-9)
    # The motion ends on the control grid: its last goal is the plan's goal, at rest.
    assert traj.times_s[-1] == pytest.approx(traj.duration_s, abs=1e-9)
    q_end, qd_end, _ = traj.sample(traj.times_s[-1])
    assert np.allclose(q_end, P[-1], atol=1e-9) and np.allclose(qd_end, 0.0, atol=1e-9)


@given(P=paths(max_k=5, reach=0.995), mode=st.sampled_from(["exact", "blended"]))
@settings(max_examples=25, deadline=None)
def test_paths_at_the_joint_limits_stay_within_them(P, mode):
    traj = time_parameterize(P, LIMITS, mode, is_valid_many=always_valid)
    motor_rates_within(traj, LIMITS.motor, LIMITS.transmission.C)


@pytest.mark.parametrize("joint", [0, 5])
def test_joint_1_or_6_alone_runs_at_the_full_motor_speed(joint):
    # Joint 1 turns every motor by the same amount, joint 6 only motor 6: either may run
    # at 3.30 rad/s, where the per-joint share allows 0.55 rad/s.
    P = np.zeros((2, 6))
    P[1, joint] = 2.0
    traj = time_parameterize(P, LIMITS)
    peak = np.max(np.abs(traj.sample(np.linspace(0, traj.duration_s, 2001))[1][:, joint]))
    # Just below the limit: the duration is rounded up to whole control periods.
    assert 0.97 * V_MOTOR < peak <= V_MOTOR * (1 + LIMIT_RTOL)
    old = time_parameterize(P, LIMITS, space="joint")
    old_peak = np.max(np.abs(old.sample(np.linspace(0, old.duration_s, 2001))[1][:, joint]))
    assert 0.97 * V_MOTOR / 6 < old_peak <= V_MOTOR / 6 * (1 + LIMIT_RTOL)


def test_joints_adding_up_on_motor_6_need_the_share():
    P = np.array([np.zeros(6), np.full(6, 0.2)])  # motor 6 turns by 1.2 rad
    new, old = time_parameterize(P, LIMITS), time_parameterize(P, LIMITS, space="joint")
    assert new.duration_s == pytest.approx(old.duration_s, abs=1e-9)


@given(tr=routings(), P=paths())
@settings(max_examples=30, deadline=None)
def test_exact_mode_is_its_closed_form_optimum_up_to_the_control_period(tr, P):
    limits = JointLimits.from_servos(ARM, tr)
    traj = time_parameterize(P, limits, "exact", rate_hz=100.0)
    best = segment_optimum_times_s(traj.waypoints, limits)
    got = np.diff(traj.waypoint_times_s)
    assert np.all(got >= best - 1e-9) and np.all(got < best + 0.01 + 1e-9)


def test_path_limits_are_the_tightest_motor_along_the_segment():
    tr = Transmission.from_pulleys(np.linspace(0.5, 2.0, 6))
    limits = JointLimits.from_servos(ARM, tr)
    sp = TimingSpace.of(limits)
    dq = np.array([0.3, -0.2, 0.5, 0.1, -0.4, 0.25])
    v, a, j = sp.path_limits(dq)
    dphi = np.abs(tr.C @ dq)
    assert dphi[4] == pytest.approx(0.0, abs=1e-15)  # motor 5 does not turn: it bounds nothing
    moving = dphi > 1e-12
    assert v == pytest.approx(np.min(np.array(limits.motor.velocity_rad_s)[moving] / dphi[moving]), rel=1e-12)
    assert np.max(v * dphi / np.array(limits.motor.velocity_rad_s)) == pytest.approx(1.0, rel=1e-12)
    assert segment_optimum_times_s(np.vstack([np.zeros(6), dq]), limits)[0] == pytest.approx(
        rest_to_rest_time_s(1.0, v, a, j), rel=1e-12)


def test_blended_maps_back_through_the_exact_inverse():
    rng = np.random.default_rng(4)
    P = np.cumsum(rng.normal(0.0, 0.2, (6, 6)), axis=0)
    P = np.clip(P, -0.9 * POS, 0.9 * POS)
    traj = time_parameterize(P, LIMITS, "blended", is_valid_many=always_valid)
    assert traj.segment_blended.any()
    q, _, _ = traj.sample(traj.waypoint_times_s)
    assert np.allclose(q, traj.waypoints, atol=1e-9)  # passes through every waypoint
    sp = TimingSpace.of(LIMITS)
    X = sp.from_joint(q)
    assert np.allclose(sp.joint_from(X), q, atol=1e-12)


def test_blended_corners_outside_the_joint_limits_fall_back_to_exact():
    # Motor-space corners are not bounded by the joint box: this one, next to joint 2's
    # limit, crosses it when the limits are 0.5 rad wider; with the real limits it falls back.
    rng = np.random.default_rng(0)
    rng.uniform(-1, 1, (3, 6))
    P = rng.uniform(-1, 1, (3, 6)) * POS * 0.99
    P[1, 1] = POS[1] * 0.999
    wide = JointLimits(tuple(POS + 0.5), LIMITS.velocity_rad_s, LIMITS.acceleration_rad_s2,
                       LIMITS.jerk_rad_s3, LIMITS.motor, LIMITS.transmission)
    loose = time_parameterize(P, wide, "blended", is_valid_many=always_valid)
    assert loose.fallback_segments == ()
    assert np.max(np.abs(loose.sample(np.linspace(0, loose.duration_s, 3000))[0][:, 1])) > POS[1]
    traj = time_parameterize(P, LIMITS, "blended", is_valid_many=always_valid)
    assert traj.fallback_segments != ()
    q = traj.sample(np.linspace(0, traj.duration_s, 5000))[0]
    assert np.all(np.abs(q) <= POS)


def test_the_executor_refuses_a_trajectory_faster_than_its_motors():
    # Timed for servos without the derating, checked against the derated ones: refused.
    fast = JointLimits.from_servos(ARM, motor=MotorLimits.mx64(derating=1.0))
    traj = time_parameterize(np.array([np.zeros(6), np.r_[0.0, 0, 0, 0, 0, 1.0]]), fast)
    tr = Transmission()
    with pytest.raises(DriverError, match="motor 6") as exc:
        check_trajectory(traj, tr, (-1_000_000, 1_000_000), (1, 2, 3, 4, 5, 6), MotorLimits.mx64())
    assert exc.value.fault == "motor_limit"
    check_trajectory(traj, tr, (-1_000_000, 1_000_000), (1, 2, 3, 4, 5, 6), MotorLimits.mx64(derating=1.0))


def test_check_catches_a_motor_jerk_violation():
    t = np.arange(4) * 0.01
    qdd = np.zeros((4, 6))
    qdd[2:, 5] = 1.0  # motor 6's acceleration jumps by 1 rad/s^2 in 10 ms: 100 rad/s^3
    z = np.zeros((4, 6))
    with pytest.raises(DriverError, match="motor 6 jerk") as exc:
        check_joint_samples(t, z, z, qdd, LIMITS)
    assert exc.value.fault == "motor_limit"


def test_motor_timing_is_much_faster_on_plan_like_paths():
    rng = np.random.default_rng(7)
    ratios = {"exact": [], "blended": []}
    for _ in range(8):
        a, b = rng.uniform(-0.6, 0.6, 6) * POS, rng.uniform(-0.6, 0.6, 6) * POS
        P = a + (b - a) * np.linspace(0, 1, 5)[:, None]
        P[1:-1] += rng.normal(0, 0.15, (3, 6))
        P = np.clip(P, -0.95 * POS, 0.95 * POS)
        for mode in ratios:
            old = time_parameterize(P, LIMITS, mode, is_valid_many=always_valid, space="joint")
            new = time_parameterize(P, LIMITS, mode, is_valid_many=always_valid)
            ratios[mode].append(old.duration_s / new.duration_s)
    assert np.median(ratios["exact"]) > 1.5 and np.median(ratios["blended"]) > 1.3


@pytest.mark.parametrize("seed", [0, 1])
def test_tracking_keeps_every_motor_within_its_limits_under_random_pulleys(seed):
    from tentacle import env
    from tentacle.driver import TrackSettings, synthetic_hand_motion, track

    P_TARGET, D_TARGET = np.array([0.2405, -0.033, 0.022]), np.array([1.0, 0.0, 0.0])
    scene = env.Scene(name="free", targets=(env.Target("t", tuple(P_TARGET), tuple(D_TARGET)),))
    rng = np.random.default_rng(seed)
    tr = Transmission.from_pulleys(rng.uniform(0.4, 2.5, (6, 6)), rng.choice([-1.0, 1.0], (6, 6)))
    motion = synthetic_hand_motion(np.eye(4), 2.0, np.random.default_rng(seed))
    r = track(scene, "t", motion, rate_hz=200, arm=ARM, transmission=tr,
              settings=TrackSettings(check_collisions=False))
    rec = r.records
    m, C = MotorLimits.mx64(), tr.C
    for x, bound in ((rec["qd"], m.velocity_rad_s), (rec["qdd"], m.acceleration_rad_s2),
                     (np.diff(rec["qdd"], axis=0) * 200.0, m.jerk_rad_s3)):
        assert np.all(np.abs(x @ C.T) <= np.array(bound) * (1 + 1e-6) + 1e-6)
    assert np.max(np.abs(rec["qd"] @ C.T)) > 0.0
