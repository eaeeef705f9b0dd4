"""Parameterised inspection-scene families, deterministic per seed (issue 3, section 2).

Every generated scene is checked before it is returned (issue 12): the start and, per
target, an IK configuration reaching it at level 5 keep a clearance (5 mm by default,
capsule model) and a joint-limit margin (3 degrees), and each target is certified by a
witness path from the start (``env.witness``). Geometry is laid out in the arm's base frame
(x forward, z up, joint 1 at the origin) and then placed in the world by the base pose.
"""

from __future__ import annotations

import logging
import math
from dataclasses import replace

import numpy as np

from tentacle.env.errors import SceneError
from tentacle.env.family_params import GenerationError, check_params
from tentacle.env.geometry import rotation_from_rpy, rpy_from_rotation, transform_from_pose
from tentacle.env.scene import Box, Cylinder, Scene, Sphere, Target

log = logging.getLogger(__name__)

FAMILIES = ("shelf", "pipes", "cavity", "occluded", "clutter")

#: Distance (m) from an inspected surface to the tool tip of its target.
STANDOFF_M = 0.025
#: The start of every generated scene: the pose a user holds the arm in before an
#: inspection, ready to reach in. The tool points straight ahead (psi = 0 and
#: q4 + q5 + q6 = 0), so the user aims the arm like a torch; both sections are folded so
#: the whole arm stays within 8 cm ahead of joint 1, clear of the workpiece (the families
#: place every object at least 9.7 cm ahead) and with its weight near the hand; every joint
#: sits at least 18 degrees inside its limit (calibration error cannot push it against a
#: stop) and the links are 26 mm apart. Chosen as the most compact such pose by a search
#: (issue 12, item 2); the old tucked start had q2 one degree from its limit.
READY_START = (2.05, 0.0, -2.05, 0.3, 1.85, -2.15)
#: Default clearance (m) of the start and of every target's witness configuration.
CLEARANCE_M = 0.005
#: Default margin (degrees) every joint of those configurations keeps inside its limits.
LIMIT_MARGIN_DEG = 3.0
#: Default wall-time budget (s) of the witness search per target.
CERTIFY_TIME_S = 10.0
#: Range samples tried per IK solution range when looking for a collision-free solution.
_RANGE_SAMPLES = 9
#: Valid IK candidates whose clearance is computed per target (clearance is the slow query).
_CLEARANCE_EVALS = 12
#: Goal configurations wanted per target (the roots of the witness search's goal tree).
_GOALS = 4


# ---------------------------------------------------------------------------------------
# Verification
# ---------------------------------------------------------------------------------------

def ik_candidates(arm, p_base, d_base) -> np.ndarray:
    """(n, 6) IK configurations of a base-frame pose (empty unless it is 5-DoF reachable)."""
    from tentacle.ik import solve

    res = solve(arm, p_base, d_base, degrade_to=5)
    if res.level != 5:
        return np.zeros((0, 6))
    parts = [np.asarray(res.solutions, float).reshape(-1, 6)]
    for rng_ in res.ranges:
        parts.append(rng_.at_many(np.linspace(rng_.s_min, rng_.s_max, _RANGE_SAMPLES)))
    return np.vstack(parts)


def within_margin(arm, Q, limit_margin_rad: float) -> np.ndarray:
    """(N,) bool: every joint of (N, 6) ``Q`` at least ``limit_margin_rad`` inside its limit."""
    return np.all(np.abs(np.atleast_2d(Q)) <= arm.limits_array - limit_margin_rad, axis=1)


def has_margins(checker, q, clearance_m: float, limit_margin_rad: float) -> bool:
    """True when ``q`` is valid, keeps the limit margin and has ``clearance_m`` clearance."""
    return bool(within_margin(checker.arm, q, limit_margin_rad)[0] and checker.is_valid(q)
                and checker.clearance(q) >= clearance_m)


