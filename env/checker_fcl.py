"""The FCL back-end of ``env.CollisionChecker`` (``backend="fcl"``), and the FCL narrow phase
the other back-ends share.

``FclWorld`` holds python-fcl objects of the links and the scene and decides a state's
candidate pairs with ``fcl.collide`` (GJK from libccd, see ``env.collision``); edges are
checked at the samples of ``resolution`` (``core.motion.motion_fractions``). ``FclBackend``
is the previous checker: a numpy pre-filter (``env.broadphase``), then FCL; it is kept as
the measured baseline. Nothing here is certified between samples.
"""

from __future__ import annotations

import math

import numpy as np

from tentacle.core.motion import motion_fractions
from tentacle.env.broadphase import ObjectBounds, scene_candidates, self_candidates
from tentacle.env.checker_backend import CheckerBackend, CheckerSetup
from tentacle.env.geometry import (
    point_segment_distance,
    segment_box_distance,
    segment_cylinder_distance,
    segment_segment_distance,
)
from tentacle.env.links import N_LINKS, SELF_PAIRS, link_transforms
from tentacle.env.scene import Box, Capsule, Cylinder, Mesh, Sphere

#: States pre-filtered at once (bounds the (N, 7, J, 3) temporaries to a few MB).
_CHUNK = 1024


def fcl_object_geometry(o):
    """A new python-fcl geometry of scene object ``o`` (in its own frame)."""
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


def link_geometry_frames(links) -> np.ndarray:
    """(7, 4, 4) float: pose of each link's FCL geometry in its link frame."""
    T = np.zeros((N_LINKS, 4, 4))
    for k in range(N_LINKS):
        T[k] = links.fcl_geometry(k)[1]
    return T


def capsule_endpoints(setup: CheckerSetup, links, Q, T_world_base) -> tuple[np.ndarray, np.ndarray]:
    """World endpoints (N, 7, 3) of the bounding capsules of ``links`` for (N, 6) ``Q``."""
    T = T_world_base @ link_transforms(setup.arm, Q)
    x0 = links.segments[:, 0]
    x1 = links.segments[:, 1]
    R = T[..., :3, :3]
    t = T[..., :3, 3]
    return t + R[..., :, 0] * x0[None, :, None], t + R[..., :, 0] * x1[None, :, None]


