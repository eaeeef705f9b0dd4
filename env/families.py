"""Parameterised inspection-scene families, deterministic per seed (issue 3, section 2).

Every generated scene is checked before it is returned: the start is collision-free, and
every target is 5-DoF reachable (``ik.solve`` level 5) with at least one IK solution that
is valid in the scene (capsule model). Geometry is laid out in the arm's base frame
(x forward, z up, joint 1 at the origin) and then placed in the world by the base pose.
"""

from __future__ import annotations

import logging
import math

import numpy as np

from env.errors import SceneError
from env.geometry import rotation_from_rpy, rpy_from_rotation, transform_from_pose
from env.scene import Box, Cylinder, Scene, Sphere, Target

log = logging.getLogger(__name__)

FAMILIES = ("shelf", "pipes", "cavity", "occluded", "clutter")

#: Distance (m) from an inspected surface to the tool tip of its target.
STANDOFF_M = 0.025
#: A compact start: the base section folded (J4 about 6 cm ahead), the tip section raised and folded back.
TUCKED_START = (0.0, 2.6, -2.3, 1.5, 1.2, 0.5)
#: Range samples tried per IK solution range when looking for a collision-free solution.
_RANGE_SAMPLES = 9


# ---------------------------------------------------------------------------------------
# Verification
# ---------------------------------------------------------------------------------------

def ik_candidates(arm, p_base, d_base) -> np.ndarray:
    """(n, 6) IK configurations of a base-frame pose (empty unless it is 5-DoF reachable)."""
    from ik import solve

    res = solve(arm, p_base, d_base, degrade_to=5)
    if res.level != 5:
        return np.zeros((0, 6))
    parts = [np.asarray(res.solutions, float).reshape(-1, 6)]
    for rng_ in res.ranges:
        parts.append(rng_.at_many(np.linspace(rng_.s_min, rng_.s_max, _RANGE_SAMPLES)))
    return np.vstack(parts)


def target_witness(checker, scene: Scene, name: str) -> np.ndarray | None:
    """A collision-free IK solution (6,) of target ``name``, or None if there is none."""
    p, d = scene.target_in_base(name)
    Q = ik_candidates(checker.arm, p, d)
    if len(Q) == 0:
        return None
    ok = checker.is_valid_many(Q)
    return Q[np.argmax(ok)] if ok.any() else None


def verify_scene(scene: Scene, arm) -> dict:
    """Check the generator's guarantees; returns ``{target name: witness q (6,) or None}``.

    Raises SceneError when the start configuration is not valid.
    """
    from env.collision import CollisionChecker

    checker = CollisionChecker(scene, arm)
    if not checker.is_valid(scene.start_array):
        raise SceneError(f"scene {scene.name!r}: the start configuration is not valid")
    return {t.name: target_witness(checker, scene, t.name) for t in scene.targets}


# ---------------------------------------------------------------------------------------
# Helpers
# ---------------------------------------------------------------------------------------

def _target(name, point, normal, standoff=STANDOFF_M) -> Target:
    """Inspection pose looking at ``point`` on a surface with outward ``normal``."""
    n = np.asarray(normal, float)
    n = n / np.linalg.norm(n)
    return Target(name, np.asarray(point, float) + standoff * n, -n)


def _to_world(objects, targets, T_world_base):
    R, t = T_world_base[:3, :3], T_world_base[:3, 3]
    out_o = []
    for o in objects:
        Rw = R @ rotation_from_rpy(np.asarray(o.rpy))
        pos = R @ np.asarray(o.position) + t
        rpy = (0.0, 0.0, 0.0) if isinstance(o, Sphere) else tuple(rpy_from_rotation(Rw))
        out_o.append(_replace_pose(o, pos, rpy))
    out_t = [Target(g.name, R @ g.position_array + t, R @ g.direction_array) for g in targets]
    return out_o, out_t


def _replace_pose(o, pos, rpy):
    from dataclasses import replace

    return replace(o, position=tuple(pos), rpy=tuple(rpy))


