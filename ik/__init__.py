"""ik: the arm model and the analytic all-branch 5-DoF IK with graceful degradation."""

from tentacle.ik import jitcache

jitcache.refresh()  # before the jitted modules load their cached code

from tentacle.ik.arm import Arm  # noqa: E402
from tentacle.ik.branches import branch_of  # noqa: E402
from tentacle.ik.errors import IKInputError, TentacleError  # noqa: E402
from tentacle.ik.result import IKResult, SolutionRange  # noqa: E402
from tentacle.ik.solve import solve, solve_many  # noqa: E402

__all__ = ["Arm", "IKInputError", "IKResult", "SolutionRange", "TentacleError", "branch_of", "solve",
           "solve_many"]
