"""Shared fixtures of the driver tests: the example plan and one simulated bus per protocol."""

from __future__ import annotations

import json
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from tentacle.driver import JointLimits, ServoBus, SimulatedBus
from tentacle.driver.simbus import DEFAULT_INITIAL_TICKS
from tentacle.ik import Arm

DATA = Path(__file__).parent / "data"
EXAMPLE_PLAN = DATA / "example_plan.json"


def always_valid(Q):
    return np.ones(len(Q), dtype=bool)


class StateChecker:
    """A test checker with env.CollisionChecker's interface, from a state-validity function.

    ``check_motions`` samples each motion with the toolkit's one edge-sampling rule
    (``core.motion.motion_fractions``) and returns the first invalid fraction, NaN where free.
    """

    def __init__(self, is_valid_many=always_valid):
        self._valid = is_valid_many
        self.n_motions = 0

    def is_valid_many(self, Q):
        return np.asarray(self._valid(np.asarray(Q, dtype=float)), dtype=bool)

    def check_motions(self, Q0, Q1, resolution=0.01):
        from tentacle.core.motion import motion_fractions

        Q0, Q1 = np.atleast_2d(Q0), np.atleast_2d(Q1)
        out = np.full(len(Q0), np.nan)
        for m, (a, b) in enumerate(zip(Q0, Q1)):
            f = motion_fractions(a, b, resolution)
            ok = self.is_valid_many(a + f[:, None] * (b - a))
            if not ok.all():
                out[m] = f[int(np.argmin(ok))]
        self.n_motions += len(Q0)
        return out


FREE = StateChecker()


@pytest.fixture(scope="session")
def plan():
    """The example plan's arm, start and path: the driver takes arrays, not files."""
    data = json.loads(EXAMPLE_PLAN.read_text())
    arm = Arm(lengths=tuple(data["arm"]["lengths"]), limits=tuple(data["arm"]["limits"]))
    return SimpleNamespace(arm=arm, start=np.array(data["start"]), path=np.array(data["path"]))


@pytest.fixture(scope="session")
def limits(plan):
    return JointLimits.from_servos(plan.arm)


@pytest.fixture(scope="module", params=[1, 2], ids=["protocol1", "protocol2"])
def sim(request):
    """A simulated bus in real time (its servos move with the wall clock)."""
    with SimulatedBus(protocol=request.param) as s:
        yield s


def virtual_sim(protocol: int):
    """A simulated bus in virtual time: its servos move only when ``clock`` sleeps. A test
    module runs on it with a ``sim`` fixture of its own that yields from this."""
    with SimulatedBus(protocol=protocol, virtual_time=True) as s:
        yield s


@pytest.fixture
def clock(sim):
    """The bus's virtual clock, from 0 s (``execute(..., clock=clock)`` does not sleep)."""
    return sim.clock()


def ctrl_c():
    """What the Ctrl-C signal does in the sleeping main thread."""
    raise KeyboardInterrupt


class EventClock:
    """A clock that runs ``events`` ((time_s, callable)) once it has slept past their time:
    faults injected or Ctrl-C pressed at a given moment of a run, without real time."""

    def __init__(self, clock, events):
        self._clock = clock
        self._events = sorted(events, key=lambda e: e[0])
        self._t0 = clock.now()
        self.fired = 0

    def now(self) -> float:
        return self._clock.now()

    def sleep(self, duration_s: float) -> None:
        self._clock.sleep(duration_s)
        while self._events and self._events[0][0] <= self.now() - self._t0:
            _, fn = self._events.pop(0)
            self.fired += 1
            fn()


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
