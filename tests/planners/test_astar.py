"""A*: equals BFS (4-connected), networkx Dijkstra and the .scen optimal lengths (8)."""

from __future__ import annotations

import math

import networkx as nx
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from planners import GridMap, InstanceError, PlanStatus, astar, free_space_graph
from planners.scen import load_grid, load_scen
from warehouse.distances import bfs_distances


@st.composite
def grids(draw, max_side: int = 9):
    rows = draw(st.integers(2, max_side))
    cols = draw(st.integers(2, max_side))
    bits = draw(st.lists(st.booleans(), min_size=rows * cols, max_size=rows * cols))
    free = ~np.array(bits, dtype=bool).reshape(rows, cols) | (np.arange(rows * cols).reshape(
        rows, cols) % 3 == 0)
    cells = np.argwhere(free)
    a = draw(st.integers(0, len(cells) - 1))
    b = draw(st.integers(0, len(cells) - 1))
    return free, (int(cells[a][1]), int(cells[a][0])), (int(cells[b][1]), int(cells[b][0]))


@settings(max_examples=150, deadline=None)
@given(grids())
def test_astar_4_equals_bfs(case):
    free, start, goal = case
    result = astar(GridMap(free), start, goal, connectivity=4)
    expected = bfs_distances(free, np.array([start]))[0, goal[1], goal[0]]
    if expected < 0:
        assert result.status is PlanStatus.INFEASIBLE
    else:
        assert result.status is PlanStatus.OPTIMAL
        assert result.sum_of_costs == expected
        assert len(result.paths[0]) == expected + 1


@settings(max_examples=100, deadline=None)
@given(grids())
def test_astar_8_equals_networkx_dijkstra(case):
    free, start, goal = case
    grid = GridMap(free)
    result = astar(grid, start, goal, connectivity=8)
    graph = free_space_graph(grid, connectivity=8)
    try:
        expected = nx.dijkstra_path_length(graph, start, goal, weight="weight")
    except nx.NetworkXNoPath:
        assert result.status is PlanStatus.INFEASIBLE
        return
    assert result.sum_of_costs == pytest.approx(expected)
    path = result.paths[0]
    for (c0, r0), (c1, r1) in zip(path[:-1].tolist(), path[1:].tolist(), strict=True):
        assert max(abs(c1 - c0), abs(r1 - r0)) == 1
        if c0 != c1 and r0 != r1:  # a diagonal: both side cells free (no corner cutting)
            assert free[r0, c1] and free[r1, c0]


@pytest.mark.parametrize(
    "map_name", ["empty-16-16", "random-32-32-10", "room-32-32-4", "maze-32-32-2",
                 "warehouse-10-20-10-2-1"]
)
def test_astar_8_matches_scen_optimal_lengths(map_name, mapf_data):
    base = mapf_data
    grid = load_grid(base / f"{map_name}.map")
    agents = load_scen(base / f"{map_name}-random-1.scen")[:120]
    for agent in agents:
        result = astar(grid, agent.start, agent.goal, connectivity=8)
        assert result.status is PlanStatus.OPTIMAL
        assert math.isclose(result.sum_of_costs, agent.optimal_length, abs_tol=1e-6)


def test_free_space_graph_matches_grid():
    free = np.ones((3, 4), dtype=bool)
    free[1, 1] = False
    g4 = free_space_graph(GridMap(free), 4)
    g8 = free_space_graph(GridMap(free), 8)
    assert g4.number_of_nodes() == 11
    assert g4.number_of_edges() == 13
    # diagonals around the blocked cell would cut its corner, so only the (2,1)-(3,0) kind remain
    assert g8.number_of_edges() == 13 + 4
    assert all(d["weight"] in (1.0, math.sqrt(2)) for *_, d in g8.edges(data=True))


def test_bad_cells_raise():
    free = np.ones((3, 3), dtype=bool)
    free[1, 1] = False
    grid = GridMap(free)
    with pytest.raises(InstanceError, match="blocked"):
        astar(grid, (1, 1), (0, 0))
    with pytest.raises(InstanceError, match="outside"):
        astar(grid, (0, 0), (5, 0))
    with pytest.raises(InstanceError, match="connectivity"):
        astar(grid, (0, 0), (2, 2), connectivity=6)


@settings(max_examples=60, deadline=None)
@given(grids())
def test_grid_distance_tables_equal_networkx_breadth_first_lengths(case):
    free, _, _ = case
    grid = GridMap(free)
    graph = nx.Graph()
    graph.add_nodes_from(range(grid.n))
    for i, (c, r) in enumerate(grid.cells):
        for dc, dr in ((1, 0), (0, 1)):
            if r + dr < grid.rows and c + dc < grid.cols and grid.index[r + dr, c + dc] >= 0:
                graph.add_edge(i, int(grid.index[r + dr, c + dc]))
    sources = list(range(0, grid.n, 2))
    table = grid.distances(sources)
    for row, source in zip(table, sources, strict=True):
        lengths = nx.single_source_shortest_path_length(graph, source)
        assert row.tolist() == [lengths.get(i, -1) for i in range(grid.n)]
