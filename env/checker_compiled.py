"""The compiled back-end of ``env.CollisionChecker`` (the default): one compiled call per state
batch or edge, edges certified by conservative advancement (``env.fastcheck``).

Capsule links against primitives and each other are decided by the kernels exactly; the
capsules are thickened by ``clearance_m``, so a certified edge keeps ``clearance_m`` from
everything at every point, not only at its evaluated states. Scene meshes are compiled and
certified the same way (``env.meshphase``: a BVH over each mesh's triangles, exact distances).
Carved links are checked as their capsule covers (``env.cover``, ``env.coverphase``), which
contain them, so carved edges are certified too (:class:`CarvedBackend`); carved links
without a cover go to FCL (``env.checker_fcl.FclWorld``) on the pairs the compiled broad
phase cannot clear, at the samples of ``resolution``: those edges are not certified.
"""

from __future__ import annotations

import numpy as np

from tentacle.env.checker_backend import CheckerBackend, CheckerSetup
from tentacle.env.links import N_LINKS, SELF_PAIRS
from tentacle.env.tolerances import CA_FLOOR_M, CA_MAX_EVALUATIONS, PREFILTER_MARGIN_M


def pack_arm(setup: CheckerSetup, segments, radii, T_world_base) -> np.ndarray:
    """The kernels' arm array (``fastcheck.pack_arm``) for link capsules ``segments`` and
    ``radii`` at ``T_world_base``."""
    from tentacle.env import fastcheck as fc

    sync = fc.SYNC_FRACTION if setup.sync_fraction is None else float(setup.sync_fraction)
    return fc.pack_arm(setup.arm.lengths_array, setup.limits, segments, radii,
                       T_world_base, CA_FLOOR_M, CA_MAX_EVALUATIONS, setup.precheck_rad, sync)


def arm_at(arm_f: np.ndarray, setup: CheckerSetup, T_world_base) -> np.ndarray:
    """``arm_f`` with its base pose set to ``T_world_base`` (a copy unless it is the setup's)."""
    from tentacle.env import fastcheck as fc

    if T_world_base is setup.T_world_base:
        return arm_f
    f = arm_f.copy()
    f[fc.A_T:fc.A_T + 16] = np.asarray(T_world_base, float).reshape(16)
    return f


