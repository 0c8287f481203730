"""Paths to actions for both motion models, space-time scheduling, and OMPL expert tours."""

from __future__ import annotations

import numpy as np
import pytest

from planners.continuous.fleet import plan_ompl_tours
from planners.continuous.lattice import path_to_lattice_actions
from planners.continuous.model import FreeSpace, Unicycle
from planners.continuous.timing import schedule
from planners.continuous.tracker import track_path
from planners.result import PlanStatus
from warehouse.actions import NOOP
from warehouse.env import WarehouseEnv
from warehouse.layout import Box, Layout
from warehouse.scenarios import PAPER_SCENARIOS as SCENARIOS
from warehouse.scenarios import EnvConfig, builtin_layout

CONTINUOUS = EnvConfig(motion="continuous")


def replay(layout: Layout, config: EnvConfig, actions: np.ndarray) -> dict:
    """The episode metrics of ``actions`` stepped in the env (collisions end nothing)."""
    env = WarehouseEnv(scenario=None, layout=layout, motion=config.motion,
                       reset_on_collision=False, max_steps=len(actions) + 1)
    env.reset(seed=0)
    for joint in actions:
        _, _, terminated, truncated, info = env.step(joint)
        if terminated or truncated:
            return info["metrics"]
    return {"collisions": -1, "completion_rate": 0.0}


def test_tracker_reaches_the_goal_through_a_gap_without_collisions():
    layout = Layout(name="gap", size=(8.0, 5.0), vehicles=((1.5, 2.5),), cargo=((6.5, 2.5),),
                    obstacles=(Box(center=(4.0, 1.0), size=(1.0, 2.0)),
                               Box(center=(4.0, 4.1), size=(1.0, 1.8))))
    model = Unicycle.of(layout, CONTINUOUS)
    space = FreeSpace(layout, model.radius + 1e-3)
    path = np.array([[1.5, 2.5], [4.0, 2.6], [6.5, 2.5]])
    tracked = track_path(space, model, (1.5, 2.5, 0), path, model.pick_radius - 1e-3)
    assert tracked is not None and len(tracked.actions) >= 10
    episode = replay(layout, CONTINUOUS, np.array(tracked.actions)[:, None])
    assert episode["collisions"] == 0 and episode["completion_rate"] == 1.0


def test_lattice_actions_follow_a_metric_path_over_free_cells():
    layout = builtin_layout("simple-fixed")
    start, goal = layout.vehicles[0], layout.cargo[0]
    actions = path_to_lattice_actions(layout, np.array([start, (start[0] + 3.2, start[1] - 2.1),
                                                        goal]))
    env = WarehouseEnv(scenario="simple-fixed")
    env.reset(seed=0)
    for action in actions:
        *_, info = env.step(np.array([action]))
        assert sum(info["reward_terms"][k][0] for k in ("obstacle", "wall")) == 0
    assert tuple(info["positions"][0]) == layout.cell_of(goal)


def test_schedule_waits_for_a_crossing_vehicle_and_never_comes_closer_than_the_gap():
    # Ours drives east along y = 0; the other crosses x = 2 southwards, arriving at t = 2.
    positions = np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [3.0, 0.0], [4.0, 0.0]])
    actions = np.ones(4, dtype=np.int64)
    others = np.array([[[2.0, -2.0]], [[2.0, -1.0]], [[2.0, 0.0]], [[2.0, 1.0]], [[2.0, 2.0]],
                       [[2.0, 3.0]]])
    timed = schedule(actions, positions, others, gap=0.7, horizon=30)
    assert timed is not None and (timed == NOOP).sum() >= 1
    done = np.concatenate([[0], np.cumsum(timed != NOOP)])
    ours = positions[done]
    theirs = others[np.minimum(np.arange(len(ours)), len(others) - 1), 0]
    dense = np.linspace(0, 1, 50)[:, None, None]
    gaps = np.linalg.norm((ours[:-1] + dense * (ours[1:] - ours[:-1]))
                          - (theirs[:-1] + dense * (theirs[1:] - theirs[:-1])), axis=-1)
    assert gaps.min() >= 0.7 - 1e-9
    parked = np.full((3, 1, 2), [2.0, 0.0])  # the other stands on our path for good
    assert schedule(actions, positions, parked, gap=0.7, horizon=30) is None


@pytest.mark.parametrize("motion", ["continuous", "lattice"])
@pytest.mark.parametrize("scenario", SCENARIOS)
def test_ompl_tours_replay_collision_free_and_complete(scenario, motion):
    layout = builtin_layout(scenario)
    config = EnvConfig(motion=motion)
    plan = plan_ompl_tours(layout, config, planner="rrtconnect", time_limit=20.0, seed=3)
    assert plan.status is PlanStatus.SOLVED, plan.message
    assert plan.actions.shape[1] == len(layout.vehicles)
    assert sorted(c for tour in plan.tours for c in tour) == list(range(len(layout.cargo)))
    assert plan.length >= plan.lower_bound * 0.999
    episode = replay(layout, config, plan.actions)
    assert episode["collisions"] == 0 and episode["completion_rate"] == 1.0


def test_ompl_tours_report_a_timeout_with_the_vehicle():
    plan = plan_ompl_tours(builtin_layout("complex-fixed"), CONTINUOUS, time_limit=0.01)
    assert plan.status is PlanStatus.TIMEOUT and not plan.status.solved
    assert "time limit" in plan.message and "vehicle" in plan.message
    assert plan.runtime_s < 10 and plan.actions.size == 0