def margin_goals(checker, scene: Scene, name: str, clearance_m: float = CLEARANCE_M,
                 limit_margin_deg: float = LIMIT_MARGIN_DEG, inflated=None) -> np.ndarray:
    """(K, 6) IK configurations of target ``name`` that keep both margins (K may be 0).

    ``inflated`` is a checker of the same scene whose capsules are ``clearance_m`` thicker:
    a configuration valid for it is exactly ``clearance_m`` clear of the scene and at
    least ``2 clearance_m`` clear of itself, so it keeps the margin without the slow
    ``clearance`` query. Only when it leaves fewer than ``_GOALS`` goals is ``clearance``
    computed, for at most ``_CLEARANCE_EVALS`` of the others (spread over the list).
    """
    p, d = scene.target_in_base(name)
    Q = ik_candidates(checker.arm, p, d)
    if len(Q) == 0:
        return Q
    Q = Q[within_margin(checker.arm, Q, math.radians(limit_margin_deg))]
    Q = Q[checker.is_valid_many(Q)] if len(Q) else Q
    if len(Q) == 0:
        return Q
    sure = inflated.is_valid_many(Q) if inflated is not None else np.zeros(len(Q), bool)
    keep = list(Q[sure])
    rest = Q[~sure]
    if len(keep) < _GOALS and len(rest):
        if len(rest) > _CLEARANCE_EVALS:
            rest = rest[np.unique(np.linspace(0, len(rest) - 1, _CLEARANCE_EVALS).round().astype(int))]
        for q in rest:  # clearance is the slow query: stop once a few goals are known
            if checker.clearance(q) >= clearance_m:
                keep.append(q)
                if len(keep) >= _GOALS:
                    break
    return np.array(keep).reshape(-1, 6)


def inflated_checker(scene: Scene, arm, clearance_m: float):
    """A checker whose link capsules are ``clearance_m`` thicker (see :func:`margin_goals`)."""
    from tentacle.env.collision import CollisionChecker
    from tentacle.env.links import DEFAULT_RADIUS_M

    return CollisionChecker(scene, arm, radius_m=DEFAULT_RADIUS_M + clearance_m)


def target_witness(checker, scene: Scene, name: str) -> np.ndarray | None:
    """A collision-free IK solution (6,) of target ``name``, or None if there is none.

    The last state of the target's witness path when it has one.
    """
    t = scene.target(name)
    if t.witness is not None:
        return t.witness_array[-1]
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
    from tentacle.env.collision import CollisionChecker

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
    return replace(o, position=tuple(pos), rpy=tuple(rpy))


def _inflated(obj, by_m: float):
    """``obj`` grown by ``by_m`` on every side: it contains every point within ``by_m`` of it."""
    if isinstance(obj, Box):
        return replace(obj, size=tuple(np.asarray(obj.size) + 2 * by_m))
    if isinstance(obj, Sphere):
        return replace(obj, radius=obj.radius + by_m)
    return replace(obj, radius=obj.radius + by_m, length=obj.length + 2 * by_m)


def _clear_of(obj, arm, Q, clearance_m: float = 0.0) -> bool:
    """True when ``obj`` alone is at least ``clearance_m`` from every configuration ``Q`` (N, 6).

    Conservative: the object is inflated by ``clearance_m`` and must then touch nothing.
    """
    from tentacle.env.collision import CollisionChecker

    if clearance_m > 0.0:
        obj = _inflated(obj, clearance_m)
    probe = CollisionChecker(Scene("probe", objects=(obj,)), arm)
    Q = np.atleast_2d(Q)
    # Limits are not the object's business: clip into them before asking.
    Q = np.clip(Q, -arm.limits_array, arm.limits_array)
    return bool(probe.is_valid_many(Q).all())


# ---------------------------------------------------------------------------------------
# Families (base frame)
# ---------------------------------------------------------------------------------------

def _shelf(rng, arm, rows=2, cols=2, cell_m=0.10, depth_m=0.11, board_m=0.008,
           box_density=0.35, want=4, **_):
    if want > 5 * rows * cols:
        raise GenerationError(f"parameter targets must be at most {5 * rows * cols} for a "
                              f"{rows} x {cols} shelf (5 faces per cell), got {want}")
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


def _pipes(rng, arm, n_front=2, n_back=2, radius_range_m=(0.010, 0.018), want=3, **_):
    objs, targets = [], []
    per_weld = max(3, math.ceil(3 * want / (2 * n_back)))  # spares replace uncertified ones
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
            for k in range(per_weld):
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


def _cavity(rng, arm, size_m=0.13, wall_m=0.006, opening_m=0.075, want=3, **_):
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
    for k in range(max(4, math.ceil(3 * want / 5))):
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


