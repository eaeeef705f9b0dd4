"""What the viewer and the pictures show: a scene or plan file as world-frame geometry.

Both ``tentacle view`` and ``tentacle render`` draw the same things from it: the scene, the
IK of one target with the line L, the base and tip planes and every range along L (paper
section III, figure 16), and a plan's timed path. Drawing code lives in
``tentacle.viewer`` (viser) and ``tentacle.pictures`` (matplotlib).
"""

from __future__ import annotations

import functools
import json
import logging
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

log = logging.getLogger(__name__)

PLAN_SCHEMA = "tentacle.plan/1"
#: Capsule radius the pictures and the viewer draw links with when not carved (metres).
LINK_RADIUS_M = 0.008
#: Sideways offset of the ranges drawn on L (figure 16 draws them beside L): first row,
#: then one more step per (base elbow, tip elbow) pair so coinciding ranges stay apart.
RANGE_OFFSET_M = 0.006
RANGE_OFFSET_STEP_M = 0.004

# One colour per IK branch (l3_sign, base_elbow, tip_elbow), RGB in [0, 1]:
# warm colours for l3 along h, cool colours for l3 against it.
_BRANCH_COLORS = {
    (+1, +1, +1): (0.84, 0.15, 0.16),
    (+1, +1, -1): (1.00, 0.50, 0.05),
    (+1, -1, +1): (0.89, 0.47, 0.76),
    (+1, -1, -1): (0.74, 0.74, 0.13),
    (-1, +1, +1): (0.12, 0.47, 0.71),
    (-1, +1, -1): (0.09, 0.75, 0.81),
    (-1, -1, +1): (0.17, 0.63, 0.17),
    (-1, -1, -1): (0.58, 0.40, 0.74),
}
_PLAIN = (0.5, 0.5, 0.5)

LEVEL_TEXT = {
    5: "5: pose reached",
    4: "4: position reached, yaw or pitch kept",
    3: "3: position reached, nearest direction",
    2: "2: out of reach, pointing at the target",
    0: "0: not reached",
}


def branch_color(branch) -> tuple[float, float, float]:
    """RGB in [0, 1] of an IK branch ``(l3_sign, base_elbow, tip_elbow)``."""
    return _BRANCH_COLORS.get(tuple(int(b) for b in branch), _PLAIN)


def branch_label(branch) -> str:
    """Short text of a branch, e.g. ``l3+ base+ tip-``."""
    s = ["+" if int(b) > 0 else "-" for b in branch]
    return f"l3{s[0]} base{s[1]} tip{s[2]}"


def transform_points(T: np.ndarray, P: np.ndarray) -> np.ndarray:
    """Points ``P`` (..., 3) mapped by the rigid transform ``T`` (4, 4)."""
    return np.asarray(P, float) @ T[:3, :3].T + T[:3, 3]


# --------------------------------------------------------------------------------------
# The IK picture of one pose: L, planes, ranges (paper III, figure 16)
# --------------------------------------------------------------------------------------
@dataclass(frozen=True)
class RangeSegment:
    """One solution range drawn beside L.

    Attributes
    ----------
    index : int, its position in ``IKResult.ranges``
    branch : (l3_sign, base_elbow, tip_elbow)
    s_min, s_max : float, metres along L (joint 4's position from the foot, along l3)
    ends_world : (2, 3) float, metres: joint 4 at s_min and s_max, on L
    drawn_world : (2, 3) float, metres: the same, offset beside L (far side for l3 along
        h, near side against it, as in figure 16)
    arrow_world : (2, 3) float, metres: a short arrow along l3 from the drawn midpoint
    """

    index: int
    branch: tuple[int, int, int]
    s_min: float
    s_max: float
    ends_world: np.ndarray
    drawn_world: np.ndarray
    arrow_world: np.ndarray

    @property
    def color(self):
        return branch_color(self.branch)

    @property
    def label(self) -> str:
        return (f"range {self.index} ({branch_label(self.branch)}): "
                f"s {1e3 * self.s_min:+.1f}..{1e3 * self.s_max:+.1f} mm")


