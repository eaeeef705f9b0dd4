"""Collision checking of arm configurations and joint-space motions in a scene.

``CollisionChecker`` (default ``backend="compiled"``) answers in one compiled call per
state batch or edge for the capsule model (``env.fastcheck``: FK, BVH broad phase, exact
narrow phase against boxes, cylinders, spheres, capsules and between links), and certifies
edges by conservative advancement instead of sampling them. FCL stays the narrow phase of
meshes (scene meshes, carved links) on the pairs the compiled broad phase cannot clear;
those pairs are checked at the samples of ``resolution`` along an edge (FCL's distance is
not trusted for certification, see below). ``backend="fcl"`` is the previous checker (numpy
pre-filter, FCL on every remaining pair, sampled edges), kept as the measured baseline.
``NaiveChecker`` makes one ``fcl.collide`` call per link-object and link-link pair per
state; it is the reference of the agreement tests.

Solver settings (see tests/env/test_fcl_pairs.py): ``fcl.collide`` uses GJK from libccd
(``GST_LIBCCD``); the built-in ``GST_INDEP`` solver misses shallow contacts (up to ~30 um
deep) of capsules with boxes, capsules, cylinders and meshes. ``fcl.distance`` ignores the
solver choice and overestimates capsule-box and capsule-cylinder distances by up to
millimetres (GJK stops early), so ``clearance`` uses the exact analytic distances of
``env.geometry`` for primitives and FCL distance only for meshes.
"""

from __future__ import annotations

import abc
import logging
import math
from dataclasses import dataclass

import numpy as np

from tentacle.core.motion import motion_fractions  # the one edge-sampling rule (re-exported)
from tentacle.env.broadphase import ObjectBounds, scene_candidates, self_candidates
from tentacle.env.geometry import (
    point_segment_distance,
    segment_box_distance,
    segment_cylinder_distance,
    segment_segment_distance,
)
from tentacle.env.links import (
    DEFAULT_RADIUS_M,
    N_LINKS,
    SELF_PAIRS,
    LinkGeometry,
    capsule_geometry,
    link_transforms,
    mesh_geometry,
)
from tentacle.env.scene import Box, Capsule, Cylinder, Mesh, Scene, Sphere
from tentacle.env.tolerances import (CA_FLOOR_M, CA_MAX_EVALUATIONS, EDGE_PRECHECK_RAD,
                            PREFILTER_MARGIN_M)

log = logging.getLogger(__name__)

MODELS = ("capsules", "carved")
BACKENDS = ("compiled", "fcl")
#: States pre-filtered at once (bounds the (N, 7, J, 3) temporaries to a few MB).
_CHUNK = 1024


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


def _fcl_object_geometry(o):
    import fcl

    if isinstance(o, Box):
        return fcl.Box(*o.size)
    if isinstance(o, Sphere):
        return fcl.Sphere(o.radius)
    if isinstance(o, Cylinder):
        return fcl.Cylinder(o.radius, o.length)
    if isinstance(o, Capsule):
        return fcl.Capsule(o.radius, o.length)
    if isinstance(o, Mesh):
        g = fcl.BVHModel()
        g.beginModel(len(o.vertices), len(o.faces))
        g.addSubModel(np.asarray(o.vertices, float), np.asarray(o.faces, np.int64))
        g.endModel()
        return g
    raise TypeError(f"unknown scene object type {type(o).__name__}")


