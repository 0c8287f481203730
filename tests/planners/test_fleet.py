"""Large-fleet solvers (prioritized SIPP, LaCAM, PIBT): valid plans, honest bounds, speed."""

from __future__ import annotations

import itertools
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


@pytest.mark.parametrize("solver", ["lacam", "pibt"])
def test_head_on_agents_pass_through_a_side_pocket(plan_checker, solver):
    """A corridor with one side pocket: two agents heading past each other must use it.

    Plain PIBT livelocks in nearly all of these (each agent wants the other's cell); the
    swap operation makes one retreat to the pocket's branch, wherever it is (between them,
    behind one of them)."""
    goals = [(6, 0), (0, 0)]
    for pocket in range(1, 6):
        free = np.zeros((2, 7), dtype=bool)
        free[0, :] = True
        free[1, pocket] = True
        grid = GridMap(free)
        for a, b in itertools.combinations(range(7), 2):
            starts = [(a, 0), (b, 0)]
            result = FLEET[solver](grid, starts, goals, time_limit=5)
            assert result.status.solved, (pocket, starts, result.message)
            plan_checker(free, starts, [[g] for g in goals], result.paths)


@pytest.mark.parametrize("solver", ["lacam", "pibt"])
def test_200_vehicles_on_the_movingai_warehouse(solver, scen_instance, plan_checker):
    """LaCAM and PIBT (no aisle livelock with the swap operation) plan 200 vehicles."""
    grid, starts, goals = scen_instance("warehouse-10-20-10-2-1", "random-1", 200)
    result = FLEET[solver](grid, starts, goals, time_limit=30, rng=np.random.default_rng(1))
    assert result.status.solved, result.message
    plan_checker(grid.free, starts.tolist(), goals[:, None].tolist(), result.paths)
    assert result.lower_bound is not None
    assert result.lower_bound <= result.sum_of_costs < 3 * result.lower_bound


def test_lacam_is_deterministic_for_a_seed(scen_instance):
    grid, starts, goals = scen_instance("warehouse-10-20-10-2-1", "random-3", 100)
    plans = [lacam(grid, starts, goals, time_limit=30, rng=np.random.default_rng(7)).paths
             for _ in range(2)]
    assert len(plans[0]) == 100
    assert all(np.array_equal(a, b) for a, b in zip(*plans, strict=True))


def test_lacam_proves_a_crowded_pocket_infeasible():
    """Three agents, a T of four cells: the two on the bar can never swap sides."""
    free = np.zeros((2, 3), dtype=bool)
    free[0, :] = True
    free[1, 1] = True
    grid = GridMap(free)
    result = lacam(grid, [(0, 0), (2, 0), (1, 1)], [(2, 0), (0, 0), (1, 1)], time_limit=5)
    assert result.status is PlanStatus.INFEASIBLE, result.message


@st.composite
def tiny_instances(draw):
    rows, cols = draw(st.sampled_from([(1, 4), (2, 2), (2, 3), (3, 3)]))
    free = np.ones((rows, cols), dtype=bool)
    for _ in range(draw(st.integers(0, 2))):
        free[draw(st.integers(0, rows - 1)), draw(st.integers(0, cols - 1))] = False
    cells = [(int(c), int(r)) for r, c in np.argwhere(free)]
    n = draw(st.integers(2, 3))
    if len(cells) < n:
        return None
    starts = draw(st.lists(st.sampled_from(cells), min_size=n, max_size=n, unique=True))
    goals = draw(st.lists(st.sampled_from(cells), min_size=n, max_size=n, unique=True))
    return free, starts, goals


@settings(max_examples=40, deadline=None)
@given(tiny_instances())
def test_lacam_is_complete_on_tiny_instances(plan_checker, joint_optimum, case):
    """LaCAM solves exactly the instances a joint-state search can (and proves the rest)."""
    if case is None:
        return
    free, starts, goals = case
    result = lacam(GridMap(free), starts, goals, time_limit=30)
    solvable = joint_optimum(free, starts, goals) is not None
    assert result.status.solved == solvable, result.message
    if solvable:
        plan_checker(free, starts, [[g] for g in goals], result.paths)
    else:
        assert result.status is PlanStatus.INFEASIBLE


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
