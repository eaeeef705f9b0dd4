"""Guidance for the user of the handheld arm: where to move the base to get the target back
into full (level-5) reach, derived from the degraded IK (paper III-D, the pointing gesture).

Definition. With the base orientation held, a base translation ``t`` (world frame, metres)
moves the target in the base frame to ``p' = p - R_world_base^T t`` (the direction is
unchanged). The guidance is the smallest ``t`` found for which ``ik.solve(p', d)`` is at
level 5, searched along a few directions: the hints (the vector from the arm's pointing
tip to the target at level 2; the move that puts the target back where it was in the
base frame at the last level-5 cycle) first, then the 6 axes and 8 diagonals of the world.
Along each direction the distance grows geometrically from ``first_step_m`` until the pose
is reached (pruned at the best distance so far), then is bisected ``bisections`` times:
the answer is the reached end of the bracket, so it is always a verified level-5 move
(collisions and the tool's orientation change are not considered). Levels 3 and 4 are
handled the same way as level 2, only their hints differ.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from typing import Iterator

import numpy as np

from tentacle import ik
from tentacle.driver.errors import DriverInputError

log = logging.getLogger(__name__)

_AXES = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], float)
_DIAGONALS = np.array([[sx, sy, sz] for sx in (1, -1) for sy in (1, -1) for sz in (1, -1)],
                      float) / math.sqrt(3.0)
_SAME_DIRECTION_COS = math.cos(math.radians(5.0))  # hints closer than this are merged


@dataclass(frozen=True)
class GuidanceSettings:
    """How the guidance is searched.

    Attributes
    ----------
    max_distance_m : float, metres, longest base move considered
    first_step_m : float, metres, first distance tried along each direction
    growth : float, > 1, ratio of successive distances along a direction
    bisections : int, halvings of the bracket found along the best directions
    tests_per_cycle : int, reachability tests per control cycle when run inside the loop
        (the search spreads over cycles; about 45 us per test)
    """

    max_distance_m: float = 0.3
    first_step_m: float = 0.002
    growth: float = 1.5
    bisections: int = 6
    tests_per_cycle: int = 12

    def __post_init__(self):
        if not (self.max_distance_m > self.first_step_m > 0.0):
            raise DriverInputError("need max_distance_m > first_step_m > 0")
        if not self.growth > 1.0:
            raise DriverInputError(f"growth must exceed 1, got {self.growth}")
        if self.bisections < 0 or self.tests_per_cycle < 1:
            raise DriverInputError("bisections must be >= 0 and tests_per_cycle >= 1")


@dataclass(frozen=True, eq=False)
class Guidance:
    """Where to move the base.

    Attributes
    ----------
    translation_m : (3,) float, metres, world frame; zeros when not found
    found : bool, a level-5 move within ``max_distance_m`` was found
    n_tests : int, reachability tests made
    """

    translation_m: np.ndarray
    found: bool
    n_tests: int

    @property
    def distance_m(self) -> float:
        return float(np.linalg.norm(self.translation_m))

    @property
    def direction(self) -> np.ndarray:
        """(3,) unit vector, world frame (zeros when there is nothing to do)."""
        n = self.distance_m
        return self.translation_m / n if n > 0.0 else np.zeros(3)


def _directions(hints) -> np.ndarray:
    dirs = []
    for h in list(hints) + list(_AXES) + list(_DIAGONALS):
        h = np.asarray(h, dtype=float)
        n = float(np.linalg.norm(h))
        if not math.isfinite(n) or n < 1e-9:
            continue
        h = h / n
        if all(float(h @ g) < _SAME_DIRECTION_COS for g in dirs):
            dirs.append(h)
    return np.array(dirs)


def search_steps(arm, position, direction, R_world_base, hints=(),
                 settings: GuidanceSettings | None = None) -> Iterator[None]:
    """The guidance search as a generator: one ``yield`` per reachability test.

    Its return value (``StopIteration.value``) is the :class:`Guidance`. The control loop
    advances it a few tests per cycle; :func:`guidance_search` runs it to the end.

    Parameters
    ----------
    arm : ik.Arm
    position, direction : (3,) float, the target in the base frame (metres, unit)
    R_world_base : (3, 3) float, the base orientation
    hints : iterable of (3,) float, world-frame directions tried first
    settings : GuidanceSettings, optional
    """
    s = settings or GuidanceSettings()
    p = np.asarray(position, dtype=float)
    d = np.asarray(direction, dtype=float)
    Rt = np.asarray(R_world_base, dtype=float).T
    n_tests = 0

    def reached(t_world) -> bool:
        return ik.solve(arm, p - Rt @ t_world, d, degrade_to=5).level == 5

    best = math.inf
    best_t = None
    for u in _directions(hints):
        lo, r = 0.0, s.first_step_m
        hit = None
        while r <= min(best, s.max_distance_m) * (1.0 + 1e-12):
            n_tests += 1
            ok = reached(r * u)
            yield
            if ok:
                hit = r
                break
            lo, r = r, r * s.growth
        if hit is None:
            continue
        hi = hit
        for _ in range(s.bisections):
            mid = 0.5 * (lo + hi)
            n_tests += 1
            ok = reached(mid * u)
            yield
            if ok:
                hi = mid
            else:
                lo = mid
        if hi < best:
            best, best_t = hi, hi * u
    if best_t is None:
        return Guidance(np.zeros(3), False, n_tests)
    return Guidance(best_t, True, n_tests)


def guidance_search(arm, position, direction, R_world_base, hints=(),
                    settings: GuidanceSettings | None = None) -> Guidance:
    """Run :func:`search_steps` to completion and return its :class:`Guidance`."""
    gen = search_steps(arm, position, direction, R_world_base, hints, settings)
    while True:
        try:
            next(gen)
        except StopIteration as stop:
            return stop.value


class GuidanceTracker:
    """The loop's guidance state: spreads searches over cycles and keeps the latest answer.

    Between searches the last answer is carried forward, minus the base translation made
    since its search started (the user's progress). Before the first search of a degraded
    spell ends, the best hint is shown (move the target back to where it was in the base
    frame at the last level-5 cycle, else the level-2 pointing vector).
    """

    def __init__(self, arm, settings: GuidanceSettings | None = None):
        self.arm = arm
        self.settings = settings or GuidanceSettings()
        self._search = None
        self._search_base = None
        self._answer = None  # (translation, base position at search start)
        self._provisional = None  # (translation, base position when computed)
        self._p_last5 = None

    def update(self, level: int, pointing_base, p_base, d_base, T_world_base) -> np.ndarray:
        """(3,) float guidance translation (world, metres) for this cycle; zeros at level 5.

        ``pointing_base`` is the level-2 vector from the achieved tip to the target (base
        frame), or None.
        """
        b = T_world_base[:3, 3]
        R = T_world_base[:3, :3]
        if level == 5:
            self._p_last5 = np.array(p_base, dtype=float)
            self._search = self._answer = self._provisional = None
            return np.zeros(3)
        hints = []
        if self._p_last5 is not None:
            hints.append(R @ (p_base - self._p_last5))
        if pointing_base is not None:
            hints.append(R @ np.asarray(pointing_base, dtype=float))
        if self._provisional is None and hints:
            self._provisional = (hints[0], b.copy())
        if self._search is None:
            self._search = search_steps(self.arm, p_base, d_base, R, hints, self.settings)
            self._search_base = b.copy()
        for _ in range(self.settings.tests_per_cycle):
            try:
                next(self._search)
            except StopIteration as stop:
                g = stop.value
                if g.found:
                    self._answer = (g.translation_m, self._search_base)
                self._search = None
                break
        best = self._answer or self._provisional
        if best is None:
            return np.zeros(3)
        return best[0] - (b - best[1])
