"""The IK picture of one pose, laid out in the world: the line L, the base and tip planes,
every solution range beside L and one ghost configuration per range (paper III, figure 16).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tentacle.core.frames import apply_transform, horizontal, rotate
from tentacle.branches import branch_color, branch_label

#: Sideways offset of the ranges drawn on L (figure 16 draws them beside L): first row,
#: then one more step per (base elbow, tip elbow) pair so coinciding ranges stay apart.
RANGE_OFFSET_M = 0.006
RANGE_OFFSET_STEP_M = 0.004

LEVEL_TEXT = {
    5: "5: pose reached",
    4: "4: position reached, yaw or pitch kept",
    3: "3: position reached, nearest direction",
    2: "2: out of reach, pointing at the target",
    0: "0: not reached",
}


@dataclass(frozen=True)
class RangeSegment:
    """One solution range drawn beside L.

    Attributes
    ----------
    index : int, its position in ``IKResult.ranges``
    branch : (l3_sign, base_elbow, tip_elbow)
    s_min, s_max : float, metres along L (joint 4's position from the foot, along l3)
    ends_world : (2, 3) float, metres: joint 4 at s_min and s_max, on L
    drawn_world : (2, 3) float, metres: the same, offset beside L (far side for l3 along
        h, near side against it, as in figure 16)
    arrow_world : (2, 3) float, metres: a short arrow along l3 from the drawn midpoint
    """

    index: int
    branch: tuple[int, int, int]
    s_min: float
    s_max: float
    ends_world: np.ndarray
    drawn_world: np.ndarray
    arrow_world: np.ndarray

    @property
    def color(self):
        return branch_color(self.branch)

    @property
    def label(self) -> str:
        return (f"range {self.index} ({branch_label(self.branch)}): "
                f"s {1e3 * self.s_min:+.1f}..{1e3 * self.s_max:+.1f} mm")


@dataclass(frozen=True, eq=False)
class IKView:
    """The IK of one target and its construction, in the world frame.

    Attributes
    ----------
    result : ik.IKResult, base frame
    T_world_base : (4, 4) float
    foot_world : (3,) float: the target's foot on the base plane (origin of s)
    h_world : (3,) float, unit: direction of L
    line_world : (2, 3) float: the drawn stretch of L
    base_plane_world, tip_plane_world : (4, 3) float: corners of the drawn plane patches
    ranges : tuple of RangeSegment
    ghosts : (n, 6) float, radians: one configuration per range (its midpoint), or the
        level-2 pointing configuration
    ghost_branches : list of (3,) int tuples, or None for the pointing configuration
    """

    result: object
    T_world_base: np.ndarray
    foot_world: np.ndarray
    h_world: np.ndarray
    line_world: np.ndarray
    base_plane_world: np.ndarray
    tip_plane_world: np.ndarray
    ranges: tuple
    ghosts: np.ndarray
    ghost_branches: list

    @property
    def level(self) -> int:
        return int(self.result.level)

    def ghost_at(self, i: int, s: float) -> np.ndarray:
        """Configuration (6,) of ghost ``i`` with joint 4 at ``s`` metres along L."""
        return self.result.ranges[i].at(float(np.clip(s, self.ranges[i].s_min,
                                                      self.ranges[i].s_max)))


def ik_view(arm, position_base, direction_base, T_world_base) -> IKView:
    """Solve the IK of a base-frame pose and lay out L, the planes and the ranges.

    Parameters
    ----------
    arm : ik.Arm
    position_base : (3,) float, metres, base frame
    direction_base : (3,) float, base frame (any non-zero length)
    T_world_base : (4, 4) float
    """
    from tentacle import ik

    res = ik.solve(arm, np.asarray(position_base, float), np.asarray(direction_base, float))
    p, d = res.position, res.direction  # ranges belong to the achieved pose
    hx, hy = horizontal(p, d)
    h = np.array([hx, hy, 0.0])
    n = np.array([-hy, hx, 0.0])  # beside L in the base plane
    foot = np.array([p[0], p[1], 0.0])
    R = arm.reach_m
    # L drawn far enough to hold every range and the base origin's projection on it.
    s_all = [0.0, float(-foot @ h)]
    for r in res.ranges:
        s_all += [r.l3_sign * r.s_min, r.l3_sign * r.s_max]
    a, b = min(s_all) - 0.3 * R, max(s_all) + 0.3 * R
    line = np.array([foot + a * h, foot + b * h])
    c = 0.5 * R
    base_plane = np.array([[-c, -c, 0.0], [c, -c, 0.0], [c, c, 0.0], [-c, c, 0.0]])
    z0, z1 = min(0.0, float(p[2])) - 0.15 * R, max(0.0, float(p[2])) + 0.15 * R
    tip_plane = np.array([line[0] + [0, 0, z0], line[1] + [0, 0, z0],
                          line[1] + [0, 0, z1], line[0] + [0, 0, z1]])
    segs = []
    pair_row = {(+1, +1): 0, (+1, -1): 1, (-1, +1): 2, (-1, -1): 3}
    for i, r in enumerate(res.ranges):
        u = r.l3_sign * h
        ends = np.array([foot + r.s_min * u, foot + r.s_max * u])
        off = r.l3_sign * (RANGE_OFFSET_M
                           + RANGE_OFFSET_STEP_M * pair_row[(r.base_elbow, r.tip_elbow)]) * n
        drawn = ends + off
        mid = drawn.mean(axis=0)
        arrow = np.array([mid, mid + 0.25 * arm.lengths[3] * u])
        segs.append(RangeSegment(i, r.branch, float(r.s_min), float(r.s_max),
                                 apply_transform(T_world_base, ends),
                                 apply_transform(T_world_base, drawn),
                                 apply_transform(T_world_base, arrow)))
    ghosts = np.asarray(res.solutions, float).reshape(-1, 6)
    branches = [r.branch for r in res.ranges] if res.ranges else [None] * len(ghosts)
    return IKView(res, T_world_base, apply_transform(T_world_base, foot), rotate(T_world_base, h),
                  apply_transform(T_world_base, line),
                  apply_transform(T_world_base, base_plane),
                  apply_transform(T_world_base, tip_plane), tuple(segs), ghosts, branches)
