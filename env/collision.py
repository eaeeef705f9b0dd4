"""Collision checking of arm configurations and joint-space motions in a scene.

``CollisionChecker`` is a thin front: it checks its inputs, keeps the counters and hands
every question to one back-end (``env.checker_backend.CheckerBackend``): ``"compiled"``
(default, ``env.checker_compiled``: one compiled call per state batch or edge, certified
edges for capsules against primitives and scene meshes, and for carved links as their
capsule covers, ``env.cover``), ``"fcl"`` (``env.checker_fcl``: the previous checker, numpy
pre-filter and FCL, sampled edges, the measured baseline) and ``"naive"``
(``env.checker_naive``: one FCL test per pair per state, the reference of the agreement
tests; ``NaiveChecker``).

A clearance margin ``clearance_m`` makes every valid state, and every point of a certified
edge, keep that distance from the scene: the link capsules are thickened by it (so two
links keep ``2 clearance_m`` apart: each carries its own slack and calibration error).

Solver settings (see tests/env/test_fcl_pairs.py): ``fcl.collide`` uses GJK from libccd
(``GST_LIBCCD``); the built-in ``GST_INDEP`` solver misses shallow contacts (up to ~30 um
deep) of capsules with boxes, capsules, cylinders and meshes. ``fcl.distance`` ignores the
solver choice and overestimates capsule-box and capsule-cylinder distances by up to
millimetres (GJK stops early), so ``clearance`` uses the exact analytic distances of
``env.geometry`` for primitives and FCL distance only for meshes.
"""

from __future__ import annotations

import dataclasses
import importlib
import logging
import math

import numpy as np

from tentacle.core.motion import motion_fractions  # the one edge-sampling rule (re-exported)
from tentacle.core.tolerances import MAX_CLEARANCE_M  # re-exported
from tentacle.env.broadphase import ObjectBounds
from tentacle.env.checker_backend import CheckerBackend, CheckerSetup, CheckerStats, Counters
from tentacle.env.checker_fcl import capsule_endpoints, link_geometry_frames
from tentacle.env.checker_fcl import fcl_object_geometry as _fcl_object_geometry  # noqa: F401
from tentacle.env.links import (
    DEFAULT_RADIUS_M,
    SELF_PAIRS,
    LinkGeometry,
    capsule_geometry,
    link_transforms,
    mesh_geometry,
)
from tentacle.env.scene import Scene
from tentacle.env.tolerances import EDGE_PRECHECK_RAD

log = logging.getLogger(__name__)

__all__ = ["BACKENDS", "MAX_CLEARANCE_M", "MODELS", "CheckerBackend", "CheckerStats",
           "CollisionChecker", "NaiveChecker", "motion_fractions"]

MODELS = ("capsules", "carved")
#: Back-end name -> its module (each has ``build(setup) -> CheckerBackend``); imported on
#: first use, so a process pays only for the one it uses.
_BACKEND_MODULES = {
    "compiled": "tentacle.env.checker_compiled",
    "fcl": "tentacle.env.checker_fcl",
    "naive": "tentacle.env.checker_naive",
}
BACKENDS = tuple(_BACKEND_MODULES)



def _check_q(q, what="q") -> tuple[np.ndarray, bool]:
    arr = np.asarray(q, dtype=float)
    if arr.ndim == 1 and arr.shape[0] == 6:
        single, arr = True, arr[None, :]
    elif arr.ndim == 2 and arr.shape[1] == 6:
        single = False
    else:
        raise ValueError(f"{what} must have shape (6,) or (N, 6), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{what} must be finite")
    return arr, single


def _one(q, what) -> np.ndarray:
    arr = np.asarray(q, dtype=float)
    if arr.shape != (6,):
        raise ValueError(f"{what} must have shape (6,), got {arr.shape}")
    return arr


def check_clearance(clearance_m) -> float:
    """``clearance_m`` as a float, or ValueError: a finite number in [0, MAX_CLEARANCE_M]."""
    if (isinstance(clearance_m, bool) or not isinstance(clearance_m, (int, float))
            or not 0.0 <= clearance_m <= MAX_CLEARANCE_M):
        raise ValueError(f"clearance_m must be a number of metres in [0, {MAX_CLEARANCE_M:g}], "
                         f"got {clearance_m!r}")
    return float(clearance_m)


def thickened(links: LinkGeometry, clearance_m: float) -> LinkGeometry:
    """``links`` with every bounding capsule ``clearance_m`` thicker: the capsules themselves
    for the capsule model; carved meshes keep their shape (their narrow phase asks for the
    margin instead)."""
    if clearance_m == 0.0:
        return links
    return dataclasses.replace(links, radii=links.radii + clearance_m)


