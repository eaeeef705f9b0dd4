"""Shared fixtures of the driver tests: the example plan and one simulated bus per protocol."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from driver import JointLimits, ServoBus, SimulatedBus, load_plan
from driver.simbus import DEFAULT_INITIAL_TICKS

DATA = Path(__file__).parent / "data"
EXAMPLE_PLAN = DATA / "example_plan.json"


def always_valid(Q):
    return np.ones(len(Q), dtype=bool)


@pytest.fixture(scope="session")
def plan():
    return load_plan(EXAMPLE_PLAN)


@pytest.fixture(scope="session")
def limits(plan):
    return JointLimits.from_servos(plan.arm)


@pytest.fixture(scope="module", params=[1, 2], ids=["protocol1", "protocol2"])
def sim(request):
    with SimulatedBus(protocol=request.param) as s:
        yield s


@pytest.fixture
def bus(sim):
    """A connected bus on a freshly reset simulated bus (no faults, arm at its zero pose)."""
    for i, t in zip(sim.config.ids, DEFAULT_INITIAL_TICKS):
        sim.inject(i, "clear")
        sim.set_position(i, t)
    b = ServoBus(sim.port, protocol=sim.config.protocol, retries=3)
    with b:
        b.connect()
        b.set_torque(False)
        yield b
