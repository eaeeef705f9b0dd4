"""The executor re-checks the swept motion against the scene before anything moves (issue 16).

The blended corners leave the planner's straight segments: a collision there must be found
from the control samples, and the time it names must agree with a dense reference.
"""

import numpy as np
import pytest
from scipy.spatial import cKDTree

from tentacle.driver import (
    DriverError,
    ExecuteSettings,
    Transmission,
    calibrate,
    check_collisions,
    execute,
    joint_positions,
    ticks_from_angle,
    time_parameterize,
)
from tests.driver.conftest import FREE, EventClock, StateChecker, ctrl_c, virtual_sim



@pytest.fixture(scope="module", params=[1, 2], ids=["protocol1", "protocol2"])
def sim(request):
    """These tests run in virtual time: ``execute(..., clock=clock)`` never sleeps."""
    yield from virtual_sim(request.param)

BALL_RAD = 0.01
# A path with a corner in joints 1 and 2 that the blended motion cuts by about 0.044 rad.
CORNER_PATH = np.array([[0.1, -0.2, 0.15, 0.05, 0.1, -0.05],
                        [0.6, -0.2, 0.15, 0.05, 0.1, -0.05],
                        [1.1, 0.1, 0.15, 0.05, 0.1, -0.05]])


def _place_at(sim, cal, q):
    ticks = ticks_from_angle(cal.apply(Transmission()).motor_from_joint(q))
    for sid, t in zip(sim.config.ids, ticks):
        sim.set_position(sid, int(t))


@pytest.fixture(scope="module")
def corner(limits):
    """A blended trajectory, the validity function of a ball that only its corner enters,
    and the first time the motion enters it (computed once per module)."""
    return _corner_obstacle(limits)


def _corner_obstacle(limits):
    """A blended trajectory and a joint-space ball that only its corner enters.

    The ball sits on the blended motion where it is farthest from the straight polyline, so
    the waypoints and the straight segments are free but the timed motion is not.
    """
    blended = time_parameterize(CORNER_PATH, limits, "blended")
    t = np.linspace(0.0, blended.duration_s, 4001)
    q = blended.sample(t)[0]
    exact = time_parameterize(CORNER_PATH, limits, "exact")
    line = exact.sample(np.linspace(0.0, exact.duration_s, 8001))[0]
    gap = cKDTree(line).query(q, p=np.inf)[0]  # each sample's max-norm distance to the line
    k = int(np.argmax(gap))
    assert gap[k] > 2 * BALL_RAD, "the corner must be cut by more than the ball"
    centre = q[k]

    def valid(Q):
        return np.max(np.abs(Q - centre), axis=1) > BALL_RAD

    # Dense reference: the first time the timed motion enters the ball, on a grid of
    # duration / 20000 refined 200 times inside the step where it first enters.
    fine = np.linspace(0.0, blended.duration_s, 20001)
    k = int(np.argmax(~valid(blended.sample(fine)[0])))
    assert k > 0
    finer = np.linspace(fine[k - 1], fine[k], 201)
    t_ref = float(finer[np.argmax(~valid(blended.sample(finer)[0]))])
    assert valid(line).all()  # the straight path (the planner's) is free
    return blended, valid, t_ref


def test_a_colliding_blended_corner_is_found_with_its_time(corner):
    traj, valid, t_ref = corner
    checker = StateChecker(valid)
    with pytest.raises(DriverError, match="collides at t = ") as exc:
        check_collisions(traj, checker, 0.01)
    assert exc.value.fault == "collision"
    t_named = float(str(exc.value).split("t = ")[1].split(" s")[0])
    assert abs(t_named - t_ref) <= 1.0 / traj.rate_hz + 1e-3
    # Every control-sample motion was checked, not only the waypoints.
    assert checker.n_motions == len(traj.times_s) - 1
    check_collisions(traj, FREE, 0.01)  # and a free scene passes


def test_execute_refuses_the_colliding_corner_before_sending(bus, sim, corner, clock):
    cal = calibrate(bus)
    _place_at(sim, cal, CORNER_PATH[0])
    traj, valid, _ = corner
    checker = StateChecker(valid)
    goals_before = {i: s["goal_ticks"] for i, s in sim.state().items()}
    with pytest.raises(DriverError, match="the trajectory collides at t = .* nothing was sent"):
        execute(traj, bus, cal, checker=checker, clock=clock)
    state = sim.state()
    assert not any(s["torque"] for s in state.values())
    assert {i: s["goal_ticks"] for i, s in state.items()} == goals_before


def test_no_checker_is_refused_unless_told(bus, sim, plan, limits, clock):
    cal = calibrate(bus)
    _place_at(sim, cal, plan.start)
    traj = time_parameterize(plan.path[:2], limits)
    with pytest.raises(DriverError, match="no collision checker"):
        execute(traj, bus, cal, clock=clock)
    assert not any(s["torque"] for s in sim.state().values())
    res = execute(traj, bus, cal, settings=ExecuteSettings(require_scene_check=False), clock=clock)
    assert res.status == "completed"


def test_the_approach_move_is_checked_swept_and_named(bus, sim, plan, limits, clock):
    cal = calibrate(bus)  # the arm rests at its zero pose, away from the start: an approach is needed
    traj = time_parameterize(plan.path[:2], limits)
    mid = 0.5 * plan.start  # on the straight approach from zero to the start
    checker = StateChecker(lambda Q: np.max(np.abs(Q - mid), axis=1) > 0.01)
    with pytest.raises(DriverError, match="the approach move to the start collides at t = "):
        execute(traj, bus, cal, checker=checker, clock=clock)
    assert not any(s["torque"] for s in sim.state().values())
    res = execute(traj, bus, cal, checker=FREE, clock=clock)
    assert res.approach_duration_s > 0.0 and res.status == "completed"


def test_progress_reports_every_read(bus, sim, plan, limits, clock):
    cal = calibrate(bus)
    _place_at(sim, cal, plan.start)
    traj = time_parameterize(plan.path, limits)
    seen = []
    res = execute(traj, bus, cal, checker=FREE, progress=seen.append, clock=clock)
    assert len(seen) == res.n_reads
    t = np.array([p.time_s for p in seen])
    assert np.all(np.diff(t) > 0) and t[-1] == pytest.approx(traj.duration_s, abs=1e-6)
    segs = [p.segment for p in seen]
    assert segs[0] == 0 and segs[-1] == traj.n_segments - 1 and segs == sorted(segs)
    assert all(p.phase == "trajectory" and np.isfinite(p.tracking_error_rad) for p in seen)


def test_interrupted_execution_reports_where_the_arm_stopped(bus, sim, plan, limits, clock):
    cal = calibrate(bus)
    _place_at(sim, cal, plan.start)
    traj = time_parameterize(plan.path, limits)
    clock = EventClock(clock, [(1.0, ctrl_c)])
    res = execute(traj, bus, cal, checker=FREE, clock=clock)
    assert res.status == "interrupted"
    now = joint_positions(bus, cal.apply(Transmission()))
    assert np.max(np.abs(res.final_q - now)) < np.radians(0.5)  # read after braking
    assert np.max(np.abs(res.final_q - plan.start)) > np.radians(1.0)  # not the pose before the motion