@dataclass(frozen=True, eq=False)
class IKView:
    """The IK of one target and its construction, in the world frame.

    Attributes
    ----------
    result : ik.IKResult, base frame
    T_world_base : (4, 4) float
    foot_world : (3,) float: the target's foot on the base plane (origin of s)
    h_world : (3,) float, unit: direction of L
    line_world : (2, 3) float: the drawn stretch of L
    base_plane_world, tip_plane_world : (4, 3) float: corners of the drawn plane patches
    ranges : tuple of RangeSegment
    ghosts : (n, 6) float, radians: one configuration per range (its midpoint), or the
        level-2 pointing configuration
    ghost_branches : list of (3,) int tuples, or None for the pointing configuration
    """

    result: object
    T_world_base: np.ndarray
    foot_world: np.ndarray
    h_world: np.ndarray
    line_world: np.ndarray
    base_plane_world: np.ndarray
    tip_plane_world: np.ndarray
    ranges: tuple
    ghosts: np.ndarray
    ghost_branches: list

    @property
    def level(self) -> int:
        return int(self.result.level)

    def ghost_at(self, i: int, s: float) -> np.ndarray:
        """Configuration (6,) of ghost ``i`` with joint 4 at ``s`` metres along L."""
        return self.result.ranges[i].at(float(np.clip(s, self.ranges[i].s_min,
                                                      self.ranges[i].s_max)))


def ik_view(arm, position_base, direction_base, T_world_base) -> IKView:
    """Solve the IK of a base-frame pose and lay out L, the planes and the ranges.

    Parameters
    ----------
    arm : ik.Arm
    position_base : (3,) float, metres, base frame
    direction_base : (3,) float, base frame (any non-zero length)
    T_world_base : (4, 4) float
    """
    import ik
    from ik.kernel import horizontal

    res = ik.solve(arm, np.asarray(position_base, float), np.asarray(direction_base, float))
    p, d = res.position, res.direction  # ranges belong to the achieved pose
    hx, hy = horizontal(float(p[0]), float(p[1]), float(d[0]), float(d[1]))
    h = np.array([hx, hy, 0.0])
    n = np.array([-hy, hx, 0.0])  # beside L in the base plane
    foot = np.array([p[0], p[1], 0.0])
    R = arm.reach_m
    # L drawn far enough to hold every range and the base origin's projection on it.
    s_all = [0.0, float(-foot @ h)]
    for r in res.ranges:
        s_all += [r.l3_sign * r.s_min, r.l3_sign * r.s_max]
    a, b = min(s_all) - 0.3 * R, max(s_all) + 0.3 * R
    line = np.array([foot + a * h, foot + b * h])
    c = 0.5 * R
    base_plane = np.array([[-c, -c, 0.0], [c, -c, 0.0], [c, c, 0.0], [-c, c, 0.0]])
    z0, z1 = min(0.0, float(p[2])) - 0.15 * R, max(0.0, float(p[2])) + 0.15 * R
    tip_plane = np.array([line[0] + [0, 0, z0], line[1] + [0, 0, z0],
                          line[1] + [0, 0, z1], line[0] + [0, 0, z1]])
    segs = []
    pair_row = {(+1, +1): 0, (+1, -1): 1, (-1, +1): 2, (-1, -1): 3}
    for i, r in enumerate(res.ranges):
        u = r.l3_sign * h
        ends = np.array([foot + r.s_min * u, foot + r.s_max * u])
        off = r.l3_sign * (RANGE_OFFSET_M
                           + RANGE_OFFSET_STEP_M * pair_row[(r.base_elbow, r.tip_elbow)]) * n
        drawn = ends + off
        mid = drawn.mean(axis=0)
        arrow = np.array([mid, mid + 0.25 * arm.lengths[3] * u])
        segs.append(RangeSegment(i, r.branch, float(r.s_min), float(r.s_max),
                                 transform_points(T_world_base, ends),
                                 transform_points(T_world_base, drawn),
                                 transform_points(T_world_base, arrow)))
    ghosts = np.asarray(res.solutions, float).reshape(-1, 6)
    branches = [r.branch for r in res.ranges] if res.ranges else [None] * len(ghosts)
    R_wb = T_world_base[:3, :3]
    return IKView(res, T_world_base, transform_points(T_world_base, foot), R_wb @ h,
                  transform_points(T_world_base, line),
                  transform_points(T_world_base, base_plane),
                  transform_points(T_world_base, tip_plane), tuple(segs), ghosts, branches)


