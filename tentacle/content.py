"""Loading what the viewer and the pictures show: a scene or plan file as world-frame geometry.

Both ``tentacle view`` and ``tentacle render`` draw the same things from it: the scene, the
IK of one target (``tentacle.ikview``), and a plan (``tentacle.planview``) with its timed
path. Drawing code lives in ``tentacle.viewer`` (viser) and ``tentacle.pictures`` (matplotlib).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from tentacle.core.frames import apply_transform, pose_base_from_world, rotate, world_from_base
from tentacle.branches import branch_label
from tentacle.ikview import IKView, ik_view
from tentacle.meshes import capsule_links
from tentacle.planview import PlanView, goal_source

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
    plan : PlanView or None
    model : str, "capsules" or "carved"
    link_meshes : tuple of 7 (vertices, faces) in link frames, or None for capsules
    """

    source: Path
    scene: object
    arm: object
    T_world_base: np.ndarray
    start: np.ndarray
    targets: list
    target_name: str | None
    ik: IKView | None
    plan: PlanView | None
    model: str
    link_meshes: tuple | None = field(default=None, repr=False)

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


def read_plan(path) -> PlanView:
    """Read a ``tentacle.plan/1`` file (through ``planner.PlanFile``) and time its path.

    Raises
    ------
    planner.PlanFileError (a ValueError)
        Naming the file and the key.
    """
    from tentacle.planner.planfile import PlanFile

    pf = PlanFile.read(path)
    return PlanView(pf, timed_path(pf) if pf.solved else None, goal_source(pf))


def timed_path(planfile):
    """The plan's path timed as the executor would time it (exact mode, servo limits)."""
    from tentacle.driver import JointLimits, time_parameterize

    return time_parameterize(planfile.path, JointLimits.from_servos(planfile.arm), mode="exact",
                             approach_start_index=planfile.extra.get("approach_start_index"))  # issue 23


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
    if suffix == ".json" and schema_of(path) == "tentacle.tour/1":
        return _tour_content(path, target, links, carved)
    if suffix == ".json":
        plan = read_plan(path)
        scene = None
        if plan.file.scene:
            scene_path = path.parent / plan.file.scene
            if not scene_path.is_file():
                raise ValueError(f"{path}: key 'scene': no scene file at {scene_path}")
            scene = _scene_from(scene_path)
        return _plan_content(path, plan, scene, target, links, carved)
    if suffix in (".yaml", ".yml"):
        return _scene_content(path, _scene_from(path), target, links, carved)
    raise ValueError(f"{path}: expected a scene (.yaml) or a plan (.json), "
                     f"got {suffix or 'no suffix'!r}")


def from_plan(planfile, scene=None, links=None, carved: bool | None = None) -> Content:
    """What is drawn of a plan held in memory (``planner.PlanFile``), in ``scene`` if given."""
    plan = PlanView(planfile, timed_path(planfile) if planfile.solved else None,
                    goal_source(planfile))
    source = planfile.source or Path(f"{planfile.target_name or 'plan'}.json")
    return _plan_content(source, plan, scene, None, links, carved)


def _plan_content(path, plan: PlanView, scene, target, links, carved) -> Content:
    pf = plan.file
    tname = pf.target_name
    tp, td = pf.target_position, pf.target_direction / np.linalg.norm(pf.target_direction)
    if target is not None and target != tname:
        raise ValueError(f"{path}: the plan is for target {tname!r}, not {target!r}")
    targets = [(tname or "target", tp, td)]
    if scene is not None:
        targets = _scene_targets(scene)
        if tname not in [x[0] for x in targets]:
            targets.append((tname or "target", tp, td))
    view = ik_view(pf.arm, *pose_base_from_world(pf.T_world_base, tp, td), pf.T_world_base)
    if plan.goal is not None and plan.goal_source is None:
        plan = replace(plan, goal_source=f"a sample of {branch_label(_branch(pf.arm, plan.goal, view))}")
    return _content(path, scene, pf.arm, pf.T_world_base, pf.start, targets, tname, view, plan,
                    _want_carved(links, carved, plan.model), links)


def schema_of(path) -> str | None:
    """The ``schema`` key of a JSON file, or None (the file's reader then says what is wrong)."""
    import json

    try:
        data = json.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return data.get("schema") if isinstance(data, dict) else None


def _tour_content(path, target, links, carved) -> Content:
    """A tour (``tentacle.tour/1``): its scene, every target numbered, the whole motion."""
    from tentacle.tourview import read_tour_view

    tour = read_tour_view(path)
    tf = tour.file
    if target is not None:
        raise ValueError(f"{path}: a tour shows no single target's IK (drop --target)")
    scene = None
    if tf.scene_path is not None:
        if not tf.scene_path.is_file():
            raise ValueError(f"{path}: key 'scene_file': no scene file at {tf.scene_path}")
        scene = _scene_from(tf.scene_path)
        tf.check_scene(scene)
    T = tf.T_world_base if tf.T_world_base is not None else (
        scene.T_world_base if scene is not None else np.eye(4))
    if scene is not None:
        targets = _scene_targets(scene)
    else:  # where the legs end is where the targets are
        p, d = tf.arm.fk(tour.stops)
        targets = [(n, world_from_base(T, pk), rotate(T, dk))
                   for n, pk, dk in zip(tf.order, p, d)]
    return _content(path, scene, tf.arm, T, tf.start, targets, None, None, tour,
                    _want_carved(links, carved, tour.model), links)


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


def _content(path, scene, arm, T, start, targets, tname, view, plan, want_carved, links) -> Content:
    meshes = None
    if want_carved:
        from tentacle.env.carving import default_carved_meshes, load_carved_links

        meshes = tuple(load_carved_links(links)) if links else default_carved_meshes(arm)
    log.info("loaded %s: %d targets, IK of %s, plan %s", path, len(targets), tname,
             plan.status if plan else None)
    return Content(Path(path), scene, arm, T, start, targets, tname, view, plan,
                   "carved" if want_carved else "capsules", meshes)
