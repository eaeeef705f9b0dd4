"""Inspect a part: from its surface and a camera on the tool axis to a coverage tour (issue 25).

The part's surface is sampled by area; candidate views around each surface region are kept
when one of their IK ranges (paper III-C) reaches them collision-free with the scene
families' margins; a lazy greedy set cover picks the fewest views that see ``coverage`` of
what any reachable view sees, and ``plan_tour`` visits them (strategy ``approach``: a view
is an approach target). ``covered`` counts what the planned tour's views see.
"""

from __future__ import annotations

import heapq
import logging
import math
import time
from dataclasses import dataclass, replace

import numpy as np

from tentacle.planner.camera import Camera, InspectionError
from tentacle.planner.tourfile import Coverage, Tour

log = logging.getLogger(__name__)

#: The most surface samples a part may get (issue 25): the visibility matrix holds
#: views x samples booleans and every sample is written to tour.json; a spacing that would
#: give more is refused.
MAX_SAMPLES = 20_000
#: A line of sight ends this far short of its surface sample (metres), so that the sample's
#: own triangle does not block it (0.1 mm: 1/50 of the default spacing).
SIGHT_TOL_M = 1e-4
#: Where each candidate view sits in the working distance, as fractions of [min, max].
STANDOFF_FRACTIONS = (0.2, 0.5, 0.8)
#: Candidate directions around a region's normal: the normal itself and this many
#: azimuths at a tilt of ``TILT_SHARE`` of the incidence limit.
TILT_AZIMUTHS = 6
TILT_SHARE = 0.5
#: Fractions of each IK range's [s_min, s_max] tried for a collision-free configuration.
RANGE_FRACTIONS = (0.2, 0.5, 0.8)
#: Rounds of choosing more views when planned tours skip chosen ones.
REPAIR_ROUNDS = 2
#: How the views are chosen: the lazy greedy cover of the candidates (the method), or the
#: baseline of the benchmark (one view per region along its normal at mid standoff, the
#: reachable ones, in region order, visited in that order).
SELECTIONS = ("cover", "baseline")
#: Views x samples pairs tested per batch (memory: a few hundred MB at most).
_PAIR_BATCH = 2_000_000


@dataclass(frozen=True, eq=False)
class Views:
    """Candidate views: camera positions and tool axes in the world, and what each sees.

    Attributes
    ----------
    position : (V, 3) float, metres, world: the tool tip (the camera)
    axis : (V, 3) float, unit, world: the tool axis (the viewing direction)
    region : (V,) int, the surface region each view was made for
    reachable : (V,) bool, a collision-free level-5 IK configuration keeps the margins
    seen : (V, N) bool, sample n is seen from view v (computed for reachable views only)
    """

    position: np.ndarray
    axis: np.ndarray
    region: np.ndarray
    reachable: np.ndarray
    seen: np.ndarray


@dataclass(frozen=True, eq=False)
class InspectionResult:
    """What ``plan_inspection`` returns: the tour over the chosen views and its coverage.

    Attributes
    ----------
    tour : planner.Tour
        The planned tour; its targets are the views (``view-K``), ``tour.coverage`` the
        coverage record written to tour.json.
    coverage : planner.tourfile.Coverage
        Samples, coverable and covered counts, the camera, each sample's state.
    normals : (N, 3) float, unit, world: the samples' surface normals
    candidates : int, candidate views made
    reachable : int, candidate views with a collision-free level-5 configuration
    chosen : tuple of str, the views handed to ``plan_tour`` (last round)
    target : int, covered samples wanted (``ceil(coverage * coverable)``)
    planning_time_s : float, seconds, the whole call (for the baseline, without the
        candidate views that only count what is coverable)
    selection : str, how the views were chosen (``SELECTIONS``)
    """

    tour: Tour
    coverage: Coverage
    normals: np.ndarray
    candidates: int
    reachable: int
    chosen: tuple
    target: int
    planning_time_s: float
    selection: str = "cover"

    @property
    def fraction(self) -> float:
        """covered / coverable (0 when nothing is coverable)."""
        c = self.coverage
        return c.covered / c.coverable if c.coverable else 0.0

    @property
    def reached(self) -> bool:
        """Something is coverable and the tour sees the wanted share of it."""
        return self.coverage.coverable > 0 and self.coverage.covered >= self.target


