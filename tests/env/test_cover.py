"""Capsule covers of the carved links (env.cover) and the certified carved checker on them
(env.coverphase): containment, excess, agreement with FCL on the exact meshes, tunnelling,
and covers that do not match their STLs."""

import shutil

import numpy as np
import pytest
import trimesh
from hypothesis import HealthCheck, given, settings, strategies as st

from tentacle.env import CollisionChecker, Scene, Sphere, load_carved_links
from tentacle.env.carving import load_carved_cover
from tentacle.env.cover import (
    COVER_FILE,
    DESIGN_EXCESS_M,
    _Solid,
    capsule_surface_samples,
    load_cover,
    prove_contained,
    seg_point_distances,
    within,
)
from tentacle.env.errors import SceneError
from tentacle.env.links import LINK_NAMES, N_LINKS, link_transforms
from tentacle.ik import Arm

from tests.env.helpers import free_path, random_scene, random_states

ARM = Arm()
EXCESS_LIMIT_M = 0.001  # the bound on how far a cover may stick out


@pytest.fixture(scope="module")
def meshes(carved_dir):
    return load_carved_links(carved_dir)


@pytest.fixture(scope="module")
def covers(carved_dir):
    return load_cover(carved_dir, LINK_NAMES)


def _in_cover(cover, P) -> np.ndarray:
    A, B = cover.segments[:, 0], cover.segments[:, 1]
    return (seg_point_distances(A, B, P) <= cover.radii[:, None] * (1 + 1e-12)).any(axis=0)


def test_every_vertex_and_dense_surface_samples_inside(meshes, covers):
    rng = np.random.default_rng(3)
    for (v, f), cover in zip(meshes, covers):
        m = trimesh.Trimesh(v, f, process=False)
        P = np.concatenate([v, trimesh.sample.sample_surface(m, 20000, seed=rng)[0]])
        assert _in_cover(cover, P).all(), cover.name


@settings(max_examples=60, deadline=None)
@given(k=st.integers(0, N_LINKS - 1), face=st.integers(0, 10**6),
       ab=st.tuples(st.floats(0, 1), st.floats(0, 1)),
       depth=st.floats(0.0, 1.0))
def test_containment_hypothesis(meshes, covers, k, face, ab, depth):
    """Any point of a face, or between a face point and the link's centroid (the carved
    links are star-shaped about it), lies in the cover."""
    v, f = meshes[k]
    tri = v[f[face % len(f)]]
    a, b = ab
    if a + b > 1.0:
        a, b = 1.0 - a, 1.0 - b
    p = tri[0] + a * (tri[1] - tri[0]) + b * (tri[2] - tri[0])
    q = p + depth * (v.mean(axis=0) - p)
    assert _in_cover(covers[k], np.array([p, q])).all()


def test_excess_is_within_1_mm_and_measured(meshes, covers):
    """Every cover surface point is within the design excess of its link (trimesh's exact
    point-mesh distance, the independent reference), and the reported figure is that max."""
    for (v, f), cover in zip(meshes, covers):
        m = trimesh.Trimesh(v, f, process=False)
        A, B, R = cover.segments[:, 0], cover.segments[:, 1], cover.radii
        P = capsule_surface_samples(A, B, R, n_ring=16, n_axis=5)
        d = -trimesh.proximity.signed_distance(m, P)  # trimesh: positive inside
        excess = max(float(d.max()), 0.0)
        assert excess <= DESIGN_EXCESS_M + 1e-9 < EXCESS_LIMIT_M, cover.name
        assert cover.excess_m == pytest.approx(excess, abs=2e-5), cover.name


def test_proof_has_teeth(meshes, covers):
    """Dropping the largest capsule leaves parts of the link the proof cannot settle."""
    v, f = meshes[3]
    c = covers[3]
    keep = np.argsort(c.radii)[:-1]
    left = prove_contained(_Solid(v, f), v.min(0), v.max(0), c.segments[keep, 0],
                           c.segments[keep, 1], c.radii[keep])
    assert len(left) > 0
    assert prove_contained(_Solid(v, f), v.min(0), v.max(0), c.segments[:, 0],
                           c.segments[:, 1], c.radii).shape == (0, 3)


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**31))
def test_compiled_within_matches_reference(seed):
    rng = np.random.default_rng(seed)
    A, B, X = rng.normal(size=(7, 3)), rng.normal(size=(7, 3)), rng.normal(size=(50, 3))
    B[0] = A[0]  # a sphere
    R = rng.uniform(0.1, 1.5, 7)
    d = seg_point_distances(A, B, X)
    got = within(A, B, R, X)
    clear = np.abs(d - R[:, None]) > 1e-12
    assert np.array_equal(got[clear], (d <= R[:, None])[clear])


