"""How the viewer and the pictures tell IK branches apart: one colour and one label per
branch ``(l3_sign, base_elbow, tip_elbow)`` (the branches themselves: ``ik.branches``)."""

from __future__ import annotations

# One colour per IK branch (l3_sign, base_elbow, tip_elbow), RGB in [0, 1]:
# warm colours for l3 along h, cool colours for l3 against it.
BRANCH_COLORS = {
    (+1, +1, +1): (0.84, 0.15, 0.16),
    (+1, +1, -1): (1.00, 0.50, 0.05),
    (+1, -1, +1): (0.89, 0.47, 0.76),
    (+1, -1, -1): (0.74, 0.74, 0.13),
    (-1, +1, +1): (0.12, 0.47, 0.71),
    (-1, +1, -1): (0.09, 0.75, 0.81),
    (-1, -1, +1): (0.17, 0.63, 0.17),
    (-1, -1, -1): (0.58, 0.40, 0.74),
}
#: Colour of anything without a branch (the level-2 pointing configuration).
PLAIN = (0.5, 0.5, 0.5)


def branch_color(branch) -> tuple[float, float, float]:
    """RGB in [0, 1] of an IK branch ``(l3_sign, base_elbow, tip_elbow)``."""
    return BRANCH_COLORS.get(tuple(int(b) for b in branch), PLAIN)


def branch_label(branch) -> str:
    """Short text of a branch, e.g. ``l3+ base+ tip-``."""
    s = ["+" if int(b) > 0 else "-" for b in branch]
    return f"l3{s[0]} base{s[1]} tip{s[2]}"
