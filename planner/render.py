"""The ``--png`` picture of a plan: the scene, the arm at poses along the path, the tip's trace.

Headless (matplotlib Agg). World frame; the target arrow in red, the achieved pose in
green when it differs (degraded IK).
"""

from __future__ import annotations

import logging

import numpy as np

log = logging.getLogger(__name__)

#: Arm poses drawn along the path (evenly spaced in joint-space arc length).
N_POSES = 8
#: Joint step (radians) of the tip trace.
TRACE_RESOLUTION_RAD = 0.01


def _poses_along(Q: np.ndarray, n: int) -> np.ndarray:
    """(n, 6) configurations evenly spaced by arc length along the polyline Q (K, 6)."""
    if len(Q) < 2:
        return Q.copy()
    seg = np.linalg.norm(np.diff(Q, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    if s[-1] <= 0:
        return Q[:1].copy()
    t = np.linspace(0.0, s[-1], n)
    return np.stack([np.interp(t, s, Q[:, j]) for j in range(6)], axis=1)


def render_plan(result, scene, path, title: str | None = None, elev: float = 22.0,
                azim: float = -60.0) -> None:
    """Write a PNG of ``result`` (a PlanResult) in ``scene`` to ``path``.

    Parameters
    ----------
    result : PlanResult
    scene : env.Scene
        The scene it was planned in (obstacles are drawn from it).
    path : str or Path
        Output PNG.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    from env.render import fit_axes, object_mesh
    from planner.plan import densify

    arm = result.arm
    T = np.asarray(result.T_world_base, dtype=float)

    def world(points):
        return points @ T[:3, :3].T + T[:3, 3]

    fig = plt.figure(figsize=(6.4, 5.6), dpi=110)
    ax = fig.add_subplot(111, projection="3d")
    pts_all = []
    for o in scene.objects:
        m = object_mesh(o)
        ax.add_collection3d(Poly3DCollection(m.vertices[m.faces],
                                             facecolor=(0.55, 0.6, 0.7, 0.3),
                                             edgecolor=(0.3, 0.3, 0.35, 0.12), linewidth=0.2))
        pts_all.append(m.vertices)

    Q = result.path if result.solved else result.start[None, :]
    poses = _poses_along(Q, N_POSES) if result.solved else Q
    cmap = plt.get_cmap("viridis")
    for i, q in enumerate(poses):
        P = world(arm.joint_points(q))
        frac = i / max(len(poses) - 1, 1)
        end = i in (0, len(poses) - 1)
        label = "start" if i == 0 else ("goal" if i == len(poses) - 1 else None)
        ax.plot(P[:, 0], P[:, 1], P[:, 2], "-o", color=cmap(frac), lw=2.5 if end else 1.0,
                ms=2.5 if end else 1.2, alpha=1.0 if end else 0.6, label=label)
        pts_all.append(P)
    if result.solved:
        tip = world(arm.fk(densify(result.path, TRACE_RESOLUTION_RAD))[0])
        ax.plot(tip[:, 0], tip[:, 1], tip[:, 2], "--", color="tab:orange", lw=1.2,
                label="tip trace")
        pts_all.append(tip)

    for p, d, color, label in ((result.target_position, result.target_direction, "tab:red",
                                "target"),
                               (result.achieved_position, result.achieved_direction,
                                "tab:green", "achieved")):
        if label == "achieved" and result.level == 5:
            continue
        ax.quiver(*(p - 0.04 * d), *(0.04 * d), color=color, arrow_length_ratio=0.35)
        ax.scatter(*p, color=color, s=10, label=label)
        pts_all.append(np.asarray(p)[None])

    fit_axes(ax, np.vstack(pts_all))
    ax.view_init(elev=elev, azim=azim)
    s = result.statistics
    ax.set_title(title or (f"{result.target_name or 'pose'}: {result.status}, level "
                           f"{result.level}, {result.planner}/{result.strategy}, "
                           f"{s.path_length_rad:.2f} rad"), fontsize=9)
    ax.legend(loc="upper left", fontsize=7)
    fig.tight_layout()
    fig.savefig(str(path))
    plt.close(fig)
    log.info("rendered plan to %s", path)
