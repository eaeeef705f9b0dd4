"""Graceful degradation (paper III-D): each level against its definition and against dense
brute-force references, for the exact-events search (default) and the old scan."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, event, example, given, settings
from hypothesis import strategies as st

from tentacle import ik
from tentacle.core.frames import angle_between
from tentacle.ik.degrade import direction_from, yaw_pitch
from tests.helpers import assert_pose_close

ARM = ik.Arm()
N_PER_LEVEL = 8


def reachable(p, d):
    return ik.solve(ARM, p, d, degrade_to=5).level == 5


def _poses_by_level():
    rng = np.random.default_rng(11)
    found = {4: [], 3: [], 2: []}
    while min(len(v) for v in found.values()) < N_PER_LEVEL:
        p = rng.uniform(-0.25, 0.25, 3)
        d = rng.normal(size=3)
        d /= np.linalg.norm(d)
        res = ik.solve(ARM, p, d)
        if res.level in found and len(found[res.level]) < N_PER_LEVEL:
            found[res.level].append((p, d, res))
    return found


POSES = _poses_by_level()


def _smallest_change(p, yaw, pitch, keep, step):
    """Dense reference: smallest change of the free angle that makes the pose reachable."""
    span = math.pi / 2 if keep == "yaw" else math.pi
    for k in range(1, int(span / step) + 2):
        for sgn in (1, -1):
            ch = min(k * step, span)
            if keep == "yaw":
                pt = pitch + sgn * ch
                if abs(pt) > math.pi / 2:
                    continue
                d = direction_from(yaw, pt)
            else:
                d = direction_from(yaw + sgn * ch, pitch)
            if reachable(p, d):
                return ch
    return math.inf


@pytest.mark.parametrize("i", range(N_PER_LEVEL))
def test_level4_keeps_yaw_or_pitch_and_changes_the_other_least(i):
    p, d, res = POSES[4][i]
    assert res.position_error <= 1e-12  # (p / scale * scale rounds)
    assert reachable(p, res.direction)
    assert_pose_close(ARM, res.solutions, p, res.direction)
    yaw, pitch = yaw_pitch(p, d)
    ya, pa = yaw_pitch(p, res.direction)
    kept_yaw = abs(math.remainder(ya - yaw, 2 * math.pi)) < 1e-9
    kept_pitch = abs(pa - pitch) < 1e-9
    assert kept_yaw or kept_pitch
    change = abs(pa - pitch) if kept_yaw else abs(math.remainder(ya - yaw, 2 * math.pi))
    step = math.radians(0.1)
    best = min(_smallest_change(p, yaw, pitch, "yaw", step),
               _smallest_change(p, yaw, pitch, "pitch", step))
    # the reference is a 0.1-degree scan: it can only overshoot the true boundary
    assert change <= best + 1e-9
    assert change >= best - step - 1e-9


@pytest.mark.parametrize("i", range(N_PER_LEVEL))
def test_level3_reaches_the_position_with_the_nearest_direction(i):
    p, d, res = POSES[3][i]
    assert res.position_error <= 1e-12  # (p / scale * scale rounds)
    assert_pose_close(ARM, res.solutions, p, res.direction)
    yaw, pitch = yaw_pitch(p, d)
    # neither yaw nor pitch alone can be kept (else it would be level 4)
    step = math.radians(0.1)
    assert _smallest_change(p, yaw, pitch, "yaw", step) == math.inf
    assert _smallest_change(p, yaw, pitch, "pitch", step) == math.inf
    # reference optimum: a dense Fibonacci sphere, each reachable point slid toward d
    n = 20000
    k = np.arange(n) + 0.5
    phi = np.arccos(1 - 2 * k / n)
    th = np.pi * (1 + 5**0.5) * k
    sphere = np.stack([np.cos(th) * np.sin(phi), np.sin(th) * np.sin(phi), np.cos(phi)], 1)
    order = np.argsort(-(sphere @ d))
    best = math.inf
    hits = 0
    for j in order:
        c = sphere[j]
        if not reachable(p, c):
            continue
        lo, hi = 0.0, 1.0  # bisect along the great circle from c toward d
        for _ in range(30):
            mid = 0.5 * (lo + hi)
            v = (1 - mid) * c + mid * d
            v /= np.linalg.norm(v)
            lo, hi = (mid, hi) if reachable(p, v) else (lo, mid)
        v = (1 - lo) * c + lo * d
        v /= np.linalg.norm(v)
        best = min(best, math.acos(min(1.0, v @ d)))
        hits += 1
        if hits >= 40:
            break
    assert res.direction_error <= best + math.radians(0.5)


@pytest.mark.parametrize("i", range(N_PER_LEVEL))
def test_level2_points_at_the_target(i):
    p, d, res = POSES[2][i]
    q = res.solutions[0]
    assert q[1] == q[2] == q[4] == q[5] == 0.0
    assert np.all(np.abs(q) <= np.array(ARM.limits))
    assert res.ranges == ()
    # brute force over (q1, q4) within limits
    m1, m4 = ARM.limits[0], ARM.limits[3]
    g1 = np.linspace(-m1, m1, 1201)
    g4 = np.linspace(-m4, m4, 1201)
    Q = np.zeros((g1.size * g4.size, 6))
    Q[:, 0] = np.repeat(g1, g4.size)
    Q[:, 3] = np.tile(g4, g1.size)
    P, _ = ARM.fk(Q)
    brute = np.min(np.linalg.norm(P - p, axis=1))
    assert res.position_error <= brute + 1e-12
    assert res.position_error == pytest.approx(np.linalg.norm(ARM.fk(q)[0] - p))


def test_out_of_reach_far_away_is_level2_pointing_toward_it():
    p = np.array([1.0, 0.2, 0.1])
    res = ik.solve(ARM, p, [1.0, 0.0, 0.0])
    assert res.level == 2
    tip = res.position
    # the arm points at the target: the tip lies on the way to it
    assert np.linalg.norm(tip - p) < np.linalg.norm(p) - 0.25


def test_degrade_to_limits_the_levels():
    p, d, _ = POSES[3][0]
    res = ik.solve(ARM, p, d, degrade_to=4)
    assert res.level == 0 and res.solutions.shape == (0, 6)
    assert ik.solve(ARM, p, d, degrade_to=3).level == 3


# -- poses whose reachable interval is narrower than 0.5 degree ------------------------------
# The arm straight at azimuth AZ, pulled back by 0.1 um: only directions within about 0.1
# degree of straight reach that position, so every reachable interval of yaw or pitch is
# far narrower than the old 0.5-degree scan step.

NARROW_PULLBACK_M = 1e-7


def _narrow_position(az):
    return (ARM.reach_m - NARROW_PULLBACK_M) * np.array([math.cos(az), math.sin(az), 0.0])


def _reachable_interval(p, angles, direction_of):
    ok = np.array([reachable(p, direction_of(a)) for a in angles])
    assert ok.any() and not ok[0] and not ok[-1]
    return angles[ok].min(), angles[ok].max()


@pytest.mark.parametrize("az", [0.0, 0.4])
def test_level4_finds_a_pitch_interval_narrower_than_the_scan_step(az):
    p = _narrow_position(az)
    fine = np.radians(np.arange(-1.0, 1.0, 0.001))
    lo, hi = _reachable_interval(p, fine, lambda x: direction_from(az, x))
    assert hi - lo < math.radians(0.5)
    pitch0 = math.radians(30.25)  # 0.5-degree steps from here straddle the interval
    d = direction_from(az, pitch0)
    res = ik.solve(ARM, p, d)
    assert res.level == 4
    assert_pose_close(ARM, res.solutions, p, res.direction)
    ya, pa = yaw_pitch(p, res.direction)
    assert abs(math.remainder(ya - az, 2 * math.pi)) < 1e-9
    # dense reference over the whole pitch range (0.01 degree), then the fine edge
    step = math.radians(0.01)
    assert _smallest_change(p, az, pitch0, "yaw", step) == pytest.approx(pitch0 - pa, abs=step)
    assert pa == pytest.approx(hi, abs=math.radians(0.001))
    assert ik.solve(ARM, p, d, degrade_method="scan").level < 4  # the old scan misses it


@pytest.mark.parametrize("az", [0.0, 0.4])
def test_level4_finds_a_yaw_interval_narrower_than_the_scan_step(az):
    p = _narrow_position(az)
    fine = np.radians(np.arange(-1.0, 1.0, 0.001))
    lo, hi = _reachable_interval(p, fine, lambda y: direction_from(az + y, 0.0))
    assert hi - lo < math.radians(0.5)
    yaw0 = az + math.radians(40.25)
    res = ik.solve(ARM, p, direction_from(yaw0, 0.0))
    assert res.level == 4
    assert_pose_close(ARM, res.solutions, p, res.direction)
    ya, pa = yaw_pitch(p, res.direction)
    assert abs(pa) < 1e-9
    assert math.remainder(ya - az, 2 * math.pi) == pytest.approx(hi, abs=math.radians(0.001))


def test_level3_finds_a_reachable_cap_narrower_than_the_scan_step():
    az = 0.4
    p = _narrow_position(az)
    d = direction_from(az + math.radians(40.25), math.radians(30.25))
    res = ik.solve(ARM, p, d)
    assert res.level == 3
    assert_pose_close(ARM, res.solutions, p, res.direction)
    # brute force over the small cap of reachable directions (0.005-degree grid)
    grid = np.radians(np.arange(-0.2, 0.2, 0.005))
    best = math.inf
    for dy in grid:
        for dp in grid:
            c = direction_from(az + dy, dp)
            if reachable(p, c):
                best = min(best, math.acos(min(1.0, float(c @ d))))
    assert best < math.inf
    assert res.direction_error <= best + math.radians(0.5)
    assert ik.solve(ARM, p, d, degrade_method="scan").level == 2  # the old grid misses it


# -- both methods, warm starts, properties ------------------------------------------------------

@pytest.mark.parametrize("level, slack", [(4, 1e-5), (3, math.radians(0.01))])
def test_events_are_never_worse_than_the_scan(level, slack):
    """Both refine J4's place or the boundary numerically, so they agree to a small slack
    (the events search samples and refines s; the scan bisects, or pattern-searches to
    0.05 degree at level 3)."""
    for p, d, res in POSES[level]:
        old = ik.solve(ARM, p, d, degrade_method="scan")
        assert old.level == level
        assert res.direction_error <= old.direction_error + slack


def test_warm_start_gives_the_same_level3_answer():
    for p, d, res in POSES[3]:
        near = p + np.array([1e-4, -1e-4, 5e-5])
        cold = ik.solve(ARM, near, d)
        warm = ik.solve(ARM, near, d, warm_start=res)
        assert warm.level == cold.level == 3
        assert warm.direction_error <= cold.direction_error + math.radians(0.5)
        assert_pose_close(ARM, warm.solutions, near, warm.direction)


def test_unknown_method_is_refused():
    with pytest.raises(ValueError, match="degrade_method"):
        ik.solve(ARM, [0.5, 0.5, 0.5], [1.0, 0.0, 0.0], degrade_method="grid")


unit = st.lists(st.floats(-1.0, 1.0), min_size=3, max_size=3).map(np.array).filter(
    lambda v: np.linalg.norm(v) > 0.1).map(lambda v: v / np.linalg.norm(v))


# Degraded (level 4 and 3) poses are most common from a half to 0.85 of the arm's reach:
# nearer the base most poses are reachable (level 5), farther most are only pointed at
# (level 2), and this test has nothing to check at either (test_level2_* covers level 2).
#: Within this of +-90 degrees of pitch the yaw is not defined (hypothesis found a request
#: 1.6e-10 rad off vertical whose yaw "changed" by 90 degrees to the same direction).
POLE_RAD = 1e-6

degradable = st.tuples(unit, st.floats(0.5 * ARM.reach_m, 0.85 * ARM.reach_m)).map(
    lambda ur: ur[0] * ur[1])


@settings(max_examples=30, deadline=None)
@given(p=degradable, d=unit, seed=st.integers(0, 2**31))
# singular poses the level-5 solver misses while the directions around them are reachable
@example(p=np.array([0.09375, 0.0, 0.0]), d=np.array([0.0, 1.0, 0.0]), seed=0)
@example(p=np.array([0.0625, 0.0, 0.0]), d=np.array([1.0, 0.0, 0.0]), seed=0)
@example(p=np.array([0.0625, 0.0, 0.001]), d=np.array([1.0, 0.0, 0.0]), seed=0)
# a request 1.6e-10 rad off vertical: its pitch rounds to 90 degrees, where the yaw is undefined
@example(p=np.array([0.0, 0.1875, 0.0]), d=np.array([1.64261079e-10, 0.0, 1.0]), seed=0)
# 3.9e-9 rad off the downward pole: acos(c . d) rounds to 0 for directions that close
# a pose whose kept-yaw event search found nothing although a pitch change of 0.019 reaches
@example(p=np.array([0.13851789991715402, 0.05540716004520248, 0.01558325998355882]),
         d=np.array([0.9222859513965601, 0.3689143821841506, 0.11528574271881412]), seed=0)
@example(p=np.array([0.11048543, 0.0, -0.11048543]), d=np.array([0.0, 3.93972732e-09, -1.0]), seed=0)
def test_degraded_answers_beat_every_sampled_reachable_direction(p, d, seed):
    """Whatever the level, the answer is reached exactly, and no reachable direction
    sampled at random is nearer the request than the optimum (0.5 degree slack at level 3,
    the pitch or yaw change at level 4)."""
    res = ik.solve(ARM, p, d)
    event(f"level {res.level}")
    assume(res.level in (4, 3))  # a reachable pose, or one pointed at, is not degraded
    assert res.position_error <= 1e-12  # (p / scale * scale rounds)
    assert_pose_close(ARM, res.solutions, p, res.direction)
    rng = np.random.default_rng(seed)
    yaw, pitch = yaw_pitch(p, d)
    if res.level == 3:
        samples = rng.normal(size=(300, 3))
        for c in samples / np.linalg.norm(samples, axis=1)[:, None]:
            if reachable(p, c):
                assert res.direction_error <= math.acos(min(1.0, float(c @ d))) + math.radians(0.5)
        return
    if abs(abs(pitch) - math.pi / 2) < POLE_RAD:
        # at the pole the yaw is undefined (every yaw is the same direction): no reachable
        # direction sampled near the request is nearer it than the answer
        for x in rng.uniform(-POLE_RAD, POLE_RAD, (300, 2)):
            c = direction_from(yaw + x[0] / POLE_RAD, pitch - abs(x[1]) * math.copysign(1.0, pitch))
            if reachable(p, c):
                # (atan2, not acos: the request may be nanoradians off the pole, below what
                # acos of a dot product resolves; 1e-8 rad: the IK answers at the pole
                # itself, within a few nanoradians of such a request, and the reachability
                # of a direction that close is decided at the same rounding)
                assert res.direction_error <= angle_between(c, d) + 1e-8
        return
    # level 4: no sampled direction keeping the yaw or the pitch changes the other less
    ya, pa = yaw_pitch(p, res.direction)
    kept_yaw = abs(math.remainder(ya - yaw, 2 * math.pi)) < 1e-9
    change = abs(pa - pitch) if kept_yaw else abs(math.remainder(ya - yaw, 2 * math.pi))
    for x in rng.uniform(-math.pi / 2, math.pi / 2, 150):
        if reachable(p, direction_from(yaw, x)):
            assert abs(x - pitch) >= change - 1e-9
    for x in rng.uniform(-math.pi, math.pi, 150):
        if reachable(p, direction_from(yaw + x, pitch)):
            assert abs(x) >= change - 1e-9
