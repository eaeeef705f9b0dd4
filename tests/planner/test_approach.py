"""The approach strategy (issue 23): traced entries along the tool axis, shortened when
blocked, a fallback when none is free, and the CLI's checks of --approach."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tentacle import env, ik, planner
from tentacle.core.frames import pose_base_from_world
from tentacle.core.motion import densify, motion_fractions
from tentacle.planner import PlanSettings, PlanStatus, plan
from tentacle.planner import approach as ap
from tentacle.planner.errors import PlannerInputError
from tests.planner.fakes import BoxChecker, FakeScene, FakeTarget

ARM = ik.Arm()
LIMITS = np.array(ARM.limits)
#: The dense FK check of the tests: finer than the trace's own line check.
CHECK_RES_RAD = 2e-4


def _assert_on_line(Q, position, direction, length_m=None):
    """FK of the dense path ``Q``: tip within 0.5 mm of the line, direction within 0.5 deg
    of d, and (with ``length_m``) from ``length_m`` out to the target."""
    D = densify(Q, CHECK_RES_RAD)
    dist, ang = ap.line_errors(ARM, D, np.asarray(position), np.asarray(direction))
    assert dist.max() <= 0.5e-3, f"tip {dist.max() * 1e3:.3f} mm off the line"
    assert np.degrees(ang.max()) <= 0.5, f"direction {np.degrees(ang.max()):.3f} deg off d"
    p, _ = ARM.fk(Q)
    t = (position - p) @ direction  # distance back along the line
    assert abs(t[-1]) <= 1e-6
    if length_m is not None:
        assert t[0] == pytest.approx(length_m, abs=1e-6)
        assert np.all(np.diff(t) < 0)  # straight in, never backing out


class TipWall(BoxChecker):
    """A cylinder around the target's line, from ``wall_m`` behind the target outwards, that
    the tool tip may not enter (an obstacle in the approach's way); joint limits as usual."""

    model = "tip-wall"

    def __init__(self, arm, position, direction, wall_m: float, radius_m: float = 0.004):
        super().__init__(arm)
        self.arm, self.p, self.d = arm, np.asarray(position, float), np.asarray(direction, float)
        self.wall_m, self.radius_m = wall_m, radius_m

    def is_valid_many(self, Q):
        ok = super().is_valid_many(Q)
        P, _ = self.arm.fk(np.atleast_2d(np.asarray(Q, float)))
        v = self.p - P
        t = v @ self.d
        off = np.linalg.norm(v - t[:, None] * self.d[None, :], axis=1)
        return ok & ~((t > self.wall_m) & (off < self.radius_m))


def _pose(q):
    p, d = ARM.fk(np.asarray(q, float))
    return p, d


Q_REACH = np.array([0.5, -0.4, 0.3, 0.6, -0.5, 0.4])


# ---------------------------------------------------------------------------------------
# Geometry of the traces
# ---------------------------------------------------------------------------------------

q_strategy = st.lists(st.floats(-0.8, 0.8), min_size=6, max_size=6).map(lambda v: np.array(v) * LIMITS)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(q=q_strategy, length=st.sampled_from([0.01, 0.03, 0.06]))
def test_every_offered_approach_runs_straight_along_the_tool_axis(q, length):
    p, d = _pose(q)
    ikr = ik.solve(ARM, p, d, degrade_to=5)
    found, attempts = ap.find_approaches(ikr, ARM, BoxChecker(ARM), length, 0.005, 0.01)
    assert len(attempts) >= len(ikr.ranges)
    for tr in found.traces:
        _assert_on_line(tr.path, p, d, found.length_m)
        assert found.length_m in ap.lengths_to_try(length, 0.005)
        # it keeps the branch of the range it started from, all the way out
        r = ikr.ranges[tr.range_index]
        # (an elbow at exactly 0 belongs to both of its branches)
        for q_k in tr.path:
            for joint, sign in ((1, r.base_elbow), (4, r.tip_elbow)):
                assert q_k[joint] * sign >= -1e-9
        # atol 1e-7: at a straight elbow the batched and the single IK differ by ~5e-8 rad
        # (an arccos at 1: tests/ik/test_solve.py FOLD_TOL); elsewhere they agree to 1e-12
        assert np.allclose(tr.path[-1], r.at(r.s_min + tr.seed_fraction * (r.s_max - r.s_min)),
                           atol=1e-7, rtol=0)
    for a in attempts:  # an attempt is offered iff it is free over the whole length
        offered = ap.reason_of(a, found.length_m) is None
        assert offered == (a.reason is None and a.extent_m >= found.length_m - 1e-12 > 0)


def _configs_reference(p, d, t, branch, s0):
    """The slow definition of a trace's configuration at distance t: the IK of the pose
    ``p - t d``, among its ranges of the trace's branch the one nearest joint 4 held still
    (``s0 + l3_sign t |d_xy|``, clipped into the range), evaluated there by the range."""
    ikr = ik.solve(ARM, p - t * d, d, degrade_to=5)
    s = s0 + branch[0] * t * math.hypot(d[0], d[1])
    best = None
    for r in ikr.ranges:
        if r.branch != tuple(int(b) for b in branch):
            continue
        c = min(max(s, r.s_min), r.s_max)
        if best is None or abs(c - s) < best[0]:
            best = (abs(c - s), r, c)
    return np.full(6, np.nan) if best is None else best[1].at_many([best[2]])[0]


@settings(max_examples=20, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(q=q_strategy)
def test_batched_trace_configurations_match_the_per_pose_reference(q):
    p, d = _pose(q)
    ikr = ik.solve(ARM, p, d, degrade_to=5)
    if not ikr.ranges:
        return
    branches = np.array([r.branch for r in ikr.ranges] * 2, dtype=float)
    s0 = np.array([r.s_min for r in ikr.ranges] + [r.s_max for r in ikr.ranges])
    T = np.array([0.0, 0.004, 0.0125, 0.03, 0.07])
    got = ap._Line(ARM, p, d).configs_many(T, branches, s0)
    for i in range(len(s0)):
        for j, t in enumerate(T):
            want = _configs_reference(p, d, float(t), branches[i], float(s0[i]))
            assert np.array_equal(np.isnan(got[i, j]), np.isnan(want))
            # (ik.solve and the batched ik.solve_many agree to ~1e-8 rad at a stretched arm)
            assert np.allclose(got[i, j][~np.isnan(want)], want[~np.isnan(want)], atol=1e-6, rtol=0)


def test_a_coarse_grid_is_refined_until_the_tip_stays_on_the_line(monkeypatch):
    p, d = _pose(Q_REACH)
    ikr = ik.solve(ARM, p, d)
    monkeypatch.setattr(ap, "COARSE_STEP_M", 0.06)  # one segment: the line check must refine it
    found, attempts = ap.find_approaches(ikr, ARM, BoxChecker(ARM), 0.06, 0.06, 0.01)
    assert found.status == ap.FULL and found.traces
    for tr in found.traces:
        assert len(tr.path) > 3  # states were inserted
        _assert_on_line(tr.path, p, d, 0.06)


def test_without_ranges_there_is_no_approach():
    far = np.array([1.0, 0.0, 0.0])  # out of reach: level 2, no IK range
    ikr = ik.solve(ARM, far, np.array([1.0, 0.0, 0.0]))
    assert ikr.level == 2 and not ikr.ranges
    found, attempts = ap.find_approaches(ikr, ARM, BoxChecker(ARM), 0.03, 0.005, 0.01)
    assert found.status == ap.NO_APPROACH and attempts == [] and found.fallback == "all-ranges"


def test_lengths_halve_down_to_the_minimum():
    assert ap.lengths_to_try(0.03, 0.005) == pytest.approx((0.03, 0.015, 0.0075, 0.005))
    assert ap.lengths_to_try(0.02, 0.005) == pytest.approx((0.02, 0.01, 0.005))
    assert ap.lengths_to_try(0.005, 0.005) == (0.005,)


# ---------------------------------------------------------------------------------------
# Blocked approaches: shorter, or none (fallback)
# ---------------------------------------------------------------------------------------


def _plan_with_wall(wall_m, seed=0):
    p, d = _pose(Q_REACH)
    scene = FakeScene(targets=(FakeTarget("t", tuple(p), tuple(d)),))
    checker = TipWall(ARM, p, d, wall_m)
    return plan(scene, "t", strategy="approach", time_limit_s=2.0, rng=np.random.default_rng(seed),
                arm=ARM, checker=checker, settings=PlanSettings(simplify_time_s=0.02)), checker, p, d


def _assert_path_valid(r, checker):
    assert r.solved, r.reason
    assert np.all(checker.is_valid_many(densify(r.path, 0.005)))


def test_a_free_approach_is_full_and_ends_the_path():
    r, checker, p, d = _plan_with_wall(1.0)
    _assert_path_valid(r, checker)
    a = r.approach
    assert a.status == ap.FULL and a.reason == "" and a.fallback is None
    assert a.length_m == pytest.approx(0.03)
    _assert_on_line(r.path[a.start_index:], p, d, 0.03)
    # the stand-off is where OMPL's path ended: one of the offered goal states
    offered = [c.q for c in r.candidates if c.offered]
    assert min(np.max(np.abs(np.array(offered) - r.path[a.start_index]), axis=1)) < 1e-9


def test_a_blocked_approach_is_shortened_by_halving():
    r, checker, p, d = _plan_with_wall(0.012)  # 30 and 15 mm blocked, 7.5 mm free
    _assert_path_valid(r, checker)
    a = r.approach
    assert a.status == ap.SHORTENED and a.length_m == pytest.approx(0.0075)
    assert "0.0075" in a.reason
    _assert_on_line(r.path[a.start_index:], p, d, 0.0075)
    assert all(c.reason and "blocked" in c.reason for c in r.candidates if not c.offered)


def test_no_free_approach_falls_back_to_all_ranges():
    r, checker, p, d = _plan_with_wall(0.002)  # even 5 mm is blocked
    _assert_path_valid(r, checker)  # the fallback goals still reach the target
    a = r.approach
    assert a.status == ap.NO_APPROACH and a.fallback == "all-ranges"
    assert a.length_m == 0.0 and a.start_index is None and "fall back" in a.reason
    assert r.strategy == "approach"
    assert any(c.source == "range" for c in r.candidates)
    keys = planner.plan_to_dict(r)
    assert keys["approach_status"] == "no_approach" and keys["approach_start_index"] is None


def test_a_target_configuration_in_collision_is_a_reason_not_an_error():
    p, d = _pose(Q_REACH)
    ikr = ik.solve(ARM, p, d)
    box = [(ikr.solutions[0] - 0.02, ikr.solutions[0] + 0.02)]
    found, attempts = ap.find_approaches(ikr, ARM, BoxChecker(ARM, box), 0.03, 0.005, 0.01)
    assert any(a.reason == "target configuration in collision" for a in attempts)
    assert found.traces  # the other ranges still give approaches


# ---------------------------------------------------------------------------------------
# Scene families: cavity and shelf
# ---------------------------------------------------------------------------------------


@pytest.mark.parametrize("family,seed", [("cavity", 0), ("shelf", 0)])
def test_family_target_solves_with_an_approach(family, seed):
    scene = env.generate(family, seed, arm=ARM)
    checker = env.CollisionChecker(scene, ARM)
    target = scene.targets[0]
    r = plan(scene, target.name, strategy="approach", time_limit_s=10.0,
             rng=np.random.default_rng(seed), arm=ARM, checker=checker)
    assert r.solved, r.reason
    a = r.approach
    assert a.status in (ap.FULL, ap.SHORTENED) and a.start_index is not None
    p, d = pose_base_from_world(scene.T_world_base, target.position, target.direction)
    _assert_on_line(r.path[a.start_index:], p, d, a.length_m)
    assert env.path_is_free(r.path, checker, 0.005)
    reference = env.CollisionChecker(scene, ARM, backend="fcl")  # independent narrow phase
    assert np.all(reference.is_valid_many(densify(r.path[a.start_index:], 0.002)))


# ---------------------------------------------------------------------------------------
# Settings, plan.json and the CLI
# ---------------------------------------------------------------------------------------


@pytest.mark.parametrize("kw", [dict(approach_m=0), dict(approach_m=-0.01), dict(approach_m=math.nan),
                                dict(approach_m=0.3), dict(approach_min_m=0.0),
                                dict(approach_m=0.01, approach_min_m=0.02), dict(approach_m=True)])
def test_settings_refuse_bad_approach_lengths(kw):
    with pytest.raises(PlannerInputError, match="approach"):
        PlanSettings(**kw)


def test_plan_json_marks_the_approach(tmp_path):
    r, _, _, _ = _plan_with_wall(1.0)
    f = planner.write_plan(r, tmp_path / "plan.json")
    data = json.loads(f.read_text())
    assert data["approach_start_index"] == r.approach.start_index
    assert data["approach_m"] == pytest.approx(0.03) and data["approach_status"] == "full"
    back = planner.read_plan(f)
    assert back.approach_start_index == r.approach.start_index
    other = plan(FakeScene(targets=(FakeTarget("t", *map(tuple, _pose(Q_REACH))),)), "t",
                 time_limit_s=1.0, rng=np.random.default_rng(0), arm=ARM, checker=BoxChecker(ARM))
    assert not any(k.startswith("approach") for k in planner.plan_to_dict(other))


SCENE = str(Path(__file__).resolve().parents[2] / "examples" / "scenes" / "shelf-01.yaml")


@pytest.mark.parametrize("argv,words", [
    (["--strategy", "approach", "--approach", "0"], "argument --approach"),
    (["--strategy", "approach", "--approach", "-0.01"], "argument --approach"),
    (["--strategy", "approach", "--approach", "nan"], "argument --approach"),
    (["--strategy", "approach", "--approach", "0.25"], "argument --approach"),
    (["--approach", "0.02"], "--approach is for --strategy approach"),
    (["--strategy", "nearest", "--approach", "0.02"], "--approach is for --strategy approach"),
])
def test_cli_refuses_bad_approach(tmp_path, monkeypatch, capsys, argv, words):
    from tentacle.cli import main

    monkeypatch.chdir(tmp_path)
    rc = main(["plan", SCENE, "--target", "cell01-back", *argv])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 1 and len(err) == 1 and words in err[0], err
    assert list(tmp_path.iterdir()) == []


# ---------------------------------------------------------------------------------------
# Tours: approach into each target, retreat out of it
# ---------------------------------------------------------------------------------------


def test_a_tour_enters_and_leaves_every_target_along_its_axis():
    scene = env.Scene.load(Path(__file__).resolve().parents[2] / "examples" / "scenes" / "cavity-01.yaml")
    checker = env.CollisionChecker(scene, ARM)
    tour = planner.plan_tour(scene, strategy="approach", time_limit_s=2.0,
                             rng=np.random.default_rng(1), arm=ARM, checker=checker)
    assert tour.complete and len(tour.legs) == len(scene.targets)
    traces = {}
    for i, leg in enumerate(tour.legs):
        p, d = scene.target_in_base(leg.target)
        found, _ = ap.find_approaches(ik.solve(ARM, p, d), ARM, checker, 0.03, 0.005,
                                      PlanSettings().dense_resolution_rad)
        # the leg ends with one of the target's traced approaches ...
        ends = [tr for tr in found.traces if len(leg.path) >= len(tr.path)
                and np.allclose(leg.path[-len(tr.path):], tr.path, atol=1e-12)]
        assert ends, leg.target
        _assert_on_line(ends[0].path, p, d, found.length_m)
        traces[i] = ends[0]
        # ... and the next begins with its reverse: the retreat back out along the line
        if i > 0:
            back = traces[i - 1].path[::-1]
            assert np.allclose(leg.path[:len(back)], back, atol=1e-12)
    assert env.path_is_free(tour.path, checker, 0.005)
    # the cost model counts every approach and retreat
    model = tour.time_model
    for i, leg in enumerate(tour.legs):
        moves = ap.move_time_s(traces[i], model) + (ap.move_time_s(traces[i - 1], model) if i else 0.0)
        assert leg.duration_s >= moves > 0


def test_other_seeds_are_traced_only_when_no_middle_goes_the_full_length():
    p, d = _pose(Q_REACH)
    ikr = ik.solve(ARM, p, d)
    wide = [i for i, r in enumerate(ikr.ranges) if r.s_max > r.s_min]
    assert wide  # the test needs a range with more than one point
    found, attempts = ap.find_approaches(ikr, ARM, BoxChecker(ARM), 0.03, 0.005, 0.01)
    assert found.status == ap.FULL and {a.seed_fraction for a in attempts} == {0.5}
    assert len(attempts) == len(ikr.ranges)
    blocked = TipWall(ARM, p, d, wall_m=0.012)  # no trace goes past 12 mm: shortened
    found, attempts = ap.find_approaches(ikr, ARM, blocked, 0.03, 0.005, 0.01)
    assert found.status == ap.SHORTENED
    assert len(attempts) == len(ikr.ranges) + 2 * len(wide)
    keys = [(a.range_index, ap.SEED_FRACTIONS.index(a.seed_fraction)) for a in attempts]
    assert keys == sorted(keys)  # each range's seeds together, the middle first
