"""CBS: optimal (equals brute force), conflict-free, bounded below, fails fast and cleanly."""

from __future__ import annotations

import time

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from planners import CBSConfig, GridMap, PlanStatus, astar, cbs, solve
from planners.grid.cbs import solve_cbs
from planners.grid.cbs_heuristics import min_vertex_cover
from planners.grid.ecbs import ECBSConfig
from planners.grid.instance import Instance

ABLATIONS = {
    "full": CBSConfig(),
    "no-prioritize": CBSConfig(prioritize=False),
    "no-bypass": CBSConfig(bypass=False),
    "no-heuristic": CBSConfig(heuristic="none"),
    "cg": CBSConfig(heuristic="cg"),
    "dg": CBSConfig(heuristic="dg"),
    "no-cat": CBSConfig(conflict_avoidance=False),
    "no-target": CBSConfig(target_reasoning=False),
    "no-rectangle": CBSConfig(rectangle_reasoning=False),
    "no-corridor": CBSConfig(corridor_reasoning=False),
    "plain": CBSConfig(False, False, "none", False, False, False, False),
}


@st.composite
def tiny_instances(draw):
    rows, cols = draw(st.integers(2, 4)), draw(st.integers(2, 4))
    free = np.ones((rows, cols), dtype=bool)
    for _ in range(draw(st.integers(0, 3))):
        free[draw(st.integers(0, rows - 1)), draw(st.integers(0, cols - 1))] = False
    cells = [(int(c), int(r)) for r, c in np.argwhere(free)]
    n = draw(st.integers(2, 3 if rows * cols <= 9 else 2))
    if len(cells) < n + 1:
        free[:] = True
        cells = [(c, r) for r in range(rows) for c in range(cols)]
    starts = draw(st.lists(st.sampled_from(cells), min_size=n, max_size=n, unique=True))
    goals = draw(st.lists(st.sampled_from(cells), min_size=n, max_size=n, unique=True))
    return free, starts, goals


@settings(max_examples=100, deadline=None)
@given(tiny_instances(), st.sampled_from(sorted(ABLATIONS)))
def test_cbs_equals_brute_force(joint_optimum, plan_checker, case, variant):
    free, starts, goals = case
    grid = GridMap(free)
    expected = joint_optimum(free, starts, goals)
    limit = 0.2 if expected is None else 5.0  # unsolvable ones may only time out
    result = cbs(grid, starts, goals, time_limit=limit, config=ABLATIONS[variant])
    if expected is None:
        assert result.status in (PlanStatus.INFEASIBLE, PlanStatus.TIMEOUT)
        return
    if result.status is PlanStatus.TIMEOUT:
        # CBS is exponential even on some 3 x 3 cases with three agents; it must then say so
        # and keep an honest bound, never return a worse plan.
        assert result.paths == () and result.lower_bound <= expected
        return
    assert result.status is PlanStatus.OPTIMAL
    assert result.sum_of_costs == expected
    plan_checker(free, starts, [[g] for g in goals], result.paths)
    singles = sum(astar(grid, s, g).sum_of_costs for s, g in zip(starts, goals, strict=True))
    assert result.sum_of_costs >= singles
    assert result.makespan == max(len(p) - 1 for p in result.paths)


@pytest.mark.parametrize(
    ("map_name", "k"), [("empty-8-8", 12), ("random-32-32-10", 15), ("room-32-32-4", 10)]
)
def test_cbs_on_benchmark_scenarios(map_name, k, scen_instance, plan_checker):
    grid, starts, goals = scen_instance(map_name, "random-1", k)
    costs = set()
    for variant in ("full", "no-prioritize", "no-bypass", "no-heuristic", "cg", "no-cat",
                    "no-target", "no-rectangle", "no-corridor"):
        result = cbs(grid, starts, goals, time_limit=20, config=ABLATIONS[variant])
        assert result.status is PlanStatus.OPTIMAL, variant
        plan_checker(grid.free, starts.tolist(), goals[:, None].tolist(), result.paths)
        costs.add(result.sum_of_costs)
        singles = sum(astar(grid, s, g).sum_of_costs for s, g in zip(starts, goals, strict=True))
        assert result.sum_of_costs >= singles
        assert result.lower_bound == result.sum_of_costs
    assert len(costs) == 1, "every improvement must keep the optimum"


