"""Paths to env actions and back; typed results."""

from __future__ import annotations

import numpy as np
import pytest

from planners import PathError, PlanResult, PlanStatus, actions_to_paths, paths_to_actions
from planners.errors import InstanceError
from planners.grid.conflicts import first_conflict
from warehouse.actions import EAST, NORTH, SOUTH, WAIT, WEST


def test_round_trip_pads_finished_vehicles_with_waits():
    paths = [np.array([[0, 0], [1, 0], [1, 1]]), np.array([[3, 3], [3, 2], [2, 2], [2, 2], [1, 2]])]
    actions = paths_to_actions(paths)
    assert actions.shape == (4, 2)
    assert actions[:, 0].tolist() == [EAST, SOUTH, WAIT, WAIT]
    assert actions[:, 1].tolist() == [NORTH, WEST, WAIT, WEST]
    replay = actions_to_paths(np.array([[0, 0], [3, 3]]), actions)
    assert replay[:, 0].tolist()[:3] == paths[0].tolist()
    assert replay[:, 1].tolist() == paths[1].tolist()


def test_jumps_and_bad_actions_raise():
    with pytest.raises(PathError, match="jumps"):
        paths_to_actions([np.array([[0, 0], [1, 1]])])
    with pytest.raises(PathError, match="jumps"):
        paths_to_actions([np.array([[0, 0], [2, 0]])])
    with pytest.raises(PathError, match="no paths"):
        paths_to_actions([])
    with pytest.raises(PathError):
        actions_to_paths(np.zeros((1, 2)), np.array([[7]]))


def test_first_conflict_finds_vertex_and_swap():
    a = np.array([[0, 0], [1, 0], [2, 0]])
    b = np.array([[2, 0], [1, 0]])
    hit = first_conflict([a, b])
    assert hit is not None and hit.kind == "vertex" and hit.time == 1
    c = np.array([[1, 0], [0, 0]])
    d = np.array([[0, 0], [1, 0]])
    hit = first_conflict([c, d])
    assert hit is not None and hit.kind == "swap" and hit.time == 1 and hit.agents == (0, 1)
    parked = np.array([[5, 5]])
    assert first_conflict([a, parked]) is None
    assert first_conflict([np.array([[0, 0], [0, 1], [0, 2]]), np.array([[0, 2]])]).kind == "vertex"


def test_results_are_frozen_and_validated():
    result = PlanResult(PlanStatus.SOLVED, "x", paths=([[0, 0], [0, 1]],), sum_of_costs=1.0,
                        makespan=1, lower_bound=1.0)
    assert not result.paths[0].flags.writeable
    with pytest.raises(AttributeError):
        result.status = PlanStatus.TIMEOUT  # type: ignore[misc]
    assert result.suboptimality == 1.0
    assert result.to_dict()["paths"] == [[[0, 0], [0, 1]]]
    with pytest.raises(InstanceError):
        PlanResult(PlanStatus.OPTIMAL, "x")
    with pytest.raises(InstanceError):
        PlanResult(PlanStatus.SOLVED, "x", paths=(np.zeros((3,)),), sum_of_costs=0.0)
