"""Results of the IK: solution ranges (paper III-C) and the IKResult of one pose."""

from __future__ import annotations

import functools
from dataclasses import dataclass, field

import numpy as np

from tentacle.ik import kernel
from tentacle.ik.errors import IKInputError


@dataclass(frozen=True, eq=False)
class _PoseContext:
    """What a range needs to turn s into q: normalised arm and achieved pose."""

    L: np.ndarray  # (7,) link lengths / scale
    M: np.ndarray  # (6,) joint limits, radians
    scale: float  # metres per normalised unit
    p: np.ndarray  # (3,) achieved position / scale, base frame
    d: np.ndarray  # (3,) achieved unit direction, base frame


@dataclass(frozen=True)
class SolutionRange:
    """A continuous family of IK solutions: l3 slides along L between s_min and s_max.

    Attributes
    ----------
    l3_sign : int
        +1 when l3 points along the horizontal part of the direction, -1 against it.
    base_elbow : int
        +1 means q2 > 0.
    tip_elbow : int
        +1 means q5 > 0.
    s_min, s_max : float, metres
        Signed position of joint 4 along L, measured from the target's foot on the base
        plane, positive along l3. Every s in [s_min, s_max] gives a valid solution.
    """

    l3_sign: int
    base_elbow: int
    tip_elbow: int
    s_min: float
    s_max: float
    _ctx: _PoseContext = field(repr=False, compare=False)

    @property
    def branch(self) -> tuple[int, int, int]:
        """(l3_sign, base_elbow, tip_elbow)."""
        return (self.l3_sign, self.base_elbow, self.tip_elbow)

    @property
    def length_m(self) -> float:
        """s_max - s_min, metres (0 for a single-point range)."""
        return self.s_max - self.s_min

    def at(self, s: float) -> np.ndarray:
        """Joint configuration (6,) radians with joint 4 at position s (metres) along L."""
        s = float(s)
        if not np.isfinite(s):
            raise IKInputError(f"s must be finite, got {s}")
        slack = 1e-9 * self._ctx.scale
        if s < self.s_min - slack or s > self.s_max + slack:
            raise IKInputError(f"s = {s} m lies outside the range [{self.s_min}, {self.s_max}] m")
        return self.at_many(np.array([s]))[0]

    def at_many(self, s) -> np.ndarray:
        """Configurations (k, 6) for an array of s (metres), clipped into the range."""
        c = self._ctx
        S = np.clip(np.asarray(s, dtype=float).reshape(-1), self.s_min, self.s_max) / c.scale
        Q = np.empty((S.shape[0], 6))
        kernel.q_at_many(c.L, c.M, c.p[0], c.p[1], c.p[2], c.d[0], c.d[1], c.d[2],
                         float(self.l3_sign), float(self.base_elbow), float(self.tip_elbow),
                         S, Q)
        return Q

    def midpoint(self) -> np.ndarray:
        """The paper's representative solution: the configuration at the middle of the range."""
        return self.at(0.5 * (self.s_min + self.s_max))

    def sample(self, rng: np.random.Generator, n: int = 1) -> np.ndarray:
        """(n, 6) configurations with s drawn uniformly over the range."""
        return self.at_many(rng.uniform(self.s_min, self.s_max, size=n))


@dataclass(frozen=True, eq=False)
class IKResult:
    """The IK of one pose, in the base frame.

    Attributes
    ----------
    level : int
        5 pose reached; 4 position reached with yaw or pitch kept; 3 position reached
        with the nearest reachable direction; 2 position out of reach (pointing);
        0 not reached at the levels allowed by ``solve(..., degrade_to=...)``.
    solutions : (n, 6) float, radians
        One configuration per range (its midpoint); for level 2 the single pointing
        configuration.
    position, direction : (3,) float
        The pose actually achieved (metres; unit vector). Solutions and ranges belong
        to it.
    position_error : float, metres
        Distance from the requested to the achieved position.
    direction_error : float, radians
        Angle between the requested and the achieved direction.
    requested_position, requested_direction : (3,) float
        The pose asked for (direction normalised).
    ranges : tuple of SolutionRange
        Every valid range of the achieved pose, in the order of ``solutions`` (empty for
        level 2). Built on first access from ``range_table``.
    range_table : (n, 5) float
        Rows (l3_sign, base_elbow, tip_elbow, s_min, s_max), metres.
    """

    level: int
    solutions: np.ndarray
    position: np.ndarray
    direction: np.ndarray
    position_error: float
    direction_error: float
    requested_position: np.ndarray
    requested_direction: np.ndarray
    range_table: np.ndarray
    _arm: tuple | None = field(default=None, repr=False)  # (L, M, scale), shared

    @functools.cached_property
    def ranges(self) -> tuple:
        if self.range_table.shape[0] == 0:
            return ()
        L, M, scale = self._arm
        ctx = _PoseContext(L, M, scale, np.asarray(self.position) / scale, self.direction)
        return tuple(
            SolutionRange(int(r[0]), int(r[1]), int(r[2]), r[3], r[4], ctx)
            for r in self.range_table.tolist()
        )

    @property
    def reached(self) -> bool:
        """True at level 5."""
        return self.level == 5

    def nearest(self, q) -> np.ndarray:
        """The solution nearest q in joint space (Euclidean)."""
        if self.solutions.shape[0] == 0:
            raise IKInputError("this result has no solution")
        q = np.asarray(q, dtype=float).reshape(6)
        return self.solutions[np.argmin(np.linalg.norm(self.solutions - q, axis=1))]

    def to_dict(self) -> dict:
        """JSON-ready summary (radians, metres)."""
        return {
            "level": int(self.level),
            "requested": {"position": self.requested_position.tolist(),
                          "direction": self.requested_direction.tolist()},
            "achieved": {"position": self.position.tolist(),
                         "direction": self.direction.tolist()},
            "position_error_m": float(self.position_error),
            "direction_error_rad": float(self.direction_error),
            "solutions": self.solutions.tolist(),
            "ranges": [
                {"l3_sign": r.l3_sign, "base_elbow": r.base_elbow, "tip_elbow": r.tip_elbow,
                 "s_min": r.s_min, "s_max": r.s_max}
                for r in self.ranges
            ],
        }
