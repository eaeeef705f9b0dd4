"""Headless pictures (matplotlib, Agg) of a scene, the IK branches of a target and a plan:
the one picture module (``tentacle render`` and ``tentacle plan --png`` both draw here).

Draws what ``tentacle view`` shows: obstacles (``env.render.object_mesh``), targets as
arrows, the IK ghost arms by branch with L, the base and tip planes and the ranges along
L (paper III-C, figure 16), and a plan's arm snapshots and tip trace.
"""

from __future__ import annotations

import logging

import numpy as np

from tentacle.core.files import atomic_path
from tentacle.core.frames import apply_transform
from tentacle.branches import branch_color, branch_label
from tentacle.content import Content
from tentacle.ikview import LEVEL_TEXT
from tentacle.planview import drawable, tip_trace

log = logging.getLogger(__name__)

#: Camera of each named view: (elevation, azimuth) in degrees.
VIEWS = {"iso": (24.0, -60.0), "top": (90.0, -90.0), "side": (0.0, -90.0)}
DEFAULT_SIZE_PX = (960, 720)
_DPI = 100
_OBJECT_FACE = (0.55, 0.6, 0.7, 0.30)
_OBJECT_EDGE = (0.3, 0.3, 0.35, 0.15)
_START = "black"
_GOAL = "tab:brown"
_TARGET = "tab:red"
_POINTING = (0.4, 0.4, 0.4)
#: An inspection tour's surface samples by state (``planner.Coverage.state``).
SAMPLE_COLORS = {2: ("tab:green", "seen"), 1: ("tab:orange", "coverable, missed"),
                 0: ("0.55", "unreachable")}


def _draw_arm(ax, P, color, lw=2.5, alpha=1.0, label=None, ms=3):
    ax.plot(P[:, 0], P[:, 1], P[:, 2], "-o", color=color, lw=lw, ms=ms, alpha=alpha,
            label=label)


def render(content: Content, path, view: str = "iso", size_px=DEFAULT_SIZE_PX,
           show_ik: bool = True, title: str | None = None) -> tuple[int, int]:
    """Write a PNG of ``content``.

    Parameters
    ----------
    content : Content
    path : output PNG path (written atomically: no file is left if drawing fails)
    view : {"iso", "top", "side"}
    size_px : (width, height) in pixels
    show_ik : draw the IK ghosts, L, the planes and the ranges of the shown target

    Returns
    -------
    (width, height) of the written image in pixels
    """
    if view not in VIEWS:
        raise ValueError(f"view must be one of {sorted(VIEWS)}, got {view!r}")
    w, h = (int(v) for v in size_px)
    if w < 100 or h < 100:
        raise ValueError(f"size must be at least 100x100 pixels, got {w}x{h}")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from tentacle.env.render import fit_axes

    fig = plt.figure(figsize=(w / _DPI, h / _DPI), dpi=_DPI)
    try:
        ax = fig.add_axes([0.0, 0.0, 0.78, 0.92], projection="3d")
        pts, legend = [], []
        _draw_obstacles(ax, content, pts)
        _draw_base(ax, content.T_world_base)
        if show_ik and content.ik is not None:
            legend += _draw_ik(ax, content, pts)
        _draw_arm(ax, content.world_points(content.start), _START, label="start")
        pts.append(content.world_points(content.start))
        if drawable(content.plan):
            _draw_plan(ax, content, pts)
        if content.model == "carved":
            legend += _draw_carved_links(ax, content)
        _draw_targets(ax, content, pts)
        legend += _draw_samples(ax, content)
        fit_axes(ax, np.vstack(pts))
        ax.tick_params(labelsize=7)
        ax.view_init(elev=VIEWS[view][0], azim=VIEWS[view][1])
        handles, _ = ax.get_legend_handles_labels()
        fig.legend(handles=handles + legend, loc="center right", fontsize=8, frameon=False)
        fig.suptitle(title or _title(content), fontsize=9)
        with atomic_path(path) as tmp:
            fig.savefig(str(tmp), dpi=_DPI, format="png")
    finally:
        plt.close(fig)
    log.info("rendered %s (%s view) to %s", content.name, view, path)
    return w, h


def render_plan(plan, scene, path, title: str | None = None) -> tuple[int, int]:
    """Write the PNG of a ``planner.Plan`` planned in ``scene`` (``tentacle plan --png``):
    the same picture as ``tentacle render`` of its plan file."""
    from tentacle.content import from_plan

    return render(from_plan(plan, scene), path, title=title)


def _draw_obstacles(ax, content: Content, pts: list) -> None:
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    from tentacle.env.render import object_mesh

    scene = content.scene
    for o in (scene.objects if scene is not None else ()):
        m = object_mesh(o)
        ax.add_collection3d(Poly3DCollection(m.vertices[m.faces], facecolor=_OBJECT_FACE,
                                             edgecolor=_OBJECT_EDGE, linewidth=0.2))
        pts.append(m.vertices)


def _draw_base(ax, T) -> None:
    """The base: a frame at joint 1 (x red, y green, z blue)."""
    o = T[:3, 3]
    for k, c in enumerate(("r", "g", "b")):
        e = o + 0.03 * T[:3, k]
        ax.plot(*np.stack([o, e]).T, color=c, lw=1.2)


