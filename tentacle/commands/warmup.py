"""``tentacle warmup``: compile every numba kernel the commands use, once, ahead of them.

On a cold cache the first command compiles for about a minute; this does it up front (``make
demo`` calls it first) and says what was compiled, how long it took and where the cache
lives. On a warm cache it only loads the kernels (about a second).
"""

from __future__ import annotations

import logging
import time

log = logging.getLogger(__name__)


def register(sub) -> None:
    p = sub.add_parser("warmup", help="compile the numba kernels ahead (once, about a minute cold)",
                       description="Compile every compiled kernel of the IK, collision checking "
                       "and planning into numba's on-disk cache, so the first real command "
                       "does not. Fast when the cache is already warm.")
    p.set_defaults(func=run)


def _warm_ik(arm) -> None:
    """Every IK level (5 reached, 4/3 position only, 2 out of reach), both degrade methods."""
    import numpy as np

    from tentacle import ik

    poses = [((0.12, 0.10, 0.08), (0.0, 0.0, 1.0)),  # reached
             ((0.05, 0.20, 0.10), (1.0, 0.0, 0.0)),
             ((0.0, 0.0, 0.30), (0.0, 0.0, -1.0)),
             ((0.5, 0.5, 0.5), (1.0, 0.0, 0.0))]  # far out of reach
    for method in ("events", "scan"):
        for p, d in poses:
            ik.solve(arm, p, d, degrade_method=method)
    P = np.array([p for p, _ in poses])
    D = np.array([d for _, d in poses])
    ik.solve_many(arm, P, D)
    from tentacle.ik import damped

    damped.warm(arm)  # handheld execution's correction


def _warm_scene_and_plan(arm) -> None:
    """A generated scene (its generator and certifier), the checker's queries and one plan."""
    import numpy as np

    from tentacle import env, planner

    scene = env.generate("clutter", seed=1, arm=arm, n_targets=1)
    checker = env.CollisionChecker(scene, arm)
    Q = np.array([scene.start, np.zeros(6)])
    checker.is_valid_many(Q)
    checker.check_motions(Q[:1], Q[1:])
    checker.check_motion(Q[0], Q[1])
    checker.clearance(Q[0])
    checker.link_poses(Q)
    planner.plan(scene, scene.targets[0], arm=arm, checker=checker, time_limit_s=0.2,
                 rng=np.random.default_rng(0))


def _warm_meshes(arm) -> None:
    """The mesh narrow phase (a scene with a closed mesh: states, certified edges, clearance)
    and the sight-line kernel of ``tentacle inspect``; a tetrahedron built in code (no file)."""
    import numpy as np

    from tentacle import env
    from tentacle.env.scene import Mesh, Scene
    from tentacle.env.sightline import SightTree

    V = 0.02 * np.array([[1.0, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1]])
    F = np.array([[0, 1, 2], [0, 3, 1], [0, 2, 3], [1, 3, 2]])
    tet = Mesh("warmup-tetrahedron", position=(0.12, 0.0, 0.1), vertices=V, faces=F)
    checker = env.CollisionChecker(Scene(name="warmup", objects=(tet,)), arm)
    Q = np.array([np.zeros(6), np.full(6, 0.3)])
    checker.is_valid_many(Q)
    checker.check_motions(Q[:1], Q[1:])
    checker.clearance(Q[0])
    SightTree(V[F]).blocked(np.zeros((1, 3)), np.ones((1, 3)))


def _warm_carved(arm) -> None:
    """The carved model: the default carved links and their covers (carved once per machine,
    then read from disk: ``env.carving``) and the cover kernels' states and edges."""
    import numpy as np

    from tentacle import env

    checker = env.CollisionChecker(env.Scene(name="warmup"), arm, model="carved")
    Q = np.array([np.zeros(6), np.full(6, 0.3)])
    checker.is_valid_many(Q)
    checker.check_motions(Q[:1], Q[1:])


STEPS = (("IK kernels", _warm_ik), ("collision kernels, scene generation, planning", _warm_scene_and_plan),
         ("mesh and sight-line kernels", _warm_meshes), ("carved links and their covers", _warm_carved))


def run(args) -> int:
    from tentacle import ik
    from tentacle.core import jitcache
    from tentacle.env import fastcheck

    arm = ik.Arm()
    t_all = time.perf_counter()
    for what, step in STEPS:
        before = jitcache.compile_count()
        t0 = time.perf_counter()
        step(arm)
        n = jitcache.compile_count() - before
        state = f"compiled {n} functions" if n else "loaded from the cache"
        print(f"{what}: {state} in {time.perf_counter() - t0:.1f} s")
    print(f"warm-up done in {time.perf_counter() - t_all:.1f} s; numba cache in "
          f"{jitcache.cache_dir_of(ik.kernel.__file__)} and {jitcache.cache_dir_of(fastcheck.__file__)}")
    return 0
