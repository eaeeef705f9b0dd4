"""Loading what the viewer and the pictures show: a scene or plan file as world-frame geometry.

Both ``tentacle view`` and ``tentacle render`` draw the same things from it: the scene, the
IK of one target (``tentacle.ikview``), and a plan or tour (``planner.Plan``,
``planner.Tour``, read directly; ``tentacle.planview`` words them) with its timed path. Drawing code lives in ``tentacle.viewer`` (viser) and ``tentacle.pictures`` (matplotlib).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from tentacle.core.frames import apply_transform, pose_base_from_world, rotate, world_from_base
from tentacle.branches import branch_label
from tentacle.ikview import IKView, ik_view
from tentacle.meshes import capsule_links
from tentacle.planview import goal_source, title

log = logging.getLogger(__name__)


# --------------------------------------------------------------------------------------
# Everything to show
# --------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class Content:
    """A scene or a plan, ready to draw.

    Attributes
    ----------
    source : Path, the file given
    scene : env.Scene or None (a plan without a scene file)
    arm : ik.Arm
    T_world_base : (4, 4) float
    start : (6,) float, radians
    targets : list of (name, position (3,), direction (3,)), world frame
    target_name : str or None, the target whose IK is shown
    ik : IKView or None
    plan : planner.Plan or planner.Tour or None
    model : str, "capsules" or "carved"
    link_meshes : tuple of 7 (vertices, faces) in link frames, or None for capsules
    trajectory : driver.Trajectory or None, the plan's path timed as the executor times it
        (made by the loader so that drawing needs no timing law); None without a motion
    goal_source : str or None, where the plan's goal came from ("midpoint of ...", ...)
    """

    source: Path
    scene: object
    arm: object
    T_world_base: np.ndarray
    start: np.ndarray
    targets: list
    target_name: str | None
    ik: IKView | None
    plan: object | None
    model: str
    link_meshes: tuple | None = field(default=None, repr=False)
    trajectory: object | None = field(default=None, repr=False)
    goal_source: str | None = None

    @property
    def numbers(self) -> dict[str, int]:
        """A tour's targets by their place in the visiting order (empty for a plan)."""
        return dict(getattr(self.plan, "numbers", None) or {})

    @property
    def coverage(self):
        """An inspection tour's coverage of its part (``planner.Coverage``: each surface
        sample seen, coverable but missed, or unreachable), or None."""
        return getattr(self.plan, "coverage", None)

    def plan_title(self) -> str:
        """One line naming the plan or tour (see ``tentacle.planview.title``)."""
        return title(self.plan, self.trajectory, self.goal_source)

    @property
    def name(self) -> str:
        if self.scene is not None:
            return self.scene.name
        return self.source.stem

    def world_points(self, q) -> np.ndarray:
        """Chain points B0, J1..J6, T of ``q`` ((6,) or (N, 6)) in the world: (8, 3) or (N, 8, 3)."""
        return apply_transform(self.T_world_base, self.arm.joint_points(q))

    def link_poses(self, q) -> np.ndarray:
        """(7, 4, 4) world poses of the link frames of ``q`` (see ``env.link_transforms``)."""
        from tentacle.env import link_transforms

        return self.T_world_base @ link_transforms(self.arm, np.asarray(q, float))

    def link_geometry(self) -> list[tuple[np.ndarray, np.ndarray]]:
        """Seven (vertices, faces) meshes in the link frames: carved, or capsules."""
        if self.link_meshes is not None:
            return [(np.asarray(v, float), np.asarray(f, int)) for v, f in self.link_meshes]
        return capsule_links(self.arm)


def _scene_from(path):
    from tentacle import env

    return env.Scene.load(path)


def timed_path(motion):
    """A plan's or tour's path timed as the executor would time it (exact mode, servo
    limits; a tour leg after leg, stopping at every target, without the dwell), or None
    when there is nothing to run."""
    from tentacle.driver import JointLimits, time_parameterize
    from tentacle.planner import Tour

    if not motion.solved:
        return None
    limits = JointLimits.from_servos(motion.arm)
    if isinstance(motion, Tour):
        from tentacle.driver.tour_timing import time_tour

        return time_tour([leg.path for leg in motion.legs], limits, "exact", dwell_s=0.0)
    return time_parameterize(motion.path, limits, mode="exact",
                             approach_start_index=motion.approach_start_index)  # issue 23


def _motion_scene(path, motion):
    """The scene a plan or tour names, checked to be the one it was made in (or None)."""
    scene_path = motion.scene_path
    if scene_path is None:
        return None
    key = "scene_file" if hasattr(motion, "legs") else "scene"
    if not scene_path.is_file():
        raise ValueError(f"{path}: key {key!r}: no scene file at {scene_path}")
    scene = _scene_from(scene_path)
    motion.check_scene(scene)  # refuse to draw a plan in a scene it was not made in
    return scene


