"""planner.inspection (issue 25): samples, sight lines and visibility against brute-force
references, the lazy greedy cover against plain greedy and exhaustive search, the coverage
section of tour.json, and one small inspection end to end."""

from __future__ import annotations

import itertools
import json
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tentacle import env, planner
from tentacle.env.sightline import SightTree
from tentacle.planner import inspection as insp
from tentacle.planner.planfile import PlanFileError

BASE = dict(name="ball", base_position=(0.0, 0.0, 1.0), start=(2.05, 0.0, -2.05, 0.3, 1.85, -2.15))


def ball_scene(occluder: bool = False):
    objects = [env.Sphere("ball", (0.16, 0.0, 0.92), radius=0.025)]
    if occluder:
        objects.append(env.Box("plate", (0.16, 0.0, 0.975), size=(0.03, 0.03, 0.004)))
    return env.Scene(objects=tuple(objects), **BASE)


# ---------------------------------------------------------------------------------------
# Brute-force references
# ---------------------------------------------------------------------------------------


def segment_hits_triangle(a, b, tri) -> bool:
    """Whether segment a -> b meets triangle tri (3, 3) at 0 < t <= 1: the plane crossing,
    then barycentric coordinates of the crossing point by solving a 3x3 system."""
    n = np.cross(tri[1] - tri[0], tri[2] - tri[0])
    denom = float(np.dot(n, b - a))
    if denom == 0.0:
        return False
    t = float(np.dot(n, tri[0] - a)) / denom
    if not 0.0 < t <= 1.0:
        return False
    x = a + t * (b - a)
    M = np.column_stack([tri[1] - tri[0], tri[2] - tri[0], n])
    u, v, _ = np.linalg.solve(M, x - tri[0])
    return u >= 0 and v >= 0 and u + v <= 1


def seen_reference(c, axis, x, normal, camera, triangles) -> bool:
    """One view, one sample, by the definitions of the issue, over every triangle."""
    v = x - c
    dist = float(np.linalg.norm(v))
    if not camera.standoff_min_m <= dist <= camera.standoff_max_m:
        return False
    u = v / dist
    if math.degrees(math.acos(np.clip(np.dot(u, axis), -1, 1))) > 0.5 * camera.fov_deg:
        return False
    if math.degrees(math.acos(np.clip(np.dot(-u, normal), -1, 1))) > camera.incidence_deg:
        return False
    end = x - insp.SIGHT_TOL_M * u
    return not any(segment_hits_triangle(c, end, t) for t in triangles)


coords = st.floats(-1.0, 1.0, allow_nan=False, allow_infinity=False)
point = st.tuples(coords, coords, coords).map(np.array)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(st.tuples(point, point, point), min_size=1, max_size=12),
       st.lists(st.tuples(point, point), min_size=1, max_size=12))
def test_sight_tree_agrees_with_a_loop_over_every_triangle(tris, segs):
    T = np.array([np.stack(t) for t in tris])
    areas = np.linalg.norm(np.cross(T[:, 1] - T[:, 0], T[:, 2] - T[:, 0]), axis=1)
    T = T[areas > 1e-3]  # near-degenerate triangles: the kernel calls them no area
    if len(T) == 0:
        return
    A = np.array([s[0] for s in segs])
    B = np.array([s[1] for s in segs])
    got = SightTree(T).blocked(A, B)
    for k, (a, b) in enumerate(zip(A, B)):
        hits = [segment_hits_triangle(a, b, t) for t in T]
        # a segment through a triangle's edge is ambiguous to rounding: skip those
        if got[k] != any(hits):
            margin = min(_edge_margin(a, b, t) for t in T)
            assert margin < 1e-9, (k, got[k], hits)


def _edge_margin(a, b, tri) -> float:
    n = np.cross(tri[1] - tri[0], tri[2] - tri[0])
    denom = float(np.dot(n, b - a))
    if abs(denom) < 1e-12:
        return 0.0
    t = float(np.dot(n, tri[0] - a)) / denom
    x = a + t * (b - a)
    M = np.column_stack([tri[1] - tri[0], tri[2] - tri[0], n])
    u, v, _ = np.linalg.solve(M, x - tri[0])
    return min(abs(u), abs(v), abs(1 - u - v), abs(t), abs(1 - t))