def _clear_of(obj, arm, Q) -> bool:
    """True when ``obj`` alone touches none of the configurations ``Q`` (N, 6)."""
    from env.collision import CollisionChecker

    probe = CollisionChecker(Scene("probe", objects=(obj,)), arm)
    Q = np.atleast_2d(Q)
    # Limits are not the object's business: clip into them before asking.
    Q = np.clip(Q, -arm.limits_array, arm.limits_array)
    return bool(probe.is_valid_many(Q).all())


# ---------------------------------------------------------------------------------------
# Families (base frame)
# ---------------------------------------------------------------------------------------

def _shelf(rng, arm, rows=2, cols=2, cell_m=0.10, depth_m=0.11, board_m=0.008,
           box_density=0.35, **_):
    x0 = rng.uniform(0.10, 0.14)
    width, height = cols * cell_m, rows * cell_m
    y0 = -0.5 * width + rng.uniform(-0.02, 0.02)
    z0 = -0.5 * height + rng.uniform(-0.03, 0.03)
    xc = x0 + 0.5 * depth_m
    objs = [Box("back", (x0 + depth_m + 0.5 * board_m, y0 + 0.5 * width, z0 + 0.5 * height),
                size=(board_m, width + board_m, height + board_m))]
    for c in range(cols + 1):
        objs.append(Box(f"side{c}", (xc, y0 + c * cell_m, z0 + 0.5 * height),
                        size=(depth_m, board_m, height + board_m)))
    for r in range(rows + 1):
        objs.append(Box(f"board{r}", (xc, y0 + 0.5 * width, z0 + r * cell_m),
                        size=(depth_m, width + board_m, board_m)))
    targets = []
    inner = 0.5 * cell_m - 0.5 * board_m
    for r in range(rows):
        for c in range(cols):
            yc, zc = y0 + (c + 0.5) * cell_m, z0 + (r + 0.5) * cell_m
            if rng.uniform() < box_density:
                s = rng.uniform(0.02, 0.035, 3)
                bx = rng.uniform(x0 + 0.6 * depth_m, x0 + depth_m - 0.5 * s[0])
                by = yc + rng.uniform(-1, 1) * (inner - 0.5 * s[1] - 0.004)
                objs.append(Box(f"box{r}{c}", (bx, by, zc - inner + 0.5 * s[2] + 1e-4),
                                (0.0, 0.0, rng.uniform(-0.5, 0.5)), size=tuple(s)))
            u = lambda: rng.uniform(-0.5, 0.5) * inner  # noqa: E731
            faces = [
                ("back", (x0 + depth_m, yc + u(), zc + u()), (-1, 0, 0)),
                ("left", (x0 + rng.uniform(0.3, 0.8) * depth_m, yc - inner, zc + u()), (0, 1, 0)),
                ("right", (x0 + rng.uniform(0.3, 0.8) * depth_m, yc + inner, zc + u()), (0, -1, 0)),
                ("floor", (x0 + rng.uniform(0.3, 0.7) * depth_m, yc + u(), zc - inner), (0, 0, 1)),
                ("ceiling", (x0 + rng.uniform(0.3, 0.8) * depth_m, yc + u(), zc + inner), (0, 0, -1)),
            ]
            for i in rng.permutation(len(faces)):
                fname, p, nrm = faces[i]
                targets.append(_target(f"cell{r}{c}-{fname}", p, nrm))
    return objs, targets


