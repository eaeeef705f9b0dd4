"""The clocks a stream is timed by: the wall clock, and a simulated bus's virtual time."""

import time

import numpy as np
import pytest

from tentacle.driver import ServoBus, SimulatedBus
from tentacle.driver.clock import WALL_CLOCK
from tentacle.driver.simbus import DEFAULT_INITIAL_TICKS


def test_wall_clock_is_monotonic_and_sleeps():
    t0 = WALL_CLOCK.now()
    WALL_CLOCK.sleep(0.01)
    WALL_CLOCK.sleep(-1.0)  # nothing, no error
    assert WALL_CLOCK.now() - t0 >= 0.009


def test_virtual_servos_move_only_when_the_clock_sleeps():
    with SimulatedBus(protocol=2, virtual_time=True) as sim, ServoBus(sim.port, protocol=2) as bus:
        bus.connect()
        bus.set_torque(True)
        goals = np.array(DEFAULT_INITIAL_TICKS) + 400
        bus.write_goals(goals)
        time.sleep(0.05)  # wall time passes: a virtual bus does not move with it
        assert np.array_equal(bus.read_positions(), DEFAULT_INITIAL_TICKS)
        clock = sim.clock()
        clock.sleep(0.05)
        mid = bus.read_positions()
        assert clock.now() == pytest.approx(0.05)
        assert np.all(mid > DEFAULT_INITIAL_TICKS) and np.all(mid < goals)
        # 400 ticks at the no-load 63 rpm (4300 ticks/s): well under a second of virtual time
        clock.sleep(1.0)
        assert np.array_equal(bus.read_positions(), goals)


def test_a_wall_clock_bus_has_no_virtual_clock():
    with SimulatedBus(protocol=1) as sim:
        with pytest.raises(ValueError, match="virtual time"):
            sim.clock()
        with pytest.raises(ValueError, match="virtual time"):
            sim._call("advance", 0.1)
