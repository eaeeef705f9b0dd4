import numpy as np
import pytest
import ruckig
from hypothesis import given, settings, strategies as st

from tentacle.driver import DriverError, JointLimits, time_parameterize
from tentacle.driver.limits import check_joint_samples
from tentacle.ik.arm import Arm

LIMITS = JointLimits.from_servos(Arm())
POS = np.array(LIMITS.position_rad)
# The same per-joint box without the motors: its checks stay at the joints.
JOINT_BOX = JointLimits(LIMITS.position_rad, LIMITS.velocity_rad_s, LIMITS.acceleration_rad_s2,
                        LIMITS.jerk_rad_s3)
SPACES = pytest.mark.parametrize("space", ["motor", "joint"])


@st.composite
def paths(draw, max_k=6):
    k = draw(st.integers(2, max_k))
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    return rng.uniform(-0.9, 0.9, (k, 6)) * POS * draw(st.floats(0.05, 1.0))


def smooth_path(rng, k=6, noise=0.1):
    a, b = rng.uniform(-1.2, 1.2, 6), rng.uniform(-1.2, 1.2, 6)
    P = a + (b - a) * np.linspace(0, 1, k)[:, None]
    P[1:-1] += rng.normal(0, noise, (k - 2, 6))
    return P


def assert_within_limits(traj):
    t, q, qd, qdd = traj.samples()
    check_joint_samples(t, q, qd, qdd, traj.limits)  # raises DriverError on any violation
    # Also between control ticks.
    tf = np.linspace(0, traj.duration_s, 4 * len(t))
    qf, qdf, qddf = traj.sample(tf)
    check_joint_samples(tf, qf, qdf, qddf, traj.limits)
    if traj.space == "joint":  # the old timing also keeps the per-joint box
        check_joint_samples(tf, qf, qdf, qddf, JOINT_BOX)


@given(P=paths(), mode=st.sampled_from(["exact", "blended"]), space=st.sampled_from(["motor", "joint"]))
@settings(max_examples=60, deadline=None)
def test_every_sample_within_limits(P, mode, space):
    traj = time_parameterize(P, LIMITS, mode, is_valid_many=lambda Q: np.ones(len(Q), bool), space=space)
    assert traj.space == space
    assert_within_limits(traj)
    q0, qd0, _ = traj.sample(0.0)
    q1, qd1, _ = traj.sample(traj.duration_s)
    assert np.allclose(q0, P[0], atol=1e-9) and np.allclose(q1, P[-1], atol=1e-9)
    assert np.allclose(qd0, 0, atol=1e-9) and np.allclose(qd1, 0, atol=1e-9)


@SPACES
@given(P=paths())
@settings(max_examples=30, deadline=None)
def test_exact_passes_through_every_waypoint_on_the_control_grid(P, space):
    traj = time_parameterize(P, LIMITS, "exact", rate_hz=100, space=space)
    q, qd, _ = traj.sample(traj.waypoint_times_s)
    assert np.allclose(q, traj.waypoints, atol=1e-9)
    assert np.allclose(qd, 0.0, atol=1e-9)  # rest at every waypoint
    grid = traj.times_s
    for tw in traj.waypoint_times_s:  # segment durations are whole control periods
        assert np.min(np.abs(grid - tw)) < 1e-9


@SPACES
@given(P=paths())
@settings(max_examples=20, deadline=None)
def test_exact_stays_on_the_straight_segments(P, space):
    traj = time_parameterize(P, LIMITS, "exact", space=space)
    for k in range(traj.n_segments):
        a, b = traj.waypoints[k], traj.waypoints[k + 1]
        ts = np.linspace(traj.waypoint_times_s[k], traj.waypoint_times_s[k + 1], 25)
        q = traj.sample(ts)[0]
        d = (b - a) / np.linalg.norm(b - a)
        off = (q - a) - ((q - a) @ d)[:, None] * d
        assert np.max(np.abs(off)) < 1e-6


@SPACES
def test_blended_is_clearly_shorter_on_smooth_plans(space):
    rng = np.random.default_rng(1)
    ratios = []
    for _ in range(10):
        P = smooth_path(rng)
        e = time_parameterize(P, LIMITS, "exact", space=space)
        b = time_parameterize(P, LIMITS, "blended", is_valid_many=lambda Q: np.ones(len(Q), bool), space=space)
        assert b.duration_s <= e.duration_s + 1e-9
        ratios.append(b.duration_s / e.duration_s)
    assert np.mean(ratios) < 0.9


def _distance_to_polyline(Q, P):
    d = np.full(len(Q), np.inf)
    for a, b in zip(P[:-1], P[1:]):
        s = np.clip(((Q - a) @ (b - a)) / ((b - a) @ (b - a)), 0.0, 1.0)
        d = np.minimum(d, np.linalg.norm(Q - (a + s[:, None] * (b - a)), axis=1))
    return d


