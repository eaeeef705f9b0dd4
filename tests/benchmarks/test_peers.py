"""benchmarks.peers: the peer's robot model equals the checker's, problems, verification, tables."""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from tentacle import env
from tentacle import ik
from tentacle import planner
from tentacle.benchmarks import peers
from tentacle.benchmarks.peers_model import (
    TOOL_LINK,
    URDF_LINKS,
    adjacent_pairs,
    srdf_adjacent,
    tool_pose,
    urdf_with_capsules,
)
from tentacle.env.links import SELF_PAIRS, capsule_geometry, link_transforms

# Unequal lengths and radii so that a swapped link or radius shows.
ARM = ik.Arm(lengths=(0.04, 0.06, 0.045, 0.05, 0.07, 0.04, 0.03))
RADII = (0.006, 0.007, 0.008, 0.009, 0.0085, 0.0075, 0.0065)


def _endpoints(arm, links, q):
    """(7, 2, 3): each checker capsule's segment ends in the base frame (the reference)."""
    T = link_transforms(arm, q)
    out = np.zeros((7, 2, 3))
    for k in range(7):
        for e in range(2):
            out[k, e] = T[k, :3, 3] + T[k, :3, 0] * links.segments[k, e]
    return out


@pytest.fixture(scope="module")
def urdf_path(tmp_path_factory):
    path = tmp_path_factory.mktemp("peers") / "arm.urdf"
    path.write_text(urdf_with_capsules(ARM, capsule_geometry(ARM, RADII)))
    return path


@pytest.fixture(scope="module")
def robot(urdf_path):
    yourdfpy = pytest.importorskip("yourdfpy")
    return yourdfpy.URDF.load(str(urdf_path)), capsule_geometry(ARM, RADII)


def test_urdf_collisions_are_the_checkers_capsules(robot):
    urdf, links = robot
    rng = np.random.default_rng(11)
    for _ in range(25):
        q = rng.uniform(-1, 1, 6) * ARM.limits_array
        urdf.update_cfg({f"joint{i + 1}": q[i] for i in range(6)})
        ends = _endpoints(ARM, links, q)
        for k, name in enumerate(URDF_LINKS):
            T_link = urdf.get_transform(name, "base_link")
            cols = urdf.link_map[name].collisions
            cyl = [c for c in cols if c.geometry.cylinder is not None]
            sph = [c for c in cols if c.geometry.sphere is not None]
            assert len(cyl) == 1 and len(sph) == 2 and len(cols) == 3
            c = cyl[0]
            T = T_link @ c.origin
            half = 0.5 * c.geometry.cylinder.length * T[:3, 2]  # cylinders lie along local z
            got = sorted([T[:3, 3] - half, T[:3, 3] + half], key=lambda p: tuple(p))
            want = sorted(ends[k], key=lambda p: tuple(p))
            np.testing.assert_allclose(got, want, atol=1e-9)
            assert c.geometry.cylinder.radius == pytest.approx(links.radii[k], abs=1e-15)
            centres = sorted([(T_link @ s.origin)[:3, 3] for s in sph], key=lambda p: tuple(p))
            np.testing.assert_allclose(centres, want, atol=1e-9)
            for s in sph:
                assert s.geometry.sphere.radius == pytest.approx(links.radii[k], abs=1e-15)


def test_urdf_radii_are_a_real_checkers(tmp_path):
    yourdfpy = pytest.importorskip("yourdfpy")
    checker = env.CollisionChecker(env.Scene("empty"), ARM)
    path = tmp_path / "arm.urdf"
    path.write_text(urdf_with_capsules(ARM, checker.links))
    urdf = yourdfpy.URDF.load(str(path))
    for k, name in enumerate(URDF_LINKS):
        for c in urdf.link_map[name].collisions:
            g = c.geometry.cylinder or c.geometry.sphere
            assert g.radius == pytest.approx(checker.links.radii[k], abs=1e-15)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(-1.0, 1.0), min_size=6, max_size=6))
