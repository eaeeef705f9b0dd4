"""The exact fibres of ik.sweep against the independent numpy reference (tests/ik/reference)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tentacle import ik
from tentacle.ik import sweep
from tentacle.ik.solve import kernel_params
from tests.ik import reference as ref

ARM = ik.Arm()
LIMITS = np.array(ARM.limits)
L, M, SCALE = kernel_params(ARM)
MARGIN = 1e-7  # grid angles this close to an arc end are not compared


def fibre_point(q):
    """Position, l3 azimuth alpha, tip-plane angle phi and J4's place s (metres) of q."""
    p, d = ARM.fk(q)
    alpha = q[0] + q[1] + q[2]
    phi = q[3] + q[4] + q[5]
    u = np.array([math.cos(alpha), math.sin(alpha)])
    s = float((ARM.joint_points(q)[4, :2] - p[:2]) @ u)
    return p, alpha, phi, s


def ref_valid(p, alpha, phi, s):
    """Any elbow valid with l3 along alpha, l6 at phi in the tip plane and J4 at s."""
    d = np.array([math.cos(phi) * math.cos(alpha), math.cos(phi) * math.sin(alpha),
                  math.sin(phi)])
    sign = 1 if math.cos(phi) > 0 else -1  # l3 along the direction's horizontal part or not
    return any(ref.valid(ARM, ref.q_on_branch(ARM, p, d, sign, be, te, s), p, d)
               for be in (1, -1) for te in (1, -1))


def membership(arcs, n, x):
    """1 inside an arc, 0 outside, None within MARGIN of an end."""
    for i in range(n):
        lo, hi = arcs[i]
        if hi - lo >= 2 * math.pi - 1e-12:
            return 1
        o = (x - lo) % (2 * math.pi)
        if min(abs(o), abs(o - (hi - lo)), abs(o - 2 * math.pi)) <= MARGIN:
            return None
        if o < hi - lo:
            return 1
    return 0


q_valid = st.lists(st.floats(-0.97, 0.97), min_size=6, max_size=6).map(
    lambda v: np.array(v) * LIMITS).filter(
    # straight elbows put the reference's two-link IK exactly on its reach limit
    lambda q: abs(q[1]) > 0.01 and abs(q[4]) > 0.01 and ref.planar_collision_free(ARM, q))


def _compare_row(p, s, own, angles, fixed, which):
    arcs = np.empty((sweep.MAX_ARCS, 2))
    if which == "base":
        n = sweep.base_arcs(L, M, p[0] / SCALE, p[1] / SCALE, s / SCALE, arcs)
    else:
        n = sweep.tip_arcs(L, M, p[2] / SCALE, s / SCALE, arcs)
    # the fibre's own angle (a valid configuration) is on an arc
    assert sweep.nearest_on_arcs(arcs, n, own, 0.0)[0] <= 1e-9
    for a in angles:
        m = membership(arcs, n, a)
        if m is None or (which == "base" and abs(math.cos(fixed)) < 1e-6) \
                or (which == "tip" and abs(math.cos(a)) < 1e-6):
            continue
        want = ref_valid(p, a, fixed, s) if which == "base" else ref_valid(p, fixed, a, s)
        assert bool(m) == want, f"{which} arc membership at {a} (arcs {arcs[:n].tolist()})"


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.filter_too_much])
@given(q=q_valid, offset=st.floats(0.0, 0.01))
def test_base_arcs_are_the_valid_l3_azimuths(q, offset):
    p, alpha, phi, s = fibre_point(q)
    grid = np.linspace(-math.pi, math.pi, 361)[:-1] + offset
    _compare_row(p, s, alpha, np.concatenate([grid, alpha + np.linspace(-0.05, 0.05, 41)]),
                 phi, "base")


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.filter_too_much])
@given(q=q_valid, offset=st.floats(0.0, 0.01))
def test_tip_arcs_are_the_valid_tip_angles(q, offset):
    p, alpha, phi, s = fibre_point(q)
    grid = np.linspace(-math.pi, math.pi, 361)[:-1] + offset
    _compare_row(p, s, phi, np.concatenate([grid, phi + np.linspace(-0.05, 0.05, 41)]),
                 alpha, "tip")


def test_arcs_cover_a_narrow_valid_set():
    """J4 where the base can only just reach it: A(s) is one arc narrower than 0.5 degree,
    found exactly (its ends are events), and dense sampling agrees with the reference."""
    q = np.array([0.3, 0.0, 0.0, 0.4, 0.2, -0.3])
    p, alpha, phi, s = fibre_point(q)
    s_edge = s - 1e-6  # J3 then sits just inside the reach circle of the straight l1, l2
    arcs = np.empty((sweep.MAX_ARCS, 2))
    n = sweep.base_arcs(L, M, p[0] / SCALE, p[1] / SCALE, s_edge / SCALE, arcs)
    widths = [hi - lo for lo, hi in arcs[:n]]
    assert n >= 1 and min(widths) < math.radians(0.5)
    lo, hi = arcs[int(np.argmin(widths))]
    inside = np.linspace(lo, hi, 9)[1:-1]
    assert all(ref_valid(p, a, phi, s_edge) for a in inside)
    assert not ref_valid(p, lo - 1e-4, phi, s_edge) and not ref_valid(p, hi + 1e-4, phi, s_edge)


@pytest.mark.parametrize("x, want", [(0.0, (0.0, 0.0)), (1.0, (0.5, 0.5)), (-3.0, (0.5, -2.5))])
def test_nearest_on_arcs(x, want):
    arcs = np.array([[-0.5, 0.5], [-2.5 + 0.0, -2.0]])
    d, a = sweep.nearest_on_arcs(arcs, 2, x, 0.0)
    assert d == pytest.approx(want[0]) and math.remainder(a - want[1], 2 * math.pi) == \
        pytest.approx(0.0, abs=1e-12)
