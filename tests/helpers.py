"""Helpers shared by the test packages."""

from __future__ import annotations

import numpy as np

FK_TOL = 1e-9


def assert_pose_close(arm, q, position, direction, tol=FK_TOL):
    """FK of q (6,) or (N, 6) reaches position and direction within tol."""
    P, D = arm.fk(np.atleast_2d(q))
    assert np.max(np.abs(P - position)) <= tol, f"position error {np.max(np.abs(P - position))}"
    assert np.max(np.abs(D - direction)) <= tol, f"direction error {np.max(np.abs(D - direction))}"