def test_a_blocked_and_a_free_segment():
    tri = np.array([[[0, -1, -1], [0, 1, -1], [0, 0, 1.0]]])
    tree = SightTree(tri)
    got = tree.blocked([[-1, 0, 0], [-1, 0, 0], [-1, 0, 0]], [[1, 0, 0], [-0.1, 0, 0], [1, 5, 0]])
    assert got.tolist() == [True, False, False]


@settings(max_examples=8, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.integers(0, 10_000), st.floats(20.0, 120.0), st.floats(30.0, 90.0))
def test_visibility_agrees_with_the_brute_force_reference(seed, fov, incidence):
    rng = np.random.default_rng(seed)
    scene = ball_scene(occluder=True)
    camera = insp.Camera(fov, 0.01, 0.09, incidence)
    P, N = insp.sample_surface(insp.part_triangles(scene.object("ball")), 0.012, rng)
    C = np.array([0.16, 0.0, 0.92]) + rng.normal(size=(6, 3)) * 0.02 + [0, 0, 0.05]
    A = np.array([0.16, 0.0, 0.92]) - C
    A += rng.normal(size=A.shape) * 0.2 * np.linalg.norm(A, axis=1, keepdims=True)
    A /= np.linalg.norm(A, axis=1, keepdims=True)
    tris = np.concatenate([insp.part_triangles(o) for o in scene.objects])
    got = insp.visibility(C, A, P, N, camera, insp.scene_sight_tree(scene))
    want = np.array([[seen_reference(c, a, x, n, camera, tris) for x, n in zip(P, N)]
                     for c, a in zip(C, A)])
    geo = insp.geometric_visibility(C, A, P, N, camera)
    for v, n in zip(*np.nonzero(got != want)):  # only where a sight line grazes an edge
        u = (P[n] - C[v]) / np.linalg.norm(P[n] - C[v])
        end = P[n] - insp.SIGHT_TOL_M * u
        assert min(_edge_margin(C[v], end, t) for t in tris) < 1e-9, (v, n)
    assert np.mean(got == want) == 1.0 or np.sum(got != want) <= 2
    assert not np.any(got & ~geo)  # the line of sight only takes away


def test_the_occluder_hides_the_top_of_the_ball():
    scene = ball_scene(occluder=True)
    camera = insp.Camera()
    tri = insp.part_triangles(scene.object("ball"))
    P, N = insp.sample_surface(tri, 0.004, np.random.default_rng(0))
    C = np.array([[0.16, 0.0, 0.92 + 0.025 + 0.05]])
    A = np.array([[0.0, 0.0, -1.0]])
    free = insp.visibility(C, A, P, N, camera, insp.scene_sight_tree(ball_scene()))
    hidden = insp.visibility(C, A, P, N, camera, insp.scene_sight_tree(scene))
    assert free.sum() > 10 and hidden.sum() < free.sum()

    def through_plate(X, z):  # where the sight line crosses the plane z, off the plate's centre
        t = (z - C[0, 2]) / (X[:, 2] - C[0, 2])
        return np.abs(C[0, :2] + t[:, None] * (X[:, :2] - C[0, :2]) - [0.16, 0.0]).max(axis=1)

    shadow = P[free[0] & ~hidden[0]]
    assert len(shadow) > 0
    assert np.all(np.minimum(through_plate(shadow, 0.977), through_plate(shadow, 0.973)) <= 0.015)
    lit = P[hidden[0]]
    assert np.all(np.minimum(through_plate(lit, 0.977), through_plate(lit, 0.973)) > 0.015)


# ---------------------------------------------------------------------------------------
# Samples
# ---------------------------------------------------------------------------------------