class CollisionChecker:
    """Validity of configurations and motions of an arm in a scene.

    Parameters
    ----------
    scene : Scene
    arm : ik.Arm
    model : ``"capsules"`` (default) or ``"carved"``
        Capsules: one per link along its segment (l0 B0-J1, ..., l6 J6-T). Carved: the
        space-carved link meshes of ``env.carving`` (paper II-A.2).
    radius_m : float or 7 floats, metres
        Capsule radii (``"capsules"`` only); default 8 mm.
    link_meshes : None, a folder of ``l0.stl`` .. ``l6.stl``, or 7 meshes
        Carved link meshes (``"carved"`` only); None carves them with the defaults. A
        folder's ``cover.json`` (``tentacle carve``) gives their capsule covers and must
        match its STLs (``SceneError`` otherwise); without one, or for meshes given in
        memory, the covers are built here (``env.cover``, about 2 s a link).
    backend : ``"compiled"`` (default), ``"fcl"`` or ``"naive"``
        Compiled: ``env.checker_compiled`` decides every capsule pair with a primitive or
        another link in one compiled call and certifies edges; FCL decides what involves
        a mesh. FCL: the previous checker (numpy pre-filter, then FCL; sampled edges).
        Naive: every pair of every state through FCL (the reference).
    precheck_rad : float, radians
        Compiled capsule checker, valid-or-not edge checks (``motion_is_valid``, what a
        planner asks): states sampled this far apart, coarse to fine, reject a colliding
        edge before it is certified (``EDGE_PRECHECK_RAD``; 0: certify at once, the
        previous rule). It changes the cost, never the verdict.
    sync_fraction : float in [0, 1] or None
        Compiled capsule checker, certified edges: an element is also evaluated at the
        state advancement stops at once it has used up this share of its last certified
        step (None: ``env.fastcheck.SYNC_FRACTION``; 0: one element per state, the
        previous rule, kept to measure the change).
    clearance_m : float, metres, in [0, ``MAX_CLEARANCE_M``]
        Margin: a state is valid only when every link keeps this distance from the scene
        and two links keep twice it (each link is thickened by it), and a certified edge
        keeps it at every point. 0 (default) is the exact geometry; planning chooses its
        own default (``planner.PlanSettings.clearance_m``).

    Notes
    -----
    A configuration is valid when every joint is within its limit, no link touches a
    scene object, and no two links at least two apart touch (adjacent links share a
    joint and are never tested). The base link l0 is tested against the scene too.

    Edges of the compiled capsule checker are certified by conservative advancement
    (``env.fastcheck``) on the thickened capsules: a motion is valid only when it is proven
    to keep ``clearance_m`` everywhere between its ends; the advancement gives up, and
    reports the motion invalid, where the thickened capsules' clearance of an evaluated
    state is at most ``CA_FLOOR_M`` (0.1 mm) or after ``CA_MAX_EVALUATIONS`` states. The
    fraction returned is the first point not proven valid, and ``resolution`` is ignored.
    Carved links are checked as their capsule covers, which contain them and lie at most
    ``env.cover.DESIGN_EXCESS_M`` (0.8 mm) outside them: states and certified edges may be
    called colliding up to that much before the exact meshes touch, never free when they
    do; ``backend="fcl"`` checks the exact meshes at the samples of ``resolution``.
    :attr:`certified` says which holds.
    """

    def __init__(self, scene: Scene, arm, model: str = "capsules", radius_m=DEFAULT_RADIUS_M,
                 link_meshes=None, backend: str = "compiled",
                 precheck_rad: float = EDGE_PRECHECK_RAD, sync_fraction: float | None = None,
                 clearance_m: float = 0.0):
        if backend not in BACKENDS:
            raise ValueError(f"backend must be one of {BACKENDS}, got {backend!r}")
        if model not in MODELS:
            raise ValueError(f"model must be one of {MODELS}, got {model!r}")
        if (isinstance(precheck_rad, bool) or not isinstance(precheck_rad, (int, float))
                or not 0.0 <= precheck_rad < math.inf):
            raise ValueError(f"precheck_rad must be a finite number >= 0, got {precheck_rad!r}")
        if sync_fraction is not None and (
                isinstance(sync_fraction, bool) or not isinstance(sync_fraction, (int, float))
                or not 0.0 <= sync_fraction <= 1.0):
            raise ValueError(f"sync_fraction must be a number in [0, 1], got {sync_fraction!r}")
        self.clearance_m = check_clearance(clearance_m)
        self._build = dict(model=model, radius_m=radius_m, link_meshes=link_meshes, backend=backend,
                           precheck_rad=precheck_rad, sync_fraction=sync_fraction)
        self.scene = scene
        self.arm = arm
        self.model = model
        self.backend = backend
        self.precheck_rad = float(precheck_rad)
        self.links: LinkGeometry = _link_geometry(arm, model, radius_m, link_meshes)
        self._T_world_base = scene.T_world_base
        self._limits = arm.limits_array
        self._bounds = ObjectBounds.from_objects(scene.objects)
        self._pairs = SELF_PAIRS
        self._T_link_geom = None
        self._counters = Counters()
        self._setup = CheckerSetup(scene, arm, self.links, thickened(self.links, self.clearance_m),
                                   self.clearance_m, self._T_world_base, self._limits,
                                   self.precheck_rad, sync_fraction, self._counters)
        self._backend: CheckerBackend = importlib.import_module(
            _BACKEND_MODULES[backend]).build(self._setup)

    def with_margin(self, clearance_m: float) -> "CollisionChecker":
        """The same checker (scene, links, back-end) keeping ``clearance_m`` instead: e.g.
        the contact test (0) beside a checker with a safety margin."""
        return CollisionChecker(self.scene, self.arm, clearance_m=clearance_m, **self._build)

    # -- what the back-end says of itself ----------------------------------------------------
    @property
    def certified(self) -> bool:
        """Whether every edge this checker calls free is proven free (keeping
        ``clearance_m``) between its ends, for this scene and link model; False where edges
        are only checked at the samples of ``resolution`` (carved links without a cover, the
        fcl and naive back-ends)."""
        return bool(self._backend.certified)

    @property
    def _arm_f(self) -> np.ndarray:
        """The compiled back-end's packed arm (tests/env/test_fastcheck.py compares its
        kernels with the reference on it)."""
        return self._backend.arm_f

    # -- counters ----------------------------------------------------------------------------
    def reset_stats(self) -> None:
        """Zero the counters."""
        self._counters.reset()

    @property
    def stats(self) -> CheckerStats:
        """A snapshot of the counters (:class:`CheckerStats`)."""
        return self._counters.snapshot()

    # -- poses -------------------------------------------------------------------------------
    def link_poses(self, Q, T_world_base=None) -> np.ndarray:
        """(N, 7, 4, 4) float: world poses of the links' FCL geometries for (N, 6) ``Q``."""
        if self._T_link_geom is None:
            self._T_link_geom = link_geometry_frames(self.links)
        T_wb = self._T_world_base if T_world_base is None else T_world_base
        return T_wb @ link_transforms(self.arm, Q) @ self._T_link_geom

    def _capsule_endpoints(self, Q, T_world_base=None) -> tuple[np.ndarray, np.ndarray]:
        """World endpoints (N, 7, 3) of the links' (true) bounding capsules."""
        T_wb = self._T_world_base if T_world_base is None else T_world_base
        return capsule_endpoints(self._setup, self.links, Q, T_wb)

    # -- queries -----------------------------------------------------------------------------
    def within_limits(self, Q) -> np.ndarray:
        """(N,) bool: every joint within its limit."""
        return np.all(np.abs(Q) <= self._limits, axis=1)

    def is_valid(self, q) -> bool:
        """True when ``q`` (6,) is within the joint limits and collision-free."""
        ok = self._backend.valid(_one(q, "q"))
        self._counters.states += 1
        return bool(ok)

    def is_valid_many(self, Q, T_world_base=None) -> np.ndarray:
        """(N,) bool validity of (N, 6) configurations (limits and collisions).

        Parameters
        ----------
        Q : (N, 6) float, radians
        T_world_base : (4, 4) float, optional
            Check with the arm's base at this pose instead of the scene's (the handheld
            base moves with the user's hand); the scene's objects stay where they are.
            The checker itself is not changed (calls may interleave).
        """
        Q, _ = _check_q(Q, "Q")
        if T_world_base is None:
            T = self._T_world_base
        else:
            T = np.asarray(T_world_base, dtype=float)
            if T.shape != (4, 4) or not np.all(np.isfinite(T)):
                raise ValueError(
                    f"T_world_base must be a finite (4, 4) transform, got shape {T.shape}")
        self._counters.states += Q.shape[0]
        return self._backend.valid_many(Q, T)

    def check_motion(self, q0, q1, resolution: float = 0.01) -> float | None:
        """First invalid fraction of the straight joint-space motion ``q0 -> q1``.

        Sampled checkers sample the segment so that no joint moves more than
        ``resolution`` radians between samples, both ends included, in order from ``q0``;
        the compiled capsule checker certifies the whole segment instead (see
        :attr:`certified`).

        Returns
        -------
        s : float in [0, 1], the fraction of the first invalid sample (or the first point
            not proven valid), or None if the motion is valid (within the limits and
            collision-free)
        """
        s = self._backend.edge(_one(q0, "q0"), _one(q1, "q1"), _resolution(resolution))
        self._counters.motions += 1
        return s

    def check_motions(self, Q0, Q1, resolution: float = 0.01) -> np.ndarray:
        """Batched :meth:`check_motion`.

        Parameters
        ----------
        Q0, Q1 : (M, 6) float, radians
        resolution : float, radians, largest joint step between samples

        Returns
        -------
        s : (M,) float, the first invalid fraction of each motion, NaN where it is valid
        """
        Q0, _ = _check_q(Q0, "Q0")
        Q1, _ = _check_q(Q1, "Q1")
        if Q0.shape != Q1.shape:
            raise ValueError(f"Q0 and Q1 must have the same shape, got {Q0.shape} and {Q1.shape}")
        resolution = _resolution(resolution)
        self._counters.motions += Q0.shape[0]
        return self._backend.edges(Q0, Q1, resolution)

    def motion_is_valid(self, q0, q1, resolution: float = 0.01) -> bool:
        """``check_motion(q0, q1, resolution) is None``, faster where only that is asked
        (a planner's motion validator): the compiled checker tests the end state first."""
        ok = self._backend.motion_is_valid(_one(q0, "q0"), _one(q1, "q1"),
                                           _resolution(resolution))
        self._counters.motions += 1
        return bool(ok)

    def clearance(self, q) -> float:
        """Smallest distance (m) from the arm to the scene and between checked link pairs.

        The true link shapes, without ``clearance_m``. Joint limits are ignored. Returns
        0.0 when any checked pair touches or overlaps (no penetration depth is computed).
        Primitive objects use exact analytic distances for the capsule model; meshes
        (scene meshes, carved links) use FCL's distance.
        """
        Q, _ = _check_q(q)
        return float(self._backend.clearance(Q[0]))

    def clearance_many(self, Q) -> np.ndarray:
        """(N,) float, metres: :meth:`clearance` of every row of (N, 6) ``Q``."""
        Q, _ = _check_q(Q, "Q")
        return self._backend.clearances(Q)

    def clearance_bounds(self, Q):
        """Certified lower bounds of :meth:`clearance_many` and the link capsules that contain
        what they measure (``CheckerBackend.clearance_bounds``), or None when this checker has
        none: exact for capsule links, the covers' clearance for carved links; the FCL and
        naive back-ends have none (FCL's distances may overestimate)."""
        Q, _ = _check_q(Q, "Q")
        return self._backend.clearance_bounds(Q)