class FclWorld:
    """python-fcl objects of the links (as checked, and as they truly are) and the scene.

    A link-object or link-link pair collides when FCL says the checked shapes touch; carved
    link meshes cannot be thickened, so a pair with one also collides when FCL's distance
    is at most ``clearance_m`` (GJK distances may overestimate, see ``env.collision``).
    """

    def __init__(self, setup: CheckerSetup):
        import fcl

        self.setup = setup
        self._fcl = fcl
        self._request = fcl.CollisionRequest(gjk_solver_type=fcl.GJKSolverType.GST_LIBCCD)
        self._dist_request = fcl.DistanceRequest(gjk_solver_type=fcl.GJKSolverType.GST_LIBCCD)
        self.T_link_geom = link_geometry_frames(setup.links)
        self.checked_objs = [fcl.CollisionObject(setup.checked.fcl_geometry(k)[0], fcl.Transform())
                             for k in range(N_LINKS)]
        same = setup.checked.model == "carved" or setup.clearance_m == 0.0
        self.true_objs = self.checked_objs if same else [
            fcl.CollisionObject(setup.links.fcl_geometry(k)[0], fcl.Transform())
            for k in range(N_LINKS)]
        self._mesh_margin = setup.clearance_m if setup.checked.model == "carved" else 0.0
        self.scene_objs = []
        for o in setup.scene.objects:
            T = o.T_world_object
            self.scene_objs.append(
                fcl.CollisionObject(fcl_object_geometry(o), fcl.Transform(T[:3, :3], T[:3, 3])))
        self.bounds = ObjectBounds.from_objects(setup.scene.objects)

    def link_poses(self, Q, T_world_base) -> np.ndarray:
        """(N, 7, 4, 4) world poses of the links' FCL geometries."""
        return T_world_base @ link_transforms(self.setup.arm, Q) @ self.T_link_geom

    def place(self, objs, k: int, T) -> None:
        objs[k].setTransform(self._fcl.Transform(T[:3, :3], T[:3, 3]))

    def hit(self, o1, o2, margin: float) -> bool:
        """Whether the placed objects touch, or (``margin`` > 0) come within ``margin``."""
        fcl = self._fcl
        self.setup.counters.fcl_calls += 1
        if fcl.collide(o1, o2, self._request, fcl.CollisionResult()) > 0:
            return True
        if margin <= 0.0:
            return False
        self.setup.counters.fcl_calls += 1
        return fcl.distance(o1, o2, self._dist_request, fcl.DistanceResult()) <= margin

    def state_free(self, T, scene_pairs, self_pairs, true: bool = False) -> bool:
        """FCL on the candidate pairs of one state (link poses ``T`` (7, 4, 4)); True when free.

        ``scene_pairs``: iterable of (link, object); ``self_pairs``: of pair indices;
        ``true``: the true link shapes without the margin (for ``clearance``).
        """
        objs = self.true_objs if true else self.checked_objs
        margin = 0.0 if true else self._mesh_margin
        placed = [False] * N_LINKS
        for k, j in scene_pairs:
            if not placed[k]:
                self.place(objs, k, T[k])
                placed[k] = True
            if self.hit(objs[k], self.scene_objs[j], margin):
                return False
        for p in self_pairs:
            i, j = SELF_PAIRS[p]
            for k in (i, j):
                if not placed[k]:
                    self.place(objs, k, T[k])
                    placed[k] = True
            if self.hit(objs[i], objs[j], 2.0 * margin):
                return False
        return True

    def valid_many(self, Q, T_world_base, prefilter) -> np.ndarray:
        """(N,) validity, FCL on the pairs ``prefilter(Q, T) -> (ok, sc, pc)`` leaves."""
        ok, sc, pc = prefilter(Q, T_world_base)
        out = ok.copy()
        busy = ok & (sc.any(axis=(1, 2)) | pc.any(axis=1))
        idx = np.flatnonzero(busy)
        if len(idx):
            T = self.link_poses(Q[idx], T_world_base)
            for n, (i, (sp, pp)) in enumerate(zip(idx, pair_lists(sc, pc, idx))):
                out[i] = self.state_free(T[n], sp, pp)
        return out

    def edges(self, Q0, Q1, resolution, prefilter, ends=None) -> np.ndarray:
        """Sampled motions, FCL on the pre-filtered pairs; ``ends`` (M,) stops each motion
        at that fraction (samples beyond it are not checked). NaN where valid."""
        M = Q0.shape[0]
        T_wb = self.setup.T_world_base
        fracs = [motion_fractions(Q0[m], Q1[m], resolution) for m in range(M)]
        if ends is not None:
            fracs = [f[f <= e] for f, e in zip(fracs, ends)]
        counts = np.array([len(f) for f in fracs])
        starts = np.concatenate([[0], np.cumsum(counts)])
        F = np.concatenate(fracs)
        motion = np.repeat(np.arange(M), counts)
        Q = Q0[motion] + F[:, None] * (Q1 - Q0)[motion]
        ok, sc, pc = prefilter(Q, T_wb)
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
            T = self.link_poses(Q[hits], T_wb)
            for n, (i, (sp, pp)) in enumerate(zip(hits, pair_lists(sc, pc, hits))):
                if not ok[i] or not self.state_free(T[n], sp, pp):
                    out[m] = F[i]
                    checked[m] = i - a + 1
                    break
        self.setup.counters.states += int(checked.sum())
        return out

    def clearance(self, q) -> float:
        """Smallest distance (m) of the true links to the scene and between checked pairs at a
        collision-free (6,) ``q``: exact analytic distances for capsules against primitives
        and each other, FCL distance where a mesh is involved (nearest lower bounds first)."""
        fcl = self._fcl
        setup = self.setup
        links = setup.links
        A, B = capsule_endpoints(setup, links, q[None], setup.T_world_base)
        A, B = A[0], B[0]
        r = links.radii
        exact = []
        lazy = []  # (lower bound, kind, i, j)
        capsules = links.model == "capsules"
        bounds = self.bounds
        for j, o in enumerate(setup.scene.objects):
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
        I = np.array([p[0] for p in SELF_PAIRS])
        Jx = np.array([p[1] for p in SELF_PAIRS])
        dself = segment_segment_distance(A[I], B[I], A[Jx], B[Jx]) - r[I] - r[Jx]
        if capsules:
            exact.append(dself)
        else:
            lazy.extend((float(dself[p]), "self", int(I[p]), int(Jx[p]))
                        for p in range(len(SELF_PAIRS)))
        best = min((float(np.min(e)) for e in exact), default=math.inf)
        if lazy:
            lazy.sort()
            T = self.link_poses(q[None], setup.T_world_base)[0]
            objs = self.true_objs
            placed = set()
            for lb, kind, i, j in lazy:
                if lb >= best:
                    break
                for k in ((i,) if kind == "scene" else (i, j)):
                    if k not in placed:
                        self.place(objs, k, T[k])
                        placed.add(k)
                o2 = self.scene_objs[j] if kind == "scene" else objs[j]
                setup.counters.fcl_calls += 1
                d = fcl.distance(objs[i], o2, self._dist_request, fcl.DistanceResult())
                best = min(best, float(d))
        return best


