"""The driver end to end through dynamixel-sdk and pyserial against the simulated bus, both protocols."""

import time

import numpy as np
import pytest

from tentacle.driver import DriverError, ServoBus, SimulatedBus
from tentacle.driver.simbus import DEFAULT_INITIAL_TICKS


def test_connect_pings_and_reads(bus, sim):
    assert bus.ping() == {i: bus.table.model_number for i in bus.config.ids}
    assert np.array_equal(bus.read_positions(), DEFAULT_INITIAL_TICKS)
    state = sim.state()
    assert all(s["multi_turn"] for s in state.values())  # connect set the position mode


def test_goals_are_reached(bus, sim):
    bus.set_torque(True)
    goals = np.array([2100, 1900, -300, 5000, 2048, 4095])
    bus.write_goals(goals)
    for _ in range(400):  # poll the state, no timing assumption beyond "eventually"
        if np.array_equal(bus.read_positions(), goals):
            break
        time.sleep(0.02)
    else:
        pytest.fail(f"servos did not reach {goals}: {bus.read_positions()}")


def test_torque_off_servo_does_not_move(bus, sim):
    bus.write_goals([0, 0, 0, 0, 0, 0])
    for _ in range(50):
        bus.read_positions()
    assert np.array_equal(bus.read_positions(), DEFAULT_INITIAL_TICKS)


def test_goal_outside_servo_range_is_never_sent(bus, sim):
    before = sim.state()[1]["packets"]
    with pytest.raises(DriverError, match="servo 4") as exc:
        bus.write_goals([0, 0, 0, bus.tick_range[1] + 1, 0, 0])
    assert exc.value.fault == "motor_limit" and exc.value.servo_id == 4
    assert sim.state()[1]["packets"] == before


@pytest.mark.parametrize("fault", ["no_reply", "unplugged"])
def test_a_silent_servo_is_named(bus, sim, fault):
    sim.inject(3, fault)
    with pytest.raises(DriverError, match="servo 3 does not answer") as exc:
        bus.read_positions()
    assert exc.value.servo_id == 3 and exc.value.fault == "no_reply"


def test_corrupt_replies_fail_after_bounded_retries(bus, sim):
    sim.inject(5, "corrupt")
    with pytest.raises(DriverError, match="corrupt") as exc:
        bus.read_positions()
    assert exc.value.servo_id == 5 and exc.value.fault == "corrupt_reply"


@pytest.mark.parametrize("fault", ["no_reply", "corrupt"])
def test_transient_faults_are_retried(bus, sim, fault):
    sim.inject(2, fault, count=2)  # fewer than the 3 attempts (group read + retries)
    assert np.array_equal(bus.read_positions(), DEFAULT_INITIAL_TICKS)


@pytest.mark.parametrize("fault", ["overload", "overheating", "angle_limit", "voltage"])
def test_error_bits_are_named(bus, sim, fault):
    sim.inject(6, fault)
    with pytest.raises(DriverError, match=f"servo 6 reports {fault}") as exc:
        bus.read_positions()
    assert exc.value.servo_id == 6 and exc.value.fault == fault


def test_angle_limit_from_a_real_out_of_range_goal(sim):
    """Single-turn mode: a goal beyond 4095 makes the servo itself raise its angle-limit error."""
    for i, t in zip(sim.config.ids, DEFAULT_INITIAL_TICKS):
        sim.inject(i, "clear")
        sim.set_position(i, t)
    with ServoBus(sim.port, protocol=sim.config.protocol, multi_turn=False) as b:
        b.connect()
        assert b.tick_range == (0, 4095)
        ct = b.table
        # Bypass write_goals' own check to see the servo's reaction (it is what a bad
        # firmware setting would cause).
        with pytest.raises(DriverError) as exc:
            b._write(2, ct.goal_position, ct.goal_position_size, 5000, "goal position")
        assert exc.value.fault == "angle_limit" and exc.value.servo_id == 2
        b._write(2, ct.goal_position, ct.goal_position_size, 2000, "goal position")
        b.read_positions()  # the error cleared with a valid goal
        b.config  # keep the bus in multi-turn for the next tests
    with ServoBus(sim.port, protocol=sim.config.protocol) as b:
        b.connect()


def test_model_mismatch_is_refused():
    with SimulatedBus(protocol=2, model_number=1020) as sim, ServoBus(sim.port, protocol=2) as b:
        with pytest.raises(DriverError, match="model 1020") as exc:
            b.connect()
        assert exc.value.fault == "model_mismatch" and exc.value.servo_id == 1


def test_wrong_port_is_a_driver_error():
    with pytest.raises(DriverError, match="cannot open") as exc:
        ServoBus("/dev/does-not-exist-tentacle").open()
    assert exc.value.fault == "port"


def test_scan_reports_silent_servos_without_raising(bus, sim):
    sim.inject(4, "unplugged")
    found = bus.scan()
    assert found[4] is None and found[1] == bus.table.model_number