@SPACES
def test_blended_falls_back_to_exact_where_it_leaves_free_space(space):
    P = np.array([[0.0, 0, 0, 0, 0, 0], [1.0, 0.3, 0, 0, 0, 0], [1.3, 1.3, 0, 0, 0, 0]])
    free = time_parameterize(P, LIMITS, "blended", is_valid_many=lambda Q: np.ones(len(Q), bool), space=space)
    assert free.segment_blended.all() and free.fallback_segments == ()
    # Forbid a ball around where the blended motion strays furthest from the planner's
    # straight segments; the ball does not touch those segments.
    q = free.sample(np.linspace(0, free.duration_s, 2000))[0]
    dev = _distance_to_polyline(q, P)
    centre, radius = q[np.argmax(dev)], 0.5 * dev.max()
    assert radius > 1e-3

    def valid(Q):
        return np.linalg.norm(Q - centre, axis=1) > radius

    checked = time_parameterize(P, LIMITS, "blended", is_valid_many=valid, space=space)
    assert checked.fallback_segments != ()
    q = checked.sample(np.linspace(0, checked.duration_s, 4000))[0]
    assert valid(q).all()
    assert free.duration_s < checked.duration_s
    exact = time_parameterize(P, LIMITS, "exact", space=space)
    assert checked.duration_s <= exact.duration_s + 1e-9


@SPACES
def test_fallback_only_touches_the_offending_segments(space):
    rng = np.random.default_rng(3)
    P = smooth_path(rng, k=9, noise=0.05)
    free = time_parameterize(P, LIMITS, "blended", is_valid_many=lambda Q: np.ones(len(Q), bool), space=space)
    # Forbid the blended motion's furthest excursion within one late blended segment k only.
    b = free.segment_blended
    k = max(n for n in range(3, free.n_segments) if b[n])
    assert b.sum() >= 4 and b[:k - 1].any()
    ts = np.linspace(free.waypoint_times_s[k], free.waypoint_times_s[k + 1], 500)
    q = free.sample(ts)[0]
    dev = _distance_to_polyline(q, P)
    centre, radius = q[np.argmax(dev)], 0.5 * dev.max()

    def valid(Q):
        return np.linalg.norm(Q - centre, axis=1) > radius

    traj = time_parameterize(P, LIMITS, "blended", is_valid_many=valid, space=space)
    assert k in traj.fallback_segments
    assert set(traj.fallback_segments) <= {k - 1, k, k + 1}
    early = np.flatnonzero(b[:k - 1])  # blended segments before the fallback stay blended
    assert traj.segment_blended[early].all() and early.size
    assert valid(traj.sample(np.linspace(0, traj.duration_s, 4000))[0]).all()


class _NoCloudInput(ruckig.InputParameter):
    """An input whose intermediate_positions may never be set (the community edition would
    send them to a cloud service)."""

    created = 0

    def __init__(self, *a):
        super().__init__(*a)
        type(self).created += 1

    def __setattr__(self, name, value):
        if name == "intermediate_positions":
            raise AssertionError("intermediate_positions would call ruckig's cloud API")
        super().__setattr__(name, value)


class _NoCloudRuckig(ruckig.Ruckig):
    calls = 0

    def calculate(self, inp, *args):
        assert len(inp.intermediate_positions) == 0
        type(self).calls += 1
        return super().calculate(inp, *args)


def test_no_trajectory_call_needs_intermediate_positions(monkeypatch):
    monkeypatch.setattr(ruckig, "InputParameter", _NoCloudInput)
    monkeypatch.setattr(ruckig, "Ruckig", _NoCloudRuckig)
    rng = np.random.default_rng(0)
    P = smooth_path(rng, k=6)
    box = lambda Q: np.linalg.norm(Q - P[3], axis=1) > 0.05  # noqa: E731 (forces a fallback pass)
    for mode in ("exact", "blended"):
        for space in ("motor", "joint"):
            time_parameterize(P, LIMITS, mode, is_valid_many=box, space=space)
    assert _NoCloudInput.created > 0 and _NoCloudRuckig.calls > 0


def test_bad_inputs():
    with pytest.raises(ValueError, match="shape"):
        time_parameterize(np.zeros((1, 6)), LIMITS)
    with pytest.raises(ValueError, match="mode"):
        time_parameterize(np.zeros((2, 6)), LIMITS, mode="fast")
    with pytest.raises(ValueError, match="space"):
        time_parameterize(np.zeros((2, 6)), LIMITS, space="tendon")
    with pytest.raises(ValueError, match="motor limits"):
        time_parameterize(np.zeros((2, 6)), JOINT_BOX)
    with pytest.raises(DriverError, match="joint 2") as exc:
        time_parameterize(np.array([[0, 0, 0, 0, 0, 0], [0, 3.0, 0, 0, 0, 0]]), LIMITS)
    assert exc.value.fault == "joint_limit"


def test_a_path_that_does_not_move_gives_a_zero_length_trajectory():
    traj = time_parameterize(np.zeros((3, 6)), LIMITS)
    assert traj.duration_s == 0.0 and len(traj.times_s) == 1


@settings(max_examples=20, deadline=None)
@given(seed=st.integers(0, 2**31), mode=st.sampled_from(["exact", "blended"]))
def test_one_time_samples_the_batch_bit_for_bit(seed, mode):
    """A single time takes a path without the batch's arrays (a control cycle samples one
    time); it must give the batch's numbers exactly, at the segment ends too."""
    rng = np.random.default_rng(seed)
    tr = time_parameterize(rng.uniform(-1, 1, (5, 6)), LIMITS, mode, 200.0)
    ts = np.concatenate([rng.uniform(-0.2, tr.duration_s + 0.2, 60), tr.waypoint_times_s])
    Q, QD, QDD = tr.sample(ts)
    for k, t in enumerate(ts):
        q, qd, qdd = tr.sample(float(t))
        assert q.shape == qd.shape == qdd.shape == (6,)
        assert np.array_equal(q, Q[k]) and np.array_equal(qd, QD[k]) and np.array_equal(qdd, QDD[k])
