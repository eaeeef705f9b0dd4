"""The peer planner's side of ``benchmarks.peers``: one scene in mplib, queries planned by it.

mplib (the ``peers`` extra) is C++ OMPL + FCL + pinocchio behind Python. A query runs as
its ``Planner.plan_pose`` does (its CLIK IK from random restarts, then OMPL RRTConnect to
the IK's goals), minus the TOPP time-parameterisation that tentacle's ``plan`` does not
do either. Imported only by the benchmark: mplib is not a runtime dependency.
"""

from __future__ import annotations

import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from tentacle.benchmarks.peers_model import TOOL_LINK, srdf_adjacent, urdf_with_capsules
from tentacle.env.scene import Box, Capsule, Cylinder, Mesh, Sphere

#: mplib's own defaults (``Planner.plan_pose`` / ``Planner.IK`` of mplib 0.2).
SHIPPED_RANGE = 0.1
SHIPPED_IK_RESTARTS = 20
SHIPPED_IK_THRESHOLD = 1e-3


@dataclass(frozen=True)
class MplibVariant:
    """How mplib is asked to plan.

    Attributes
    ----------
    name : str, the label in the CSV and the table
    rrt_range : float, radians: RRTConnect's ``range`` (longest tree step)
    simplify : bool, mplib's path simplification after solving
    ik_restarts : int, CLIK runs from random configurations (mplib's ``n_init_qpos``)
    """

    name: str
    rrt_range: float = SHIPPED_RANGE
    simplify: bool = True
    ik_restarts: int = SHIPPED_IK_RESTARTS


@dataclass(frozen=True)
class MplibResult:
    """One mplib query.

    Attributes
    ----------
    status : str, mplib's words ("Exact solution", "IK Failed! ...", ...)
    path : (K, 6) float, radians; (0, 6) when it found none
    goals : int, distinct IK goals given to RRTConnect
    ik_time_s, planning_time_s, total_time_s : float, seconds (IK, OMPL's plan, both)
    """

    status: str
    path: np.ndarray
    goals: int
    ik_time_s: float
    planning_time_s: float
    total_time_s: float

    @property
    def found(self) -> bool:
        """mplib reports an exact solution (not yet checked by tentacle)."""
        return self.status == "Exact solution"


def _pose(T):
    import mplib

    return mplib.Pose(np.asarray(T, dtype=float))


def _geometry(o):
    from mplib.collision_detection import fcl

    if isinstance(o, Box):
        return fcl.Box(*o.size)
    if isinstance(o, Sphere):
        return fcl.Sphere(o.radius)
    if isinstance(o, Cylinder):  # fcl's cylinders and capsules: centred, axis along z
        return fcl.Cylinder(o.radius, o.length)
    if isinstance(o, Capsule):
        return fcl.Capsule(o.radius, o.length)
    if isinstance(o, Mesh):
        g = fcl.BVHModel()
        g.begin_model()
        g.add_sub_model(vertices=np.asarray(o.vertices, float),
                        faces=np.asarray(o.faces, np.int32))
        g.end_model()
        return g
    raise TypeError(f"unknown scene object type {type(o).__name__}")


def scene_objects(scene) -> list:
    """mplib FCLObjects of the scene's obstacles, world frame."""
    from mplib.collision_detection import fcl

    return [fcl.FCLObject(o.name, _pose(o.T_world_object),
                          [fcl.CollisionObject(_geometry(o))], [_pose(np.eye(4))])
            for o in scene.objects]


class MplibScene:
    """An mplib ``Planner`` of the arm (capsule URDF, adjacent-pairs SRDF) in one scene.

    Parameters
    ----------
    scene : env.Scene
    arm : ik.Arm
    links : env.links.LinkGeometry, the checker's capsules
    folder : path, optional; where the URDF and SRDF are written (default a temporary one)
    """

    def __init__(self, scene, arm, links, folder=None):
        import mplib

        self._tmp = None
        if folder is None:
            self._tmp = tempfile.TemporaryDirectory(prefix="peers-")
            folder = self._tmp.name
        folder = Path(folder)
        self.urdf_path = folder / "tentacle.urdf"
        self.srdf_path = folder / "tentacle.srdf"
        self.urdf_path.write_text(urdf_with_capsules(arm, links))
        self.srdf_path.write_text(srdf_adjacent())
        self.planner = mplib.Planner(str(self.urdf_path), TOOL_LINK, srdf=str(self.srdf_path),
                                     objects=scene_objects(scene))
        self.planner.set_base_pose(_pose(scene.T_world_base))

    def in_collision(self, q) -> bool:
        """mplib's own verdict on (6,) ``q`` (self and scene)."""
        p = self.planner
        p.robot.set_qpos(np.asarray(q, float), True)
        return len(p.planning_world.check_collision()) > 0

    def plan(self, start, T_base_tool, variant: MplibVariant, time_limit_s: float,
             seed: int) -> MplibResult:
        """IK of the full base-frame pose ``T_base_tool`` (4, 4), then RRTConnect to its goals.

        ``seed`` (>= 0) seeds mplib's generators (its IK restarts, OMPL, FCL) as ``seed + 1``:
        OMPL refuses 0.
        """
        import mplib

        p = self.planner
        mplib.set_global_seed(int(seed) + 1)
        start = np.asarray(start, dtype=float)
        t0 = time.perf_counter()
        status, goals = p.IK(_pose(T_base_tool), start, n_init_qpos=variant.ik_restarts,
                             threshold=SHIPPED_IK_THRESHOLD)
        t1 = time.perf_counter()
        if status != "Success":
            return MplibResult(status, np.zeros((0, 6)), 0, t1 - t0, 0.0, t1 - t0)
        p.robot.set_qpos(start, True)
        idx = p.move_group_joint_indices
        status, path = p.planner.plan(start[idx], [g[idx] for g in goals], time=time_limit_s,
                                      range=variant.rrt_range, simplify=variant.simplify)
        t2 = time.perf_counter()
        path = np.asarray(path, dtype=float).reshape(-1, 6) if status == "Exact solution" \
            else np.zeros((0, 6))
        return MplibResult(status, path, len(goals), t1 - t0, t2 - t1, t2 - t0)
