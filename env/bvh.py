"""A bounding-volume hierarchy over the scene's objects, so a query costs ~log(objects).

Built once per checker in numpy (median splits of the objects' world boxes on the longest
axis), stored flat for the compiled kernels of ``env.fastcheck``: nodes in depth-first
order, the left child of node k is k + 1, its right child ``node_i[k, 2]``; a leaf holds
``node_i[k, 1]`` objects from ``node_i[k, 0]`` on (the objects are stored in leaf order).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Objects per leaf: more makes the tree shallower, fewer makes leaves tighter.
LEAF_SIZE = 2


@dataclass(frozen=True)
class Hierarchy:
    """Flat BVH.

    Attributes
    ----------
    order : (J,) int, object indices in leaf order
    node_f : (K, 6) float, each node's world box (lo xyz, hi xyz), metres
    node_i : (K, 3) int, (first object, object count or 0 for an inner node, right child)
    """

    order: np.ndarray
    node_f: np.ndarray
    node_i: np.ndarray


def build_hierarchy(lo: np.ndarray, hi: np.ndarray) -> Hierarchy:
    """BVH of J boxes ``lo``, ``hi`` (J, 3) world, metres; J may be 0 (then one empty leaf)."""
    lo = np.asarray(lo, float).reshape(-1, 3)
    hi = np.asarray(hi, float).reshape(-1, 3)
    order: list[int] = []
    nodes_f: list[np.ndarray] = []
    nodes_i: list[list[int]] = []

    def build(idx: np.ndarray) -> int:
        k = len(nodes_f)
        box = (np.concatenate([lo[idx].min(axis=0), hi[idx].max(axis=0)]) if len(idx)
               else np.array([np.inf] * 3 + [-np.inf] * 3))
        nodes_f.append(box)
        nodes_i.append([len(order), 0, -1])
        if len(idx) <= LEAF_SIZE:
            nodes_i[k][1] = len(idx)
            order.extend(int(i) for i in idx)
            return k
        centre = 0.5 * (lo[idx] + hi[idx])
        axis = int(np.argmax(np.ptp(centre, axis=0)))
        idx = idx[np.argsort(centre[:, axis], kind="stable")]
        half = len(idx) // 2
        build(idx[:half])
        nodes_i[k][2] = build(idx[half:])
        return k

    build(np.arange(len(lo)))
    return Hierarchy(np.array(order, dtype=np.int64), np.array(nodes_f, dtype=float),
                     np.array(nodes_i, dtype=np.int64))