def load(path, target: str | None = None, links=None, carved: bool | None = None) -> Content:
    """Read a scene YAML or a plan JSON file into what is drawn.

    Parameters
    ----------
    path : str or Path
        ``*.yaml``/``*.yml`` scene, or ``*.json`` plan (``tentacle.plan/1``) or tour
        (``tentacle.tour/1``: the targets numbered in visiting order, the whole motion).
    target : str, optional
        Scene target whose IK is shown (default: the plan's target, else the scene's
        first target). Refused for a plan whose target is another one.
    links : str or Path, optional
        Folder of carved link STLs (``tentacle carve --out``); implies carved links.
    carved : bool, optional
        Draw carved links (carving them with the defaults unless ``links`` is given).
        Default: what the plan's ``model`` says; capsules for a scene.

    Raises
    ------
    ValueError, SceneError
        The file cannot be read or does not fit; the message names the file.
    """
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"{path}: no such file")
    suffix = path.suffix.lower()
    if suffix == ".json":
        from tentacle.planner import Tour, read_motion

        motion = read_motion(path)  # parsed once, read by its schema
        scene = _motion_scene(path, motion)
        if isinstance(motion, Tour):
            return _tour_content(path, motion, scene, target, links, carved)
        return _plan_content(path, motion, scene, target, links, carved)
    if suffix in (".yaml", ".yml"):
        return _scene_content(path, _scene_from(path), target, links, carved)
    raise ValueError(f"{path}: expected a scene (.yaml) or a plan (.json), "
                     f"got {suffix or 'no suffix'!r}")


def from_plan(plan, scene=None, links=None, carved: bool | None = None) -> Content:
    """What is drawn of a plan held in memory (``planner.Plan``), in ``scene`` if given."""
    source = plan.source or Path(f"{plan.target_name or 'plan'}.json")
    return _plan_content(source, plan, scene, None, links, carved)


def _plan_content(path, plan, scene, target, links, carved) -> Content:
    tname = plan.target_name
    tp, td = plan.target_position, plan.target_direction / np.linalg.norm(plan.target_direction)
    if target is not None and target != tname:
        raise ValueError(f"{path}: the plan is for target {tname!r}, not {target!r}")
    targets = [(tname or "target", tp, td)]
    if scene is not None:
        targets = _scene_targets(scene)
        if tname not in [x[0] for x in targets]:
            targets.append((tname or "target", tp, td))
    T = plan.T_world_base
    view = ik_view(plan.arm, *pose_base_from_world(T, tp, td), T)
    source = goal_source(plan)
    if plan.solved and source is None:
        source = f"a sample of {branch_label(_branch(plan.arm, plan.goal, view))}"
    return _content(path, scene, plan.arm, T, plan.start, targets, tname, view, plan,
                    _want_carved(links, carved, plan.model), links,
                    trajectory=timed_path(plan), goal_from=source)


def _tour_content(path, tour, scene, target, links, carved) -> Content:
    """A tour (``tentacle.tour/1``): its scene, every target numbered, the whole motion."""
    if target is not None:
        raise ValueError(f"{path}: a tour shows no single target's IK (drop --target)")
    T = tour.T_world_base if tour.T_world_base is not None else (
        scene.T_world_base if scene is not None else np.eye(4))
    if scene is not None and tour.coverage is None:
        targets = _scene_targets(scene)
    else:  # where the legs end is where the targets are (an inspection's views, issue 25)
        p, d = tour.arm.fk(tour.goals)
        targets = [(n, world_from_base(T, pk), rotate(T, dk))
                   for n, pk, dk in zip(tour.order, p, d)]
    return _content(path, scene, tour.arm, T, tour.start, targets, None, None, tour,
                    _want_carved(links, carved, tour.model), links, trajectory=timed_path(tour))


def _scene_content(path, scene, target, links, carved) -> Content:
    from tentacle import ik

    arm, T = ik.Arm(), scene.T_world_base
    targets = _scene_targets(scene)
    if target is not None:
        try:
            scene.target(target)
        except KeyError as exc:
            raise ValueError(f"{path}: {exc.args[0]}") from None
    tname = target if target is not None else (targets[0][0] if targets else None)
    view = None
    if tname is not None:
        view = ik_view(arm, *scene.target_in_base(tname), T)
    return _content(path, scene, arm, T, scene.start_array, targets, tname, view, None,
                    _want_carved(links, carved, "capsules"), links)


def _scene_targets(scene) -> list:
    return [(x.name, x.position_array, x.direction_array) for x in scene.targets]


def _branch(arm, q, view: IKView) -> tuple[int, int, int]:
    """The IK branch of ``q`` with respect to the pose the view's IK reached."""
    from tentacle.ik.branches import branch_of

    return branch_of(arm, q, view.result.position, view.result.direction)[0]


def _want_carved(links, carved, model) -> bool:
    return bool(links) or (carved if carved is not None else model == "carved")


def _content(path, scene, arm, T, start, targets, tname, view, plan, want_carved, links,
             trajectory=None, goal_from=None) -> Content:
    meshes = None
    if want_carved:
        from tentacle.env.carving import default_carved_meshes, load_carved_links

        meshes = tuple(load_carved_links(links)) if links else default_carved_meshes(arm)
    log.info("loaded %s: %d targets, IK of %s, %s", path, len(targets), tname,
             "no plan" if plan is None else "solved plan" if plan.solved else "unsolved plan")
    return Content(Path(path), scene, arm, T, start, targets, tname, view, plan,
                   "carved" if want_carved else "capsules", meshes, trajectory, goal_from)
