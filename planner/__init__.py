"""planner: collision-free joint paths to inspection poses, every IK branch as a goal (OMPL)."""

from tentacle.planner.goals import STRATEGIES, GoalCandidate, GoalSelection, RangeGoalSampler
from tentacle.planner.ompl_setup import PLANNERS, planner_names
from tentacle.planner.planfile import (
    SCHEMA, CandidateRange, Plan, PlanFileError, PlanStatistics, PlanStatus, plan_to_dict, read_plan,
    write_plan,
)
from tentacle.planner.plan import densify, plan
from tentacle.planner.settings import PlanSettings
from tentacle.planner.tourfile import TOUR_SCHEMA, SkippedTarget, Tour, TourLeg, read_tour, write_tour
from tentacle.planner.tour import DEFAULT_TIME_MODEL, MoveTimeModel, TourError, plan_tour
from tentacle.planner.motionfile import read_motion
from tentacle.planner.tourfile import Coverage
from tentacle.planner.inspection import (MAX_SAMPLES, Camera, InspectionError, InspectionResult,
                                         plan_inspection)

__all__ = [
    "PLANNERS", "SCHEMA", "STRATEGIES", "CandidateRange", "GoalCandidate", "GoalSelection",
    "Plan", "PlanFileError", "PlanSettings", "PlanStatistics", "PlanStatus",
    "RangeGoalSampler", "densify", "plan", "plan_to_dict", "planner_names",
    "read_motion", "read_plan", "write_plan",
    "DEFAULT_TIME_MODEL", "MoveTimeModel", "SkippedTarget", "TOUR_SCHEMA", "Tour", "TourError",
    "TourLeg", "plan_tour", "read_tour", "write_tour",
    "MAX_SAMPLES", "Camera", "Coverage", "InspectionError", "InspectionResult", "plan_inspection",
]