# --------------------------------------------------------------------------------------
# Plans
# --------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class PlanView:
    """The parts of a ``tentacle.plan/1`` file that are drawn.

    Attributes
    ----------
    data : dict, the file as read (unknown keys kept)
    status, planner, strategy, model : str
    path : (K, 6) float, radians ((0, 6) when the plan was not solved)
    goal : (6,) float or None
    goal_source : str or None, the ``source`` of the candidate the goal came from
        ("midpoint", "range", "numeric"), with its branch when it has a range
    level : int
    """

    data: dict
    status: str
    planner: str
    strategy: str
    model: str
    path: np.ndarray
    goal: np.ndarray | None
    goal_source: str | None
    level: int

    @property
    def solved(self) -> bool:
        return self.status == "solved" and self.path.shape[0] >= 2

    @functools.cached_property
    def trajectory(self):
        """The path timed by ``driver.time_parameterize`` (exact mode, servo limits)."""
        from driver import JointLimits, time_parameterize
        from ik import Arm

        a = self.data["arm"]
        arm = Arm(lengths=tuple(a["lengths"]), limits=tuple(a["limits"]))
        return time_parameterize(self.path, JointLimits.from_servos(arm), mode="exact")

    def tip_trace(self, arm, T_world_base, n: int = 200) -> np.ndarray:
        """(n, 3) tool-tip positions along the timed trajectory, world frame."""
        traj = self.trajectory
        Q, _, _ = traj.sample(np.linspace(0.0, traj.duration_s, n))
        p, _ = arm.fk(Q)
        return transform_points(T_world_base, p)

    def title(self) -> str:
        if not self.solved:
            return f"plan {self.status}: {self.data.get('reason') or 'no path'}"
        goal = f", goal from {self.goal_source}" if self.goal_source else ""
        return (f"plan solved by {self.planner} ({self.strategy}{goal}), "
                f"{self.path.shape[0]} waypoints, {self.trajectory.duration_s:.2f} s")


def _plan_error(path, key, msg) -> ValueError:
    return ValueError(f"{path}: key {key!r}: {msg}")


def _vec(data, key, n, path) -> np.ndarray:
    try:
        a = np.asarray(data, dtype=float)
    except (TypeError, ValueError):
        raise _plan_error(path, key, f"must be {n} numbers, got {data!r:.60}") from None
    if a.shape != (n,) or not np.all(np.isfinite(a)):
        raise _plan_error(path, key, f"must be {n} finite numbers, got shape {a.shape}")
    return a


def goal_branch(q, view: IKView) -> tuple[int, int, int]:
    """The IK branch (l3_sign, base_elbow, tip_elbow) a configuration ``q`` (6,) lies on."""
    q = np.asarray(q, float)
    psi = q[0] + q[1] + q[2]
    h_base = view.T_world_base[:3, :3].T @ view.h_world
    l3 = 1 if np.cos(psi) * h_base[0] + np.sin(psi) * h_base[1] >= 0 else -1
    return (l3, 1 if q[1] > 0 else -1, 1 if q[4] > 0 else -1)


def _goal_source(data, goal) -> str | None:
    if goal is None:
        return None
    best, best_d = None, np.inf
    for c in data.get("candidates") or []:
        try:
            d = float(np.max(np.abs(np.asarray(c["q"], float) - goal)))
        except (KeyError, TypeError, ValueError):
            continue
        if d < best_d:
            best, best_d = c, d
    if best is None or best_d > 1e-3:
        return None  # a range sampled live by the planner: no fixed candidate
    src = str(best.get("source", "?"))
    r = best.get("range")
    if isinstance(r, dict) and {"l3_sign", "base_elbow", "tip_elbow"} <= set(r):
        src += f" of {branch_label((r['l3_sign'], r['base_elbow'], r['tip_elbow']))}"
    return src


