"""What the viewer and the pictures draw of a plan: its file (``planner.planfile.PlanFile``),
its timed trajectory and where its goal came from."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tentacle.core.frames import apply_transform
from tentacle.branches import branch_label

#: A goal within this distance (radians, per joint) of a fixed candidate came from it.
CANDIDATE_MATCH_RAD = 1e-3


@dataclass(frozen=True, eq=False)
class PlanView:
    """A plan ready to draw.

    Attributes
    ----------
    file : planner.PlanFile, the plan as read
    trajectory : the timed path (``duration_s``, ``sample(t)`` -> (q, qd, qdd)), or None when
        the plan is not solved; made by the loader (``tentacle.content``) so that drawing
        needs no timing law
    goal_source : str or None, the ``source`` of the candidate the goal came from
        ("midpoint", "range", "numeric"), with its branch when it has a range
    """

    file: object
    trajectory: object | None
    goal_source: str | None

    @property
    def status(self) -> str:
        return self.file.status

    @property
    def path(self) -> np.ndarray:
        """(K, 6) float, radians ((0, 6) when the plan was not solved)."""
        return self.file.path

    @property
    def goal(self) -> np.ndarray | None:
        return self.file.goal

    @property
    def model(self) -> str:
        return self.file.model

    @property
    def level(self) -> int:
        return self.file.level

    @property
    def solved(self) -> bool:
        return self.file.solved and self.path.shape[0] >= 2

    def tip_trace(self, arm, T_world_base, n: int = 200) -> np.ndarray:
        """(n, 3) tool-tip positions along the timed trajectory, world frame, metres."""
        traj = self.trajectory
        Q, _, _ = traj.sample(np.linspace(0.0, traj.duration_s, n))
        p, _ = arm.fk(Q)
        return apply_transform(T_world_base, p)

    def title(self) -> str:
        if not self.solved:
            return f"plan {self.status}: {self.file.reason or 'no path'}"
        goal = f", goal from {self.goal_source}" if self.goal_source else ""
        return (f"plan solved by {self.file.planner} ({self.file.strategy}{goal}), "
                f"{self.path.shape[0]} waypoints, {self.trajectory.duration_s:.2f} s")


def goal_source(planfile) -> str | None:
    """The source (and branch) of the fixed candidate the plan's goal is, or None when the
    goal is none of them (a range sampled live by the planner)."""
    goal = planfile.goal
    if goal is None or not planfile.candidates:
        return None
    best = min(planfile.candidates, key=lambda c: float(np.max(np.abs(c.q - goal))))
    if float(np.max(np.abs(best.q - goal))) > CANDIDATE_MATCH_RAD:
        return None
    src = best.source
    if best.range is not None:
        src += f" of {branch_label(best.range.branch)}"
    return src