# ---------------------------------------------------------------------------------------
# Surface samples
# ---------------------------------------------------------------------------------------


def part_triangles(part) -> np.ndarray:
    """(F, 3, 3) world-frame triangles of a scene object (primitives tessellated as drawn)."""
    from tentacle.env.render import object_mesh

    m = object_mesh(part)
    return np.asarray(m.vertices, float)[np.asarray(m.faces)]


def sample_count(triangles, spacing_m: float) -> int:
    """Samples a surface gets at ``spacing_m``: its area over spacing squared, rounded up."""
    area = float(np.sum(_areas(triangles)))
    return int(math.ceil(area / spacing_m ** 2))


def _areas(tri) -> np.ndarray:
    tri = np.asarray(tri, float)
    return 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)


def sample_surface(triangles, spacing_m: float, rng: np.random.Generator):
    """Points uniformly by area, one per ``spacing_m`` squared, with their faces' normals.

    Each face gets the whole part of its expected count and one more with the probability
    of the rest (stratified by face), each point uniform on its face.

    Returns
    -------
    points : (N, 3) float, metres
    normals : (N, 3) float, unit (the face's, by its vertex order)
    """
    tri = np.asarray(triangles, float).reshape(-1, 3, 3)
    areas = _areas(tri)
    keep = areas > 0.0
    tri, areas = tri[keep], areas[keep]
    expected = areas / spacing_m ** 2
    counts = np.floor(expected).astype(int)
    counts += rng.random(len(tri)) < expected - counts
    face = np.repeat(np.arange(len(tri)), counts)
    r1, r2 = np.sqrt(rng.random(len(face))), rng.random(len(face))
    a, b, c = tri[face, 0], tri[face, 1], tri[face, 2]
    points = ((1 - r1)[:, None] * a + (r1 * (1 - r2))[:, None] * b + (r1 * r2)[:, None] * c)
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    return points, n[face]


def surface_regions(points, normals, cell_m: float) -> list[np.ndarray]:
    """Samples grouped by a grid of ``cell_m`` and by the nearest of the six axis
    directions to their normal (two faces of an edge are two regions); in key order."""
    P, N = np.asarray(points, float), np.asarray(normals, float)
    if len(P) == 0:
        return []
    cell = np.floor((P - P.min(axis=0)) / cell_m).astype(np.int64)
    axes = np.vstack([np.eye(3), -np.eye(3)])
    side = np.argmax(N @ axes.T, axis=1)
    keys = np.column_stack([cell, side])
    _, inverse = np.unique(keys, axis=0, return_inverse=True)
    inverse = inverse.reshape(-1)
    order = np.argsort(inverse, kind="stable")
    splits = np.flatnonzero(np.diff(inverse[order])) + 1
    return np.split(order, splits)


def _region_anchor(points, normals, members) -> tuple[np.ndarray, np.ndarray]:
    """The member nearest the region's mean point, and the members' mean normal."""
    P, N = points[members], normals[members]
    k = int(np.argmin(np.linalg.norm(P - P.mean(axis=0), axis=1)))
    n = N.mean(axis=0)
    norm = float(np.linalg.norm(n))
    return P[k], (n / norm if norm > 1e-6 else N[k])


# ---------------------------------------------------------------------------------------
# Candidate views
# ---------------------------------------------------------------------------------------