def test_samples_are_on_the_surface_by_area_with_unit_normals():
    tri = np.array([[[0, 0, 0], [0.1, 0, 0], [0, 0.1, 0]],  # area 0.005
                    [[0, 0, 1], [0.1, 0, 1], [0, 0.3, 1]]], dtype=float)  # area 0.015
    P, N = insp.sample_surface(tri, 0.002, np.random.default_rng(3))
    assert insp.sample_count(tri, 0.002) == 5000
    assert abs(len(P) - 5000) <= 2  # stratified: at most one extra per face
    top = P[:, 2] > 0.5
    assert abs(top.sum() / len(P) - 0.75) < 0.01
    assert np.allclose(np.linalg.norm(N, axis=1), 1.0) and np.allclose(N[:, 2], 1.0)
    lo = P[~top]
    assert np.all(lo[:, 0] >= 0) and np.all(lo[:, 1] >= 0) and np.all(lo.sum(axis=1) <= 0.1 + 1e-12)


def test_regions_split_by_cell_and_by_side():
    P = np.array([[0, 0, 0], [0.001, 0, 0], [0, 0, 0.001], [0.05, 0, 0.0]])
    N = np.array([[0, 0, 1], [0, 0, 1], [1, 0, 0], [0, 0, 1.0]])
    regions = insp.surface_regions(P, N, 0.01)
    assert sorted(sorted(r.tolist()) for r in regions) == [[0, 1], [2], [3]]


def test_view_directions_tilt_by_half_the_incidence():
    cam = insp.Camera(incidence_deg=50.0)
    n = np.array([0.0, 0.6, 0.8])
    D = insp.view_directions(n, cam)
    assert np.allclose(np.linalg.norm(D, axis=1), 1.0)
    ang = np.degrees(np.arccos(np.clip(D @ n, -1, 1)))
    assert ang[0] < 1e-6 and np.allclose(ang[1:], 25.0)


# ---------------------------------------------------------------------------------------
# The cover
# ---------------------------------------------------------------------------------------


def plain_greedy(seen, need):
    have = np.zeros(seen.shape[1], bool)
    out = []
    while have.sum() < need:
        gains = (seen & ~have).sum(axis=1)
        v = int(np.argmax(gains))
        if gains[v] == 0:
            break
        out.append(v)
        have |= seen[v]
    return out


def exhaustive(seen, need) -> int:
    for k in range(0, len(seen) + 1):
        for rows in itertools.combinations(range(len(seen)), k):
            if seen[list(rows)].any(axis=0).sum() >= need if rows else need <= 0:
                return k
    return -1


@settings(max_examples=80, deadline=None)
@given(st.integers(1, 7), st.integers(1, 9), st.integers(0, 2**31), st.floats(0.05, 1.0))
def test_lazy_greedy_is_plain_greedy_and_within_the_log_bound(V, N, seed, share):
    seen = np.random.default_rng(seed).random((V, N)) < 0.35
    coverable = int(seen.any(axis=0).sum())
    need = int(math.ceil(share * coverable))
    chosen = insp.greedy_cover(seen, need)
    assert chosen == plain_greedy(seen, need)
    assert seen[chosen].any(axis=0).sum() >= need if chosen else need == 0
    opt = exhaustive(seen, need)
    harmonic = sum(1.0 / k for k in range(1, N + 1))
    assert opt <= len(chosen) <= math.ceil(opt * harmonic)


def test_cover_respects_allowed_and_already_covered():
    seen = np.array([[1, 1, 1, 0], [0, 0, 1, 1], [0, 0, 0, 1]], bool)
    assert insp.greedy_cover(seen, 4) == [0, 1]
    assert insp.greedy_cover(seen, 4, allowed=np.array([True, False, True])) == [0, 2]
    assert insp.greedy_cover(seen, 4, covered=np.array([1, 1, 1, 0], bool)) == [1]


# ---------------------------------------------------------------------------------------
# Bad input
# ---------------------------------------------------------------------------------------


@pytest.mark.parametrize("kwargs, word", [
    (dict(fov_deg=0.0), "fov_deg"), (dict(fov_deg=180.0), "fov_deg"),
    (dict(standoff_min_m=0.05, standoff_max_m=0.05), "standoff_min_m"),
    (dict(standoff_min_m=-0.01), "standoff_min_m"),
    (dict(incidence_deg=0.0), "incidence_deg"), (dict(incidence_deg=91.0), "incidence_deg"),
    (dict(fov_deg=float("nan")), "fov_deg"),
])
def test_bad_cameras_are_refused(kwargs, word):
    with pytest.raises(planner.InspectionError, match=word):
        planner.Camera(**kwargs)