class _CheckerBase(abc.ABC):
    """Shared set-up: link geometry, FCL objects, limits, counters and the public API."""

    def __init__(self, scene: Scene, arm, model: str = "capsules",
                 radius_m=DEFAULT_RADIUS_M, link_meshes=None):
        import fcl

        if model not in MODELS:
            raise ValueError(f"model must be one of {MODELS}, got {model!r}")
        self.scene = scene
        self.arm = arm
        self.model = model
        if model == "capsules":
            self.links: LinkGeometry = capsule_geometry(arm, radius_m)
        else:
            if link_meshes is None:
                from tentacle.env.carving import default_carved_meshes

                link_meshes = default_carved_meshes(arm)
            elif isinstance(link_meshes, (str, bytes)) or hasattr(link_meshes, "__fspath__"):
                from tentacle.env.carving import load_carved_links

                link_meshes = load_carved_links(link_meshes)
            self.links = mesh_geometry(link_meshes)
        self._fcl = fcl
        self._request = fcl.CollisionRequest(gjk_solver_type=fcl.GJKSolverType.GST_LIBCCD)
        self._dist_request = fcl.DistanceRequest(gjk_solver_type=fcl.GJKSolverType.GST_LIBCCD)
        self._T_world_base = scene.T_world_base
        self._limits = arm.limits_array
        self._link_objs = []
        T_link_geom = np.zeros((N_LINKS, 4, 4))
        for k in range(N_LINKS):
            g, T = self.links.fcl_geometry(k)
            T_link_geom[k] = T
            self._link_objs.append(fcl.CollisionObject(g, fcl.Transform()))
        self._T_link_geom = T_link_geom
        self._scene_objs = []
        for o in scene.objects:
            T = o.T_world_object
            self._scene_objs.append(
                fcl.CollisionObject(_fcl_object_geometry(o), fcl.Transform(T[:3, :3], T[:3, 3])))
        self._bounds = ObjectBounds.from_objects(scene.objects)
        self._pairs = SELF_PAIRS
        self.reset_stats()

    # -- counters --------------------------------------------------------------------------
    def reset_stats(self) -> None:
        """Zero the counters."""
        self._states = 0
        self._motions = 0
        self._calls = 0
        self._skipped = 0

    @property
    def stats(self) -> CheckerStats:
        """A snapshot of the counters (:class:`CheckerStats`)."""
        return CheckerStats(self._states, self._motions, self._calls, self._skipped)

    # -- poses -----------------------------------------------------------------------------
    def link_poses(self, Q, T_world_base=None) -> np.ndarray:
        """(N, 7, 4, 4) float: world poses of the links' FCL geometries for (N, 6) ``Q``."""
        T_wb = self._T_world_base if T_world_base is None else T_world_base
        return T_wb @ link_transforms(self.arm, Q) @ self._T_link_geom

    def _capsule_endpoints(self, Q, T_world_base=None) -> tuple[np.ndarray, np.ndarray]:
        """World endpoints (N, 7, 3) of the links' bounding capsules."""
        T_wb = self._T_world_base if T_world_base is None else T_world_base
        T = T_wb @ link_transforms(self.arm, Q)
        x0 = self.links.segments[:, 0]
        x1 = self.links.segments[:, 1]
        R = T[..., :3, :3]
        t = T[..., :3, 3]
        A = t + R[..., :, 0] * x0[None, :, None]
        B = t + R[..., :, 0] * x1[None, :, None]
        return A, B

    def _set_link(self, k: int, T) -> None:
        self._link_objs[k].setTransform(self._fcl.Transform(T[:3, :3], T[:3, 3]))

    def _collide(self, o1, o2) -> bool:
        self._calls += 1
        return self._fcl.collide(o1, o2, self._request, self._fcl.CollisionResult()) > 0

    # -- public API ------------------------------------------------------------------------
    def within_limits(self, Q) -> np.ndarray:
        """(N,) bool: every joint within its limit."""
        return np.all(np.abs(Q) <= self._limits, axis=1)

    def is_valid(self, q) -> bool:
        """True when ``q`` (6,) is within the joint limits and collision-free."""
        Q, _ = _check_q(q)
        return bool(self.is_valid_many(Q)[0])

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
        self._states += Q.shape[0]
        if T_world_base is None:
            return self._valid_many(Q, self._T_world_base)
        T = np.asarray(T_world_base, dtype=float)
        if T.shape != (4, 4) or not np.all(np.isfinite(T)):
            raise ValueError(f"T_world_base must be a finite (4, 4) transform, got shape {T.shape}")
        return self._valid_many(Q, T)

    def check_motion(self, q0, q1, resolution: float = 0.01) -> float | None:
        """First invalid fraction of the straight joint-space motion ``q0 -> q1``.

        Sampled checkers sample the segment so that no joint moves more than
        ``resolution`` radians between samples, both ends included, in order from ``q0``;
        the compiled capsule checker certifies the whole segment instead (see
        :class:`CollisionChecker`).

        Returns
        -------
        s : float in [0, 1], the fraction of the first invalid sample (or the first point
            not proven valid), or None if the motion is valid (within the limits and
            collision-free)
        """
        s = self.check_motions(np.asarray(q0, float)[None], np.asarray(q1, float)[None],
                               resolution)[0]
        return None if np.isnan(s) else float(s)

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
        if not (resolution > 0.0 and math.isfinite(resolution)):
            raise ValueError(f"resolution must be a positive angle in radians, got {resolution!r}")
        self._motions += Q0.shape[0]
        return self._check_motions(Q0, Q1, resolution)

    def clearance(self, q) -> float:
        """Smallest distance (m) from the arm to the scene and between checked link pairs.

        Joint limits are ignored. Returns 0.0 when any checked pair touches or overlaps
        (no penetration depth is computed). Primitive objects use exact analytic distances
        for the capsule model; meshes (scene meshes, carved links) use FCL's distance.
        """
        Q, _ = _check_q(q)
        if not self._collision_free(Q[0]):
            return 0.0
        return max(self._clearance(Q[0]), 0.0)

    # -- implemented by subclasses ---------------------------------------------------------
    @abc.abstractmethod
    def _valid_many(self, Q, T_world_base) -> np.ndarray:
        """(N,) validity of (N, 6) configurations (limits and collisions), base at T."""

    @abc.abstractmethod
    def _check_motions(self, Q0, Q1, resolution) -> np.ndarray:
        """First invalid fraction per motion (NaN where valid)."""

    @abc.abstractmethod
    def _collision_free(self, q) -> bool:
        """True when (6,) ``q`` collides with nothing (limits not checked)."""

    # -- FCL on pre-filtered pairs (the fcl backend, and meshes in the compiled one) -------
    def _eval_state(self, T, scene_pairs, self_pairs) -> bool:
        """FCL on the candidate pairs of one state; True when collision-free.

        ``scene_pairs``: iterable of (link, object); ``self_pairs``: of pair indices.
        """
        placed = [False] * N_LINKS
        for k, j in scene_pairs:
            if not placed[k]:
                self._set_link(k, T[k])
                placed[k] = True
            if self._collide(self._link_objs[k], self._scene_objs[j]):
                return False
        for p in self_pairs:
            i, j = self._pairs[p]
            for k in (i, j):
                if not placed[k]:
                    self._set_link(k, T[k])
                    placed[k] = True
            if self._collide(self._link_objs[i], self._link_objs[j]):
                return False
        return True

    # -- clearance (shared) ----------------------------------------------------------------

    def _clearance(self, q) -> float:
        fcl = self._fcl
        A, B = self._capsule_endpoints(q[None])
        A, B = A[0], B[0]
        r = self.links.radii
        exact = []
        lazy = []  # (lower bound, kind, i, j)
        capsules = self.links.model == "capsules"
        bounds = self._bounds
        for j, o in enumerate(self.scene.objects):
            Rj, tj = bounds.R[j], bounds.t[j]
            Al = (A - tj) @ Rj
            Bl = (B - tj) @ Rj
            if capsules and isinstance(o, Sphere):
                exact.append(point_segment_distance(np.zeros(3), Al, Bl) - r - o.radius)
                continue
            if capsules and isinstance(o, Capsule):
                h = np.array([0.0, 0.0, 0.5 * o.length])
                exact.append(segment_segment_distance(Al, Bl, -h, h) - r - o.radius)
                continue
            if capsules and isinstance(o, Box):
                exact.append(segment_box_distance(Al, Bl, 0.5 * np.asarray(o.size)) - r)
                continue
            if capsules and isinstance(o, Cylinder):
                exact.append(segment_cylinder_distance(Al, Bl, o.radius, o.length) - r)
                continue
            c, h = bounds.centre[j], bounds.half[j]
            lb = segment_box_distance(Al - c, Bl - c, h) - r
            lazy.extend((float(lb[k]), "scene", k, j) for k in range(N_LINKS))
        I = np.array([p[0] for p in self._pairs])
        Jx = np.array([p[1] for p in self._pairs])
        dself = segment_segment_distance(A[I], B[I], A[Jx], B[Jx]) - r[I] - r[Jx]
        if capsules:
            exact.append(dself)
        else:
            lazy.extend((float(dself[p]), "self", int(I[p]), int(Jx[p]))
                        for p in range(len(self._pairs)))
        best = min((float(np.min(e)) for e in exact), default=math.inf)
        if lazy:
            lazy.sort()
            T = self.link_poses(q[None])[0]
            placed = set()
            for lb, kind, i, j in lazy:
                if lb >= best:
                    break
                for k in ((i,) if kind == "scene" else (i, j)):
                    if k not in placed:
                        self._set_link(k, T[k])
                        placed.add(k)
                o2 = self._scene_objs[j] if kind == "scene" else self._link_objs[j]
                self._calls += 1
                d = fcl.distance(self._link_objs[i], o2, self._dist_request,
                                 fcl.DistanceResult())
                best = min(best, float(d))
        return best


