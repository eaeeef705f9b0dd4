"""The clock a stream is timed by: the wall clock on hardware, a simulated one in simulation.

``driver.execute`` and ``driver.track`` read ``now()`` and ``sleep()`` from a clock they are
given. On the servos it is :data:`WALL_CLOCK`; a simulated bus in virtual time
(``SimulatedBusConfig(virtual_time=True)``) hands out a clock whose ``sleep`` advances the
simulated servos instead of waiting, so a simulated run takes the time of its computation only.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Protocol


class Clock(Protocol):
    """What a stream needs of time."""

    def now(self) -> float:
        """Seconds on a monotonic scale (its origin is arbitrary)."""

    def sleep(self, duration_s: float) -> None:
        """Let ``duration_s`` seconds pass (nothing for <= 0)."""


@dataclass(frozen=True)
class WallClock:
    """Real time: ``time.perf_counter`` and ``time.sleep``."""

    def now(self) -> float:
        return time.perf_counter()

    def sleep(self, duration_s: float) -> None:
        if duration_s > 0.0:
            time.sleep(duration_s)


WALL_CLOCK = WallClock()