# -- the certified carved checker ------------------------------------------------------------
@pytest.fixture(scope="module")
def scene():
    return random_scene(np.random.default_rng(7), n=30)


def test_carved_compiled_is_certified_and_fcl_stays_the_reference(scene, carved_dir):
    assert CollisionChecker(scene, ARM, model="carved", link_meshes=carved_dir).certified
    assert not CollisionChecker(scene, ARM, model="carved", link_meshes=carved_dir,
                                backend="fcl").certified


def test_cover_only_adds_collisions_within_the_excess(scene, carved_dir, covers):
    """Compiled (covers) vs FCL on the exact meshes: never free where FCL collides; where
    only the cover collides the exact meshes are within the measured excess of contact (twice
    it between two links)."""
    fast = CollisionChecker(scene, ARM, model="carved", link_meshes=carved_dir)
    ref = CollisionChecker(scene, ARM, model="carved", link_meshes=carved_dir, backend="fcl")
    Q = random_states(np.random.default_rng(11), ARM, 3000)
    a, b = fast.is_valid_many(Q), ref.is_valid_many(Q)
    assert not np.any(a & ~b)
    extra = np.flatnonzero(~a & b)
    assert len(extra) > 0  # the cover is a little bigger than the links
    excess = max(c.excess_m for c in covers)
    for i in extra:
        assert ref.clearance(Q[i]) <= 2.0 * excess + 1e-6
    # the counts are close: the cover is the links to within the excess
    assert abs(int(a.sum()) - int(b.sum())) <= 0.05 * len(Q)


def test_carved_edges_never_free_where_dense_samples_collide(scene, carved_dir):
    fast = CollisionChecker(scene, ARM, model="carved", link_meshes=carved_dir)
    rng = np.random.default_rng(5)
    Q0 = random_states(rng, ARM, 300, overshoot=0.9)
    Q1 = Q0 + rng.normal(0.0, 0.25, Q0.shape)
    s = fast.check_motions(Q0, Q1)
    for i in np.flatnonzero(np.isnan(s))[:60]:
        t = np.linspace(0.0, 1.0, 400)[:, None]
        assert fast.is_valid_many(Q0[i] + t * (Q1[i] - Q0[i])).all()


def _thin_part_edges(carved_dir):
    """Edges of joint 1 (0.4 rad, 0.02 rad samples) each of which sweeps a vertex of l5 or
    l6 (edges of the carved wedges: the thin parts), 0.1 mm inside the link, through a
    0.3 mm sphere midway between two samples."""
    from tentacle.core.motion import motion_fractions

    meshes = load_carved_links(carved_dir)
    q0 = np.array([-0.2, 0.3, 0.2, 0.1, 0.2, 0.3])
    q1 = q0.copy()
    q1[0] += 0.4
    s = motion_fractions(q0, q1, 0.02)
    s_mid = 0.5 * (s[9] + s[10])
    for k in (6, 5):
        v, _ = meshes[k]
        centre = v.mean(axis=0)
        for vert in v:
            p_link = vert + 0.0001 * (centre - vert) / np.linalg.norm(centre - vert)
            T = link_transforms(ARM, q0 + s_mid * (q1 - q0))[k]
            p = T[:3, :3] @ p_link + T[:3, 3]
            yield Scene("grain", objects=(Sphere("grain", tuple(p), radius=0.0003),)), q0, q1, s_mid


def test_no_tunnelling_past_a_thin_carved_part(carved_dir):
    """Sampling at 0.02 rad misses the grain; the certified carved checker never does."""
    missed = 0
    for scene, q0, q1, s_mid in _thin_part_edges(carved_dir):
        ref = CollisionChecker(scene, ARM, model="carved", link_meshes=carved_dir, backend="fcl")
        if ref.is_valid(q0 + s_mid * (q1 - q0)) or not (ref.is_valid(q0) and ref.is_valid(q1)):
            continue
        fast = CollisionChecker(scene, ARM, model="carved", link_meshes=carved_dir)
        s = fast.check_motion(q0, q1, resolution=0.02)
        assert s is not None and s <= s_mid
        assert not fast.motion_is_valid(q0, q1, resolution=0.02)
        missed += ref.check_motion(q0, q1, resolution=0.02) is None
    assert missed >= 1  # the sampled reference jumps over the grain (twice here)


