"""The arm's Jacobian and the damped least-squares correction (ik.damped), against finite
differences and scipy's least squares on the same cost."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import least_squares

from tentacle import ik
from tentacle.ik.damped import damped_cost, jacobian, solve_damped

ARM = ik.Arm()
LIM = ARM.limits_array


def configurations():
    return st.lists(st.floats(-1.0, 1.0), min_size=6, max_size=6).map(lambda v: np.array(v) * LIM)


@settings(max_examples=200, deadline=None)
@given(configurations())
def test_jacobian_matches_central_differences_and_fk(q):
    p, d, J = jacobian(ARM, q)
    p0, d0 = ARM.fk(q)
    np.testing.assert_allclose(p, p0, atol=1e-15)
    np.testing.assert_allclose(d, d0, atol=1e-15)
    h = 1e-6
    Jn = np.zeros((6, 6))
    for j in range(6):
        dq = np.zeros(6)
        dq[j] = h
        pa, da = ARM.fk(q + dq)
        pb, db = ARM.fk(q - dq)
        Jn[:3, j], Jn[3:, j] = (pa - pb) / (2 * h), (da - db) / (2 * h)
    # central differences are exact to O(h^2) with unit-order second derivatives
    np.testing.assert_allclose(J, Jn, atol=1e-8)


def _reference(p, d, q_ref, lam, L):
    """scipy's least squares on the same augmented residual, from q_ref, bounded."""
    def res(q):
        pq, dq = ARM.fk(q)
        return np.concatenate([pq - p, L * (dq - d), lam * (q - q_ref)])
    return least_squares(res, q_ref, bounds=(-LIM, LIM), xtol=1e-15, ftol=1e-15, gtol=1e-15).x


@settings(max_examples=60, deadline=None)
@given(configurations(), st.lists(st.floats(-0.05, 0.05), min_size=6, max_size=6))
def test_damped_solution_is_the_local_minimiser_of_its_cost(q_star, offset):
    q_star = 0.8 * q_star  # away from the limits, where the bounded reference clips
    p, d = ARM.fk(q_star)
    q_ref = q_star + np.array(offset)
    q = solve_damped(ARM, p, d, q_ref, iterations=8)
    c = damped_cost(ARM, q, p, d, q_ref, 0.01, 0.1)
    c_ref = damped_cost(ARM, _reference(p, d, q_ref, 0.01, 0.1), p, d, q_ref, 0.01, 0.1)
    # no worse than scipy's minimiser from the same start (to its tolerance), and never
    # worse than the exact solution or the reference configuration themselves
    assert c <= c_ref * (1 + 1e-6) + 1e-14
    assert c <= damped_cost(ARM, q_star, p, d, q_ref, 0.01, 0.1) + 1e-14
    assert c <= damped_cost(ARM, q_ref, p, d, q_ref, 0.01, 0.1) + 1e-14


def test_damped_solution_is_nearly_exact_away_from_singularities():
    q_star = np.array([0.3, 0.6, -0.5, 0.4, -0.7, 0.5])
    p, d = ARM.fk(q_star)
    q_ref = q_star + np.array([0.02, -0.01, 0.015, -0.02, 0.01, 0.0])
    q = solve_damped(ARM, p, d, q_ref, iterations=6)
    pq, dq = ARM.fk(q)
    e_ref = np.linalg.norm(ARM.fk(q_ref)[0] - p)
    assert np.linalg.norm(pq - p) < 0.05 * e_ref  # the correction removes 95 % of the error
    assert np.linalg.norm(q - q_ref) < 0.1


def test_damped_step_is_bounded_at_the_straight_arm():
    """Straight along +x, a pose 2 mm beyond the reach: the exact IK has nothing there, and
    the damped step is at most |e| / (2 lambda) per iteration's linear model."""
    q_ref = np.zeros(6)
    p, d = ARM.fk(q_ref)
    target = p + np.array([0.002, 0.0, 0.0])
    q = solve_damped(ARM, target, d, q_ref, iterations=1, damping_m=0.01)
    assert np.max(np.abs(q - q_ref)) <= 0.002 / (2 * 0.01) + 1e-12


def test_damped_solution_stays_within_the_limits():
    q_ref = LIM * 0.999
    p, d = ARM.fk(np.zeros(6))
    q = solve_damped(ARM, p, d, q_ref, iterations=4)
    assert np.all(np.abs(q) <= LIM)
