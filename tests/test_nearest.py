"""Nearest-neighbour search: the k-d tree with a brute-force tail finds the brute-force scan's node."""

from __future__ import annotations

import numpy as np
import pytest

from manip_planner.errors import InvalidParameterError
from manip_planner.planners import BruteForceNeighbors, KDTreeNeighbors, Tree
from manip_planner.planners.nearest import KD_TREE_MIN_SIZE


@pytest.mark.parametrize("dof, tail_fraction", [(7, 1.0), (7, 0.125), (2, 0.125), (3, 0.5)])
def test_kd_tree_and_scan_agree_while_the_tree_grows(dof, tail_fraction):
    rng = np.random.default_rng(dof)
    nodes = rng.uniform(-np.pi, np.pi, (3000, dof))
    brute, kd = BruteForceNeighbors(), KDTreeNeighbors(min_size=16, tail_fraction=tail_fraction)
    checked = 0
    for n in range(1, len(nodes) + 1, 7):
        for q in rng.uniform(-3.5, 3.5, (2, dof)):
            i, j = brute.nearest(nodes[:n], q), kd.nearest(nodes[:n], q)
            d = np.linalg.norm(nodes[:n] - q, axis=1)
            assert d[j] == d.min() and (i == j or d[i] == d[j]), (n, i, j)  # the same node, ties aside
            checked += 1
    assert kd.builds > 3 and checked > 800
    # queries on nodes themselves (distance 0) and far outside the cloud
    for q in (nodes[123], nodes[-1], np.full(dof, 50.0)):
        assert brute.nearest(nodes, q) == kd.nearest(nodes, q)


def test_ties_go_to_the_lower_index_between_the_kd_tree_and_the_tail():
    nodes = np.zeros((40, 2))
    nodes[:, 0] = np.arange(40)
    nodes[35] = nodes[3]  # a duplicate in the tail of a k-d tree over the first 32 rows
    kd = KDTreeNeighbors(min_size=32, tail_fraction=1.0)  # k-d tree over rows 0-31, rows 32-39 scanned
    assert kd.nearest(nodes[:32], nodes[3]) == 3
    assert kd.nearest(nodes, nodes[3]) == 3 and kd.builds == 1 and BruteForceNeighbors().nearest(nodes, nodes[3]) == 3


def test_small_trees_are_scanned_and_bad_settings_refused():
    kd = KDTreeNeighbors()
    rng = np.random.default_rng(0)
    nodes = rng.normal(size=(KD_TREE_MIN_SIZE - 1, 7))
    kd.nearest(nodes, nodes[0])
    assert kd.builds == 0
    kd.nearest(np.vstack([nodes, nodes[:1]]), nodes[0])
    assert kd.builds == 1
    with pytest.raises(InvalidParameterError):
        KDTreeNeighbors(tail_fraction=0.0)


def test_a_tree_uses_its_neighbour_search():
    rng = np.random.default_rng(1)
    pts = rng.normal(size=(5000, 7))
    a, b = Tree(pts[0], neighbors=BruteForceNeighbors()), Tree(pts[0])
    for q in pts[1:]:
        a.add(q, a.nearest(q))
        b.add(q, b.nearest(q))
    assert isinstance(b.neighbors, KDTreeNeighbors) and b.neighbors.builds > 0
    np.testing.assert_array_equal(a.export().parents, b.export().parents)
    assert a.nearest_queries == b.nearest_queries == 4999
