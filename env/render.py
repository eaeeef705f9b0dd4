"""Headless pictures of scenes (matplotlib, Agg): obstacles, targets and arm configurations."""

from __future__ import annotations

import logging

import numpy as np

from tentacle.core.frames import apply_transform
from tentacle.env.scene import Box, Capsule, Cylinder, Mesh, Scene, Sphere

log = logging.getLogger(__name__)


def object_mesh(o):
    """A trimesh.Trimesh of a scene object in the world frame (curved shapes tessellated)."""
    import trimesh

    if isinstance(o, Box):
        m = trimesh.creation.box(extents=o.size)
    elif isinstance(o, Sphere):
        m = trimesh.creation.icosphere(subdivisions=2, radius=o.radius)
    elif isinstance(o, Cylinder):
        m = trimesh.creation.cylinder(radius=o.radius, height=o.length, sections=24)
    elif isinstance(o, Capsule):
        m = trimesh.creation.capsule(height=o.length, radius=o.radius, count=[12, 12])
    elif isinstance(o, Mesh):
        m = trimesh.Trimesh(o.vertices, o.faces, process=False)
    else:
        raise TypeError(f"unknown object type {type(o).__name__}")
    m.apply_transform(o.T_world_object)
    return m


def fit_axes(ax, points) -> None:
    """Equal-aspect 3-D limits around (N, 3) points (1 cm margin), axes labelled in metres."""
    lo, hi = points.min(axis=0), points.max(axis=0)
    c, r = 0.5 * (lo + hi), 0.5 * float(np.max(hi - lo)) + 0.01
    ax.set_xlim(c[0] - r, c[0] + r)
    ax.set_ylim(c[1] - r, c[1] + r)
    ax.set_zlim(c[2] - r, c[2] + r)
    ax.set_box_aspect((1, 1, 1))
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_zlabel("z (m)")


def render_scene(scene: Scene, path, arm=None, configurations=(), title=None,
                 elev=22.0, azim=-60.0) -> None:
    """Write a PNG of ``scene`` with the start and optional extra configurations.

    Parameters
    ----------
    scene : Scene
    path : output PNG path
    arm : ik.Arm, default ``ik.Arm()``
    configurations : iterable of (6,) radians drawn thinly (e.g. IK witnesses)
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    from tentacle.ik import Arm

    arm = arm or Arm()
    fig = plt.figure(figsize=(6.4, 5.6), dpi=110)
    ax = fig.add_subplot(111, projection="3d")
    pts_all = []
    for o in scene.objects:
        m = object_mesh(o)
        tris = m.vertices[m.faces]
        ax.add_collection3d(Poly3DCollection(tris, facecolor=(0.55, 0.6, 0.7, 0.35),
                                             edgecolor=(0.3, 0.3, 0.35, 0.15), linewidth=0.2))
        pts_all.append(m.vertices)
    T = scene.T_world_base

    def world(q):
        p = arm.joint_points(np.asarray(q, float))
        return apply_transform(T, p)

    P = world(scene.start)
    ax.plot(P[:, 0], P[:, 1], P[:, 2], "-o", color="tab:orange", lw=3, ms=3, label="start")
    pts_all.append(P)
    for i, q in enumerate(configurations):
        P = world(q)
        ax.plot(P[:, 0], P[:, 1], P[:, 2], "-o", color="tab:green", lw=1.5, ms=2,
                label="IK solution" if i == 0 else None)
        pts_all.append(P)
    for t in scene.targets:
        p, d = t.position_array, t.direction_array
        ax.quiver(*(p - 0.04 * d), *(0.04 * d), color="tab:red", arrow_length_ratio=0.35)
        ax.scatter(*p, color="tab:red", s=8)
        pts_all.append(p[None])
    fit_axes(ax, np.vstack(pts_all))
    ax.view_init(elev=elev, azim=azim)
    ax.set_title(title or f"{scene.name}: {len(scene.objects)} objects, "
                 f"{len(scene.targets)} targets", fontsize=10)
    ax.legend(loc="upper left", fontsize=8)
    fig.tight_layout()
    fig.savefig(str(path))
    plt.close(fig)
    log.info("rendered %s to %s", scene.name, path)
