"""The PRM* roadmap export: a networkx graph of valid nodes and collision-free edges."""

from __future__ import annotations

import math

import networkx as nx
import pytest

from planners.errors import InstanceError
from planners.sampling.roadmap import prm_roadmap
from planners.sampling.visibility import visibility_shortest_path
from warehouse.geometry import FREE, CollisionWorld
from warehouse.scenarios import builtin_layout


def test_roadmap_nodes_and_edges_are_free_and_shortest_paths_respect_the_optimum():
    layout = builtin_layout("simple-fixed")
    graph = prm_roadmap(layout, time_limit=0.3, seed=1)
    world = CollisionWorld(layout)
    assert graph.number_of_nodes() > 100 and graph.number_of_edges() > graph.number_of_nodes()
    pos = nx.get_node_attributes(graph, "pos")
    assert all(world.footprint(*p) == FREE for p in pos.values())
    for a, b, length in graph.edges(data="weight"):
        assert world.segment(pos[a], pos[b]) == FREE
        assert length == pytest.approx(math.dist(pos[a], pos[b]))
    largest = max(nx.connected_components(graph), key=len)
    assert len(largest) > 0.95 * graph.number_of_nodes()
    a, b = sorted(largest)[:2]
    roadmap_length = nx.shortest_path_length(graph, a, b, weight="weight")
    shortest = visibility_shortest_path(layout, pos[a], pos[b])
    assert shortest is not None and roadmap_length >= shortest[0] - 1e-6


def test_static_discs_keep_the_roadmap_away_and_bad_budgets_are_refused():
    layout = builtin_layout("dynamic")
    disc = (6.0, 6.0, 1.0)
    graph = prm_roadmap(layout, time_limit=0.1, seed=2, static_discs=[disc])
    for x, y in nx.get_node_attributes(graph, "pos").values():
        assert math.dist((x, y), disc[:2]) > disc[2] + layout.vehicle_radius
    with pytest.raises(InstanceError, match="time_limit"):
        prm_roadmap(layout, time_limit=0)
