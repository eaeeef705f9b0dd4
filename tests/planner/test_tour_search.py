"""The tour search: the layered shortest path against brute force, the order search."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tentacle.planner import tour_search
from tentacle.planner.tour_search import TourGraph, layered_shortest_path, search


def _brute_force_layers(costs):
    sizes = [C.shape[1] for C in costs]
    best = (np.inf, None)
    for choice in itertools.product(*[range(m) for m in sizes]):
        total, prev = 0.0, 0
        for C, k in zip(costs, choice):
            total += C[prev, k]
            prev = k
        if total < best[0]:
            best = (total, choice)
    return best


@settings(max_examples=150, deadline=None)
@given(st.lists(st.integers(1, 4), min_size=1, max_size=5), st.integers(0, 2**31 - 1),
       st.floats(0.0, 0.5))
def test_layered_shortest_path_is_optimal(sizes, seed, p_inf):
    rng = np.random.default_rng(seed)
    dims = [1, *sizes]
    costs = [rng.uniform(0, 10, size=(a, b)) for a, b in zip(dims[:-1], dims[1:])]
    for C in costs:
        C[rng.random(C.shape) < p_inf] = np.inf
    total, choice, blocked = layered_shortest_path(costs)
    ref_total, ref_choice = _brute_force_layers(costs)
    if np.isfinite(ref_total):
        assert total == pytest.approx(ref_total, rel=1e-12, abs=1e-12)
        assert blocked is None
        prev, again = 0, 0.0
        for C, k in zip(costs, choice):  # the choice achieves the total
            again += C[prev, k]
            prev = k
        assert again == pytest.approx(total, rel=1e-12)
    else:
        assert np.isinf(total) and blocked is not None
        # no finite prefix reaches layer `blocked` (0-based among the target layers)
        assert np.isinf(_brute_force_layers(costs[:blocked + 1])[0])
        if blocked > 0:
            assert np.isfinite(_brute_force_layers(costs[:blocked])[0])


def _random_graph(rng, n_groups, per_group):
    Q = rng.uniform(-1, 1, size=(1 + n_groups * per_group, 6))
    groups = [np.arange(1 + g * per_group, 1 + (g + 1) * per_group) for g in range(n_groups)]
    D = np.linalg.norm(Q[:, None, :] - Q[None, :, :], axis=2)
    cost = D * rng.uniform(0.5, 1.5, size=D.shape)  # asymmetric, not metric
    return TourGraph(Q, groups, cost)


def _brute_force_tour(graph, groups):
    best = np.inf
    for order in itertools.permutations(groups):
        best = min(best, graph.best_nodes(order).cost)
    return best


@pytest.mark.parametrize("seed", range(6))
def test_best_nodes_equals_enumerating_every_configuration(seed):
    rng = np.random.default_rng(seed)
    graph = _random_graph(rng, 4, 3)
    order = tuple(rng.permutation(4))
    walk = graph.best_nodes(order)
    ref = min(graph.walk_cost(nodes) for nodes in itertools.product(
        *[graph.groups[g] for g in order]))
    assert walk.cost == pytest.approx(ref, rel=1e-12)
    assert graph.walk_cost(walk.nodes) == pytest.approx(walk.cost, rel=1e-12)
    assert all(n in graph.groups[g] for g, n in zip(order, walk.nodes))


@pytest.mark.parametrize("seed", range(8))
def test_order_search_is_close_to_the_brute_force_optimum(seed):
    """2-opt / or-opt on top of the exact layer choice: within 10% of the optimum over all
    orders on 5-target graphs, and never worse than the given order."""
    rng = np.random.default_rng(100 + seed)
    graph = _random_graph(rng, 5, 3)
    groups = list(range(5))
    walk = search(graph, groups, optimise_order=True)
    opt = _brute_force_tour(graph, groups)
    assert sorted(walk.order) == groups
    assert walk.cost >= opt - 1e-12
    assert walk.cost <= 1.10 * opt
    assert walk.cost <= graph.best_nodes(tuple(groups)).cost + 1e-12


def test_given_order_is_kept():
    graph = _random_graph(np.random.default_rng(3), 4, 2)
    walk = search(graph, [2, 0, 3, 1], optimise_order=False)
    assert walk.order == (2, 0, 3, 1)


def test_nearest_nodes_takes_the_nearest_usable_configuration():
    Q = np.zeros((5, 6))
    Q[1, 0], Q[2, 0], Q[3, 0], Q[4, 0] = 1.0, 2.0, 1.5, 3.0
    graph = TourGraph(Q, [np.array([1, 2]), np.array([3, 4])], np.ones((5, 5)))
    assert graph.nearest_nodes((0, 1)).nodes == (1, 3)
    graph.set_cost(0, 1, np.inf)  # the nearest cannot be reached: the next one serves
    assert graph.nearest_nodes((0, 1)).nodes == (2, 3)
    graph.set_cost(0, 2, np.inf)
    assert graph.nearest_nodes((0, 1)).blocked == 0


def test_add_node_extends_costs_and_group():
    graph = _random_graph(np.random.default_rng(4), 2, 2)
    q = np.full(6, 0.3)
    n = graph.add_node(q, 1, lambda A, B: np.full((len(A), len(B)), 7.0))
    assert n == 5 and n in graph.groups[1]
    assert graph.cost.shape == (6, 6) and graph.cost[0, n] == 7.0 and graph.cost[n, 1] == 7.0
    assert graph.block(-1, 1).shape == (1, 3)


def test_neighbourhood_holds_2opt_and_oropt_moves():
    moves = tour_search._neighbours((0, 1, 2, 3))
    assert (0, 2, 1, 3) in moves  # 2-opt reversal of the middle
    assert (1, 2, 0, 3) in moves  # or-opt: 0 moved after 2
    assert all(sorted(m) == [0, 1, 2, 3] for m in moves)
