"""planner: collision-free joint paths to inspection poses, every IK branch as a goal (OMPL)."""

from tentacle.planner.goals import STRATEGIES, GoalCandidate, GoalSelection, RangeGoalSampler
from tentacle.planner.ompl_setup import PLANNERS, planner_names
from tentacle.planner.plan import PlanResult, PlanStatistics, PlanStatus, densify, path_is_valid, plan
from tentacle.planner.planfile import SCHEMA, PlanFile, PlanFileError, plan_to_dict, read_plan, write_plan
from tentacle.planner.settings import PlanSettings
from tentacle.planner.tour import (
    DEFAULT_TIME_MODEL, MoveTimeModel, SkippedTarget, TourError, TourLeg, TourResult, plan_tour,
)
from tentacle.planner.tourfile import TOUR_SCHEMA, TourFile, TourFileLeg, read_tour, write_tour

__all__ = [
    "PLANNERS", "SCHEMA", "STRATEGIES", "GoalCandidate", "GoalSelection", "PlanFile",
    "PlanFileError", "PlanResult", "PlanSettings", "PlanStatistics", "PlanStatus",
    "RangeGoalSampler", "densify", "path_is_valid", "plan", "plan_to_dict", "planner_names",
    "read_plan", "write_plan",
    "DEFAULT_TIME_MODEL", "MoveTimeModel", "SkippedTarget", "TOUR_SCHEMA", "TourError",
    "TourFile", "TourFileLeg", "TourLeg", "TourResult", "plan_tour", "read_tour", "write_tour",
]
