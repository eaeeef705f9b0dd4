"""The link shapes the viewer and the pictures draw when the links are not carved: capsules
of the checker's radius around each link's axis (carved links: ``env.carving``)."""

from __future__ import annotations

import functools

import numpy as np

#: Capsule radius the pictures and the viewer draw links with when not carved (metres).
LINK_RADIUS_M = 0.008


@functools.lru_cache(maxsize=4)
def _capsule_links(arm, radius_m: float):
    import trimesh

    out = []
    for a in arm.lengths:
        m = trimesh.creation.capsule(height=a, radius=radius_m, count=[10, 10])
        m.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [0, 1, 0]))
        m.apply_translation([a / 2, 0, 0])  # capsule axis along link x, from 0 to a
        out.append((np.asarray(m.vertices), np.asarray(m.faces)))
    return tuple(out)


def capsule_links(arm, radius_m: float = LINK_RADIUS_M) -> list:
    """Seven capsule meshes ``(vertices (V, 3), faces (F, 3))`` in the link frames
    (axis along x, from 0 to the link length a_k, metres)."""
    return list(_capsule_links(arm, float(radius_m)))