# -- covers that do not match ------------------------------------------------------------------
def test_a_cover_that_does_not_match_its_stl_is_refused(carved_dir, tmp_path, scene):
    bad = tmp_path / "links"
    shutil.copytree(carved_dir, bad)
    v, f = load_carved_links(bad)[3]
    trimesh.Trimesh(v * 1.01, f, process=False).export(str(bad / "l3.stl"))
    with pytest.raises(SceneError, match=r"cover of l3 does not match .*l3\.stl") as err:
        CollisionChecker(scene, ARM, model="carved", link_meshes=bad)
    assert "\n" not in str(err.value)
    (bad / COVER_FILE).write_text("{not json")
    with pytest.raises(SceneError, match="not a carved-link cover"):
        load_carved_cover(bad)


def test_carving_writes_the_cover_with_the_stls(carved_dir):
    names = sorted(p.name for p in carved_dir.iterdir())
    assert names == sorted([f"l{k}.stl" for k in range(7)] + [COVER_FILE])
    covers = load_cover(carved_dir, LINK_NAMES)
    assert [c.name for c in covers] == list(LINK_NAMES)
    assert all(0.0 <= c.excess_m <= DESIGN_EXCESS_M + 1e-12 for c in covers)


def test_packed_groups_and_links_bound_their_capsules(covers):
    """Every cover capsule lies inside its group's bounding capsule and its link's (the
    kernels skip what those clear), with and without a margin."""
    from tentacle.env.coverphase import N_GROUPS, pack_cover

    for margin in (0.0, 0.002):
        cov_f, cov_i, grp_f, segments, radii = pack_cover(ARM.lengths_array, covers, margin)
        assert len(cov_f) == sum(len(c.radii) for c in covers)
        for k in range(N_LINKS):
            for g in range(k * N_GROUPS, (k + 1) * N_GROUPS):
                e = cov_f[cov_i[g]:cov_i[g + 1]]
                if not len(e):
                    continue
                P = e[:, :6].reshape(-1, 3)
                r = np.repeat(e[:, 6], 2)
                for (x0, x1), R in (((grp_f[g, 0], grp_f[g, 1]), grp_f[g, 2]),
                                    (tuple(segments[k]), radii[k])):
                    axis = np.array([[x0, 0, 0]]), np.array([[x1, 0, 0]])
                    d = seg_point_distances(axis[0], axis[1], P)[0]
                    assert np.all(d + r <= R), (k, g)
            # the capsules of link k are the cover's, thickened by the margin
            got = cov_f[cov_i[k * N_GROUPS]:cov_i[(k + 1) * N_GROUPS], 6]
            assert np.allclose(np.sort(got), np.sort(covers[k].radii + margin))


def _cover_pair_reference(covers, T, i, j) -> float:
    """Smallest distance of the covers of links i and j at link frames T: every capsule
    pair, in the base frame, by env.geometry's vectorised closed form (the slow path)."""
    from tentacle.env.geometry import segment_segment_distance

    S = [covers[k].segments @ T[k][:3, :3].T + T[k][:3, 3] for k in (i, j)]
    d = segment_segment_distance(S[0][:, None, 0], S[0][:, None, 1], S[1][None, :, 0],
                                 S[1][None, :, 1])
    return float((d - covers[i].radii[:, None] - covers[j].radii[None, :]).min())


def _bisect_to(dist, q_in, q_out, cutoff):
    """A state on q_in -> q_out where ``dist`` (<= 0 at q_in, > cutoff at q_out) lies in
    (0, cutoff], by bisection; None if 60 halvings do not land there."""
    lo, hi = 0.0, 1.0
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        q = q_in + mid * (q_out - q_in)
        d = dist(q)
        if d <= 0.0:
            lo = mid
        elif d > cutoff:
            hi = mid
        else:
            return q
    return None


def _near_contact(covers, q_in, q_out, i, j, cutoff):
    """A state where the covers of links i, j are within (0, cutoff] of each other."""
    return _bisect_to(lambda q: _cover_pair_reference(covers, link_transforms(ARM, q), i, j),
                      q_in, q_out, cutoff)