def _pipes(rng, arm, n_front=2, n_back=2, radius_range_m=(0.010, 0.018), **_):
    objs, targets = [], []
    half_len = 0.16
    rot = (math.pi / 2, 0.0, 0.0)  # cylinder axis (local z) along world -y
    xf = rng.uniform(0.12, 0.15)
    xb = xf + rng.uniform(0.07, 0.09)
    zs_f = np.linspace(-0.08, 0.08, n_front) + rng.uniform(-0.015, 0.015, n_front)
    zs_b = np.linspace(-0.08, 0.08, n_back) + rng.uniform(-0.015, 0.015, n_back)
    zs_b += 0.5 * (zs_f[1] - zs_f[0]) if n_front > 1 else 0.0
    for i, z in enumerate(zs_f):
        r = rng.uniform(*radius_range_m)
        objs.append(Cylinder(f"front{i}", (xf, 0.0, z), rot, radius=r, length=2 * half_len))
    for i, z in enumerate(zs_b):
        r = rng.uniform(*radius_range_m)
        objs.append(Cylinder(f"back{i}", (xb, 0.0, z), rot, radius=r, length=2 * half_len))
        for w in range(2):
            yw = rng.uniform(-0.08, 0.08)
            rw = r + 0.003
            objs.append(Cylinder(f"weld{i}{w}", (xb, yw, z), rot, radius=rw, length=0.008))
            for k in range(3):
                alpha = rng.uniform(-1.1, 1.1)
                nrm = np.array([-math.cos(alpha), 0.0, math.sin(alpha)])
                p = np.array([xb, yw, z]) + rw * nrm
                targets.append(_target(f"weld{i}{w}-{k}", p, nrm))
    zlo = min(zs_f.min(), zs_b.min()) - 0.05
    zhi = max(zs_f.max(), zs_b.max()) + 0.03
    for sgn, nm in ((-1, "post-left"), (1, "post-right")):
        objs.append(Box(nm, (0.5 * (xf + xb), sgn * (half_len + 0.01), 0.5 * (zlo + zhi)),
                        size=(xb - xf + 0.05, 0.02, zhi - zlo)))
    return objs, targets


def _cavity(rng, arm, size_m=0.13, wall_m=0.006, opening_m=0.075, **_):
    s, w = size_m, wall_m
    x0 = rng.uniform(0.11, 0.14)  # front face
    c = np.array([x0 + 0.5 * s, rng.uniform(-0.03, 0.03), rng.uniform(-0.03, 0.03)])
    h = 0.5 * s
    objs = [
        Box("back", c + (h, 0, 0), size=(w, s + w, s + w)),
        Box("left", c + (0, -h, 0), size=(s + w, w, s + w)),
        Box("right", c + (0, h, 0), size=(s + w, w, s + w)),
        Box("bottom", c + (0, 0, -h), size=(s + w, s + w, w)),
        Box("top", c + (0, 0, h), size=(s + w, s + w, w)),
    ]
    o = 0.5 * opening_m
    frame = 0.5 * (s - opening_m)
    objs += [
        Box("lip-left", c + (-h, -(o + 0.5 * frame), 0), size=(w, frame, s)),
        Box("lip-right", c + (-h, o + 0.5 * frame, 0), size=(w, frame, s)),
        Box("lip-bottom", c + (-h, 0, -(o + 0.5 * frame)), size=(w, opening_m, frame)),
        Box("lip-top", c + (-h, 0, o + 0.5 * frame), size=(w, opening_m, frame)),
    ]
    hi = h - 0.5 * w
    targets = []
    for k in range(4):
        u = lambda a=0.5: rng.uniform(-a, a) * hi  # noqa: E731
        faces = [
            ("back", c + (hi, u(), u()), (-1, 0, 0)),
            ("left", c + (u(0.2) + 0.3 * hi, -hi, u()), (0, 1, 0)),
            ("right", c + (u(0.2) + 0.3 * hi, hi, u()), (0, -1, 0)),
            ("bottom", c + (u(0.2) + 0.3 * hi, u(), -hi), (0, 0, 1)),
            ("top", c + (u(0.2) + 0.3 * hi, u(), hi), (0, 0, -1)),
        ]
        for i in rng.permutation(len(faces)):
            fname, p, nrm = faces[i]
            targets.append(_target(f"{fname}-{k}", p, nrm))
    return objs, targets