def _occluded(rng, arm, plate_m=(0.08, 0.07), gap_m=0.11, want=1, **_):
    xp = rng.uniform(0.10, 0.13)
    zc = rng.uniform(-0.03, 0.0)
    yc = rng.uniform(-0.02, 0.02)
    objs = [Box("plate", (xp, yc, zc), size=(0.006, plate_m[0], plate_m[1]))]
    xb = xp + gap_m
    objs.append(Box("block", (xb + 0.03, yc, zc), size=(0.06, 0.14, 0.14)))
    targets = []
    for k in range(max(48, 16 * want)):
        beta = rng.uniform(0.2, 0.9) * rng.choice([-1.0, 1.0])
        gamma = rng.uniform(-0.5, 0.5)
        p = (xb, yc + rng.uniform(-0.3, 0.3) * plate_m[0], zc + rng.uniform(-0.3, 0.3) * plate_m[1])
        # Look at the hidden face, tilted so the wrist can come over or under the plate.
        nrm = np.array([-math.cos(beta) * math.cos(gamma), -math.sin(gamma),
                        math.sin(beta) * math.cos(gamma)])
        targets.append(Target(f"hidden-{k}", np.asarray(p) + STANDOFF_M * nrm, -nrm))
    return objs, targets


def _clutter(rng, arm, n_objects=20, size_range_m=(0.01, 0.04),
             workspace_m=((-0.05, 0.33), (-0.3, 0.3), (-0.25, 0.3)), want=3,
             clearance_m=CLEARANCE_M, limit_margin_rad=math.radians(LIMIT_MARGIN_DEG), **_):
    from tentacle.env.collision import CollisionChecker

    empty = CollisionChecker(Scene("empty"), arm)
    start = np.array(READY_START)
    n_targets = want + 1  # one spare replaces an uncertified target
    witnesses, targets, objs = [start], [], []
    lim = arm.limits_array
    tries = 0
    while len(targets) < n_targets and tries < 400:
        tries += 1
        q = rng.uniform(-0.8, 0.8, 6) * lim
        if not has_margins(empty, q, clearance_m, limit_margin_rad):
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
        if not _clear_of(obj, arm, np.vstack(witnesses + [q]), clearance_m):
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
        if _clear_of(obj, arm, W, clearance_m):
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
             **params) -> Scene:
    """Generate a scene of ``family``, deterministic for a given ``seed`` and parameters.

    Every problem (the start and one target) keeps margins: the start and each target's
    end configuration have ``clearance_m`` clearance (capsule model, to the scene and
    between checked link pairs) and every joint ``limit_margin_deg`` inside its limits.
    With ``certify`` (default) each target also gets a witness path found by
    :func:`env.witness.find_witness` within ``certify_time_s``; a target without one is
    replaced by another of the layout's candidates, or, when none is left, kept without a
    witness (uncertified). Both are logged (warning for kept ones).

    Parameters
    ----------
    family : one of :data:`FAMILIES`
    seed : int
    arm : ik.Arm, default ``ik.Arm()``
    n_targets : int, alias of ``targets``
    **params : checked by :func:`env.family_params.check_params` (unknown names, wrong
        types and out-of-range values raise GenerationError). Common: ``targets`` (family
        default: shelf 4, pipes 3, cavity 3, occluded 1, clutter 3), ``clearance_m``
        (0.005), ``limit_margin_deg`` (3), ``certify`` (True), ``certify_time_s`` (10),
        ``base_position`` ((0, 0, 1) m), ``base_yaw_range`` (0.3 rad), ``max_attempts``
        (20). Per family: ``rows``, ``cols``, ``cell_m``, ``depth_m``, ``board_m``,
        ``box_density`` (shelf); ``n_front``, ``n_back``, ``radius_range_m`` (pipes);
        ``size_m``, ``wall_m``, ``opening_m`` (cavity); ``plate_m``, ``gap_m``
        (occluded); ``n_objects``, ``size_range_m``, ``workspace_m`` (clutter).

    Returns
    -------
    Scene, with :data:`READY_START` as its start
    """
    from tentacle.ik import Arm

    if family not in _BUILDERS:
        raise GenerationError(f"unknown scene family {family!r}; expected one of {FAMILIES}")
    arm = arm or Arm()
    if n_targets is not None:
        if "targets" in params:
            raise GenerationError("give targets or n_targets, not both")
        params["targets"] = n_targets
    p = check_params(family, params, np.degrees(arm.limits_array))
    opts = {k: p.pop(k, v) for k, v in (
        ("targets", _DEFAULT_TARGETS[family]), ("clearance_m", CLEARANCE_M),
        ("limit_margin_deg", LIMIT_MARGIN_DEG), ("certify", True),
        ("certify_time_s", CERTIFY_TIME_S), ("base_position", (0.0, 0.0, 1.0)),
        ("base_yaw_range", 0.3), ("max_attempts", 20))}
    rng = np.random.default_rng(seed)
    # The witness search has its own stream: certifying never changes the layouts drawn.
    witness_rng = np.random.default_rng([abs(int(seed)), 0x5717])
    for attempt in range(opts["max_attempts"]):
        scene = _layout(family, seed, rng, arm, p, opts)
        if scene is None:
            log.info("%s seed %d attempt %d: the start lacks its margins", family, seed, attempt)
            continue
        kept = _pick_targets(scene, arm, opts, witness_rng)
        if kept is not None:
            log.info("%s seed %d: accepted on attempt %d", family, seed, attempt)
            return _drop_spares(family, scene.replace(targets=tuple(kept)))
        log.info("%s seed %d attempt %d: fewer than %d targets keep their margins", family,
                 seed, attempt, opts["targets"])
    raise SceneError(f"could not generate a {family} scene for seed {seed} with "
                     f"{opts['targets']} reachable targets (clearance {opts['clearance_m']} m, "
                     f"limit margin {opts['limit_margin_deg']} deg) in {opts['max_attempts']} "
                     "attempts; relax the parameters")


