"""Space-time A* and SIPP: constraints, reservations and the goal-holding rule."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from planners import GridMap
from planners.grid.instance import Instance
from planners.grid.sipp import Reservations, sipp
from planners.grid.spacetime import ConflictTable, SpaceTimeTable, build_mdd, space_time_astar


def _corridor(length: int = 5) -> GridMap:
    return GridMap(np.ones((1, length), dtype=bool))


def _task(grid: GridMap, start, goals):
    return Instance(grid, [start], [goals]).tasks[0]


def test_unconstrained_path_is_shortest():
    grid = GridMap(np.ones((4, 4), dtype=bool))
    task = _task(grid, (0, 0), [(3, 2)])
    path = space_time_astar(grid.nbrs4, task, SpaceTimeTable(grid.n))
    assert path is not None and len(path) - 1 == 5


def test_vertex_constraint_forces_a_wait():
    grid = _corridor()
    task = _task(grid, (0, 0), [(4, 0)])
    table = SpaceTimeTable(grid.n)
    table.forbid_vertex(int(grid.index[0, 2]), 2)
    path = space_time_astar(grid.nbrs4, task, table)
    assert path is not None and len(path) - 1 == 5
    assert path[2] != grid.index[0, 2]


def test_edge_constraint_is_honoured():
    grid = GridMap(np.ones((2, 3), dtype=bool))
    task = _task(grid, (0, 0), [(2, 0)])
    table = SpaceTimeTable(grid.n)
    a, b = int(grid.index[0, 0]), int(grid.index[0, 1])
    table.forbid_move(a, b, 1)
    path = space_time_astar(grid.nbrs4, task, table)
    assert path is not None and path[1] != b
    assert len(path) - 1 == 3  # one wait beats the 4-step detour


def test_goal_holding_rule_delays_the_finish():
    grid = _corridor()
    task = _task(grid, (0, 0), [(2, 0)])
    table = SpaceTimeTable(grid.n)
    table.forbid_vertex(int(grid.index[0, 2]), 7)
    path = space_time_astar(grid.nbrs4, task, table)
    assert path is not None
    assert len(path) - 1 == 8  # it may only settle on the goal after t = 7


def test_impossible_constraints_return_none_not_hang():
    grid = _corridor(3)
    task = _task(grid, (0, 0), [(2, 0)])
    table = SpaceTimeTable(grid.n)
    table.reserve_path([int(grid.index[0, 1])])  # something parks in the only middle cell
    assert space_time_astar(grid.nbrs4, task, table) is None
    res = Reservations(grid.n)
    res.add_path([int(grid.index[0, 1])])
    assert sipp(grid.nbrs4, task, res) is None


def test_goal_sequence_is_visited_in_order():
    grid = GridMap(np.ones((3, 3), dtype=bool))
    task = _task(grid, (0, 0), [(2, 2), (0, 2), (2, 0)])
    path = space_time_astar(grid.nbrs4, task, SpaceTimeTable(grid.n))
    assert path is not None and len(path) - 1 == 4 + 2 + 4
    cells = [tuple(grid.cells[v]) for v in path]
    assert cells.index((2, 2)) < cells.index((0, 2)) < len(cells) - 1


def test_mdd_levels_of_an_open_grid():
    grid = GridMap(np.ones((3, 3), dtype=bool))
    task = _task(grid, (0, 0), [(2, 2)])
    mdd = build_mdd(grid.nbrs4, task, SpaceTimeTable(grid.n), 4)
    assert [len(level) for level in mdd] == [1, 2, 3, 2, 1]
    assert build_mdd(grid.nbrs4, task, SpaceTimeTable(grid.n), 5)[5] == {int(grid.index[2, 2])}


@st.composite
def reserved_instances(draw):
    rows, cols = draw(st.integers(2, 5)), draw(st.integers(2, 5))
    free = np.ones((rows, cols), dtype=bool)
    for _ in range(draw(st.integers(0, 3))):
        free[draw(st.integers(0, rows - 1)), draw(st.integers(0, cols - 1))] = False
    cells = [(int(c), int(r)) for r, c in np.argwhere(free)]
    if len(cells) < 3:
        free[:] = True
        cells = [(c, r) for r in range(rows) for c in range(cols)]
    grid = GridMap(free)
    picks = draw(st.lists(st.sampled_from(cells), min_size=2, max_size=2, unique=True))
    others = []
    for _ in range(draw(st.integers(0, 2))):
        walk = [grid.id_of(draw(st.sampled_from(cells)))]
        for _ in range(draw(st.integers(0, 6))):
            walk.append(draw(st.sampled_from([*grid.nbrs4[walk[-1]], walk[-1]])))
        others.append(walk)
    return grid, picks[0], picks[1], others


@settings(max_examples=150, deadline=None)
@given(reserved_instances())
def test_sipp_and_space_time_astar_agree(case):
    """Both low levels find the same earliest finish against the same reservations."""
    grid, start, goal, others = case
    task = _task(grid, start, [goal])
    table, res = SpaceTimeTable(grid.n), Reservations(grid.n)
    for walk in others:
        table.reserve_path(walk)
        res.add_path(walk)
    a = space_time_astar(grid.nbrs4, task, table)
    b = sipp(grid.nbrs4, task, res)
    if task.start in {w[0] for w in others}:
        return  # the start itself is reserved at t = 0: not a well-posed instance
    assert (a is None) == (b is None)
    if a is not None and b is not None:
        assert len(a) == len(b)
        for path in (a, b):
            for t, v in enumerate(path):
                for walk in others:
                    at = walk[min(t, len(walk) - 1)]
                    assert at != v, "vertex conflict with a reservation"
                    if t and t < len(walk):
                        swap = walk[t] == path[t - 1] and walk[t - 1] == v != path[t - 1]
                        assert not swap, "swap with a reservation"
            for walk in others:
                for t in range(len(path), len(walk)):
                    assert walk[t] != path[-1], "parked on a cell crossed later"


@settings(max_examples=100, deadline=None)
@given(reserved_instances(), st.integers(0, 3))
def test_a_lower_bound_on_the_cost_keeps_it_and_removal_undoes_a_path(case, slack):
    """``min_cost`` at or below the optimum changes nothing but the search order; a conflict
    table that adds and removes a path is back to empty."""
    grid, start, goal, others = case
    task = _task(grid, start, [goal])
    table = SpaceTimeTable(grid.n)
    for walk in others:
        table.reserve_path(walk)
    plain = space_time_astar(grid.nbrs4, task, table)
    if plain is None:
        return
    cost = len(plain) - 1
    bounded = space_time_astar(grid.nbrs4, task, table, min_cost=max(0, cost - slack))
    assert bounded is not None and len(bounded) - 1 == cost
    cat = ConflictTable(grid.n)
    for walk in others:
        cat.add(walk)
    for walk in others:
        cat.remove(walk)
    assert cat.at == {} and cat.moves == {} and cat.parked == {} and cat.ends == {}
