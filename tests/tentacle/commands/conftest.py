"""Fixtures of the command tests: the planner tests' arm and clutter scene."""

from tests.planner.conftest import arm, clutter  # noqa: F401  (fixtures, shared)