def _occluded(rng, arm, plate_m=(0.10, 0.09), gap_m=0.11, **_):
    xp = rng.uniform(0.10, 0.13)
    zc = rng.uniform(-0.03, 0.0)
    yc = rng.uniform(-0.02, 0.02)
    objs = [Box("plate", (xp, yc, zc), size=(0.006, plate_m[0], plate_m[1]))]
    xb = xp + gap_m
    objs.append(Box("block", (xb + 0.03, yc, zc), size=(0.06, 0.14, 0.14)))
    targets = []
    for k in range(12):
        beta = rng.uniform(0.2, 0.9) * rng.choice([-1.0, 1.0])
        gamma = rng.uniform(-0.5, 0.5)
        p = (xb, yc + rng.uniform(-0.3, 0.3) * plate_m[0], zc + rng.uniform(-0.3, 0.3) * plate_m[1])
        # Look at the hidden face, tilted so the wrist can come over or under the plate.
        nrm = np.array([-math.cos(beta) * math.cos(gamma), -math.sin(gamma),
                        math.sin(beta) * math.cos(gamma)])
        targets.append(Target(f"hidden-{k}", np.asarray(p) + STANDOFF_M * nrm, -nrm))
    return objs, targets


def _clutter(rng, arm, n_objects=20, n_targets=3, size_range_m=(0.01, 0.04),
             workspace_m=((-0.05, 0.33), (-0.3, 0.3), (-0.25, 0.3)), **_):
    from env.collision import CollisionChecker

    empty = CollisionChecker(Scene("empty"), arm)
    start = np.array(TUCKED_START)
    witnesses, targets, objs = [start], [], []
    lim = arm.limits_array
    tries = 0
    while len(targets) < n_targets and tries < 400:
        tries += 1
        q = rng.uniform(-0.8, 0.8, 6) * lim
        if not empty.is_valid(q):
            continue
        p, d = arm.fk(q)
        if p[0] < 0.08:  # keep targets in front of the hand
            continue
        # The inspected object sits beyond the tip, facing it.
        kind = rng.integers(3)
        size = rng.uniform(*size_range_m)
        centre = p + d * (STANDOFF_M + 0.5 * size)
        name = f"inspected{len(targets)}"
        if kind == 0:
            Rz = rpy_from_rotation(_frame_with_x(-d))
            obj = Box(name, centre, tuple(Rz), size=(size, size * 1.5, size * 1.5))
        elif kind == 1:
            obj = Sphere(name, centre, radius=0.5 * size)
        else:
            Rz = rpy_from_rotation(_frame_with_x(-d)[:, [1, 2, 0]])
            obj = Cylinder(name, centre, tuple(Rz), radius=0.5 * size, length=size * 2)
        if not _clear_of(obj, arm, np.vstack(witnesses + [q])):
            continue
        if any(not _clear_of(obj, arm, w) for w in witnesses):
            continue
        witnesses.append(q)
        objs.append(obj)
        targets.append(Target(f"t{len(targets)}", p, d))
    lo = np.array([w[0] for w in workspace_m])
    hi = np.array([w[1] for w in workspace_m])
    W = np.vstack(witnesses)
    tries = 0
    while len(objs) < n_objects + len(targets) and tries < 40 * n_objects:
        tries += 1
        kind = rng.integers(3)
        pos = rng.uniform(lo, hi)
        rpy = rng.uniform(-math.pi, math.pi, 3)
        name = f"o{len(objs) - len(targets)}"
        if kind == 0:
            obj = Box(name, pos, rpy, size=tuple(rng.uniform(*size_range_m, 3)))
        elif kind == 1:
            obj = Sphere(name, pos, radius=0.5 * rng.uniform(*size_range_m))
        else:
            obj = Cylinder(name, pos, rpy, radius=0.5 * rng.uniform(*size_range_m),
                           length=rng.uniform(*size_range_m) * 1.5)
        # Keep clear of the tool tips so each target's inspected surface stays visible.
        if any(np.linalg.norm(np.asarray(t.position) - pos) < 0.04 for t in targets):
            continue
        if _clear_of(obj, arm, W):
            objs.append(obj)
    return objs, targets


