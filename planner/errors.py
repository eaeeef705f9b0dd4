"""The planner package's error for bad input (unknown planner or strategy, bad parameter, shape)."""

from __future__ import annotations

from tentacle.core.errors import TentacleError


class PlannerInputError(TentacleError, ValueError):
    """A bad argument to the planner: the message names the argument and what is allowed."""
