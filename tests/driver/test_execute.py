"""Executing trajectories on the simulated bus: checks before sending, tracking, faults, Ctrl-C."""

import numpy as np
import pytest

from tentacle.driver import (
    Calibration,
    DriverError,
    ExecuteSettings,
    ServoBus,
    Transmission,
    calibrate,
    execute,
    joint_positions,
    ticks_from_angle,
    time_parameterize,
)
from tests.driver.conftest import FREE, EventClock, StateChecker, always_valid, ctrl_c, virtual_sim



@pytest.fixture(scope="module", params=[1, 2], ids=["protocol1", "protocol2"])
def sim(request):
    """These tests run in virtual time: ``execute(..., clock=clock)`` never sleeps."""
    yield from virtual_sim(request.param)


def _place_at(sim, cal, q):
    """Put the simulated arm at joint angles ``q`` (as if moved there by hand)."""
    ticks = ticks_from_angle(cal.apply(Transmission()).motor_from_joint(q))
    for sid, t in zip(sim.config.ids, ticks):
        sim.set_position(sid, int(t))


def _full(plan, limits):
    return time_parameterize(plan.path, limits, "exact")


def _short(plan, limits, mode="exact"):
    """The example plan's first segment (about a second)."""
    return time_parameterize(plan.path[:2], limits, mode, is_valid_many=always_valid)


def test_executes_exact_and_blended_to_the_goal(bus, sim, plan, limits, clock):
    cal = calibrate(bus)
    for mode in ("exact", "blended"):
        traj = time_parameterize(plan.path, limits, mode, is_valid_many=always_valid)
        res = execute(traj, bus, cal, checker=FREE, clock=clock)
        assert res.status == "completed"
        assert res.n_cycles >= len(traj.times_s) and res.n_reads > 0
        # One tick of quantisation per motor, seen through C^-1: well under half a degree.
        assert np.all(res.final_error_rad < np.radians(0.5))
        assert np.all(np.isfinite(res.tracking_error_max_rad))
    assert all(s["torque"] for s in sim.state().values())  # at_end="hold"


def test_release_at_end(bus, sim, plan, limits, clock):
    cal = calibrate(bus)
    _place_at(sim, cal, plan.start)
    traj = _short(plan, limits)
    res = execute(traj, bus, cal, checker=FREE, settings=ExecuteSettings(at_end="release"), clock=clock)  # no approach
    assert res.approach_duration_s == 0.0
    assert not any(s["torque"] for s in sim.state().values())


def test_refuses_without_calibration(bus, sim, plan, limits, clock):
    with pytest.raises(DriverError, match="calibrate") as exc:
        execute(_short(plan, limits), bus, None, checker=FREE, clock=clock)
    assert exc.value.fault == "not_calibrated"
    assert not any(s["torque"] for s in sim.state().values())


def test_uncalibrated_when_told(bus, sim, plan, limits, clock):
    _place_at(sim, Calibration(offsets_rad=(0.0,) * 6), plan.start)
    res = execute(_short(plan, limits), bus, None, checker=FREE, settings=ExecuteSettings(allow_uncalibrated=True), clock=clock)
    assert res.status == "completed"


def test_approach_is_collision_checked_or_refused(bus, sim, plan, limits, clock):
    cal = calibrate(bus)  # the arm is at its zero pose, away from the plan's start
    traj = _short(plan, limits)
    with pytest.raises(DriverError, match="approach move is disabled") as exc:
        execute(traj, bus, cal, settings=ExecuteSettings(approach=False), clock=clock)
    assert exc.value.fault == "not_at_start"
    with pytest.raises(DriverError, match="no collision checker"):
        execute(traj, bus, cal, clock=clock)
    with pytest.raises(DriverError, match="collides") as exc:
        execute(traj, bus, cal, checker=StateChecker(lambda Q: np.linalg.norm(Q - 0.5 * plan.start, axis=1) > 0.02), clock=clock)
    assert exc.value.fault == "collision"
    assert not any(s["torque"] for s in sim.state().values())  # nothing was sent
    res = execute(traj, bus, cal, checker=FREE, clock=clock)
    assert res.approach_duration_s > 0.0
    assert np.allclose(joint_positions(bus, cal.apply(Transmission())), plan.path[1], atol=np.radians(0.5))


def test_motor_limit_violation_is_refused_before_sending(sim, plan, limits, clock):
    with ServoBus(sim.port, protocol=sim.config.protocol, multi_turn=False) as b:
        b.connect()
        b.set_torque(False)
        cal = Calibration(offsets_rad=(0.0,) * 6)
        # Motor 6 turns by the sum of all joints: 6 x 0.6 rad = 206 deg, past tick 4095.
        P = np.array([np.zeros(6), np.full(6, 0.6)])
        traj = time_parameterize(P, limits)
        before = sim.state()[1]["packets"]
        with pytest.raises(DriverError, match="servo 6") as exc:
            execute(traj, b, cal, checker=FREE, clock=clock)
        assert exc.value.fault == "motor_limit"
        after = sim.state()[1]["packets"]
        assert after == before  # refused before a single packet was sent
        b.connect()  # no-op reconfiguration check
    with ServoBus(sim.port, protocol=sim.config.protocol) as b:
        b.connect()  # back to multi-turn for the next tests


def test_a_servo_that_stops_answering_stops_the_motion(bus, sim, plan, limits, clock):
    cal = calibrate(bus)
    _place_at(sim, cal, plan.start)
    traj = _full(plan, limits)
    clock = EventClock(clock, [(0.4, lambda: sim.inject(4, "unplugged"))])
    with pytest.raises(DriverError, match="servo 4") as exc:
        execute(traj, bus, cal, checker=FREE, settings=ExecuteSettings(on_fault="release"), clock=clock)
    assert clock.fired == 1
    assert exc.value.fault == "no_reply" and exc.value.servo_id == 4
    state = sim.state()
    assert not any(state[i]["torque"] for i in (1, 2, 3, 5, 6))  # released the others


def test_overload_during_motion(bus, sim, plan, limits, clock):
    cal = calibrate(bus)
    _place_at(sim, cal, plan.start)
    traj = _full(plan, limits)
    clock = EventClock(clock, [(0.4, lambda: sim.inject(2, "overload"))])
    with pytest.raises(DriverError, match="servo 2 reports overload"):
        execute(traj, bus, cal, checker=FREE, clock=clock)
    assert clock.fired == 1


def test_stuck_servo_is_a_tracking_fault(bus, sim, plan, limits, clock):
    cal = calibrate(bus)
    _place_at(sim, cal, plan.start)
    sim.inject(1, "stuck")
    with pytest.raises(DriverError, match="servo 1 lags") as exc:
        execute(_short(plan, limits), bus, cal, checker=FREE,
                settings=ExecuteSettings(max_tracking_error_rad=0.05), clock=clock)
    assert exc.value.fault == "tracking"


def test_ctrl_c_brakes_and_holds(bus, sim, plan, limits, clock):
    cal = calibrate(bus)
    _place_at(sim, cal, plan.start)
    traj = _full(plan, limits)
    clock = EventClock(clock, [(0.5, ctrl_c)])
    res = execute(traj, bus, cal, checker=FREE, clock=clock)
    assert res.status == "interrupted"
    state = sim.state()
    assert all(s["torque"] for s in state.values())  # holding
    goals = np.array([state[i]["goal_ticks"] for i in bus.config.ids])
    lo, hi = bus.tick_range
    assert np.all((goals >= lo) & (goals <= hi))