def _frame_with_x(x) -> np.ndarray:
    """A rotation whose first column is the unit vector ``x``."""
    x = np.asarray(x, float) / np.linalg.norm(x)
    a = np.array([0.0, 0.0, 1.0]) if abs(x[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    y = np.cross(a, x)
    y /= np.linalg.norm(y)
    return np.stack([x, y, np.cross(x, y)], axis=1)


_BUILDERS = {"shelf": _shelf, "pipes": _pipes, "cavity": _cavity, "occluded": _occluded,
             "clutter": _clutter}
_DEFAULT_TARGETS = {"shelf": 4, "pipes": 3, "cavity": 3, "occluded": 1, "clutter": 3}


def generate(family: str, seed: int, arm=None, n_targets: int | None = None,
             base_position=(0.0, 0.0, 1.0), base_yaw_range=0.3, max_attempts: int = 20,
             **params) -> Scene:
    """Generate a scene of ``family``, deterministic for a given ``seed`` and parameters.

    Parameters
    ----------
    family : one of :data:`FAMILIES`
    seed : int
    arm : ik.Arm, default ``ik.Arm()``
    n_targets : int, targets to keep (family default: shelf 4, pipes 3, cavity 3,
        occluded 1, clutter 3)
    base_position : (3,) float, metres, base frame origin in the world
    base_yaw_range : float, radians, the base yaw is drawn in +- this
    max_attempts : int, layouts tried before giving up (SceneError)
    **params : family parameters, e.g. ``rows``, ``cols``, ``cell_m``, ``box_density``
        (shelf); ``n_front``, ``n_back`` (pipes); ``size_m``, ``opening_m`` (cavity);
        ``plate_m``, ``gap_m`` (occluded); ``n_objects``, ``size_range_m`` (clutter)

    Returns
    -------
    Scene, with a tucked start and targets that each have a collision-free IK solution
    """
    from env.collision import CollisionChecker
    from ik import Arm

    if family not in _BUILDERS:
        raise ValueError(f"unknown scene family {family!r}; expected one of {FAMILIES}")
    arm = arm or Arm()
    want = _DEFAULT_TARGETS[family] if n_targets is None else int(n_targets)
    if want < 1:
        raise ValueError(f"n_targets must be at least 1, got {n_targets!r}")
    if family == "clutter":
        params.setdefault("n_targets", want)
    rng = np.random.default_rng(seed)
    for attempt in range(max_attempts):
        yaw = rng.uniform(-base_yaw_range, base_yaw_range)
        T = transform_from_pose(base_position, (0.0, 0.0, yaw))
        objs_b, targets_b = _BUILDERS[family](rng, arm, **params)
        objs, cands = _to_world(objs_b, targets_b, T)
        scene = Scene(f"{family}-{seed:02d}" if seed >= 0 else family,
                      base_position=base_position, base_rpy=(0.0, 0.0, yaw),
                      start=TUCKED_START, objects=tuple(objs), targets=tuple(cands))
        checker = CollisionChecker(scene, arm)
        if not checker.is_valid(scene.start_array):
            log.info("%s seed %d attempt %d: start collides", family, seed, attempt)
            continue
        kept = []
        for t in cands:
            if target_witness(checker, scene, t.name) is not None:
                kept.append(t)
                if len(kept) == want:
                    break
        if len(kept) == want:
            log.info("%s seed %d: accepted on attempt %d", family, seed, attempt)
            return scene.replace(targets=tuple(kept))
        log.info("%s seed %d attempt %d: %d of %d targets reachable", family, seed,
                 attempt, len(kept), want)
    raise SceneError(f"could not generate a {family} scene for seed {seed} with {want} "
                     f"reachable targets in {max_attempts} attempts; relax the parameters")