@example([0.0, 0.0, 0.0, 0.0, 0.0, 1e-9])  # below the reference's resolution (see below)
def test_tool_pose_is_the_urdf_tool_frame(urdf_path, u):
    # A fresh model per example: yourdfpy (trimesh's scene graph) keeps a joint's old
    # transform when the new value is within ~1e-8 of it, so a shared model would compare
    # a stale frame whenever hypothesis tries two nearby configurations.
    # yourdfpy also treats a joint angle below ~1e-8 rad as 0 (an angle of 3e-9 gives the
    # identity), so the reference is wrong by that much there: such angles are set to 0.
    urdf = pytest.importorskip("yourdfpy").URDF.load(str(urdf_path))
    q = np.array(u) * ARM.limits_array
    q[np.abs(q) < 1e-7] = 0.0
    urdf.update_cfg({f"joint{i + 1}": q[i] for i in range(6)})
    T = tool_pose(ARM, q)
    np.testing.assert_allclose(T, urdf.get_transform(TOOL_LINK, "base_link"), atol=1e-9)
    p, d = ARM.fk(q)
    np.testing.assert_allclose(T[:3, 3], p, atol=1e-9)
    np.testing.assert_allclose(T[:3, 0], d, atol=1e-9)


def test_srdf_disables_exactly_the_adjacent_pairs():
    root = ET.fromstring(srdf_adjacent())
    got = {frozenset((e.get("link1"), e.get("link2"))) for e in root.iter("disable_collisions")}
    want = {frozenset((URDF_LINKS[k], URDF_LINKS[k + 1])) for k in range(6)}
    assert got == want
    tested = {frozenset((URDF_LINKS[i], URDF_LINKS[j])) for i, j in SELF_PAIRS}
    every = {frozenset((a, b)) for a in URDF_LINKS for b in URDF_LINKS if a != b}
    assert got | tested == every and not (got & tested)
    assert len(adjacent_pairs()) == 6


def test_urdf_writer_refuses_carved_links():
    links = capsule_geometry(ARM)
    carved = type(links)("carved", links.segments, links.radii, None)
    with pytest.raises(ValueError, match="capsule"):
        urdf_with_capsules(ARM, carved)


def test_problems_goal_pose_comes_from_a_valid_ik_solution():
    arm = ik.Arm()
    seen = 0
    for problem, checker in peers.problems(["occluded", "clutter"], [0], arm):
        seen += 1
        assert checker.is_valid(problem.q_hint)
        ep, ed = peers.goal_errors(arm, problem.q_hint, problem.p_base, problem.d_base)
        assert ep < 1e-9 and ed < 1e-9
        np.testing.assert_allclose(problem.T_base_goal[:3, 3], problem.p_base, atol=1e-9)
        np.testing.assert_allclose(problem.T_base_goal[:3, 0], problem.d_base, atol=1e-9)
        R = problem.T_base_goal[:3, :3]
        np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-12)
    assert seen == 4  # occluded-0 has one target, clutter-0 three


def test_tentacle_range_is_ompl_default_of_our_space():
    extent = math.sqrt(sum((2.0 * m) ** 2 for m in ik.Arm().limits))
    assert peers.tentacle_range_rad(ik.Arm()) == pytest.approx(0.2 * extent, rel=1e-12)


def test_verify_path_rejects_collisions_wrong_starts_and_misses():
    arm = ik.Arm()
    problem, checker = next(peers.problems(["clutter"], [0], arm))
    r = planner.plan(problem.scene, problem.target, rng=np.random.default_rng(0), arm=arm,
                     checker=checker, time_limit_s=2.0)
    assert r.solved
    assert peers.verify_path(r.path, problem, arm, checker)[:2] == (True, True)
    rng = np.random.default_rng(3)
    Q = rng.uniform(-1, 1, (400, 6)) * arm.limits_array
    bad = Q[~checker.is_valid_many(Q)][0]
    through = np.vstack([problem.start, bad, r.path[-1]])
    assert peers.verify_path(through, problem, arm, checker)[0] is False
    assert peers.verify_path(r.path[1:], problem, arm, checker)[0] is False  # not at the start
    short = r.path[:-1] if len(r.path) > 2 else r.path[:1]
    valid, reaches, ep, _ = peers.verify_path(short, problem, arm, checker)
    assert (reaches, ep > peers.PEER_GOAL_TOLERANCE) == (False, True)
    assert peers.verify_path(np.zeros((0, 6)), problem, arm, checker)[:2] == (False, False)


def _r(family, target, variant, solved, t, found=None):
    planner_name = "tentacle" if variant.startswith("all-ranges") else "mplib"
    return {"family": family, "seed": 0, "target": target, "planner": planner_name,
            "variant": variant, "solved": solved, "total_time_s": t,
            "planning_time_s": t / (2.0 if planner_name == "tentacle" else 1.0),
            "found": solved if found is None else found}