def pair_lists(sc, pc, idx):
    """Per state in ``idx``: its candidate (link, object) pairs and self-pair indices."""
    n = len(idx)
    s_state, s_link, s_obj = np.nonzero(sc[idx])
    p_state, p_pair = np.nonzero(pc[idx])
    s_cut = np.searchsorted(s_state, np.arange(n + 1))
    p_cut = np.searchsorted(p_state, np.arange(n + 1))
    s_pairs = list(zip(s_link.tolist(), s_obj.tolist()))
    p_list = p_pair.tolist()
    return [(s_pairs[s_cut[i]:s_cut[i + 1]], p_list[p_cut[i]:p_cut[i + 1]]) for i in range(n)]


class FclBackend(CheckerBackend):
    """The previous checker: numpy pre-filter on the checked bounding capsules, FCL on every
    remaining pair, edges sampled at ``resolution``."""

    certified = False

    def __init__(self, setup: CheckerSetup):
        self.setup = setup
        self.world = FclWorld(setup)

    def _prefilter(self, Q, T_world_base):
        setup = self.setup
        N = Q.shape[0]
        J = len(self.world.scene_objs)
        P = len(SELF_PAIRS)
        ok = np.all(np.abs(Q) <= setup.limits, axis=1)
        sc = np.zeros((N, N_LINKS, J), dtype=bool)
        pc = np.zeros((N, P), dtype=bool)
        r = setup.checked.radii
        for s in range(0, N, _CHUNK):
            A, B = capsule_endpoints(setup, setup.checked, Q[s:s + _CHUNK], T_world_base)
            sc[s:s + _CHUNK] = scene_candidates(A, B, r, self.world.bounds)
            pc[s:s + _CHUNK] = self_candidates(A, B, r, SELF_PAIRS)
        setup.counters.pairs_skipped += int(N * (N_LINKS * J + P) - sc.sum() - pc.sum())
        return ok, sc, pc

    def valid_many(self, Q, T_world_base) -> np.ndarray:
        return self.world.valid_many(Q, T_world_base, self._prefilter)

    def edges(self, Q0, Q1, resolution) -> np.ndarray:
        return self.world.edges(Q0, Q1, resolution, self._prefilter)

    def clearance(self, q) -> float:
        # Candidates of the thickened shapes include those of the true ones.
        ok, sc, pc = self._prefilter(q[None], self.setup.T_world_base)
        T = self.world.link_poses(q[None], self.setup.T_world_base)[0]
        (sp, pp), = pair_lists(sc, pc, np.array([0]))
        if not self.world.state_free(T, sp, pp, true=True):
            return 0.0
        return max(self.world.clearance(q), 0.0)


def build(setup: CheckerSetup) -> FclBackend:
    """The FCL back-end of ``setup``."""
    return FclBackend(setup)
