"""ik: the arm model and the analytic all-branch 5-DoF IK with graceful degradation."""

from ik.arm import Arm
from ik.errors import TentacleError
from ik.result import IKResult, SolutionRange
from ik.solve import solve, solve_many

__all__ = ["Arm", "IKResult", "SolutionRange", "TentacleError", "solve", "solve_many"]
