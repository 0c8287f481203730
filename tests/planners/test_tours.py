"""Cargo tours: exact assignment equals brute force; plans run in the env collision-free."""

from __future__ import annotations

import itertools

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

import warehouse  # noqa: F401  (registers the env ids)
from planners import (
    GridMap,
    InstanceError,
    PlanStatus,
    assign_tours,
    paths_to_actions,
    plan_cargo_tours,
)
from planners.grid.auto import CBS_MAX_VEHICLES, AutoConfig
from planners.grid.tour_bounds import makespan_lower_bound, total_lower_bound
from planners.registry import tour_planners
from warehouse.env import WarehouseEnv
from warehouse.scenarios import get_scenario


def _all_lengths(dvc: np.ndarray, dcc: np.ndarray):
    """Every assignment's tour lengths, each tour in its shortest order."""
    m, k = dvc.shape
    for owner in itertools.product(range(m), repeat=k):
        lengths = []
        for v in range(m):
            mine = [c for c in range(k) if owner[c] == v]
            shortest = min(
                (dvc[v, p[0]] + sum(dcc[a, b] for a, b in zip(p, p[1:], strict=False))
                 for p in itertools.permutations(mine)), default=0,
            ) if mine else 0
            lengths.append(int(shortest))
        yield lengths


def _brute_force(dvc: np.ndarray, dcc: np.ndarray) -> tuple[int, int]:
    return min((max(lengths), sum(lengths)) for lengths in _all_lengths(dvc, dcc))


@st.composite
def metric_instances(draw):
    m, k = draw(st.integers(1, 3)), draw(st.integers(1, 5))
    points = draw(st.lists(st.tuples(st.integers(0, 9), st.integers(0, 9)),
                           min_size=m + k, max_size=m + k))
    p = np.array(points)
    d = np.abs(p[:, None, :] - p[None, :, :]).sum(-1)
    return d[:m, m:], d[m:, m:]


@settings(max_examples=200, deadline=None)
@given(metric_instances())
@example((np.array([[2, 3, 4], [3, 2, 5], [3, 4, 3]]),
          np.array([[0, 1, 2], [1, 0, 3], [2, 3, 0]])))  # a prefix-greedy DP got (3, 7)
def test_exact_assignment_equals_brute_force(case):
    dvc, dcc = case
    result = assign_tours(dvc, dcc)
    assert result.exact
    assert (result.makespan, result.total) == _brute_force(dvc, dcc)
    assert sorted(c for t in result.tours for c in t) == list(range(dcc.shape[0]))
    assert result.makespan_lower_bound == result.makespan


@settings(max_examples=100, deadline=None)
@given(metric_instances())
def test_lower_bounds_hold_for_every_assignment(case):
    dvc, dcc = case
    every = list(_all_lengths(dvc, dcc))
    total = total_lower_bound(dvc, dcc, upper=min(sum(x) for x in every))
    assert total <= min(sum(x) for x in every)
    assert total >= total_lower_bound(dvc, dcc, rounds=0)  # never below the spanning tree
    assert makespan_lower_bound(dvc, total) <= min(max(x) for x in every)


@settings(max_examples=10, deadline=None)
@given(st.integers(0, 10_000), st.integers(2, 16), st.integers(11, 60))
def test_fleet_heuristic_partitions_the_cargo(seed, m, k):
    rng = np.random.default_rng(seed)
    p = rng.integers(0, 40, size=(m + k, 2))
    d = np.abs(p[:, None, :] - p[None, :, :]).sum(-1)
    result = assign_tours(d[:m, m:], d[m:, m:], time_limit=2.0, restarts=40, rng=rng)
    assert sorted(c for t in result.tours for c in t) == list(range(k))
    assert result.lengths == tuple(
        int(d[v, m + t[0]] + sum(d[m + a, m + b] for a, b in zip(t, t[1:], strict=False)))
        if t else 0 for v, t in enumerate(result.tours))
    assert result.makespan_lower_bound <= result.makespan
    assert result.total_lower_bound <= result.total


@settings(max_examples=15, deadline=None)
@given(st.integers(0, 10_000))
def test_heuristic_assignment_bounds_hold(seed):
    rng = np.random.default_rng(seed)
    p = rng.integers(0, 30, size=(3 + 16, 2))
    d = np.abs(p[:, None, :] - p[None, :, :]).sum(-1)
    result = assign_tours(d[:3, 3:], d[3:, 3:], time_limit=0.5, rng=rng)
    assert not result.exact
    assert sorted(c for t in result.tours for c in t) == list(range(16))
    assert result.makespan_lower_bound <= result.makespan
    assert result.total_lower_bound <= result.total
    assert result.makespan == max(result.lengths)


