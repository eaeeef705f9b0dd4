"""The naive back-end of ``env.CollisionChecker``: the reference of the agreement tests.

One FCL test per link-object and link-link pair per state, no pre-filter (stops at a state's
first collision); edges checked state by state at the samples of ``resolution``.
"""

from __future__ import annotations

import numpy as np

from tentacle.core.motion import motion_fractions
from tentacle.env.checker_backend import CheckerBackend, CheckerSetup
from tentacle.env.checker_fcl import FclWorld
from tentacle.env.links import N_LINKS, SELF_PAIRS

class NaiveBackend(CheckerBackend):
    """Every pair of every state through FCL (``FclWorld.state_free`` on all pairs)."""

    certified = False

    def __init__(self, setup: CheckerSetup):
        self.setup = setup
        self.world = FclWorld(setup)
        J = len(self.world.scene_objs)
        self._scene_pairs = [(k, j) for k in range(N_LINKS) for j in range(J)]
        self._self_pairs = list(range(len(SELF_PAIRS)))

    def _free(self, q, T_world_base, true=False) -> bool:
        T = self.world.link_poses(q[None], T_world_base)[0]
        return self.world.state_free(T, self._scene_pairs, self._self_pairs, true)

    def _valid(self, q, T_world_base) -> bool:
        return bool(np.all(np.abs(q) <= self.setup.limits)) and self._free(q, T_world_base)

    def valid_many(self, Q, T_world_base) -> np.ndarray:
        return np.array([self._valid(q, T_world_base) for q in Q], dtype=bool)

    def edges(self, Q0, Q1, resolution) -> np.ndarray:
        T_wb = self.setup.T_world_base
        out = np.full(Q0.shape[0], np.nan)
        for m in range(Q0.shape[0]):
            for s in motion_fractions(Q0[m], Q1[m], resolution):
                self.setup.counters.states += 1
                if not self._valid(Q0[m] + s * (Q1[m] - Q0[m]), T_wb):
                    out[m] = s
                    break
        return out

    def clearance(self, q) -> float:
        if not self._free(q, self.setup.T_world_base, true=True):
            return 0.0
        return max(self.world.clearance(q), 0.0)


def build(setup: CheckerSetup) -> NaiveBackend:
    """The naive back-end of ``setup``."""
    return NaiveBackend(setup)