def _draw_ik(ax, content: Content, pts: list) -> list:
    """L, the base and tip planes, the ranges and the ghost arms; returns legend entries."""
    from matplotlib.lines import Line2D
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    iv = content.ik
    ax.add_collection3d(Poly3DCollection([iv.base_plane_world], facecolor=(0.9, 0.2, 0.2, 0.07),
                                         edgecolor=(0.9, 0.2, 0.2, 0.4), linewidth=0.6))
    ax.add_collection3d(Poly3DCollection([iv.tip_plane_world], facecolor=(0.2, 0.7, 0.2, 0.07),
                                         edgecolor=(0.2, 0.7, 0.2, 0.4), linewidth=0.6))
    ax.plot(*iv.line_world.T, color="k", lw=1.0, ls="--", label="L")
    ax.scatter(*iv.foot_world, color="k", s=10)
    pts.append(iv.line_world)
    for seg in iv.ranges:
        ax.plot(*seg.drawn_world.T, color=seg.color, lw=5, solid_capstyle="butt")
        ax.quiver(*seg.arrow_world[0], *(seg.arrow_world[1] - seg.arrow_world[0]),
                  color=seg.color, arrow_length_ratio=0.5, lw=1)
    ghost_alpha = 0.45 if content.plan is not None else 0.8
    for q, br in zip(iv.ghosts, iv.ghost_branches):
        P = content.world_points(q)
        _draw_arm(ax, P, _POINTING if br is None else branch_color(br), lw=1.6,
                  alpha=ghost_alpha, ms=2)
        pts.append(P)
    seen = []
    for br in iv.ghost_branches:
        if br is not None and br not in seen:
            seen.append(br)
    legend = [Line2D([], [], color=branch_color(b), lw=3, label=branch_label(b)) for b in seen]
    if any(b is None for b in iv.ghost_branches):
        legend.append(Line2D([], [], color=_POINTING, lw=3, label="pointing"))
    return legend


def _draw_plan(ax, content: Content, pts: list) -> None:
    """Snapshots of the arm along the timed path, the tip trace and the goal."""
    plan, traj = content.plan, content.trajectory
    Q, _, _ = traj.sample(np.linspace(0.0, traj.duration_s, 7)[1:-1])
    for q in Q:
        _draw_arm(ax, content.world_points(q), "0.35", lw=1.0, alpha=0.35, ms=0)
    trace = tip_trace(traj, content.arm, content.T_world_base)
    ax.plot(*trace.T, color="tab:purple", lw=1.5, label="tip trace")
    P = content.world_points(plan.path[-1])
    _draw_arm(ax, P, _GOAL, label="goal")
    pts += [trace, P]


def _draw_carved_links(ax, content: Content) -> list:
    """The carved link shapes, at the goal (or the start without a solved plan)."""
    from matplotlib.lines import Line2D
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    plan = content.plan
    q_show = plan.path[-1] if drawable(plan) else content.start
    for (V, F), Tk in zip(content.link_geometry(), content.link_poses(q_show)):
        W = apply_transform(Tk, V)
        ax.add_collection3d(Poly3DCollection(W[F], facecolor=(0.55, 0.35, 0.2, 0.35),
                                             edgecolor="none"))
    return [Line2D([], [], color=(0.55, 0.35, 0.2), lw=6, label="carved links")]


def _draw_targets(ax, content: Content, pts: list) -> None:
    numbers = content.numbers  # a tour: the visiting order
    for name, p, d in content.targets:
        shown = name == content.target_name
        L = 0.04 if shown else 0.03
        ax.quiver(*(p - L * d), *(L * d), color=_TARGET if shown else "tab:pink",
                  arrow_length_ratio=0.35, lw=1.5 if shown else 1.0)
        ax.scatter(*p, color=_TARGET, s=10 if shown else 5)
        if name in numbers:
            ax.text(*(p - L * d), str(numbers[name]), fontsize=9, fontweight="bold",
                    color="k")
        pts.append(np.stack([p, p - L * d]))


def _draw_samples(ax, content: Content) -> list:
    """An inspection tour's surface samples, coloured seen / coverable but missed /
    unreachable; returns legend entries with their counts."""
    from matplotlib.lines import Line2D

    cov = content.coverage
    if cov is None or cov.points is None:
        return []
    out = []
    for state, (color, label) in SAMPLE_COLORS.items():
        P = cov.points[cov.state == state]
        if len(P):
            ax.scatter(P[:, 0], P[:, 1], P[:, 2], color=color, s=3, depthshade=False)
        out.append(Line2D([], [], color=color, marker="o", lw=0, ms=4,
                          label=f"{label} ({len(P)})"))
    return out


def _title(content: Content) -> str:
    lines = [f"{content.name}"]
    if content.ik is not None:
        iv = content.ik
        lines[0] += (f" - target {content.target_name}: IK level {LEVEL_TEXT.get(iv.level, iv.level)}, "
                     f"{len(iv.ghosts)} solutions, {len(iv.ranges)} ranges on L")
    if content.plan is not None:
        lines.append(content.plan_title())
    cov = content.coverage
    if cov is not None:
        pct = 100.0 * cov.covered / cov.coverable if cov.coverable else 0.0
        lines.append(f"part {cov.part}: {cov.covered}/{cov.coverable} coverable samples seen "
                     f"({pct:.1f}%), {cov.samples - cov.coverable} of {cov.samples} unreachable")
    return "\n".join(lines)