def _layout(family, seed, rng, arm, p, opts) -> Scene | None:
    """One drawn layout in the world, or None when its start lacks the margins."""
    from tentacle.env.collision import CollisionChecker

    yaw = rng.uniform(-opts["base_yaw_range"], opts["base_yaw_range"])
    T = transform_from_pose(opts["base_position"], (0.0, 0.0, yaw))
    objs_b, targets_b = _BUILDERS[family](
        rng, arm, want=opts["targets"], clearance_m=opts["clearance_m"],
        limit_margin_rad=math.radians(opts["limit_margin_deg"]), **p)
    objs, cands = _to_world(objs_b, targets_b, T)
    scene = Scene(f"{family}-{seed:02d}" if seed >= 0 else family,
                  base_position=opts["base_position"], base_rpy=(0.0, 0.0, yaw),
                  start=READY_START, objects=tuple(objs), targets=tuple(cands))
    checker = CollisionChecker(scene, arm)
    ok = has_margins(checker, scene.start_array, opts["clearance_m"],
                     math.radians(opts["limit_margin_deg"]))
    return scene if ok else None


def _pick_targets(scene: Scene, arm, opts, witness_rng) -> list | None:
    """The first ``targets`` candidates that keep their margins (certified first), or None."""
    from tentacle.env.collision import CollisionChecker
    from tentacle.env.witness import find_witness

    checker = CollisionChecker(scene, arm)
    inflated = inflated_checker(scene, arm, opts["clearance_m"]) if opts["clearance_m"] > 0 else None
    want = opts["targets"]
    certified, uncertified = [], []
    for i, t in enumerate(scene.targets):
        goals = margin_goals(checker, scene, t.name, opts["clearance_m"],
                             opts["limit_margin_deg"], inflated)
        if len(goals) == 0:
            continue
        if not opts["certify"]:
            certified.append((i, t))
        else:
            path = find_witness(checker, scene.start_array, goals, witness_rng,
                                opts["certify_time_s"])
            if path is None:
                log.info("%s: no witness for target %s in %g s; replacing it", scene.name,
                         t.name, opts["certify_time_s"])
                uncertified.append((i, t))
            else:
                certified.append((i, replace(t, witness=tuple(map(tuple, path)))))
        if len(certified) == want:
            break
    if len(certified) + len(uncertified) < want:
        return None
    kept = certified + uncertified[: want - len(certified)]
    if len(certified) < want:
        log.warning("%s: no replacement left; kept %d uncertified target(s): %s", scene.name,
                    want - len(certified), ", ".join(t.name for _, t in kept[len(certified):]))
    return [t for _, t in sorted(kept, key=lambda it: it[0])]


def _drop_spares(family: str, scene: Scene) -> Scene:
    """Clutter: remove the inspected objects of spare targets that were not kept."""
    if family != "clutter":
        return scene
    used = {t.name[1:] for t in scene.targets}  # t3 inspects inspected3
    objs = [o for o in scene.objects
            if not (o.name.startswith("inspected") and o.name[len("inspected"):] not in used)]
    # Removing obstacles keeps every witness valid, so they are kept (Scene.replace would
    # drop them on any change of the objects).
    return replace(scene, objects=tuple(objs))