@settings(max_examples=12, deadline=None, suppress_health_check=list(HealthCheck))
@given(seed=st.integers(0, 2**31), cutoff=st.sampled_from([0.0, 0.001, 0.004]))
def test_pair_cover_distance_matches_every_capsule_pair(carved_dir, covers, seed, cutoff):
    """The kernel's culled pair clearance (boxes in a link's frame, kept capsules) is the
    exhaustive one when at most the cutoff, and a lower bound above the cutoff otherwise;
    random states, and states bisected to within the cutoff of contact."""
    from tentacle.env import coverphase as cp
    from tentacle.env.fastcheck import PAIR_I, PAIR_J

    b = CollisionChecker(Scene("empty"), ARM, model="carved", link_meshes=carved_dir)._backend
    A, B, Tl, Q1, EA, EB, placed, stack, gstack, al, bl, brk, GA, GB = cp._scratch(len(b.cov_f), 0)
    rng = np.random.default_rng(seed)
    states = list(random_states(rng, ARM, 40, overshoot=1.0))
    refs = np.array([[_cover_pair_reference(covers, link_transforms(ARM, q), i, j)
                      for i, j in zip(PAIR_I, PAIR_J)] for q in states])
    for p in np.flatnonzero((refs <= 0.0).any(axis=0) & (refs > cutoff).any(axis=0)):
        q = _near_contact(covers, states[int(np.argmin(refs[:, p]))],
                          states[int(np.argmax(refs[:, p]))], PAIR_I[p], PAIR_J[p],
                          max(cutoff, 1e-4))
        if q is not None:
            states.append(q)
    close = 0
    for q in states:
        cp._set_state(q, b.arm_f, A, B, Q1, placed)
        T = link_transforms(ARM, q)
        for i, j in zip(PAIR_I, PAIR_J):
            got = cp.pair_cover_distance(i, j, cutoff, b.arm_f, b.cov_f, b.cov_i, b.grp_f, A, B,
                                         Tl, Q1, placed, stack, GA, GB)
            ref = _cover_pair_reference(covers, T, i, j)
            if ref <= 0.0:  # touching: the search stops at the first overlap
                assert got <= 0.0, (q, i, j)
            elif ref <= cutoff:
                close += 1
                assert got == pytest.approx(ref, abs=1e-9), (q, i, j)
            else:
                assert cutoff < got <= ref + 1e-9, (q, i, j)
    assert close > 0 or cutoff == 0.0  # the exact branch is reached


def _cover_scene_reference(covers, T_world, k, scene_pack) -> float:
    """Smallest distance of link k's cover (world link frame T_world) to every scene
    object: every capsule-object pair by fastcheck.object_distance_many, no cutoff."""
    from tentacle.env.narrowphase import object_distance_many

    obj_f, obj_k = scene_pack[0], scene_pack[1]
    S = covers[k].segments @ T_world[:3, :3].T + T_world[:3, 3]  # (E, 2, 3) world
    best = np.inf
    for j in range(len(obj_f)):
        R, t = obj_f[j, :9].reshape(3, 3), obj_f[j, 9:12]
        local = (S - t) @ R  # R^T (p - t), row-wise
        n = len(S)
        out = np.empty(n)
        object_distance_many(np.full(n, obj_k[j, 0]), np.tile(obj_f[j, 12:15], (n, 1)),
                                np.ascontiguousarray(local[:, 0]),
                                np.ascontiguousarray(local[:, 1]), out)
        best = min(best, float((out - covers[k].radii).min()))
    return best