class CollisionChecker(_CheckerBase):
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
        Carved link meshes (``"carved"`` only); None carves them with the defaults.
    backend : ``"compiled"`` (default) or ``"fcl"``
        Compiled: ``env.fastcheck`` decides every capsule pair with a primitive or
        another link in one compiled call and certifies edges; FCL decides what involves
        a mesh. FCL: the previous checker (numpy pre-filter, then FCL; sampled edges).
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

    Notes
    -----
    A configuration is valid when every joint is within its limit, no link touches a
    scene object, and no two links at least two apart touch (adjacent links share a
    joint and are never tested). The base link l0 is tested against the scene too.

    Edges of the compiled capsule checker are certified by conservative advancement
    (``env.fastcheck``): a motion is valid only when it is proven collision-free
    everywhere between its ends; the advancement gives up, and reports the motion
    invalid, where the clearance of an evaluated state is at most ``CA_FLOOR_M``
    (0.1 mm) or after ``CA_MAX_EVALUATIONS`` states. The fraction returned is the first
    point not proven valid, and ``resolution`` is ignored except for pairs involving a
    scene mesh, which FCL checks at those samples. Carved links are
    meshes, so their edges are sampled at ``resolution`` (compiled broad phase, FCL
    narrow phase).
    """

    def __init__(self, scene: Scene, arm, model: str = "capsules", radius_m=DEFAULT_RADIUS_M,
                 link_meshes=None, backend: str = "compiled",
                 precheck_rad: float = EDGE_PRECHECK_RAD, sync_fraction: float | None = None):
        if backend not in BACKENDS:
            raise ValueError(f"backend must be one of {BACKENDS}, got {backend!r}")
        if (isinstance(precheck_rad, bool) or not isinstance(precheck_rad, (int, float))
                or not 0.0 <= precheck_rad < math.inf):
            raise ValueError(f"precheck_rad must be a finite number >= 0, got {precheck_rad!r}")
        if sync_fraction is not None and (
                isinstance(sync_fraction, bool) or not isinstance(sync_fraction, (int, float))
                or not 0.0 <= sync_fraction <= 1.0):
            raise ValueError(f"sync_fraction must be a number in [0, 1], got {sync_fraction!r}")
        super().__init__(scene, arm, model, radius_m, link_meshes)
        self.backend = backend
        self.precheck_rad = float(precheck_rad)
        self._sync = sync_fraction
        if backend == "compiled":
            self._compile()

    # -- compiled set-up --------------------------------------------------------------------
    def _compile(self) -> None:
        from tentacle.env import fastcheck as fc

        objs = self.scene.objects
        meshes = [i for i, o in enumerate(objs) if isinstance(o, Mesh)]
        prims = [i for i, o in enumerate(objs) if not isinstance(o, Mesh)]
        self._fc = fc
        self._arm_f = self._pack_arm(self._T_world_base)
        if self.model == "capsules":
            # h1-mesh hook: meshes are compiled and certified too (env.meshphase).
            self._exact = fc.pack_objects(objs, range(len(objs)))
            self._mesh = None
        else:  # carved links: every pair needing a narrow phase goes to FCL
            self._exact = None
            self._mesh = fc.pack_objects(objs, range(len(objs)), meshes_as_boxes=True)
        self._counts = np.zeros(1, dtype=np.int64)
        if self._exact is not None:
            # Load the kernels a planner uses now (from numba's cache), not in its first query.
            q = np.zeros(6)
            fc.state_code(q, self._arm_f, *self._exact)
            fc.states_codes(q[None], self._arm_f, *self._exact, np.empty(1, np.int8))
            fc.edge_kernel(q, q, self._arm_f, *self._exact, np.zeros(1, np.int64))
            fc.edge_valid_kernel(q, q, self._arm_f, *self._exact, np.zeros(1, np.int64))
            fc.edges_kernel(q[None], q[None], self._arm_f, *self._exact,  # plan()'s re-check
                            np.zeros(1, np.int64), np.empty(1))

    def _pack_arm(self, T_world_base) -> np.ndarray:
        sync = self._fc.SYNC_FRACTION if self._sync is None else float(self._sync)
        return self._fc.pack_arm(self.arm.lengths_array, self._limits, self.links.segments,
                                 self.links.radii, T_world_base, CA_FLOOR_M,
                                 CA_MAX_EVALUATIONS, self.precheck_rad, sync)

    def _arm_at(self, T_world_base) -> np.ndarray:
        if T_world_base is self._T_world_base:
            return self._arm_f
        f = self._arm_f.copy()
        f[self._fc.A_T:self._fc.A_T + 16] = np.asarray(T_world_base, float).reshape(16)
        return f

    # -- queries ----------------------------------------------------------------------------
    def is_valid(self, q) -> bool:
        """True when ``q`` (6,) is within the joint limits and collision-free."""
        if self.backend == "compiled" and self._mesh is None:
            arr = np.asarray(q, dtype=float)
            if arr.shape == (6,):
                c = self._fc.state_code(arr, self._arm_f, *self._exact)
                if c == 2:
                    raise ValueError("q must be finite")
                self._states += 1
                return c == 0
        return super().is_valid(q)

    def check_motion(self, q0, q1, resolution: float = 0.01) -> float | None:
        if self.backend == "compiled" and self._mesh is None:
            a = np.asarray(q0, dtype=float)
            b = np.asarray(q1, dtype=float)
            if a.shape == (6,) and b.shape == (6,):
                s = self._fc.edge_kernel(a, b, self._arm_f, *self._exact, self._counts)
                if s == self._fc.BAD_INPUT:
                    raise ValueError("q0 and q1 must be finite")
                self._motions += 1
                return None if s == self._fc.FREE else s
        return super().check_motion(q0, q1, resolution)

    check_motion.__doc__ = _CheckerBase.check_motion.__doc__

    def motion_is_valid(self, q0, q1, resolution: float = 0.01) -> bool:
        """``check_motion(q0, q1, resolution) is None``, faster where only that is asked
        (a planner's motion validator): the compiled checker tests the end state first."""
        if self.backend == "compiled" and self._mesh is None:
            a = np.asarray(q0, dtype=float)
            b = np.asarray(q1, dtype=float)
            if a.shape == (6,) and b.shape == (6,):
                v = self._fc.edge_valid_kernel(a, b, self._arm_f, *self._exact, self._counts)
                if v < 0:
                    raise ValueError("q0 and q1 must be finite")
                self._motions += 1
                return v == 1
        return self.check_motion(q0, q1, resolution) is None

    @property
    def stats(self) -> CheckerStats:
        """A snapshot of the counters (:class:`CheckerStats`)."""
        extra = int(self._counts[0]) if self.backend == "compiled" else 0
        return CheckerStats(self._states + extra, self._motions, self._calls, self._skipped)

    def reset_stats(self) -> None:
        super().reset_stats()
        if getattr(self, "_counts", None) is not None:
            self._counts[0] = 0

    def _prefiltered(self, Q, T_world_base):
        N = Q.shape[0]
        J = len(self._scene_objs)
        P = len(self._pairs)
        if self.backend == "fcl":
            ok = self.within_limits(Q)
            sc_all = np.zeros((N, N_LINKS, J), dtype=bool)
            pc_all = np.zeros((N, P), dtype=bool)
            for s in range(0, N, _CHUNK):
                A, B = self._capsule_endpoints(Q[s:s + _CHUNK], T_world_base)
                sc_all[s:s + _CHUNK] = scene_candidates(A, B, self.links.radii, self._bounds)
                pc_all[s:s + _CHUNK] = self_candidates(A, B, self.links.radii, self._pairs)
        else:
            ok = np.zeros(N, dtype=bool)
            sc_all = np.zeros((N, N_LINKS, J), dtype=bool)
            pc_all = np.zeros((N, P), dtype=bool)
            self._fc.candidates_kernel(np.ascontiguousarray(Q), self._arm_at(T_world_base),
                                       *self._mesh, PREFILTER_MARGIN_M, ok, sc_all, pc_all)
            if self.model == "capsules":  # self pairs were decided exactly
                pc_all[:] = False
        n_pairs = N * (N_LINKS * J + P)
        self._skipped += int(n_pairs - sc_all.sum() - pc_all.sum())
        return ok, sc_all, pc_all

    def _valid_many(self, Q, T_world_base) -> np.ndarray:
        if self.backend == "fcl" or self._exact is None:
            return self._fcl_valid_many(Q, T_world_base)
        codes = np.empty(Q.shape[0], dtype=np.int8)
        self._fc.states_codes(np.ascontiguousarray(Q), self._arm_at(T_world_base),
                              *self._exact, codes)
        out = codes == 0
        if self._mesh is not None and out.any():
            idx = np.flatnonzero(out)
            out[idx] = self._fcl_valid_many(Q[idx], T_world_base)
        return out

    def _check_motions(self, Q0, Q1, resolution) -> np.ndarray:
        if self.backend == "fcl" or self._exact is None:
            return self._fcl_check_motions(Q0, Q1, resolution)
        s = np.empty(Q0.shape[0])
        self._fc.edges_kernel(np.ascontiguousarray(Q0), np.ascontiguousarray(Q1),
                              self._arm_f, *self._exact, self._counts, s)
        if np.any(s == self._fc.BAD_INPUT):
            raise ValueError("Q0 and Q1 must be finite")
        out = np.where(s == self._fc.FREE, np.nan, s)
        if self._mesh is not None:
            # Mesh pairs: FCL at the samples, up to where the compiled part failed.
            ends = np.where(np.isnan(out), 1.0, out)
            sm = self._fcl_check_motions(Q0, Q1, resolution, ends)
            out = np.fmin(out, sm)
        return out

    def _collision_free(self, q) -> bool:
        if self.backend == "compiled" and self._exact is not None:
            arm_f = self._arm_f.copy()
            arm_f[self._fc.A_LIM:self._fc.A_LIM + 6] = np.inf  # limits are not asked
            if self._fc.state_code(np.ascontiguousarray(q, float), arm_f, *self._exact) != 0:
                return False
            if self._mesh is None:
                return True
        ok, sc, pc = self._prefiltered(q[None], self._T_world_base)
        T = self.link_poses(q[None])[0]
        (sp, pp), = self._pair_lists(sc, pc, np.array([0]))
        return self._eval_state(T, sp, pp)

    def _clearance(self, q) -> float:
        if self.backend == "compiled" and self._exact is not None and self._mesh is None:
            return float(self._fc.state_clearance(np.ascontiguousarray(q, float), self._arm_f,
                                                  *self._exact))
        return super()._clearance(q)

    @staticmethod
    def _pair_lists(sc, pc, idx):
        """Per state in ``idx``: its candidate (link, object) pairs and self-pair indices."""
        n = len(idx)
        s_state, s_link, s_obj = np.nonzero(sc[idx])
        p_state, p_pair = np.nonzero(pc[idx])
        s_cut = np.searchsorted(s_state, np.arange(n + 1))
        p_cut = np.searchsorted(p_state, np.arange(n + 1))
        s_pairs = list(zip(s_link.tolist(), s_obj.tolist()))
        p_list = p_pair.tolist()
        return [(s_pairs[s_cut[i]:s_cut[i + 1]], p_list[p_cut[i]:p_cut[i + 1]])
                for i in range(n)]

    def _fcl_valid_many(self, Q, T_world_base) -> np.ndarray:
        ok, sc, pc = self._prefiltered(Q, T_world_base)
        out = ok.copy()
        busy = ok & (sc.any(axis=(1, 2)) | pc.any(axis=1))
        idx = np.flatnonzero(busy)
        if len(idx):
            T = self.link_poses(Q[idx], T_world_base)
            for n, (i, (sp, pp)) in enumerate(zip(idx, self._pair_lists(sc, pc, idx))):
                out[i] = self._eval_state(T[n], sp, pp)
        return out

    def _fcl_check_motions(self, Q0, Q1, resolution, ends=None) -> np.ndarray:
        """Sampled motions, FCL on the pre-filtered pairs; ``ends`` (M,) stops each motion
        at that fraction (samples beyond it are not checked)."""
        M = Q0.shape[0]
        fracs = [motion_fractions(Q0[m], Q1[m], resolution) for m in range(M)]
        if ends is not None:
            fracs = [f[f <= e] for f, e in zip(fracs, ends)]
        counts = np.array([len(f) for f in fracs])
        starts = np.concatenate([[0], np.cumsum(counts)])
        F = np.concatenate(fracs)
        motion = np.repeat(np.arange(M), counts)
        Q = Q0[motion] + F[:, None] * (Q1 - Q0)[motion]
        ok, sc, pc = self._prefiltered(Q, self._T_world_base)
        busy = ~ok | sc.any(axis=(1, 2)) | pc.any(axis=1)
        out = np.full(M, np.nan)
        checked = counts.copy()  # samples examined per motion
        for m in range(M):
            a, b = starts[m], starts[m + 1]
            hits = a + np.flatnonzero(busy[a:b])
            if len(hits) == 0:
                continue
            bad = np.flatnonzero(~ok[hits])
            # Samples past the first limit violation need no collision check.
            if len(bad):
                hits = hits[:bad[0] + 1]
            T = self.link_poses(Q[hits])
            for n, (i, (sp, pp)) in enumerate(zip(hits, self._pair_lists(sc, pc, hits))):
                if not ok[i] or not self._eval_state(T[n], sp, pp):
                    out[m] = F[i]
                    checked[m] = i - a + 1
                    break
        self._states += int(checked.sum())
        return out


class NaiveChecker(_CheckerBase):
    """The plain way: one ``fcl.collide`` per link-object and link-link pair per state.

    Same interface and state answers as :class:`CollisionChecker` (stops at the first
    collision of a state), edges sampled at ``resolution``; the reference of the
    agreement tests.
    """

    def _state_free(self, q, T_world_base=None) -> bool:
        T = self.link_poses(q[None], T_world_base)[0]
        for k in range(N_LINKS):
            self._set_link(k, T[k])
        for k in range(N_LINKS):
            for o in self._scene_objs:
                if self._collide(self._link_objs[k], o):
                    return False
        for i, j in self._pairs:
            if self._collide(self._link_objs[i], self._link_objs[j]):
                return False
        return True

    def _valid_many(self, Q, T_world_base) -> np.ndarray:
        ok = self.within_limits(Q)
        return np.array([bool(ok[i]) and self._state_free(Q[i], T_world_base)
                         for i in range(Q.shape[0])], dtype=bool)

    def _check_motions(self, Q0, Q1, resolution) -> np.ndarray:
        out = np.full(Q0.shape[0], np.nan)
        for m in range(Q0.shape[0]):
            F = motion_fractions(Q0[m], Q1[m], resolution)
            for s in F:
                q = Q0[m] + s * (Q1[m] - Q0[m])
                self._states += 1
                if not (np.all(np.abs(q) <= self._limits) and self._state_free(q)):
                    out[m] = s
                    break
        return out

    def _collision_free(self, q) -> bool:
        return self._state_free(q)