def read_plan(path) -> PlanView:
    """Read the keys of a ``tentacle.plan/1`` file that are drawn, checking each.

    Raises
    ------
    ValueError
        Naming the file and the key: not JSON, wrong schema, a missing or malformed key.
    """
    path = Path(path)
    try:
        data = json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise ValueError(f"{path}: not valid JSON ({exc})") from exc
    except UnicodeDecodeError:
        raise ValueError(f"{path}: not a text file") from None
    if not isinstance(data, dict):
        raise ValueError(f"{path}: a plan must be a JSON object")
    if data.get("schema") != PLAN_SCHEMA:
        raise _plan_error(path, "schema", f"must be {PLAN_SCHEMA!r}, got {data.get('schema')!r}")
    for key in ("arm", "base", "start", "target", "status", "path"):
        if key not in data:
            raise _plan_error(path, key, "missing")
    arm = data["arm"]
    if not isinstance(arm, dict) or "lengths" not in arm or "limits" not in arm:
        raise _plan_error(path, "arm", "must be an object with 'lengths' and 'limits'")
    _vec(arm["lengths"], "arm.lengths", 7, path)
    _vec(arm["limits"], "arm.limits", 6, path)
    base = data["base"]
    if not isinstance(base, dict):
        raise _plan_error(path, "base", "must be an object with 'position' and 'rpy'")
    _vec(base.get("position"), "base.position", 3, path)
    _vec(base.get("rpy"), "base.rpy", 3, path)
    _vec(data["start"], "start", 6, path)
    tgt = data["target"]
    if not isinstance(tgt, dict):
        raise _plan_error(path, "target", "must be an object with 'position' and 'direction'")
    _vec(tgt.get("position"), "target.position", 3, path)
    d = _vec(tgt.get("direction"), "target.direction", 3, path)
    if np.linalg.norm(d) < 1e-9:
        raise _plan_error(path, "target.direction", "must be non-zero")
    try:
        Q = np.asarray(data["path"], dtype=float)
    except (TypeError, ValueError):
        raise _plan_error(path, "path", "must be a list of 6-vectors") from None
    if Q.size == 0:
        Q = Q.reshape(0, 6)
    if Q.ndim != 2 or Q.shape[1] != 6 or not np.all(np.isfinite(Q)):
        raise _plan_error(path, "path", f"must be a list of 6-vectors, got shape {Q.shape}")
    scene = data.get("scene")
    if scene is not None and not isinstance(scene, str):
        raise _plan_error(path, "scene", "must be a path string or null")
    goal = data.get("goal")
    goal = None if goal is None else _vec(goal, "goal", 6, path)
    status = str(data["status"])
    if status == "solved" and Q.shape[0] < 2:
        raise _plan_error(path, "path", "a solved plan needs at least 2 waypoints")
    return PlanView(data, status, str(data.get("planner", "?")), str(data.get("strategy", "?")),
                    str(data.get("model", "capsules")), Q, goal, _goal_source(data, goal),
                    int(data.get("level", 0)))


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
        return transform_points(self.T_world_base, self.arm.joint_points(q))

    def link_poses(self, q) -> np.ndarray:
        """(7, 4, 4) world poses of the link frames of ``q`` (see ``env.link_transforms``)."""
        from env import link_transforms

        return self.T_world_base @ link_transforms(self.arm, np.asarray(q, float))

    def link_geometry(self) -> list[tuple[np.ndarray, np.ndarray]]:
        """Seven (vertices, faces) meshes in the link frames: carved, or capsules."""
        if self.link_meshes is not None:
            return [(np.asarray(v, float), np.asarray(f, int)) for v, f in self.link_meshes]
        return capsule_links(self.arm)


