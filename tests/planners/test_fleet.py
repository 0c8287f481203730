"""Large-fleet solvers (prioritized SIPP, LaCAM, PIBT): valid plans, honest bounds, speed."""

from __future__ import annotations

import time

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from planners import GridMap, PlanStatus, lacam, pibt, prioritized, solve
from planners.grid.fleet import solve_lacam
from planners.grid.instance import Instance

FLEET = {"pp": prioritized, "lacam": lacam, "pibt": pibt}


@pytest.mark.parametrize("solver", sorted(FLEET))
def test_fleet_plans_are_valid_on_the_warehouse(solver, scen_instance, plan_checker):
    grid, starts, goals = scen_instance("warehouse-10-20-10-2-1", "random-2", 60)
    result = FLEET[solver](grid, starts, goals, time_limit=20, rng=np.random.default_rng(3))
    assert result.status.solved, result.message
    plan_checker(grid.free, starts.tolist(), goals[:, None].tolist(), result.paths)
    assert result.lower_bound is not None
    assert result.lower_bound <= result.sum_of_costs
    assert result.suboptimality is not None and result.suboptimality >= 1.0


def test_pp_meets_the_200_vehicle_target(scen_instance, plan_checker):
    """200 vehicles on warehouse-10-20-10-2-1: under 10 s and within 1.5x the lower bound."""
    grid, starts, goals = scen_instance("warehouse-10-20-10-2-1", "random-1", 200)
    began = time.perf_counter()
    result = solve(grid, starts, goals, solver="pp", time_limit=10)
    assert time.perf_counter() - began < 10
    assert result.status.solved
    assert result.suboptimality is not None and result.suboptimality <= 1.5
    plan_checker(grid.free, starts.tolist(), goals[:, None].tolist(), result.paths)


@st.composite
def small_instances(draw):
    rows, cols = draw(st.integers(3, 6)), draw(st.integers(3, 6))
    free = np.ones((rows, cols), dtype=bool)
    for _ in range(draw(st.integers(0, 4))):
        free[draw(st.integers(0, rows - 1)), draw(st.integers(0, cols - 1))] = False
    cells = [(int(c), int(r)) for r, c in np.argwhere(free)]
    n = draw(st.integers(2, max(2, min(6, len(cells) // 2))))
    if len(cells) < n:
        return None
    starts = draw(st.lists(st.sampled_from(cells), min_size=n, max_size=n, unique=True))
    goals = draw(st.lists(st.sampled_from(cells), min_size=n, max_size=n, unique=True))
    return free, starts, goals


@settings(max_examples=60, deadline=None)
@given(small_instances(), st.sampled_from(sorted(FLEET)))
def test_fleet_plans_are_valid_or_honest_failures(plan_checker, case, solver):
    if case is None:
        return
    free, starts, goals = case
    result = FLEET[solver](GridMap(free), starts, goals, time_limit=0.5)
    if result.status.solved:
        plan_checker(free, starts, [[g] for g in goals], result.paths)
        assert result.lower_bound is not None and result.sum_of_costs >= result.lower_bound
    else:
        assert result.paths == ()


def test_lacam_proves_a_corridor_swap_infeasible():
    grid = GridMap(np.ones((1, 4), dtype=bool))
    result = lacam(grid, [(0, 0), (3, 0)], [(3, 0), (0, 0)], time_limit=5)
    assert result.status is PlanStatus.INFEASIBLE


def test_lacam_solves_where_pibt_livelocks(plan_checker):
    """A T-junction: two agents must pass each other using the side pocket."""
    free = np.zeros((2, 5), dtype=bool)
    free[0, :] = True
    free[1, 2] = True
    grid = GridMap(free)
    starts, goals = [(0, 0), (4, 0)], [(4, 0), (0, 0)]
    result = lacam(grid, starts, goals, time_limit=5)
    assert result.status.solved
    plan_checker(free, starts, [[g] for g in goals], result.paths)


def test_multi_goal_lacam(plan_checker):
    grid = GridMap(np.ones((4, 4), dtype=bool))
    starts = [(0, 0), (3, 3)]
    seqs = [[(3, 0), (0, 3)], [(0, 3), (3, 0), (2, 2)]]
    result = solve_lacam(Instance(grid, starts, seqs), time_limit=5)
    assert result.status.solved
    plan_checker(grid.free, starts, seqs, result.paths)


def test_pp_infeasible_and_timeout_are_statuses():
    free = np.ones((3, 3), dtype=bool)
    free[1, :] = False
    grid = GridMap(free)
    assert prioritized(grid, [(0, 0)], [(0, 2)]).status is PlanStatus.INFEASIBLE
    corridor = GridMap(np.ones((1, 4), dtype=bool))
    began = time.perf_counter()
    result = prioritized(corridor, [(0, 0), (3, 0)], [(3, 0), (0, 0)], time_limit=0.3)
    assert result.status is PlanStatus.TIMEOUT
    assert time.perf_counter() - began < 1.0
