"""Collision checking of arm configurations and joint-space motions in a scene, with FCL.

``CollisionChecker`` runs a conservative vectorised numpy pre-filter (``env.broadphase``)
over all states and links at once, then python-fcl's narrow phase on the few pairs left.
``NaiveChecker`` makes one ``fcl.collide`` call per link-object and link-link pair per
state; it is the reference of the agreement tests and the speed baseline.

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

from core.motion import motion_fractions  # the one edge-sampling rule (re-exported)
from env.broadphase import ObjectBounds, scene_candidates, self_candidates
from env.geometry import (
    point_segment_distance,
    segment_box_distance,
    segment_cylinder_distance,
    segment_segment_distance,
)
from env.links import (
    DEFAULT_RADIUS_M,
    N_LINKS,
    SELF_PAIRS,
    LinkGeometry,
    capsule_geometry,
    link_transforms,
    mesh_geometry,
)
from env.scene import Box, Capsule, Cylinder, Mesh, Scene, Sphere

log = logging.getLogger(__name__)

MODELS = ("capsules", "carved")
#: States pre-filtered at once (bounds the (N, 7, J, 3) temporaries to a few MB).
_CHUNK = 1024


@dataclass(frozen=True)
class CheckerStats:
    """Counters of a checker since it was made or last reset.

    Attributes
    ----------
    states_checked : int, configurations checked (each sample of a motion counts)
    motions_checked : int, straight joint-space segments checked
    fcl_calls : int, python-fcl ``collide`` and ``distance`` calls
    pairs_skipped : int, link-object and link-link pairs the pre-filter ruled out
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
                from env.carving import default_carved_meshes

                link_meshes = default_carved_meshes(arm)
            elif isinstance(link_meshes, (str, bytes)) or hasattr(link_meshes, "__fspath__"):
                from env.carving import load_carved_links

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
    def link_poses(self, Q) -> np.ndarray:
        """(N, 7, 4, 4) float: world poses of the links' FCL geometries for (N, 6) ``Q``."""
        T = self._T_world_base @ link_transforms(self.arm, Q) @ self._T_link_geom
        return T

    def _capsule_endpoints(self, Q) -> tuple[np.ndarray, np.ndarray]:
        """World endpoints (N, 7, 3) of the links' bounding capsules."""
        T = self._T_world_base @ link_transforms(self.arm, Q)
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
        """
        Q, _ = _check_q(Q, "Q")
        self._states += Q.shape[0]
        if T_world_base is None:
            return self._valid_many(Q)
        T = np.asarray(T_world_base, dtype=float)
        if T.shape != (4, 4) or not np.all(np.isfinite(T)):
            raise ValueError(f"T_world_base must be a finite (4, 4) transform, got shape {T.shape}")
        saved = self._T_world_base
        self._T_world_base = T
        try:
            return self._valid_many(Q)
        finally:
            self._T_world_base = saved

    def check_motion(self, q0, q1, resolution: float = 0.01) -> float | None:
        """First invalid fraction of the straight joint-space motion ``q0 -> q1``.

        Samples the segment so that no joint moves more than ``resolution`` radians
        between samples, both ends included, in order from ``q0``.

        Returns
        -------
        s : float in [0, 1], the fraction of the first invalid sample, or None if every
            sample is valid (within the limits and collision-free)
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
        M = Q0.shape[0]
        fracs = [motion_fractions(Q0[m], Q1[m], resolution) for m in range(M)]
        self._motions += M
        return self._check_motions(Q0, Q1, fracs)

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
    def _valid_many(self, Q) -> np.ndarray:
        """(N,) validity of (N, 6) configurations (limits and collisions)."""

    @abc.abstractmethod
    def _check_motions(self, Q0, Q1, fracs) -> np.ndarray:
        """First invalid fraction per motion (NaN where valid), sampled at ``fracs``."""

    @abc.abstractmethod
    def _collision_free(self, q) -> bool:
        """True when (6,) ``q`` collides with nothing (limits not checked)."""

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

    Notes
    -----
    A configuration is valid when every joint is within its limit, no link touches a
    scene object, and no two links at least two apart touch (adjacent links share a
    joint and are never tested). The base link l0 is tested against the scene too.
    """

    def _candidates(self, Q):
        A, B = self._capsule_endpoints(Q)
        r = self.links.radii
        sc = scene_candidates(A, B, r, self._bounds)
        pc = self_candidates(A, B, r, self._pairs)
        return sc, pc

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

    def _prefiltered(self, Q):
        """Limits ok (N,), scene candidates (N, 7, J) and self candidates (N, P)."""
        N = Q.shape[0]
        J = len(self._scene_objs)
        ok = self.within_limits(Q)
        sc_all = np.zeros((N, N_LINKS, J), dtype=bool)
        pc_all = np.zeros((N, len(self._pairs)), dtype=bool)
        for s in range(0, N, _CHUNK):
            sc, pc = self._candidates(Q[s:s + _CHUNK])
            sc_all[s:s + _CHUNK] = sc
            pc_all[s:s + _CHUNK] = pc
        n_pairs = N * (N_LINKS * J + len(self._pairs))
        self._skipped += int(n_pairs - sc_all.sum() - pc_all.sum())
        return ok, sc_all, pc_all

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

    def _valid_many(self, Q) -> np.ndarray:
        ok, sc, pc = self._prefiltered(Q)
        out = ok.copy()
        busy = ok & (sc.any(axis=(1, 2)) | pc.any(axis=1))
        idx = np.flatnonzero(busy)
        if len(idx):
            T = self.link_poses(Q[idx])
            for n, (i, (sp, pp)) in enumerate(zip(idx, self._pair_lists(sc, pc, idx))):
                out[i] = self._eval_state(T[n], sp, pp)
        return out

    def _check_motions(self, Q0, Q1, fracs) -> np.ndarray:
        M = Q0.shape[0]
        counts = np.array([len(f) for f in fracs])
        starts = np.concatenate([[0], np.cumsum(counts)])
        F = np.concatenate(fracs)
        motion = np.repeat(np.arange(M), counts)
        Q = Q0[motion] + F[:, None] * (Q1 - Q0)[motion]
        ok, sc, pc = self._prefiltered(Q)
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

    def _collision_free(self, q) -> bool:
        sc, pc = self._candidates(q[None])
        T = self.link_poses(q[None])[0]
        (sp, pp), = self._pair_lists(sc, pc, np.array([0]))
        return self._eval_state(T, sp, pp)


class NaiveChecker(_CheckerBase):
    """The plain way: one ``fcl.collide`` per link-object and link-link pair per state.

    Same interface and answers as :class:`CollisionChecker` (stops at the first
    collision of a state); the reference for agreement tests and the speed baseline.
    """

    def _state_free(self, q) -> bool:
        T = self.link_poses(q[None])[0]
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

    def _valid_many(self, Q) -> np.ndarray:
        ok = self.within_limits(Q)
        return np.array([bool(ok[i]) and self._state_free(Q[i]) for i in range(Q.shape[0])],
                        dtype=bool)

    def _check_motions(self, Q0, Q1, fracs) -> np.ndarray:
        out = np.full(Q0.shape[0], np.nan)
        for m, F in enumerate(fracs):
            for s in F:
                q = Q0[m] + s * (Q1[m] - Q0[m])
                self._states += 1
                if not (np.all(np.abs(q) <= self._limits) and self._state_free(q)):
                    out[m] = s
                    break
        return out

    def _collision_free(self, q) -> bool:
        return self._state_free(q)