def test_unreachable_cargo_is_an_error():
    with pytest.raises(InstanceError, match="cannot be reached"):
        assign_tours(np.array([[3, -1]]), np.array([[0, -1], [-1, 0]]))


def _run(env_id: str, seed: int, solver: str = "auto") -> tuple[dict, object]:
    env = gym.make(env_id)
    _, info = env.reset(seed=seed)
    layout = env.unwrapped.current_layout()
    assert (layout.vehicle_cells() == info["positions"]).all()
    result = plan_cargo_tours(layout, time_limit=20, solver=solver)
    assert result.status.solved, result.message
    episode = None
    for joint in paths_to_actions(result.paths):
        *_, terminated, truncated, info = env.step(joint)
        if terminated or truncated:
            episode = info["metrics"]
            break
    env.close()
    assert episode is not None, "the plan ended before the episode did"
    return episode, result


@pytest.mark.parametrize(
    ("env_id", "seeds"),
    [("warehouse/SimpleFixed-v0", [0]), ("warehouse/ComplexFixed-v0", [0]),
     ("warehouse/Dynamic-v0", [0, 1, 2, 3, 4])],
)
def test_cargo_tours_complete_every_scenario_without_collisions(env_id, seeds):
    for seed in seeds:
        episode, result = _run(env_id, seed)
        assert episode["collisions"] == 0
        assert episode["completion_rate"] == 1.0
        assert episode["steps"] <= result.makespan
        assert result.lower_bound <= result.sum_of_costs


@pytest.mark.parametrize("solver", tour_planners())
def test_every_tour_solver_completes_complex_fixed(solver):
    episode, result = _run("warehouse/ComplexFixed-v0", 0, solver)
    assert episode["collisions"] == 0 and episode["completion_rate"] == 1.0


def test_single_vehicle_tours_are_optimal(plan_checker):
    layout = get_scenario("simple-fixed").layout
    result = plan_cargo_tours(layout, time_limit=10)
    assert result.status is PlanStatus.OPTIMAL
    assert result.assignment is not None and result.assignment.exact
    assert result.sum_of_costs == result.assignment.total == result.lower_bound
    cargo = layout.cargo_cells()
    seqs = [cargo[list(t)].tolist() for t in result.tours]
    plan_checker(GridMap.from_layout(layout).free, layout.vehicle_cells().tolist(), seqs,
                 result.paths)


def test_bad_solver_name_raises():
    with pytest.raises(InstanceError, match="unknown tours planner 'magic'; choose one of"):
        plan_cargo_tours(get_scenario("simple-fixed").layout, solver="magic")


@pytest.mark.parametrize(("vehicles", "solver"), [(8, "tours+cbs"),
                                                  (CBS_MAX_VEHICLES + 8, "tours+pp")])
def test_auto_picks_the_solver_by_fleet_size(vehicles, solver, plan_checker):
    env = WarehouseEnv(scenario="procedural", n_vehicles=vehicles, n_cargo=2 * vehicles,
                       min_size=40, max_size=40)
    env.reset(seed=3)
    layout = env.current_layout()
    result = plan_cargo_tours(layout, time_limit=20)
    assert result.solver == solver and result.status.solved
    assert result.lower_bound <= result.sum_of_costs
    assert result.assignment.makespan_lower_bound <= result.makespan
    cargo = layout.cargo_cells()
    seqs = [cargo[list(t)].tolist() if t else [start]
            for t, start in zip(result.tours, layout.vehicle_cells().tolist(), strict=True)]
    plan_checker(GridMap.from_layout(layout).free, layout.vehicle_cells().tolist(), seqs,
                 result.paths)


def test_auto_falls_back_when_cbs_runs_out_of_its_share():
    layout = get_scenario("complex-fixed").layout
    result = plan_cargo_tours(layout, time_limit=10, config=AutoConfig(cbs_share=1e-9))
    assert result.solver == "tours+pp" and result.stats["fallbacks"] == 1
    assert result.status.solved
    timeout = plan_cargo_tours(layout, time_limit=0)
    assert timeout.status is PlanStatus.TIMEOUT and timeout.solver == "tours+cbs"