def test_summarise_counts_and_ratios_on_both_solved_only():
    rows = [_r("shelf", "a", "all-ranges", 1, 0.1), _r("shelf", "a", "tuned", 1, 0.5),
            _r("shelf", "b", "all-ranges", 1, 0.2), _r("shelf", "b", "tuned", 1, 0.4),
            _r("shelf", "c", "all-ranges", 0, 1.0), _r("shelf", "c", "tuned", 1, 0.9),
            _r("shelf", "d", "all-ranges", 1, 0.3), _r("shelf", "d", "tuned", 0, 1.0, found=1),
            _r("pipes", "a", "all-ranges", 1, 0.01), _r("pipes", "a", "tuned", 0, 1.0)]
    s = {(x["family"], x["planner"]): x for x in peers.summarise(rows)}
    ours, theirs = s[("shelf", peers.TENTACLE)], s[("shelf", "mplib/tuned")]
    assert (ours["solved"], theirs["solved"], ours["problems"]) == (3, 3, 4)
    assert theirs["both_solved"] == 2
    assert theirs["median_time_ratio"] == pytest.approx(np.median([5.0, 2.0]))
    assert theirs["median_planning_ratio"] == pytest.approx(np.median([10.0, 4.0]))
    assert ours["median_time_ratio"] == pytest.approx(1.0)
    assert theirs["median_solved_time_ms"] == pytest.approx(500.0)
    assert (theirs["rejected"], ours["rejected"]) == (1, 0)
    assert s[("pipes", "mplib/tuned")]["both_solved"] == 0
    assert math.isnan(s[("pipes", "mplib/tuned")]["median_time_ratio"])
    assert list(s)[0] == ("pipes", peers.TENTACLE)  # tentacle first in every family
    rows.append(_r("pipes", "a", "all-ranges-fcl", 1, 0.05))
    order = [p for f, p in ((x["family"], x["planner"]) for x in peers.summarise(rows))
             if f == "pipes"]
    assert order == [peers.TENTACLE, "tentacle/all-ranges-fcl", "mplib/tuned"]
    every = s[("all", "mplib/tuned")]
    assert (every["problems"], every["solved"], every["both_solved"]) == (5, 3, 2)
    assert list(s)[-1][0] == "all"


# -- with mplib (the optional ``peers`` extra) ----------------------------------------------


def test_mplib_sees_the_same_collisions_away_from_contact():
    pytest.importorskip("mplib")
    from tentacle.benchmarks.peers_mplib import MplibScene

    arm = ik.Arm()
    scene = env.generate("occluded", 0, arm=arm)
    checker = env.CollisionChecker(scene, arm)
    mscene = MplibScene(scene, arm, checker.links)
    rng = np.random.default_rng(7)
    Q = rng.uniform(-1, 1, (300, 6)) * arm.limits_array
    ours = checker.is_valid_many(Q)
    clear = np.array([checker.clearance(q) for q in Q])
    theirs = np.array([not mscene.in_collision(q) for q in Q])
    # FCL's cylinder-cylinder test in mplib reports contact up to ~3 mm early; deep
    # collisions and states clear by more than that must agree.
    sure = (clear > 0.004) | ~ours
    assert sure.sum() > 150 and ours.sum() > 50 and (~ours).sum() > 50
    np.testing.assert_array_equal(ours[sure], theirs[sure])


def test_tiny_mplib_run_rows_are_verified():
    pytest.importorskip("mplib")
    rows = list(peers.run(["clutter"], [0], 0.5, backends=("compiled", "fcl"), progress=False))
    assert len(rows) == 12 and all(set(peers.COLUMNS) <= set(r) for r in rows)
    assert {(r["planner"], r["variant"], r["backend"]) for r in rows} == {
        ("tentacle", "all-ranges", "compiled"), ("tentacle", "all-ranges-fcl", "fcl"),
        ("mplib", "shipped", ""), ("mplib", "tuned", "")}
    for r in rows:
        assert r["solved"] == (r["found"] and r["path_valid"] and r["reaches_target"])
        if r["solved"]:
            assert r["goal_position_error_m"] <= peers.PEER_GOAL_TOLERANCE
    assert sum(r["solved"] for r in rows if r["variant"] == "tuned") >= 1
    assert all(r["solved"] for r in rows if r["planner"] == "tentacle")
