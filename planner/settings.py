"""Planner settings and every numerical tolerance of the planner package, named once.

``PlanSettings`` gathers the knobs of ``planner.plan`` that are not the problem itself
(resolutions, simplification, goal sampling, the numeric baseline's budget). The solve
budget is ``plan()``'s own ``time_limit_s`` argument, not a setting.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Mapping

from tentacle.core.tolerances import DEFAULT_CLEARANCE_M  # re-exported
from tentacle.planner.errors import PlannerInputError

#: Default largest step of any one joint (radians) between two consecutive configurations
#: checked along an edge (env.CollisionChecker's ``resolution``). At 0.05 m links the
#: tool tip moves at most ~6 mm between checks; the dense re-check catches the rest.
DEFAULT_RESOLUTION_RAD = 0.02

#: The returned path is re-checked at ``resolution_rad / DENSE_FACTOR``: finer than the
#: planner's own edge checks, so a path that slipped between two checked states is caught.
DENSE_FACTOR = 4

#: Distance (radians) within which a state counts as one of the offered goal states.
#: Goal states enter the planners exactly, so this only absorbs floating-point copies.
GOAL_THRESHOLD_RAD = 1e-9

#: Largest FK error (metres, unit vector components) for a goal to count as reaching the
#: achieved pose; the numeric baseline must converge to it as well.
POSE_TOLERANCE_M = 1e-6
DIRECTION_TOLERANCE = 1e-6

#: Slack on joint limits (radians) when checking a path: OMPL interpolation and the IK's
#: clipping can land a hair outside a bound that the configuration touches.
LIMIT_SLACK_RAD = 1e-9


def _frozen_params(params: Mapping[str, Any] | None) -> tuple[tuple[str, Any], ...]:
    if params is None:
        return ()
    if isinstance(params, tuple):
        params = dict(params)
    if not isinstance(params, Mapping):
        raise PlannerInputError(f"planner_params must be a mapping name -> value, got {type(params)}")
    for k in params:
        if not isinstance(k, str):
            raise PlannerInputError(f"planner parameter names must be strings, got {k!r}")
    return tuple(sorted(params.items()))


#: Longest approach move (metres) ``PlanSettings.approach_m`` accepts: far beyond the
#: arm's links (about 0.05 m each), so a typo in millimetres is refused.
MAX_APPROACH_M = 0.2


def _check_approach(settings) -> None:
    for name in ("approach_m", "approach_min_m"):
        v = getattr(settings, name)
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) \
                or not 0 < v <= MAX_APPROACH_M:
            raise PlannerInputError(f"{name} must be a length in (0, {MAX_APPROACH_M:g}] m, got {v!r}")
        object.__setattr__(settings, name, float(v))
    if settings.approach_min_m > settings.approach_m:
        raise PlannerInputError(f"approach_min_m ({settings.approach_min_m:g} m) must not exceed "
                                f"approach_m ({settings.approach_m:g} m)")


@dataclass(frozen=True)
class PlanSettings:
    """How ``planner.plan`` plans, beyond the problem (scene, target, start).

    Attributes
    ----------
    resolution_rad : float, radians
        Largest step of any one joint between configurations checked on an edge.
    simplify : bool
        Run OMPL's path simplifier (shortcutting, smoothing, better goal) after solving.
    simplify_time_s : float, seconds
        Budget of the simplifier.
    stop_at_first_solution : bool
        Stop optimising planners at their first exact solution instead of using the whole
        time limit. Feasibility planners always stop at their first solution.
    planner_params : tuple of (name, value)
        OMPL parameters of the planner by their declared name (``range``, ``goal_bias``,
        ``rewire_factor``...). Accepts a mapping; stored sorted as pairs to stay hashable.
    edge_validity : bool
        OMPL's state checks test only the joint limits and collisions are left to the
        batched edge checks, which include both ends of every edge (see
        ``planner.ompl_setup.joint_problem``). Halves the calls into the checker.
    range_batch : int
        Configurations drawn (and checked in one batch) per range when the all-ranges
        goal region refills a branch.
    range_probe : int
        Draws per range before planning to decide whether a range can serve as goal.
    materialised_per_range : int
        Goal states drawn per range for planners that cannot use a Python goal region
        (PRM and FMT families, BIT*): the region is offered to them as fixed states.
    numeric_attempts : int
        Random restarts of the numeric (least-squares) baseline before giving up.
    recheck : str
        How the returned path is re-checked (``env.path_is_free``): ``"motions"``
        (default) checks every segment with the checker's motion check, certified whole by
        the compiled capsule checker and sampled at ``dense_resolution_rad`` by the others;
        ``"states"`` checks every state of the path densified at ``dense_resolution_rad``
        (the previous rule, the baseline).
    clearance_m : float, metres, in [0, ``env.collision.MAX_CLEARANCE_M``]
        Margin every state and edge of the path keeps from the scene (and twice it between
        links): the clearance of the checker ``plan()`` builds (``env.CollisionChecker``'s
        ``clearance_m``; a checker passed in keeps its own). Default
        :data:`DEFAULT_CLEARANCE_M`.
    """

    resolution_rad: float = DEFAULT_RESOLUTION_RAD
    simplify: bool = True
    simplify_time_s: float = 0.1
    stop_at_first_solution: bool = False
    planner_params: tuple = field(default=())
    edge_validity: bool = True
    range_batch: int = 16
    range_probe: int = 32
    materialised_per_range: int = 8
    numeric_attempts: int = 100
    recheck: str = "motions"
    clearance_m: float = DEFAULT_CLEARANCE_M
    approach_m: float = 0.03
    approach_min_m: float = 0.005

    def __post_init__(self):
        object.__setattr__(self, "planner_params", _frozen_params(self.planner_params))
        for name in ("resolution_rad", "simplify_time_s"):
            v = getattr(self, name)
            if not isinstance(v, (int, float)) or not math.isfinite(v) or v <= 0:
                raise PlannerInputError(f"{name} must be a positive finite number, got {v!r}")
            object.__setattr__(self, name, float(v))
        from tentacle.env.collision import check_clearance

        try:
            object.__setattr__(self, "clearance_m", check_clearance(self.clearance_m))
        except ValueError as e:
            raise PlannerInputError(str(e)) from None
        if self.recheck not in ("motions", "states"):
            raise PlannerInputError(
                f"recheck must be 'motions' or 'states', got {self.recheck!r}")
        for name in ("range_batch", "range_probe", "materialised_per_range", "numeric_attempts"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                raise PlannerInputError(f"{name} must be a positive integer, got {v!r}")

        _check_approach(self)

    @property
    def dense_resolution_rad(self) -> float:
        """Resolution (radians) of the final re-check of the returned path."""
        return self.resolution_rad / DENSE_FACTOR
