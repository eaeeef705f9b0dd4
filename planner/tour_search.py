"""The search of an inspection tour: visiting order and configuration of every target.

A generalised travelling-salesman problem (an open path from the start) over a graph whose
nodes are the start (node 0) and sampled IK configurations grouped by target, with a move
time on every arc. For a fixed order the best configurations are a shortest path through
the layers (:func:`layered_shortest_path`, exact); the order is searched by nearest
neighbour, then 2-opt and or-opt moves, each order scored by that shortest path.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np

#: Or-opt moves relocate runs of up to this many consecutive targets.
OR_OPT_MAX_RUN = 3
#: Relative improvement an order move must bring to be taken (guards against float noise).
IMPROVEMENT_RTOL = 1e-9


@dataclass(frozen=True)
class Walk:
    """An order with its configurations and cost.

    Attributes
    ----------
    order : tuple of int
        Group (target) indices in visiting order.
    nodes : tuple of int
        The node chosen in each group, same length as ``order``.
    cost : float
        Sum of the arc costs start -> nodes[0] -> nodes[1] ... (inf if any arc is inf).
    blocked : int or None
        Position in ``order`` of the first target that no choice of the earlier
        configurations reaches with finite cost (None when ``cost`` is finite).
    """

    order: tuple
    nodes: tuple
    cost: float
    blocked: int | None = None


def layered_shortest_path(costs: Sequence[np.ndarray]) -> tuple[float, tuple[int, ...], int | None]:
    """The cheapest choice of one node per layer through a chain of layers.

    Parameters
    ----------
    costs : sequence of (m_{k-1}, m_k) float arrays
        ``costs[0]`` is (1, m_1): from the single start node to layer 1; ``costs[k]`` the
        arc costs from layer k to layer k + 1. ``inf`` marks an arc that cannot be used.

    Returns
    -------
    total : float
        The smallest sum of arc costs (inf if every choice uses an inf arc).
    choice : tuple of int
        The index chosen in each layer 1..n (some choice even when total is inf).
    blocked : int or None
        The first layer (0-based among 1..n) none of whose nodes has a finite cost.
    """
    if not costs:
        return 0.0, (), None
    best = np.asarray(costs[0], dtype=float)[0].copy()
    back = []
    blocked = None if np.isfinite(best).any() else 0
    for layer, C in enumerate(costs[1:], start=1):
        total = best[:, None] + np.asarray(C, dtype=float)
        arg = np.argmin(total, axis=0)
        back.append(arg)
        best = total[arg, np.arange(total.shape[1])]
        if blocked is None and not np.isfinite(best).any():
            blocked = layer
    k = int(np.argmin(best))
    total = float(best[k])
    choice = [k]
    for arg in reversed(back):
        k = int(arg[k])
        choice.append(k)
    return total, tuple(reversed(choice)), blocked


class TourGraph:
    """Arc costs between the start and every target's configurations.

    Parameters
    ----------
    Q : (N, 6) float, radians
        Node 0 is the start; the others are candidate configurations.
    groups : sequence of (m_t,) int arrays
        The nodes of each target (disjoint, none of them 0).
    cost : (N, N) float
        Arc costs (seconds); copied, then updated with :meth:`set_cost` as legs are planned.
    """

    def __init__(self, Q: np.ndarray, groups: Sequence[np.ndarray], cost: np.ndarray):
        self.Q = np.asarray(Q, dtype=float)
        self.groups = [np.asarray(g, dtype=int) for g in groups]
        self.cost = np.array(cost, dtype=float)
        self._blocks: dict[tuple[int, int], np.ndarray] = {}  # (group | -1, group) -> costs

    def set_cost(self, a: int, b: int, value: float) -> None:
        self.cost[a, b] = value
        self._blocks.clear()

    def block(self, ga: int, gb: int) -> np.ndarray:
        """The cost matrix from group ``ga`` (-1: the start) to group ``gb``."""
        key = (ga, gb)
        B = self._blocks.get(key)
        if B is None:
            rows = np.array([0]) if ga < 0 else self.groups[ga]
            B = self._blocks[key] = self.cost[np.ix_(rows, self.groups[gb])]
        return B

    def add_node(self, q: np.ndarray, group: int, pair_cost) -> int:
        """Add configuration q (6,) to ``group``; its arcs get ``pair_cost(A, B) -> (n, m)``.
        Returns the new node's index."""
        q = np.asarray(q, dtype=float).reshape(1, 6)
        n = self.Q.shape[0]
        cost = np.empty((n + 1, n + 1))
        cost[:n, :n] = self.cost
        cost[:n, n] = pair_cost(self.Q, q)[:, 0]
        cost[n, :] = pair_cost(q, np.vstack([self.Q, q]))[0]
        self.Q, self.cost = np.vstack([self.Q, q]), cost
        self.groups[group] = np.append(self.groups[group], n)
        self._blocks.clear()
        return n

    def walk_cost(self, nodes: Sequence[int]) -> float:
        path = (0, *nodes)
        return float(sum(self.cost[a, b] for a, b in zip(path[:-1], path[1:])))

    def best_nodes(self, order: Sequence[int]) -> Walk:
        """The exact best configurations for a fixed order (shortest path through layers)."""
        order = tuple(order)
        costs = [self.block(a, b) for a, b in zip((-1, *order[:-1]), order)]
        total, choice, blocked = layered_shortest_path(costs)
        nodes = tuple(int(self.groups[g][c]) for g, c in zip(order, choice))
        return Walk(order, nodes, total, blocked)

    def nearest_nodes(self, order: Sequence[int]) -> Walk:
        """For each target in turn, the node nearest the previous one in joint space
        (Euclidean), among those whose arc is usable: what a single-answer IK gives."""
        prev, nodes, blocked = 0, [], None
        for k, g in enumerate(order):
            nodes_g = self.groups[g]
            usable = nodes_g[np.isfinite(self.cost[prev, nodes_g])]
            if not usable.size and blocked is None:
                blocked = k
            pool = usable if usable.size else nodes_g
            d = np.linalg.norm(self.Q[pool] - self.Q[prev], axis=1)
            prev = int(pool[int(np.argmin(d))])
            nodes.append(prev)
        return Walk(tuple(order), tuple(nodes), self.walk_cost(nodes), blocked)