@settings(max_examples=10, deadline=None, suppress_health_check=list(HealthCheck))
@given(seed=st.integers(0, 2**31), limit=st.sampled_from([0.0, 0.002, 0.004, 0.02]))
def test_link_cover_distance_matches_every_capsule_object_pair(carved_dir, covers, seed, limit):
    """The kernel's link-to-scene cover clearance (bounding capsule, near objects, groups,
    balls against boxes, capsules) is the exhaustive one when at most the smaller of the
    limit and COVER_SWITCH_M, and a lower bound above that otherwise."""
    from tentacle.env import coverphase as cp

    rng = np.random.default_rng(seed)
    scene = random_scene(rng, n=60)
    b = CollisionChecker(scene, ARM, model="carved", link_meshes=carved_dir)._backend
    A, B, Tl, Q1, EA, EB, placed, stack, gstack, al, bl, brk, GA, GB = cp._scratch(
        len(b.cov_f), len(b.exact[0]))
    reach = min(limit, cp.COVER_SWITCH_M)
    exact = 0
    T_base = scene.T_world_base

    def ref_of(q, k):
        return _cover_scene_reference(covers, T_base @ link_transforms(ARM, q)[k], k, b.exact)

    states = list(random_states(rng, ARM, 25, overshoot=1.0))
    refs = np.array([[ref_of(q, k) for k in range(N_LINKS)] for q in states])
    crossing = np.flatnonzero((refs <= 0.0).any(axis=0) & (refs > reach).any(axis=0))
    for k in crossing:  # the clearance is continuous: bisection lands near contact
        q = _bisect_to(lambda q: ref_of(q, k), states[int(np.argmin(refs[:, k]))],
                       states[int(np.argmax(refs[:, k]))], max(reach, 1e-4))
        assert q is not None
        states.append(q)
    for q in states:
        cp._set_state(q, b.arm_f, A, B, Q1, placed)
        T = link_transforms(ARM, q)
        for k in range(N_LINKS):
            got = cp.link_cover_distance(k, limit, True, 1.0, b.arm_f, b.cov_f, b.cov_i,
                                         b.grp_f, *b.exact, A, B, Tl, Q1, EA, EB, placed, stack,
                                         gstack, al, bl, brk, GA, GB)
            ref = _cover_scene_reference(covers, T_base @ T[k], k, b.exact)
            if ref <= 0.0:
                assert got <= 0.0, (q, k)
            elif ref <= reach:
                exact += 1
                assert got == pytest.approx(ref, abs=1e-9), (q, k)
            else:
                assert reach < got <= ref + 1e-9, (q, k)
    assert exact > 0 or reach == 0.0 or len(crossing) == 0


def test_carved_clearance_bounds_are_the_covers_clearance(carved_dir, covers):
    """clearance_bounds of carved links: the covers' exhaustive clearance (every capsule
    against every object and every self pair) where that is within COVER_SWITCH_M, a lower
    bound of it otherwise; below FCL's distance of the exact carved meshes, and within twice
    the excess of it near contact."""
    from tentacle.env import coverphase as cp
    from tentacle.env.fastcheck import PAIR_I, PAIR_J

    rng = np.random.default_rng(21)
    scene = random_scene(rng, n=40)
    chk = CollisionChecker(scene, ARM, model="carved", link_meshes=carved_dir)
    Q = random_states(rng, ARM, 120, overshoot=1.0)
    lower, segments, radii = chk.clearance_bounds(Q)
    assert segments.shape == (N_LINKS, 2) and radii.shape == (N_LINKS,)
    pack = chk._backend.exact
    exact = 0
    for q, got in zip(Q, lower):
        T = link_transforms(ARM, q)
        ref = min([_cover_scene_reference(covers, scene.T_world_base @ T[k], k, pack)
                   for k in range(N_LINKS)]
                  + [_cover_pair_reference(covers, T, i, j) for i, j in zip(PAIR_I, PAIR_J)])
        if ref <= 0.0:
            assert got == 0.0
        elif ref <= cp.COVER_SWITCH_M:
            exact += 1
            assert got == pytest.approx(ref, abs=1e-9)
        else:
            assert cp.COVER_SWITCH_M <= got <= ref + 1e-9
        true = chk.clearance(q)  # FCL on the exact meshes
        assert got <= true + 1e-9
        if 0.0 < ref <= cp.COVER_SWITCH_M:
            assert got >= true - 2 * max(c.excess_m for c in covers) - 5e-5
    assert exact > 0


def test_carved_path_clearance_is_certified_and_fcl_has_none(carved_dir):
    from tentacle.env import path_clearance

    scene = random_scene(np.random.default_rng(22), n=30)
    chk = CollisionChecker(scene, ARM, model="carved", link_meshes=carved_dir)
    path = free_path(chk, ARM, np.random.default_rng(23))
    lb = path_clearance(path, chk)
    dense = np.concatenate([chk.clearance_bounds(a + np.linspace(0, 1, 1001)[:, None] * (b - a))[0]
                            for a, b in zip(path[:-1], path[1:])])
    assert 0.0 < lb <= dense.min() + 1e-12
    fcl = CollisionChecker(scene, ARM, model="carved", link_meshes=carved_dir, backend="fcl")
    assert fcl.clearance_bounds(path) is None
    with pytest.raises(ValueError, match="no certified clearance"):
        path_clearance(path, fcl)
