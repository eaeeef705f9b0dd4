"""The protocol between ``env.CollisionChecker`` and its back-ends, and what they share.

A back-end answers three batched questions (states, edges, ``motion_is_valid``) plus the
clearance of one state, on inputs the front has already checked; ``env.checker_compiled``,
``env.checker_fcl`` and ``env.checker_naive`` implement it.
"""

from __future__ import annotations

import abc
from dataclasses import dataclass

import numpy as np

from tentacle.env.links import LinkGeometry
from tentacle.env.scene import Scene


@dataclass(frozen=True)
class CheckerStats:
    """Counters of a checker since it was made or last reset.

    Attributes
    ----------
    states_checked : int, configurations checked (each sample of a motion, or each state
        evaluated by a certified edge check, counts)
    motions_checked : int, straight joint-space segments checked
    fcl_calls : int, python-fcl ``collide`` and ``distance`` calls
    pairs_skipped : int, link-object and link-link pairs the pre-filter ruled out before
        FCL (the fcl backend, and mesh pairs of the compiled one)
    """

    states_checked: int = 0
    motions_checked: int = 0
    fcl_calls: int = 0
    pairs_skipped: int = 0


class Counters:
    """The mutable counters a front and its back-end share (``kernel``: states the compiled
    kernels evaluated, counted inside them)."""

    __slots__ = ("states", "motions", "fcl_calls", "pairs_skipped", "kernel")

    def __init__(self):
        self.kernel = np.zeros(1, dtype=np.int64)
        self.reset()

    def reset(self) -> None:
        self.states = self.motions = self.fcl_calls = self.pairs_skipped = 0
        self.kernel[0] = 0

    def snapshot(self) -> CheckerStats:
        return CheckerStats(self.states + int(self.kernel[0]), self.motions, self.fcl_calls,
                            self.pairs_skipped)


@dataclass(frozen=True)
class CheckerSetup:
    """What every back-end is built from (made once by the front).

    Attributes
    ----------
    scene : Scene
    arm : ik.Arm
    links : LinkGeometry, the links' true shapes (clearances are of these)
    checked : LinkGeometry, the shapes validity is decided on: the capsules thickened by
        ``clearance_m``; carved meshes keep their shape (``clearance_m`` is then asked of
        the narrow phase) and only their bounding capsules grow
    clearance_m : float, metres, the margin every valid state and certified edge keeps
    T_world_base : (4, 4) float
    limits : (6,) float, radians
    precheck_rad : float, radians (compiled back-end's rejection samples)
    sync_fraction : float or None (compiled back-end's advancement)
    counters : Counters
    """

    scene: Scene
    arm: object
    links: LinkGeometry
    checked: LinkGeometry
    clearance_m: float
    T_world_base: np.ndarray
    limits: np.ndarray
    precheck_rad: float
    sync_fraction: float | None
    counters: Counters


class CheckerBackend(abc.ABC):
    """One way of deciding validity. Inputs are checked by the front: ``Q`` (N, 6) finite
    float64, ``T_world_base`` a finite (4, 4), ``resolution`` a positive angle. Single-state
    and single-edge calls (``valid``, ``edge``, ``motion_is_valid``) get (6,) arrays that may
    hold non-finite values: a back-end raises ValueError for them."""

    #: Whether every edge this back-end calls free is proven free between its ends (not
    #: only at samples of ``resolution``), for this scene and link model.
    certified: bool = False
    #: What the back-end was built from.
    setup: CheckerSetup

    @abc.abstractmethod
    def valid_many(self, Q: np.ndarray, T_world_base: np.ndarray) -> np.ndarray:
        """(N,) bool: within the limits and collision-free (keeping ``clearance_m``)."""

    @abc.abstractmethod
    def edges(self, Q0: np.ndarray, Q1: np.ndarray, resolution: float) -> np.ndarray:
        """(M,) float: the first invalid fraction of each straight motion, NaN where valid."""

    @abc.abstractmethod
    def clearance(self, q: np.ndarray) -> float:
        """Smallest distance (m) of the true link shapes to the scene and between checked link
        pairs at (6,) ``q`` (limits ignored); 0.0 when something touches."""

    def clearances(self, Q: np.ndarray) -> np.ndarray:
        """(N,) :meth:`clearance` of every row of (N, 6) ``Q``."""
        return np.array([self.clearance(q) for q in Q], dtype=float)

    def clearance_bounds(self, Q: np.ndarray):
        """What a certified path clearance (``env.path_clearance``) needs, or None when this
        back-end has nothing certain to give (FCL's distances may overestimate).

        Returns
        -------
        None, or (lower, segments, radii): lower (N,) float, metres, a lower bound of the
        true link shapes' clearance (:meth:`clearance`) at every row of (N, 6) ``Q``; and
        the link capsules (link frames, (7, 2) along x and (7,)) that contain every shape
        the bound measures, so their motion bounds how fast it can change.
        """
        return None

    def motion_is_valid(self, q0: np.ndarray, q1: np.ndarray, resolution: float) -> bool:
        """Whether the whole motion is valid (what a planner's motion validator asks)."""
        return self.edge(q0, q1, resolution) is None

    def valid(self, q: np.ndarray) -> bool:
        """:meth:`valid_many` of one (6,) state at the scene's base."""
        _finite(q, "q")
        return bool(self.valid_many(q[None], self.setup.T_world_base)[0])

    def edge(self, q0: np.ndarray, q1: np.ndarray, resolution: float) -> float | None:
        """:meth:`edges` of one motion: its first invalid fraction, None when valid."""
        _finite(q0, "q0")
        _finite(q1, "q1")
        s = self.edges(q0[None], q1[None], resolution)[0]
        return None if np.isnan(s) else float(s)


def _finite(q, what):
    if not np.all(np.isfinite(q)):
        raise ValueError(f"{what} must be finite")