@pytest.mark.parametrize("kwargs, word", [
    (dict(part="nope"), "no object 'nope'"), (dict(coverage=0.0), "coverage"),
    (dict(coverage=1.01), "coverage"), (dict(spacing_m=0.0), "spacing_m"),
    (dict(spacing_m=1e-4), "limit of 20000"),
])
def test_bad_inspection_input_is_refused(kwargs, word):
    args = {"part": "ball", **kwargs}
    with pytest.raises(planner.InspectionError, match=word):
        planner.plan_inspection(ball_scene(), args.pop("part"), **args)


# ---------------------------------------------------------------------------------------
# End to end, and the file
# ---------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def inspected():
    return planner.plan_inspection(ball_scene(), "ball", coverage=0.9, spacing_m=0.008,
                                   time_limit_s=0.5, rng=np.random.default_rng(5))


def test_the_tour_sees_what_it_says(inspected):
    r = inspected
    c = r.coverage
    assert 0 < c.covered <= c.coverable <= c.samples == len(c.points)
    assert r.reached and c.covered >= math.ceil(0.9 * c.coverable)
    assert r.tour.coverage is c and len(r.tour.legs) >= 1
    assert int(np.sum(c.state == 2)) == c.covered and int(np.sum(c.state >= 1)) == c.coverable
    # what the visited views see, recomputed from their goal configurations by FK
    scene = ball_scene()
    p, d = r.tour.arm.fk(r.tour.goals)
    T = scene.T_world_base
    C, A = p @ T[:3, :3].T + T[:3, 3], d @ T[:3, :3].T
    seen = insp.visibility(C, A, c.points, r.normals, c.camera, insp.scene_sight_tree(scene))
    assert abs(int(seen.any(axis=0).sum()) - c.covered) <= 0.02 * c.covered
    for leg in r.tour.legs:
        assert env.path_is_free(leg.path, env.CollisionChecker(scene, r.tour.arm))


def test_coverage_round_trips_through_tour_json(inspected, tmp_path):
    path = tmp_path / "tour.json"
    planner.write_tour(inspected.tour, path)
    back = planner.read_tour(path)
    c, b = inspected.coverage, back.coverage
    assert (b.part, b.samples, b.coverable, b.covered, b.spacing_m) == (
        c.part, c.samples, c.coverable, c.covered, c.spacing_m)
    assert b.camera == c.camera
    assert np.allclose(b.points, c.points, atol=1e-6) and np.array_equal(b.state, c.state)
    data = json.loads(path.read_text())
    assert set(data["coverage"]) >= {"part", "camera", "spacing_m", "samples", "coverable",
                                     "covered"}
    assert set(data["coverage"]["camera"]) == {"fov_deg", "standoff_min_m", "standoff_max_m",
                                               "incidence_deg"}


@pytest.mark.parametrize("edit, word", [
    (lambda c: c.update(covered=c["coverable"] + 1), "covered <= coverable"),
    (lambda c: c["camera"].update(fov_deg=200), "fov_deg"),
    (lambda c: c.pop("samples"), "samples"),
    (lambda c: c.update(sample_state=c["sample_state"][:-1]), "sample_state"),
    (lambda c: c.update(sample_state=[0] * len(c["sample_state"])), "does not match"),
])
def test_bad_coverage_sections_are_refused(inspected, tmp_path, edit, word):
    path = tmp_path / "tour.json"
    planner.write_tour(inspected.tour, path)
    data = json.loads(path.read_text())
    edit(data["coverage"])
    path.write_text(json.dumps(data))
    with pytest.raises(PlanFileError, match=word):
        planner.read_tour(path)


def test_a_part_nothing_can_see_gives_an_empty_tour():
    far = env.Scene(objects=(env.Sphere("ball", (1.5, 0.0, 1.0), radius=0.02),), **BASE)
    r = planner.plan_inspection(far, "ball", spacing_m=0.01, rng=np.random.default_rng(0))
    assert r.coverage.coverable == 0 and r.coverage.covered == 0 and not r.tour.legs
    assert not r.reached and r.fraction == 0.0
