"""Stand-ins for env's scene and checker, so the OMPL plumbing is tested on its own.

``BoxChecker`` declares invalid every configuration inside an axis-aligned joint-space
box (plus the joint limits), with env.CollisionChecker's interface (``stats`` is a
``CheckerStats``) and the one sampling rule, ``core.motion.motion_fractions``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from tentacle.core.motion import motion_fractions
from tentacle.env.collision import CheckerStats


@dataclass(frozen=True)
class FakeTarget:
    name: str
    position: tuple
    direction: tuple


@dataclass(frozen=True)
class FakeScene:
    """The parts of env.Scene the planner reads."""

    start: tuple = (0.0,) * 6
    targets: tuple = ()
    T_world_base: np.ndarray = field(default_factory=lambda: np.eye(4))

    def target(self, name):
        for t in self.targets:
            if t.name == name:
                return t
        raise KeyError(name)


class BoxChecker:
    """Validity = within limits and outside every joint-space box ``(lo (6,), hi (6,))``."""

    model = "joint-boxes"

    def __init__(self, arm, boxes=()):
        self.arm = arm
        self.limits = np.asarray(arm.limits, dtype=float)
        self.boxes = [(np.asarray(lo, float), np.asarray(hi, float)) for lo, hi in boxes]
        self.states_checked = 0
        self.motions_checked = 0
        self.calls = 0

    @property
    def stats(self) -> CheckerStats:
        """The counters of env's checkers (the planner reads ``states_checked``)."""
        return CheckerStats(states_checked=self.states_checked,
                            motions_checked=self.motions_checked)

    def is_valid_many(self, Q):
        Q = np.atleast_2d(np.asarray(Q, dtype=float))
        self.calls += 1
        self.states_checked += Q.shape[0]
        ok = np.all(np.abs(Q) <= self.limits, axis=1)
        for lo, hi in self.boxes:
            ok &= ~np.all((Q > lo) & (Q < hi), axis=1)
        return ok

    def is_valid(self, q):
        return bool(self.is_valid_many(np.asarray(q, float)[None])[0])

    def check_motion(self, q0, q1, resolution=0.01):
        q0 = np.asarray(q0, float)
        q1 = np.asarray(q1, float)
        self.motions_checked += 1
        s = motion_fractions(q0, q1, resolution)
        ok = self.is_valid_many(q0 + (q1 - q0) * s[:, None])
        return None if ok.all() else float(s[np.argmin(ok)])

    def motion_is_valid(self, q0, q1, resolution=0.01):
        return self.check_motion(q0, q1, resolution) is None

    def check_motions(self, Q0, Q1, resolution=0.01):
        """Batched :meth:`check_motion`, as env's checkers: NaN where the motion is valid."""
        Q0 = np.atleast_2d(np.asarray(Q0, float))
        Q1 = np.atleast_2d(np.asarray(Q1, float))
        out = np.full(len(Q0), np.nan)
        for i, (a, b) in enumerate(zip(Q0, Q1)):
            s = self.check_motion(a, b, resolution)
            out[i] = np.nan if s is None else s
        return out

    def clearance(self, q):
        q = np.asarray(q, float)
        if not self.is_valid(q):
            return 0.0
        d = [float(np.max(np.maximum(lo - q, q - hi))) for lo, hi in self.boxes]
        return min(d) if d else 1.0