class CompiledBackend(CheckerBackend):
    """Kernels of ``env.fastcheck`` on the packed scene.

    Attributes
    ----------
    arm_f : (A_SIZE,) float, the checked arm (capsules thickened by ``clearance_m``)
    exact : tuple of the packed scene (``fastcheck.pack_objects``: primitives and meshes),
        or None (carved links)
    mesh : packed bounding boxes of the objects FCL decides (carved links), or None
    """

    def __init__(self, setup: CheckerSetup, exact, mesh, world):
        from tentacle.env import fastcheck as fc

        self.setup = setup
        self._fc = fc
        self.exact = exact
        self.mesh = mesh
        self.world = world
        self.arm_f = pack_arm(setup, setup.checked.segments, setup.checked.radii,
                              setup.T_world_base)
        # The true capsules, limits not asked: what ``clearance`` measures.
        self._arm_true = pack_arm(setup, setup.links.segments, setup.links.radii,
                                  setup.T_world_base)
        self._arm_true[fc.A_LIM:fc.A_LIM + 6] = np.inf
        self._counts = setup.counters.kernel
        self.certified = exact is not None and mesh is None
        if exact is not None:
            self._preload()

    def _preload(self) -> None:
        """Load the kernels a planner uses now (from numba's cache), not in its first query."""
        fc, arm_f, exact = self._fc, self.arm_f, self.exact
        q = np.zeros(6)
        fc.state_code(q, arm_f, *exact)
        fc.states_codes(q[None], arm_f, *exact, np.empty(1, np.int8))
        fc.edge_kernel(q, q, arm_f, *exact, np.zeros(1, np.int64))
        fc.edge_valid_kernel(q, q, arm_f, *exact, np.zeros(1, np.int64))
        fc.edges_kernel(q[None], q[None], arm_f, *exact,  # plan()'s re-check
                        np.zeros(1, np.int64), np.empty(1))

    def _arm_at(self, T_world_base) -> np.ndarray:
        return arm_at(self.arm_f, self.setup, T_world_base)

    # -- single state and edge: straight into the kernels where nothing needs FCL ----------
    def valid(self, q) -> bool:
        if self.mesh is not None:
            return super().valid(q)
        c = self._fc.state_code(q, self.arm_f, *self.exact)
        if c == 2:
            raise ValueError("q must be finite")
        return c == 0

    def edge(self, q0, q1, resolution) -> float | None:
        if self.mesh is not None:
            return super().edge(q0, q1, resolution)
        s = self._fc.edge_kernel(q0, q1, self.arm_f, *self.exact, self._counts)
        if s == self._fc.BAD_INPUT:
            raise ValueError("q0 and q1 must be finite")
        return None if s == self._fc.FREE else s

    def motion_is_valid(self, q0, q1, resolution) -> bool:
        """The end state first, then rejection samples, then the certificate
        (``fastcheck.edge_valid_kernel``)."""
        if self.mesh is not None:
            return super().motion_is_valid(q0, q1, resolution)
        v = self._fc.edge_valid_kernel(q0, q1, self.arm_f, *self.exact, self._counts)
        if v < 0:
            raise ValueError("q0 and q1 must be finite")
        return v == 1

    # -- batches ------------------------------------------------------------------------------
    def _prefilter(self, Q, T_world_base):
        N = Q.shape[0]
        J = len(self.setup.scene.objects)
        P = len(SELF_PAIRS)
        ok = np.zeros(N, dtype=bool)
        sc = np.zeros((N, N_LINKS, J), dtype=bool)
        pc = np.zeros((N, P), dtype=bool)
        self._fc.candidates_kernel(np.ascontiguousarray(Q), self._arm_at(T_world_base),
                                   *self.mesh, PREFILTER_MARGIN_M, ok, sc, pc)
        if self.exact is not None:  # capsule model: self pairs were decided exactly
            pc[:] = False
        self.setup.counters.pairs_skipped += int(N * (N_LINKS * J + P) - sc.sum() - pc.sum())
        return ok, sc, pc

    def valid_many(self, Q, T_world_base) -> np.ndarray:
        if self.exact is None:
            return self.world.valid_many(Q, T_world_base, self._prefilter)
        codes = np.empty(Q.shape[0], dtype=np.int8)
        self._fc.states_codes(np.ascontiguousarray(Q), self._arm_at(T_world_base), *self.exact,
                              codes)
        out = codes == 0
        if self.mesh is not None and out.any():
            idx = np.flatnonzero(out)
            out[idx] = self.world.valid_many(Q[idx], T_world_base, self._prefilter)
        return out

    def edges(self, Q0, Q1, resolution) -> np.ndarray:
        if self.exact is None:
            return self.world.edges(Q0, Q1, resolution, self._prefilter)
        s = np.empty(Q0.shape[0])
        self._fc.edges_kernel(np.ascontiguousarray(Q0), np.ascontiguousarray(Q1), self.arm_f,
                              *self.exact, self._counts, s)
        if np.any(s == self._fc.BAD_INPUT):
            raise ValueError("Q0 and Q1 must be finite")
        out = np.where(s == self._fc.FREE, np.nan, s)
        if self.mesh is not None:
            # Mesh pairs: FCL at the samples, up to where the compiled part failed.
            ends = np.where(np.isnan(out), 1.0, out)
            out = np.fmin(out, self.world.edges(Q0, Q1, resolution, self._prefilter, ends))
        return out

    def _exact_clearance(self, q) -> float:
        fc = self._fc
        if fc.state_code(q, self._arm_true, *self.exact) != 0:
            return 0.0
        return max(float(fc.state_clearance(q, self._arm_true, *self.exact)), 0.0)

    def clearances(self, Q) -> np.ndarray:
        if self.exact is None or self.mesh is not None:
            return super().clearances(Q)
        Q = np.ascontiguousarray(Q, float)
        return np.array([self._exact_clearance(q) for q in Q])

    def clearance_bounds(self, Q):
        """Capsule links (primitives and meshes): the exact clearance itself."""
        if self.exact is None or self.mesh is not None:
            return None
        links = self.setup.links
        return self.clearances(Q), links.segments, links.radii

    def clearance(self, q) -> float:
        fc = self._fc
        q = np.ascontiguousarray(q, float)
        if self.exact is not None:
            if self.mesh is None:
                return self._exact_clearance(q)
            if fc.state_code(q, self._arm_true, *self.exact) != 0:
                return 0.0
        ok, sc, pc = self._prefilter(q[None], self.setup.T_world_base)
        from tentacle.env.checker_fcl import pair_lists

        T = self.world.link_poses(q[None], self.setup.T_world_base)[0]
        (sp, pp), = pair_lists(sc, pc, np.array([0]))
        if not self.world.state_free(T, sp, pp, true=True):
            return 0.0
        return max(self.world.clearance(q), 0.0)


