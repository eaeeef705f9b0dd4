"""What the viewer and the pictures say of a plan or a tour (``planner.Plan``,
``planner.Tour``, read directly): its title, its tip trace and where its goal came from."""

from __future__ import annotations

import numpy as np

from tentacle.core.frames import apply_transform
from tentacle.branches import branch_label

#: A goal within this distance (radians, per joint) of a fixed candidate came from it.
CANDIDATE_MATCH_RAD = 1e-3


def drawable(motion) -> bool:
    """A plan or tour with a motion to draw (solved, two waypoints or more)."""
    return motion is not None and motion.solved and motion.path.shape[0] >= 2


def tip_trace(trajectory, arm, T_world_base, n: int = 200) -> np.ndarray:
    """(n, 3) tool-tip positions along a timed trajectory, world frame, metres."""
    Q, _, _ = trajectory.sample(np.linspace(0.0, trajectory.duration_s, n))
    p, _ = arm.fk(Q)
    return apply_transform(T_world_base, p)


def title(motion, trajectory, goal_from: str | None = None) -> str:
    """One line naming what a plan or tour is: how it was planned, how long it runs, and
    how its edges were checked."""
    from tentacle.planner import Tour

    checked = f"edges {motion.edges}"
    if isinstance(motion, Tour):
        skipped = f", {len(motion.skipped)} skipped" if motion.skipped else ""
        if not motion.legs:
            return f"tour: no target visited{skipped}"
        return (f"tour of {len(motion.legs)} targets ({motion.order_mode or 'given'} order, "
                f"{motion.strategy or '?'}){skipped}: {trajectory.duration_s:.2f} s of motion, "
                f"{checked}")
    if not drawable(motion):
        return f"plan {motion.status}: {motion.reason or 'no path'}"
    goal = f", goal from {goal_from}" if goal_from else ""
    return (f"plan solved by {motion.planner} ({motion.strategy}{goal}), "
            f"{motion.path.shape[0]} waypoints, {trajectory.duration_s:.2f} s, {checked}")


def goal_source(plan) -> str | None:
    """The source (and branch) of the fixed candidate the plan's goal is, or None when the
    goal is none of them (a range sampled live by the planner) or there is no goal."""
    if not plan.solved or not plan.candidates:
        return None
    goal = plan.goal
    best = min(plan.candidates, key=lambda c: float(np.max(np.abs(c.q - goal))))
    if float(np.max(np.abs(best.q - goal))) > CANDIDATE_MATCH_RAD:
        return None
    src = best.source
    if best.range is not None:
        src += f" of {branch_label(best.range.branch)}"
    return src