Evaluate = Callable[[Sequence[int]], Walk]


def nearest_neighbour_order(graph: TourGraph, groups: Sequence[int]) -> tuple[int, ...]:
    """Greedy order: from the current node, the cheapest arc into an unvisited group."""
    left, prev, order = list(groups), 0, []
    while left:
        best = min(left, key=lambda g: float(np.min(graph.cost[prev, graph.groups[g]])))
        nodes_g = graph.groups[best]
        prev = int(nodes_g[int(np.argmin(graph.cost[prev, nodes_g]))])
        order.append(best)
        left.remove(best)
    return tuple(order)


def _neighbours(order: tuple) -> list[tuple]:
    """Every 2-opt reversal and or-opt relocation (runs up to OR_OPT_MAX_RUN) of ``order``."""
    n = len(order)
    out = []
    for i in range(n - 1):
        for j in range(i + 1, n):
            out.append(order[:i] + order[i:j + 1][::-1] + order[j + 1:])
    for run in range(1, min(OR_OPT_MAX_RUN, n - 1) + 1):
        for i in range(n - run + 1):
            seg, rest = order[i:i + run], order[:i] + order[i + run:]
            for k in range(len(rest) + 1):
                if k != i:
                    out.append(rest[:k] + seg + rest[k:])
    return out


def improve_order(start: Walk, evaluate: Evaluate, max_rounds: int = 50) -> Walk:
    """Local search from ``start``: take the best 2-opt / or-opt neighbour while it is
    cheaper (best improvement), at most ``max_rounds`` rounds."""
    best = start
    seen: dict[tuple, Walk] = {best.order: best}
    for _ in range(max_rounds):
        improved = best
        for cand in _neighbours(best.order):
            w = seen.get(cand)
            if w is None:
                w = seen[cand] = evaluate(cand)
            if w.cost < improved.cost * (1.0 - IMPROVEMENT_RTOL) or (
                    np.isinf(improved.cost) and np.isfinite(w.cost)):
                improved = w
        if improved is best:
            break
        best = improved
    return best


def search(graph: TourGraph, groups: Sequence[int], *, optimise_order: bool,
           choose: str = "best", warm: Sequence[int] | None = None) -> Walk:
    """The tour over ``groups`` (in the given order unless ``optimise_order``).

    Parameters
    ----------
    graph : TourGraph
    groups : sequence of int
        The targets to visit, in their given order.
    optimise_order : bool
        Search the order (nearest neighbour and the given order as seeds, then
        :func:`improve_order`); otherwise keep it.
    choose : {"best", "nearest"}
        Configurations by the layered shortest path, or greedily nearest in joint space.
    warm : sequence of int, optional
        An order of the same groups from an earlier search: the local search starts from
        it alone (after a few arc costs changed, the earlier optimum is the best seed).
    """
    evaluate = graph.best_nodes if choose == "best" else graph.nearest_nodes
    given = evaluate(tuple(groups))
    if not optimise_order or len(groups) < 2:
        return given
    if warm is not None and sorted(warm) == sorted(groups):
        return improve_order(evaluate(tuple(warm)), evaluate)
    seeds = [given, evaluate(nearest_neighbour_order(graph, groups))]
    walks = [improve_order(s, evaluate) for s in seeds]
    return min(walks, key=lambda w: w.cost)