class CarvedBackend(CheckerBackend):
    """Carved links as their capsule covers (``env.coverphase``): compiled states and
    certified edges; the clearance of the true carved meshes is FCL's (``FclWorld``)."""

    certified = True

    def __init__(self, setup: CheckerSetup, exact):
        from tentacle.env import coverphase as cp
        from tentacle.env import fastcheck as fc

        self.setup = setup
        self._cp = cp
        self._fc = fc
        self.exact = exact
        self.cov_f, self.cov_i, self.grp_f, segments, radii = cp.pack_cover(
            setup.arm.lengths_array, setup.links.cover, setup.clearance_m)
        self.arm_f = pack_arm(setup, segments, radii, setup.T_world_base)
        # the covers without the margin, limits not asked: what clearance_bounds measures
        *self._true, self._true_segments, self._true_radii = cp.pack_cover(
            setup.arm.lengths_array, setup.links.cover, 0.0)
        self._arm_true = pack_arm(setup, self._true_segments, self._true_radii,
                                  setup.T_world_base)
        self._arm_true[fc.A_LIM:fc.A_LIM + 6] = np.inf
        self._counts = setup.counters.kernel
        self._world = None
        q = np.zeros(6)  # load the kernels a planner uses now, not in its first query
        self.valid_many(q[None], setup.T_world_base)
        self.edges(q[None], q[None], 1.0)
        self.valid(q)
        self.motion_is_valid(q, q, 1.0)

    def _arm_at(self, T_world_base) -> np.ndarray:
        return arm_at(self.arm_f, self.setup, T_world_base)

    def valid_many(self, Q, T_world_base) -> np.ndarray:
        codes = np.empty(Q.shape[0], dtype=np.int8)
        self._cp.states_codes(np.ascontiguousarray(Q), self._arm_at(T_world_base), self.cov_f,
                              self.cov_i, self.grp_f, *self.exact, codes)
        return codes == 0

    def valid(self, q) -> bool:
        c = self._cp.state_code(q, self.arm_f, self.cov_f, self.cov_i, self.grp_f, *self.exact)
        if c == 2:
            raise ValueError("q must be finite")
        return c == 0

    def motion_is_valid(self, q0, q1, resolution) -> bool:
        """The end state first, then rejection samples, then the certificate
        (``coverphase.edge_valid_kernel``), as the capsule model's."""
        v = self._cp.edge_valid_kernel(q0, q1, self.arm_f, self.cov_f, self.cov_i, self.grp_f,
                                       *self.exact, self._counts)
        if v < 0:
            raise ValueError("q0 and q1 must be finite")
        return v == 1

    def edges(self, Q0, Q1, resolution) -> np.ndarray:
        s = np.empty(Q0.shape[0])
        self._cp.edges_kernel(np.ascontiguousarray(Q0), np.ascontiguousarray(Q1), self.arm_f,
                              self.cov_f, self.cov_i, self.grp_f, *self.exact, self._counts, s)
        if np.any(s == self._fc.BAD_INPUT):
            raise ValueError("q0 and q1 must be finite")
        return np.where(s == self._fc.FREE, np.nan, s)

    def clearance_bounds(self, Q):
        """The covers' clearance (``coverphase.clearances_kernel``): the covers contain the
        carved links, so theirs is a lower bound of the links', at most the cover's excess
        (twice it between links) below it up to ``COVER_SWITCH_M``, and the bounding
        capsules' beyond."""
        out = np.empty(Q.shape[0])
        self._cp.clearances_kernel(np.ascontiguousarray(Q, float), self._arm_true, *self._true,
                                   *self.exact, out)
        return out, self._true_segments, self._true_radii

    def clearance(self, q) -> float:
        """FCL's distance of the true carved meshes (the covers only bound it from below)."""
        from tentacle.env import checker_fcl

        if self._world is None:
            self._world = checker_fcl.build(self.setup)
        return self._world.clearance(np.ascontiguousarray(q, float))


def build(setup: CheckerSetup) -> CompiledBackend:
    """Pack the scene for the kernels and make the back-end: with capsule links every object
    (primitives and meshes) goes to the exact compiled narrow phase; with carved links every
    object goes to FCL behind the compiled broad phase, as boxes. The one place where the
    scene's objects are split between the kernels and FCL."""
    from tentacle.env import fastcheck as fc
    from tentacle.env.checker_fcl import FclWorld

    objs = setup.scene.objects
    if setup.links.model == "carved" and setup.links.cover is not None:
        return CarvedBackend(setup, fc.pack_objects(objs, range(len(objs))))
    if setup.links.model == "capsules":
        exact = fc.pack_objects(objs, range(len(objs)))
        mesh = None
    else:  # carved links: every pair needing a narrow phase goes to FCL
        exact = None
        mesh = fc.pack_objects(objs, range(len(objs)), meshes_as_boxes=True)
    world = FclWorld(setup) if mesh is not None else None
    return CompiledBackend(setup, exact, mesh, world)
