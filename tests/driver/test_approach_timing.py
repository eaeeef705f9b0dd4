"""time_parameterize with an approach (issue 23): the approach is one motion along its
straight joint-space pieces, the stand-off is reached at rest, the limits hold."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tentacle import ik
from tentacle.driver import time_parameterize
from tentacle.driver.limits import JointLimits
from tentacle.driver.limits import check_joint_samples
from tentacle.planner import approach as ap
from tests.planner.fakes import BoxChecker

ARM = ik.Arm()
LIMITS = JointLimits.from_servos(ARM)


@pytest.fixture(scope="module")
def approach_path():
    """A path start -> corner -> stand-off, then a traced 30 mm approach; (path, k, p, d)."""
    p, d = ARM.fk(np.array([0.5, -0.4, 0.3, 0.6, -0.5, 0.4]))
    found, _ = ap.find_approaches(ik.solve(ARM, p, d), ARM, BoxChecker(ARM), 0.03, 0.005, 0.01)
    tr = found.traces[0]
    head = np.array([np.zeros(6), 0.5 * tr.standoff + np.array([0.2, 0, 0, 0, 0.1, 0])])
    return np.vstack([head, tr.path]), len(head), p, d


def _near_pieces(Q, P, tol):
    """Every row of Q lies within ``tol`` (radians, max norm) of the polyline P."""
    for q in Q:
        best = np.inf
        for a, b in zip(P[:-1], P[1:]):
            f = np.clip((q - a) @ (b - a) / ((b - a) @ (b - a)), 0, 1)
            best = min(best, float(np.max(np.abs(a + f * (b - a) - q))))
        assert best <= tol, best


@pytest.mark.parametrize("mode", ["exact", "blended"])
def test_the_approach_is_one_straight_motion_within_the_limits(approach_path, mode):
    P, k, p, d = approach_path
    traj = time_parameterize(P, LIMITS, mode, is_valid_many=BoxChecker(ARM).is_valid_many,
                             approach_start_index=k)
    assert np.allclose(traj.waypoints, P)
    assert np.all(np.diff(traj.waypoint_times_s) > 0)
    t_k = traj.waypoint_times_s[k]
    q_k, qd_k, _ = traj.sample(t_k)
    assert np.allclose(q_k, P[k]) and np.allclose(qd_k, 0.0)  # at rest: no corner cut into it
    ts = np.linspace(t_k, traj.duration_s, 300)
    q, qd, qdd = traj.sample(ts)
    # through every sample at its time, and within a hair of the certified straight pieces
    for j in range(k, len(P)):
        assert np.allclose(traj.sample(traj.waypoint_times_s[j])[0], P[j], atol=1e-9)
    _near_pieces(q, P[k:], 2e-4)
    dist, ang = ap.line_errors(ARM, q, p, d)
    assert dist.max() <= 0.5e-3 and np.degrees(ang.max()) <= 0.5
    assert np.all(np.linalg.norm(qd[1:-1], axis=1) > 0)  # it never stops inside the approach
    t, Q, QD, QDD = traj.samples()  # the executor's own check of the control-rate samples
    check_joint_samples(t, Q, QD, QDD, LIMITS)
    assert traj.duration_s * traj.rate_hz == pytest.approx(round(traj.duration_s * traj.rate_hz))  # on the grid
    # one motion is faster than stopping at every sample of the approach
    stops = time_parameterize(P[k:], LIMITS, "exact")
    one = time_parameterize(P[k:], LIMITS, "exact", approach_start_index=0)
    assert one.duration_s < stops.duration_s
    assert np.allclose(one.sample(one.duration_s)[0], P[-1])


def test_a_bad_approach_index_is_refused(approach_path):
    P, _, _, _ = approach_path
    for k in (-1, len(P) - 1, len(P) + 3):
        with pytest.raises(ValueError, match="approach_start_index"):
            time_parameterize(P, LIMITS, "exact", approach_start_index=k)


q_reach = st.lists(st.floats(-0.8, 0.8), min_size=6, max_size=6).map(lambda v: np.array(v) * np.array(ARM.limits))


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(q=q_reach, mode=st.sampled_from(["exact", "blended"]))
def test_the_timed_approach_stays_on_the_line(q, mode):
    """What the servos are sent, not only the planned polyline: the timed approach sampled
    every millisecond keeps the tip within 0.5 mm of the line and the direction within
    0.5 deg of d, for any reachable pose and every offered trace."""
    p, d = ARM.fk(q)
    found, _ = ap.find_approaches(ik.solve(ARM, p, d, degrade_to=5), ARM, BoxChecker(ARM), 0.03, 0.005, 0.01)
    for tr in found.traces[:3]:
        head = np.array([tr.standoff + np.array([0.1, -0.1, 0.05, 0.0, 0.0, 0.0]), tr.standoff])
        head = np.clip(head, -np.array(ARM.limits), np.array(ARM.limits))
        if np.max(np.abs(head[0] - head[1])) <= 1e-9:
            continue
        P = np.vstack([head[:1], tr.path])
        traj = time_parameterize(P, LIMITS, mode, is_valid_many=BoxChecker(ARM).is_valid_many,
                                 approach_start_index=1)
        t_k = traj.waypoint_times_s[1]
        Q, _, _ = traj.sample(np.arange(t_k, traj.duration_s + 1e-3, 1e-3))
        dist, ang = ap.line_errors(ARM, Q, p, d)
        assert dist.max() <= 0.5e-3, f"timed tip {dist.max() * 1e3:.3f} mm off the line"
        assert np.degrees(ang.max()) <= 0.5


def _off_pieces(traj, P, t0):
    """Largest joint distance (radians) of the timed motion after ``t0`` from the polyline P."""
    q, _, _ = traj.sample(np.arange(t0, traj.duration_s, 2e-3))
    A, D = P[:-1], np.diff(P, axis=0)
    f = np.clip(np.einsum("nij,ij->ni", q[:, None, :] - A[None], D) / np.einsum("ij,ij->i", D, D)[None], 0, 1)
    return float(np.abs(A[None] + f[..., None] * D[None] - q[:, None, :]).max(axis=2).min(axis=1).max())


@pytest.mark.parametrize("mode", ["exact", "blended"])
def test_an_approach_whose_smooth_curve_would_leave_its_pieces_stops_at_the_turn(mode):
    """Samples turning sharply (here a right angle, the last at joint 6's limit): a spline
    through them overshoots the certified straight pieces and the limit, so the approach
    stops at the turn and each side is timed on its own (here: its straight piece)."""
    lim = np.array(ARM.limits)
    a = np.array([0.3, -0.4, 0.2, 0.5, -0.5, lim[5] - 0.2])
    b = a + np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.2])  # up to the limit of joint 6
    c = b + np.array([0.0, 0.0, 0.0, 0.0, 0.15, 0.0])
    P = np.array([np.zeros(6), a, b, c])
    traj = time_parameterize(P, LIMITS, mode, is_valid_many=BoxChecker(ARM).is_valid_many,
                             approach_start_index=1)
    t_k = traj.waypoint_times_s[1]
    assert _off_pieces(traj, P[1:], t_k) <= 1e-9  # on the certified pieces
    q, _, _ = traj.sample(np.arange(t_k, traj.duration_s, 1e-3))
    assert np.all(np.abs(q) <= lim + 1e-12)
    assert set(traj.fallback_segments) >= {1, 2} and not traj.segment_blended[1:].any()
    for j in range(1, len(P)):  # it stops at each sample
        assert np.allclose(traj.sample(traj.waypoint_times_s[j])[1], 0.0, atol=1e-9)


def test_a_smooth_approach_stays_within_the_curve_tolerance_of_its_pieces(approach_path):
    from tentacle.driver.timing import APPROACH_CURVE_TOL_RAD

    P, k, _, _ = approach_path
    traj = time_parameterize(P, LIMITS, "exact", approach_start_index=k)
    assert traj.segment_blended[k:].all() and not traj.fallback_segments  # one smooth motion
    assert _off_pieces(traj, P[k:], traj.waypoint_times_s[k]) <= APPROACH_CURVE_TOL_RAD


def test_a_split_approach_stops_only_at_its_sharp_turn():
    lim = np.array(ARM.limits)
    a = np.array([0.3, -0.4, 0.2, 0.5, -0.5, 0.4])
    run1 = a + np.outer(np.linspace(0, 0.1, 6), np.eye(6)[5])  # straight along joint 6
    run2 = run1[-1] + np.outer(np.linspace(0, 0.08, 5)[1:], np.eye(6)[4])  # then joint 5
    P = np.vstack([np.zeros(6), run1, run2])
    traj = time_parameterize(P, LIMITS, "exact", approach_start_index=1)
    stops = np.all(traj.waypoint_velocities[2:-1] == 0.0, axis=1)
    assert stops.sum() == 1 and stops[len(run1) - 2]  # at the corner only
    assert _off_pieces(traj, P[1:], traj.waypoint_times_s[1]) <= 1e-9
    q, _, _ = traj.sample(np.arange(traj.waypoint_times_s[1], traj.duration_s, 1e-3))
    assert np.all(np.abs(q) <= lim)