def _resolution(resolution) -> float:
    try:
        ok = 0.0 < resolution < math.inf  # False for NaN
    except TypeError:
        ok = False
    if not ok or isinstance(resolution, bool):
        raise ValueError(f"resolution must be a positive angle in radians, got {resolution!r}")
    return float(resolution)


def _link_geometry(arm, model, radius_m, link_meshes) -> LinkGeometry:
    """The link shapes; carved links come with their capsule covers (``env.cover``): the
    folder's ``cover.json`` (checked against its STLs), else built from the meshes."""
    if model == "capsules":
        return capsule_geometry(arm, radius_m)
    from tentacle.env import carving

    if link_meshes is None:
        return mesh_geometry(carving.default_carved_meshes(arm), carving.default_carved_cover(arm))
    if isinstance(link_meshes, (str, bytes)) or hasattr(link_meshes, "__fspath__"):
        meshes = carving.load_carved_links(link_meshes)
        return mesh_geometry(meshes, carving.load_carved_cover(link_meshes, meshes))
    geometry = mesh_geometry(link_meshes)
    return dataclasses.replace(geometry, cover=carving.cover_of_meshes(geometry.meshes))


class NaiveChecker(CollisionChecker):
    """The plain way: one ``fcl.collide`` per link-object and link-link pair per state
    (``CollisionChecker(..., backend="naive")``).

    Same interface and state answers as :class:`CollisionChecker` (stops at the first
    collision of a state), edges sampled at ``resolution``; the reference of the
    agreement tests.
    """

    def __init__(self, scene: Scene, arm, model: str = "capsules", radius_m=DEFAULT_RADIUS_M,
                 link_meshes=None, clearance_m: float = 0.0):
        super().__init__(scene, arm, model, radius_m, link_meshes, backend="naive",
                         clearance_m=clearance_m)