def test_goal_walled_off_is_infeasible_fast():
    free = np.ones((5, 5), dtype=bool)
    free[3, :] = False
    began = time.perf_counter()
    result = cbs(GridMap(free), [(0, 0), (4, 0)], [(1, 1), (2, 4)], time_limit=30)
    assert result.status is PlanStatus.INFEASIBLE
    assert "unreachable" in result.message
    assert time.perf_counter() - began < 1.0


def test_shared_goal_and_start_are_infeasible():
    grid = GridMap(np.ones((4, 4), dtype=bool))
    assert cbs(grid, [(0, 0), (3, 3)], [(1, 1), (1, 1)]).status is PlanStatus.INFEASIBLE
    assert cbs(grid, [(0, 0), (0, 0)], [(1, 1), (2, 2)]).status is PlanStatus.INFEASIBLE


def test_corridor_swap_times_out_at_the_limit():
    """Two agents must swap in a 1-wide corridor: unsolvable, and CBS cannot prove it."""
    grid = GridMap(np.ones((1, 4), dtype=bool))
    began = time.perf_counter()
    result = cbs(grid, [(0, 0), (3, 0)], [(3, 0), (0, 0)], time_limit=0.5)
    elapsed = time.perf_counter() - began
    assert result.status is PlanStatus.TIMEOUT
    assert 0.5 <= elapsed < 1.5
    assert result.paths == () and result.sum_of_costs is None
    assert result.lower_bound is not None and result.lower_bound >= 6


def test_goal_sequences_are_visited_in_order(plan_checker):
    free = np.ones((4, 5), dtype=bool)
    free[1, 1:4] = False
    grid = GridMap(free)
    starts = [(0, 0), (4, 3)]
    seqs = [[(4, 0), (4, 3), (0, 3)], [(0, 0), (2, 0)]]
    result = solve_cbs(Instance(grid, starts, seqs), time_limit=10)
    assert result.status is PlanStatus.OPTIMAL
    plan_checker(free, starts, seqs, result.paths)


def test_min_vertex_cover():
    assert min_vertex_cover(set()) == 0
    assert min_vertex_cover({(0, 1), (1, 2), (2, 3)}) == 2
    assert min_vertex_cover({(0, 1), (0, 2), (0, 3)}) == 1
    triangle = {(0, 1), (1, 2), (0, 2)}
    assert min_vertex_cover(triangle) == 2
    big = {(i, i + 1) for i in range(60)}  # matching bound: never above the optimum (30)
    assert 1 <= min_vertex_cover(big) <= 30


@settings(max_examples=60, deadline=None)
@given(tiny_instances(), st.sampled_from([1.0, 1.2, 2.0]))
def test_ecbs_respects_its_bound(joint_optimum, plan_checker, case, weight):
    """ECBS costs at most w times the optimum and its lower bound never exceeds it."""
    free, starts, goals = case
    expected = joint_optimum(free, starts, goals)
    limit = 0.2 if expected is None else 5.0
    result = solve(GridMap(free), starts, goals, solver="ecbs", time_limit=limit,
                   config=ECBSConfig(weight))
    if expected is None or result.status is PlanStatus.TIMEOUT:
        assert not result.status.solved
        assert expected is None or result.lower_bound <= expected
        return
    assert result.status.solved, result.message
    plan_checker(free, starts, [[g] for g in goals], result.paths)
    assert result.sum_of_costs <= weight * expected + 1e-9
    assert result.lower_bound is not None and result.lower_bound <= expected
    if weight == 1.0:
        assert result.sum_of_costs == expected


def test_ecbs_on_the_warehouse(scen_instance, plan_checker):
    grid, starts, goals = scen_instance("warehouse-10-20-10-2-1", "random-1", 25)
    result = solve(grid, starts, goals, solver="ecbs", time_limit=20, config=ECBSConfig(1.5))
    assert result.status.solved
    assert result.sum_of_costs <= 1.5 * result.lower_bound
    plan_checker(grid.free, starts.tolist(), goals[:, None].tolist(), result.paths)