@functools.lru_cache(maxsize=4)
def _capsule_links(arm, radius_m: float):
    import trimesh

    out = []
    for a in arm.lengths:
        m = trimesh.creation.capsule(height=a, radius=radius_m, count=[10, 10])
        m.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [0, 1, 0]))
        m.apply_translation([a / 2, 0, 0])  # capsule axis along link x, from 0 to a
        out.append((np.asarray(m.vertices), np.asarray(m.faces)))
    return tuple(out)


def capsule_links(arm, radius_m: float = LINK_RADIUS_M) -> list:
    """Seven capsule meshes (vertices, faces) in the link frames (axis along x, 0..a_k)."""
    return list(_capsule_links(arm, float(radius_m)))


def _scene_from(path):
    import env

    return env.Scene.load(path)


def load(path, target: str | None = None, links=None, carved: bool | None = None) -> Content:
    """Read a scene YAML or a plan JSON file into what is drawn.

    Parameters
    ----------
    path : str or Path
        ``*.yaml``/``*.yml`` scene or ``*.json`` plan (``tentacle.plan/1``).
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
    import ik
    from env.geometry import transform_from_pose

    path = Path(path)
    if not path.is_file():
        raise ValueError(f"{path}: no such file")
    suffix = path.suffix.lower()
    plan = None
    if suffix == ".json":
        plan = read_plan(path)
        d = plan.data
        arm = ik.Arm(lengths=tuple(d["arm"]["lengths"]), limits=tuple(d["arm"]["limits"]))
        T = transform_from_pose(d["base"]["position"], d["base"]["rpy"])
        scene = None
        if d.get("scene"):
            scene_path = (path.parent / d["scene"])
            if not scene_path.is_file():
                raise ValueError(f"{path}: key 'scene': no scene file at {scene_path}")
            scene = _scene_from(scene_path)
        start = np.asarray(d["start"], float)
        t = d["target"]
        tname = t.get("name")
        tp, td = np.asarray(t["position"], float), np.asarray(t["direction"], float)
        td = td / np.linalg.norm(td)
        if target is not None and target != tname:
            raise ValueError(f"{path}: the plan is for target {tname!r}, not {target!r}")
        targets = [(tname or "target", tp, td)]
        if scene is not None:
            targets = [(x.name, x.position_array, x.direction_array) for x in scene.targets]
            if tname not in [x[0] for x in targets]:
                targets.append((tname or "target", tp, td))
        model = plan.model
    elif suffix in (".yaml", ".yml"):
        scene = _scene_from(path)
        arm = ik.Arm()
        T = scene.T_world_base
        start = scene.start_array
        targets = [(x.name, x.position_array, x.direction_array) for x in scene.targets]
        if target is not None:
            try:
                scene.target(target)
            except KeyError as exc:
                raise ValueError(f"{path}: {exc.args[0]}") from None
            tname = target
        else:
            tname = targets[0][0] if targets else None
        tp = td = None
        if tname is not None:
            tp, td = scene.target(tname).position_array, scene.target(tname).direction_array
        model = "capsules"
    else:
        raise ValueError(f"{path}: expected a scene (.yaml) or a plan (.json), "
                         f"got {suffix or 'no suffix'!r}")
    view = None
    if tp is not None:
        R, t0 = T[:3, :3], T[:3, 3]
        view = ik_view(arm, R.T @ (tp - t0), R.T @ td, T)
    if plan is not None and view is not None and plan.goal is not None \
            and plan.goal_source is None:
        plan = replace(plan, goal_source=f"a sample of {branch_label(goal_branch(plan.goal, view))}")
    want_carved = bool(links) or (carved if carved is not None else model == "carved")
    meshes = None
    if want_carved:
        from env.carving import default_carved_meshes, load_carved_links

        meshes = tuple(load_carved_links(links)) if links else default_carved_meshes(arm)
    log.info("loaded %s: %d targets, IK of %s, plan %s", path, len(targets), tname,
             plan.status if plan else None)
    return Content(path, scene, arm, T, start, targets, tname, view, plan,
                   "carved" if want_carved else "capsules", meshes)
