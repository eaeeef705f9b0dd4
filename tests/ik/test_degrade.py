"""Graceful degradation (paper III-D): each level against its definition."""

from __future__ import annotations

import math

import numpy as np
import pytest

import ik
from ik.degrade import direction_from, yaw_pitch
from tests.helpers import assert_pose_close

ARM = ik.Arm()


def reachable(p, d):
    return ik.solve(ARM, p, d, degrade_to=5).level == 5


def _poses_by_level():
    rng = np.random.default_rng(11)
    found = {4: [], 3: [], 2: []}
    while min(len(v) for v in found.values()) < 3:
        p = rng.uniform(-0.25, 0.25, 3)
        d = rng.normal(size=3)
        d /= np.linalg.norm(d)
        res = ik.solve(ARM, p, d)
        if res.level in found and len(found[res.level]) < 3:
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


@pytest.mark.parametrize("i", range(3))
def test_level4_keeps_yaw_or_pitch_and_changes_the_other_least(i):
    p, d, res = POSES[4][i]
    assert res.position_error == 0.0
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


@pytest.mark.parametrize("i", range(3))
def test_level3_reaches_the_position_with_the_nearest_direction(i):
    p, d, res = POSES[3][i]
    assert res.position_error == 0.0
    assert_pose_close(ARM, res.solutions, p, res.direction)
    yaw, pitch = yaw_pitch(p, d)
    # neither yaw nor pitch alone can be kept (else it would be level 4)
    step = math.radians(0.5)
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


@pytest.mark.parametrize("i", range(3))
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