def _perpendicular(n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    a = np.eye(3)[int(np.argmin(np.abs(n)))]
    u = np.cross(n, a)
    u /= np.linalg.norm(u)
    return u, np.cross(n, u)


def view_directions(normal, camera: Camera) -> np.ndarray:
    """(1 + TILT_AZIMUTHS, 3) unit directions from a surface point out to a camera."""
    n = np.asarray(normal, float)
    u, w = _perpendicular(n)
    tilt = math.radians(TILT_SHARE * camera.incidence_deg)
    phi = 2.0 * math.pi * np.arange(TILT_AZIMUTHS) / TILT_AZIMUTHS
    ring = (math.cos(tilt) * n[None, :] + math.sin(tilt) * (np.cos(phi)[:, None] * u
                                                              + np.sin(phi)[:, None] * w))
    return np.vstack([n[None, :], ring])


def candidate_poses(points, normals, regions, camera: Camera):
    """Views around every region: its anchor seen along each of ``view_directions`` at
    each of ``STANDOFF_FRACTIONS`` of the working distance.

    Returns (position (V, 3), axis (V, 3), region (V,) int); the axis points at the surface.
    """
    pos, axis, reg = [], [], []
    d = camera.standoff_min_m + np.asarray(STANDOFF_FRACTIONS) * (
        camera.standoff_max_m - camera.standoff_min_m)
    for r, members in enumerate(regions):
        x, n = _region_anchor(points, normals, members)
        D = view_directions(n, camera)
        for dist in d:
            pos.append(x[None, :] + dist * D)
            axis.append(-D)
            reg.append(np.full(len(D), r))
    if not pos:
        return np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0, int)
    return np.vstack(pos), np.vstack(axis), np.concatenate(reg)


def baseline_poses(points, normals, regions, camera: Camera):
    """The baseline's views: one per region, along its normal at mid standoff."""
    pos, axis = [], []
    for members in regions:
        x, n = _region_anchor(points, normals, members)
        pos.append(x + camera.standoff_mid_m * n)
        axis.append(-n)
    return (np.array(pos).reshape(-1, 3), np.array(axis).reshape(-1, 3),
            np.arange(len(regions)))


def reachable_views(scene, position, axis, arm, margin_checker, limit_margin_rad: float):
    """(V,) bool: view v has a level-5 IK configuration, sampled over every range at
    ``RANGE_FRACTIONS``, inside the joint limits by ``limit_margin_rad`` and valid for
    ``margin_checker`` (the scene families' thickened checker)."""
    from tentacle import ik
    from tentacle.env.families import within_margin

    V = len(position)
    ok = np.zeros(V, dtype=bool)
    if V == 0:
        return ok
    T = scene.T_world_base
    R, t = T[:3, :3], T[:3, 3]
    results = ik.solve_many(arm, (np.asarray(position) - t) @ R, np.asarray(axis) @ R,
                            degrade_to=5)
    Q, owner = [], []
    for v, res in enumerate(results):
        if res.level != 5:
            continue
        for rng_ in res.ranges:
            s = [rng_.s_min + f * (rng_.s_max - rng_.s_min) for f in RANGE_FRACTIONS]
            Q.append(rng_.at_many(s))
            owner += [v] * len(s)
    if not Q:
        return ok
    Q = np.vstack(Q)
    owner = np.asarray(owner)
    valid = within_margin(arm, Q, limit_margin_rad)
    if valid.any():
        valid[valid] = np.asarray(margin_checker.is_valid_many(Q[valid]), dtype=bool)
    ok[owner[valid]] = True
    return ok


# ---------------------------------------------------------------------------------------
# Visibility
# ---------------------------------------------------------------------------------------


def scene_sight_tree(scene):
    """Every scene object's world triangles (the part's included), for line-of-sight tests."""
    from tentacle.env.sightline import SightTree

    tris = [part_triangles(o) for o in scene.objects]
    return SightTree(np.concatenate(tris)) if tris else None


