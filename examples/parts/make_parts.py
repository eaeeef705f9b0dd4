"""Make the example parts of ``tentacle inspect`` (issue 25) and their scenes, deterministically.

    python examples/parts/make_parts.py            # writes *.ply and *.yaml next to this file

Four parts, each a closed mesh in metres (binary PLY, about 1.5 MB in all), on a table in
front of the arm, where its IK reaches: a pipe elbow (a bent tube, open at both ends), a
box with holes (manifold3d booleans), a torus, and a scanned-looking part (a lumpy
ellipsoid of about 50k faces with 0.3 mm of vertex noise, as a scanner leaves it).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
#: Where every part's frame sits in the world, and the arm's base and start (as the scene
#: families place them: the base 1 m up, the arm folded at the start).
PART_POSITION = (0.16, 0.0, 0.92)
BASE_POSITION = (0.0, 0.0, 1.0)
START = [2.05, 0.0, -2.05, 0.3, 1.85, -2.15]
TABLE_THICKNESS_M = 0.01


def _trimesh(mani):
    import trimesh

    mesh = mani.to_mesh()
    return trimesh.Trimesh(np.asarray(mesh.vert_properties)[:, :3], np.asarray(mesh.tri_verts))


def elbow():
    """A 90 degree pipe elbow: 12 mm outer and 9 mm inner radius, 35 mm bend radius."""
    from manifold3d import CrossSection, Manifold

    ring = CrossSection.circle(0.012, 48) - CrossSection.circle(0.009, 48)
    solid = Manifold.revolve(ring.translate((0.035, 0.0)), 64, 90.0)
    return _trimesh(solid.translate((-0.035 * 0.5, -0.035 * 0.5, 0.0)))


def box_with_holes():
    """A 60 x 40 x 30 mm block with two through holes (10 mm) and a blind pocket."""
    from manifold3d import Manifold

    block = Manifold.cube((0.06, 0.04, 0.03), True)
    hole = Manifold.cylinder(0.05, 0.005, 0.005, 40, True)
    holes = hole.translate((-0.015, 0.0, 0.0)) + hole.translate((0.015, 0.0, 0.0))
    side = Manifold.cylinder(0.07, 0.004, 0.004, 40, True).rotate((0.0, 90.0, 0.0))
    pocket = Manifold.cube((0.02, 0.02, 0.012), True).translate((0.0, 0.0, 0.015))
    return _trimesh(block - holes - side.translate((0.0, 0.0, -0.006)) - pocket)


def torus():
    """A torus: 35 mm major, 12 mm minor radius."""
    import trimesh

    return trimesh.creation.torus(major_radius=0.035, minor_radius=0.012, major_sections=96,
                                  minor_sections=32)


def scanned(seed: int = 25):
    """A lumpy ellipsoid (70 x 50 x 35 mm) of about 50k faces with 0.3 mm vertex noise."""
    import trimesh

    rng = np.random.default_rng(seed)
    m = trimesh.creation.uv_sphere(radius=1.0, count=[112, 114])
    V = np.asarray(m.vertices, float)
    th, ph = np.arctan2(V[:, 1], V[:, 0]), np.arccos(np.clip(V[:, 2], -1, 1))
    lumps = 1.0 + 0.12 * np.sin(3 * th) * np.sin(2 * ph) + 0.06 * np.cos(5 * ph)
    V = V * lumps[:, None] * np.array([0.035, 0.025, 0.0175])
    V += rng.normal(scale=0.0003, size=V.shape)
    return trimesh.Trimesh(V, m.faces)


PARTS = {"elbow": elbow, "box-holes": box_with_holes, "torus": torus, "scanned": scanned}


def scene_dict(name: str, mesh) -> dict:
    """The part on a table top that touches its lowest point (the table hides its bottom)."""
    lo, hi = mesh.bounds
    table_z = round(float(PART_POSITION[2] + lo[2] - 0.5 * TABLE_THICKNESS_M - 0.001), 6)
    return {
        "name": f"inspect-{name}",
        "base": {"position": list(BASE_POSITION), "rpy": [0.0, 0.0, 0.0]},
        "start": START,
        "objects": [
            {"name": "part", "type": "mesh", "file": f"{name}.ply", "scale": 1.0,
             "position": list(PART_POSITION), "rpy": [0.0, 0.0, 0.0]},
            {"name": "table", "type": "box", "size": [0.16, 0.16, TABLE_THICKNESS_M],
             "position": [PART_POSITION[0] + 0.04, PART_POSITION[1], table_z],
             "rpy": [0.0, 0.0, 0.0]},
        ],
        "targets": [],
    }


def main() -> None:
    import yaml

    for name, make in PARTS.items():
        mesh = make()
        mesh.merge_vertices()
        assert mesh.is_watertight or name == "elbow", name
        mesh.export(HERE / f"{name}.ply", encoding="binary")
        (HERE / f"{name}.yaml").write_text(
            yaml.safe_dump(scene_dict(name, mesh), sort_keys=False, default_flow_style=None))
        print(f"{name}: {len(mesh.faces)} faces, {mesh.area * 1e4:.1f} cm^2 -> {name}.ply")


if __name__ == "__main__":
    main()