def geometric_visibility(position, axis, points, normals, camera: Camera) -> np.ndarray:
    """(V, N) bool: sample n lies in view v's cone, at a working distance, within the
    incidence angle (not yet the line of sight)."""
    C, A = np.asarray(position, float).reshape(-1, 3), np.asarray(axis, float).reshape(-1, 3)
    P, N = np.asarray(points, float).reshape(-1, 3), np.asarray(normals, float).reshape(-1, 3)
    out = np.zeros((len(C), len(P)), dtype=bool)
    cos_half = math.cos(math.radians(0.5 * camera.fov_deg))
    cos_inc = math.cos(math.radians(camera.incidence_deg))
    step = max(1, _PAIR_BATCH // max(1, len(P)))
    for v0 in range(0, len(C), step):
        Vv = P[None, :, :] - C[v0:v0 + step, None, :]  # camera -> sample
        dist = np.linalg.norm(Vv, axis=2)
        with np.errstate(invalid="ignore", divide="ignore"):
            u = Vv / dist[..., None]
        ok = (dist >= camera.standoff_min_m) & (dist <= camera.standoff_max_m)
        ok &= np.einsum("vnk,vk->vn", u, A[v0:v0 + step]) >= cos_half
        ok &= np.einsum("vnk,nk->vn", u, N) <= -cos_inc
        out[v0:v0 + step] = ok
    return out


def visibility(position, axis, points, normals, camera: Camera, sight_tree) -> np.ndarray:
    """(V, N) bool: sample n is seen from view v: in the cone, at a working distance, within
    the incidence angle, and the segment from the camera to ``SIGHT_TOL_M`` short of the
    sample crosses no scene surface."""
    seen = geometric_visibility(position, axis, points, normals, camera)
    if sight_tree is None or not seen.any():
        return seen
    v, n = np.nonzero(seen)
    C = np.asarray(position, float)[v]
    P = np.asarray(points, float)[n]
    d = P - C
    end = P - SIGHT_TOL_M * d / np.linalg.norm(d, axis=1, keepdims=True)
    seen[v, n] = ~sight_tree.blocked(C, end)
    return seen


# ---------------------------------------------------------------------------------------
# The set of views
# ---------------------------------------------------------------------------------------


def greedy_cover(seen, need: int, allowed=None, covered=None) -> list[int]:
    """Lazy greedy set cover: views (rows of ``seen`` (V, N) bool) until ``need`` samples
    are covered (or nothing more can be), each time the view seeing the most uncovered
    samples (the lowest index on ties: the same choice as the plain greedy rule).

    ``allowed`` (V,) bool restricts the views; ``covered`` (N,) bool is already covered.
    Returns the chosen rows in the order chosen.
    """
    seen = np.asarray(seen, dtype=bool)
    V, N = seen.shape
    allowed = np.ones(V, bool) if allowed is None else np.asarray(allowed, bool)
    have = np.zeros(N, bool) if covered is None else np.array(covered, dtype=bool)
    count = int(have.sum())
    heap = [(-int(g), v) for v, g in enumerate((seen & ~have).sum(axis=1)) if allowed[v] and g > 0]
    heapq.heapify(heap)
    chosen = []
    while heap and count < need:
        _, v = heapq.heappop(heap)
        gain = int(np.count_nonzero(seen[v] & ~have))
        if gain == 0:
            continue
        if heap and (-gain, v) > heap[0]:
            heapq.heappush(heap, (-gain, v))  # stale: another view may now gain more
            continue
        chosen.append(v)
        have |= seen[v]
        count += gain
    return chosen


# ---------------------------------------------------------------------------------------
# plan_inspection()
# ---------------------------------------------------------------------------------------


def _check(scene, part, camera, coverage, spacing_m, rng):
    names = [o.name for o in scene.objects]
    if part not in names:
        raise InspectionError(f"scene {scene.name!r} has no object {part!r}; it has {names}")
    if not isinstance(camera, Camera):
        raise InspectionError(f"camera must be a planner.Camera, got {type(camera).__name__}")
    if isinstance(coverage, bool) or not isinstance(coverage, (int, float)) or not (
            0.0 < coverage <= 1.0):
        raise InspectionError(f"coverage must be in (0, 1], got {coverage!r}")
    if isinstance(spacing_m, bool) or not isinstance(spacing_m, (int, float)) or not (
            math.isfinite(spacing_m) and spacing_m > 0.0):
        raise InspectionError(f"spacing_m must be a positive number of metres, got {spacing_m!r}")
    if rng is not None and not isinstance(rng, np.random.Generator):
        raise InspectionError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
    tri = part_triangles(scene.object(part))
    n = sample_count(tri, spacing_m)
    if n > MAX_SAMPLES:
        raise InspectionError(f"spacing {spacing_m:g} m gives {n} samples of part {part!r}, "
                              f"more than the limit of {MAX_SAMPLES}")
    return tri


def make_views(scene, points, normals, regions, camera, arm, margin_checker, sight_tree,
               poses=candidate_poses) -> Views:
    """Candidate views (``poses``: candidate or baseline), their reachability and what the
    reachable ones see."""
    from tentacle.env.families import LIMIT_MARGIN_DEG

    position, axis, region = poses(points, normals, regions, camera)
    ok = reachable_views(scene, position, axis, arm, margin_checker, math.radians(LIMIT_MARGIN_DEG))
    seen = np.zeros((len(position), len(points)), dtype=bool)
    if ok.any():
        seen[ok] = visibility(position[ok], axis[ok], points, normals, camera, sight_tree)
    return Views(position, axis, region, ok, seen)


def view_name(v: int) -> str:
    return f"view-{v}"


def view_scene(scene, views: Views, rows):
    """The scene with the views of ``rows`` as its targets (named ``view-K``)."""
    from tentacle.env.scene import Target

    targets = tuple(Target(view_name(int(v)), views.position[v], views.axis[v]) for v in rows)
    return scene.replace(targets=targets)


def plan_inspection(scene, part: str, camera: Camera | None = None, *, coverage: float = 0.95,
                    planner: str = "RRTConnect", strategy: str = "approach",
                    time_limit_s: float = 1.0, rng: np.random.Generator | None = None,
                    spacing_m: float = 0.005, arm=None, checker=None, time_model=None,
                    settings=None, selection: str = "cover") -> InspectionResult:
    """A tour of views that sees ``coverage`` of what can be seen of the part.

    Parameters
    ----------
    scene : env.Scene
    part : str
        Name of the scene object (mesh or primitive) to inspect.
    camera : Camera, optional
        Field of view, working distance and incidence limit (default ``Camera()``).
    coverage : float in (0, 1]
        Share of the coverable samples the chosen views must see.
    planner, strategy, time_limit_s :
        As ``plan_tour`` (OMPL planner, tour strategy, seconds per leg).
    rng : np.random.Generator, optional
        The surface samples and the legs' OMPL seeds.
    spacing_m : float, metres
        One surface sample per ``spacing_m`` squared of area (at most ``MAX_SAMPLES``).
    arm, checker, time_model, settings :
        As ``plan_tour`` (``checker`` plans and re-checks the legs).
    selection : {"cover", "baseline"}
        ``SELECTIONS``: the cover (default) or the benchmark's baseline (its views in
        region order, ``order="given"``; ``coverable`` still counts what the candidates see).

    Returns
    -------
    InspectionResult
        A part nothing can see gives ``coverable == 0`` and a tour without legs.

    Raises
    ------
    InspectionError
        Unknown part, bad camera, coverage or spacing (too many samples).
    """
    t0 = time.perf_counter()
    from tentacle import ik
    from tentacle.env.families import CLEARANCE_M, inflated_checker

    camera = Camera() if camera is None else camera
    tri = _check(scene, part, camera, coverage, spacing_m, rng)
    if selection not in SELECTIONS:
        raise InspectionError(f"unknown selection {selection!r}; choose one of {list(SELECTIONS)}")
    rng = np.random.default_rng() if rng is None else rng
    arm = (checker.arm if checker is not None else ik.Arm()) if arm is None else arm
    points, normals = sample_surface(tri, spacing_m, rng)
    cell = max(spacing_m, camera.standoff_mid_m * math.tan(math.radians(0.5 * camera.fov_deg)))
    regions = surface_regions(points, normals, cell)
    margin, sight = inflated_checker(scene, arm, CLEARANCE_M), scene_sight_tree(scene)
    t_untimed = time.perf_counter()
    views = make_views(scene, points, normals, regions, camera, arm, margin, sight)
    coverable = views.seen.any(axis=0)
    need = int(math.ceil(coverage * int(coverable.sum()) - 1e-9))
    log.info("inspection of %s: %d samples, %d regions, %d/%d views reachable, %d coverable",
             part, len(points), len(regions), int(views.reachable.sum()), len(views.reachable),
             int(coverable.sum()))
    kwargs = dict(planner=planner, strategy=strategy, time_limit_s=time_limit_s, rng=rng,
                  arm=arm, checker=checker, time_model=time_model, settings=settings)
    if selection == "baseline":
        t_untimed = time.perf_counter() - t_untimed  # the candidates only count the coverable
        views = make_views(scene, points, normals, regions, camera, arm, margin, sight,
                           poses=baseline_poses)
        chosen = [int(v) for v in np.flatnonzero(views.reachable)]
        tour = _plan_views(scene, views, chosen, {**kwargs, "order": "given"}, _plan_tour())
    else:
        t_untimed = 0.0
        tour, chosen = _tour_of_views(scene, views, need, kwargs)
    seen_by_tour = _seen_by(views, tour)
    state = np.where(seen_by_tour, 2, np.where(coverable, 1, 0)).astype(np.int8)
    record = Coverage(part, camera, float(spacing_m), len(points), int(coverable.sum()),
                      int(seen_by_tour.sum()), points, state)
    return InspectionResult(replace(tour, coverage=record), record, normals,
                            len(views.reachable), int(views.reachable.sum()),
                            tuple(view_name(v) for v in chosen), need,
                            time.perf_counter() - t0 - t_untimed, selection)


def _plan_tour():
    from tentacle.planner.tour import plan_tour

    return plan_tour


def _seen_by(views: Views, tour) -> np.ndarray:
    rows = [int(name.split("-")[1]) for name in tour.order]
    return views.seen[rows].any(axis=0) if rows else np.zeros(views.seen.shape[1], bool)


def _tour_of_views(scene, views: Views, need: int, kwargs):
    """Choose views, plan the tour; where it skips views, choose others among the rest to
    make up what they saw (``REPAIR_ROUNDS``) and plan again."""
    from tentacle.planner.tour import plan_tour

    allowed = views.reachable.copy()
    chosen = greedy_cover(views.seen, need, allowed)
    tour = _plan_views(scene, views, chosen, kwargs, plan_tour)
    for _ in range(REPAIR_ROUNDS):
        if not tour.skipped or not chosen:
            break
        visited = [int(n.split("-")[1]) for n in tour.order]
        allowed[[int(s.target.split("-")[1]) for s in tour.skipped]] = False
        have = _seen_by(views, tour)
        if int(have.sum()) >= need:
            break
        more = greedy_cover(views.seen, need, allowed, have)
        if not more:
            break
        chosen = visited + more
        log.info("inspection: %d views skipped; planning again with %d more", len(tour.skipped),
                 len(more))
        tour = _plan_views(scene, views, chosen, kwargs, plan_tour)
    return tour, chosen


def _plan_views(scene, views: Views, rows, kwargs, plan_tour) -> Tour:
    if not rows:  # nothing to see: an empty tour from the scene's start
        return _empty_tour(scene, kwargs)
    sv = view_scene(scene, views, rows)
    return plan_tour(sv, [view_name(v) for v in rows], **kwargs)


def _empty_tour(scene, kwargs) -> Tour:
    from tentacle import ik

    return Tour(scene=scene.name, order=(), legs=(), skipped=(), duration_s=0.0,
                start=scene.start_array, arm=kwargs.get("arm") or ik.Arm(),
                T_world_base=scene.T_world_base, planner=kwargs["planner"],
                strategy=kwargs["strategy"], order_mode=kwargs.get("order", "optimise"),
                planning_time_s=0.0, ompl_time_s=0.0, legs_planned=0, length_rad=0.0,
                estimated_duration_s=0.0, baseline_duration_s=float("nan"))
