"""The collision shields: every joint move they return is free of vertex, swap and obstacle
conflicts; PIBT's priority rule holds; the swap operation clears corridors; the naive shield
is the engine's own resolution; the fallback hands stuck vehicles over."""

from __future__ import annotations

import numpy as np
import pytest

from planners.shield import (
    FallbackConfig,
    Frame,
    GoalDistances,
    PIBTShield,
    Progress,
    naive_shield,
    shield_priorities,
)
from planners.shield.fallback import planner_preferences
from warehouse.conflicts import resolve_conflicts


def frame_of(rows: list[str]) -> Frame:
    return Frame.from_grid(np.array([[c == "." for c in row] for row in rows]))


def assert_collision_free(frame: Frame, cells: np.ndarray, actions: np.ndarray) -> None:
    nxt = cells + frame.moves[actions]
    assert frame.free[nxt].all(), "a vehicle moves into a blocked cell"
    assert len(set(nxt.tolist())) == len(nxt), "two vehicles end in one cell"
    swapped = (nxt[:, None] == cells[None, :]) & (nxt[None, :] == cells[:, None])
    np.fill_diagonal(swapped, False)
    assert not swapped.any(), "two vehicles swap cells"


def random_instance(rng: np.random.Generator, size: int, n: int):
    free = rng.random((size, size)) > 0.25
    frame = Frame.from_grid(free)
    open_cells = np.flatnonzero(frame.free)
    cells = rng.choice(open_cells, n, replace=False)
    goals = GoalDistances.from_goals(frame, rng.choice(open_cells, n))
    return frame, cells, goals


@pytest.mark.parametrize("swap", [True, False])
def test_pibt_joint_moves_are_collision_free_on_random_instances(swap: bool) -> None:
    rng = np.random.default_rng(0)
    shield = PIBTShield(swap=swap)
    for trial in range(300):
        size = int(rng.integers(3, 9))
        n = int(rng.integers(1, min(size * size // 2, 20) + 1))
        frame, cells, goals = random_instance(rng, size, n)
        if len(cells) < n:
            continue
        preferences = rng.normal(size=(n, 5)) if trial % 2 else -goals.at(
            cells[:, None] + frame.moves).astype(float)
        actions = shield(frame, cells, preferences, goals, rng.random(n))
        assert_collision_free(frame, cells, actions)


def test_the_first_vehicle_gets_its_first_choice() -> None:
    """PIBT's rule: the highest-priority vehicle gets its first choice when that cell is free
    (empty now, or held by a vehicle that can be pushed on)."""
    rng = np.random.default_rng(1)
    shield = PIBTShield(swap=False)
    checked = 0
    for _ in range(300):
        frame, cells, goals = random_instance(rng, 6, 8)
        preferences = rng.normal(size=(8, 5))
        priorities = rng.random(8)
        actions = shield(frame, cells, preferences, goals, priorities)
        top = int(np.argmax(priorities))
        usable = frame.free[cells[top] + frame.moves]
        usable[0] = True
        wanted = int(np.argmax(np.where(usable, preferences[top], -np.inf)))
        if wanted and cells[top] + frame.moves[wanted] not in cells:
            assert actions[top] == wanted
            checked += 1
    assert checked > 100


def test_every_vehicle_keeps_its_choice_when_nobody_is_in_the_way() -> None:
    frame = frame_of(["......", "......", "......"])
    cells = frame.flat(np.array([[0, 0], [5, 2]]))
    goals = GoalDistances.from_goals(frame, cells)
    preferences = np.zeros((2, 5))
    preferences[0, 2] = preferences[1, 1] = 1.0  # east, north
    actions = PIBTShield()(frame, cells, preferences, goals, np.array([0.0, 1.0]))
    assert actions.tolist() == [2, 1]


def test_an_obstacle_move_is_never_chosen_even_if_preferred() -> None:
    frame = frame_of([".#", ".."])
    cells = frame.flat(np.array([[0, 0]]))
    goals = GoalDistances.from_goals(frame, cells)
    preferences = np.array([[0.0, 5.0, 9.0, 1.0, 7.0]])  # east (blocked) then west (wall)
    actions = PIBTShield()(frame, cells, preferences, goals, np.zeros(1))
    assert actions.tolist() == [3]  # south, the best move that is possible


def walk(frame: Frame, starts: list[list[int]], goals_at: list[list[int]], swap: bool,
         steps: int = 60) -> int | None:
    """Steps until every vehicle stands on its goal, driving them by distance (None: never)."""
    cells = frame.flat(np.array(starts))
    targets = frame.flat(np.array(goals_at))
    goals = GoalDistances.from_goals(frame, targets)
    shield = PIBTShield(swap=swap)
    since = np.zeros(len(cells))
    for t in range(steps):
        before = goals.at(cells[:, None])[:, 0]
        preferences = planner_preferences(goals.at(cells[:, None] + frame.moves))
        actions = shield(frame, cells, preferences, goals, since + 0.1 * np.arange(len(cells)))
        assert_collision_free(frame, cells, actions)
        cells = cells + frame.moves[actions]
        since = np.where(goals.at(cells[:, None])[:, 0] < before, 0, since + 1)
        if (cells == targets).all():
            return t + 1
    return None


POCKET = ["#########", "###.#####", "#.......#", "#########"]
"""A corridor with one side pocket: two vehicles can pass only by using it."""


def test_the_swap_operation_lets_vehicles_pass_head_on_in_a_corridor() -> None:
    frame = frame_of(POCKET)
    assert walk(frame, [[1, 2], [7, 2]], [[7, 2], [1, 2]], swap=True) is not None


def test_without_the_swap_operation_the_corridor_deadlocks() -> None:
    frame = frame_of(POCKET)
    assert walk(frame, [[1, 2], [7, 2]], [[7, 2], [1, 2]], swap=False) is None


def test_swap_clears_the_way_for_a_vehicle_behind() -> None:
    """A vehicle whose goal lies beyond a dead-end pocket's mouth is let through."""
    frame = frame_of(["#######", "##.####", "#.....#", "#######"])
    assert walk(frame, [[3, 2], [1, 2]], [[1, 2], [5, 2]], swap=True) is not None


def test_vehicles_sharing_a_goal_never_trigger_a_swap() -> None:
    """Swap reasoning assumes distinct goals; two vehicles chasing one cargo just queue."""
    frame = frame_of(["#######", "#.....#", "#######"])
    cells = frame.flat(np.array([[1, 1], [2, 1]]))
    goals = GoalDistances.from_goals(frame, frame.flat(np.array([[5, 1], [5, 1]])))
    shield = PIBTShield()
    preferences = planner_preferences(goals.at(cells[:, None] + frame.moves))
    actions = shield(frame, cells, preferences, goals, np.array([1.0, 0.0]))
    assert shield.swaps == 0
    assert actions.tolist() == [2, 2]  # both drive east, one behind the other


def test_naive_shield_is_the_engines_own_resolution() -> None:
    rng = np.random.default_rng(2)
    for _ in range(200):
        frame, cells, _ = random_instance(rng, 6, 10)
        proposed = rng.integers(0, 5, (1, 10))
        actions = naive_shield(frame.free[None], frame.stride, cells[None], proposed)
        assert_collision_free(frame, cells, actions[0])
        target = cells + frame.moves[proposed[0]]
        target = np.where(frame.free[target], target, cells)
        resolved, _ = resolve_conflicts(cells[None], target[None], ~np.eye(10, dtype=bool)[None])
        assert (cells + frame.moves[actions[0]] == resolved[0]).all()
        kept = actions[0] != 0
        assert (actions[0][kept] == proposed[0][kept]).all()


def test_progress_hands_a_stuck_vehicle_over_after_patience_steps() -> None:
    progress = Progress(FallbackConfig(patience=3, window=2), (1, 2))
    goal = np.array([[0, 1]])
    for t, distance in enumerate([[5, 5], [4, 5], [3, 5], [2, 5]]):
        progress.update(goal, np.array([distance]))
        assert progress.handed_over.tolist() == [[False, t == 3]]
    progress.update(goal, np.array([[1, 5]]))
    assert progress.handed_over.tolist() == [[False, True]]  # the window lasts two steps
    progress.update(goal, np.array([[0, 5]]))
    assert progress.handed_over.tolist() == [[False, False]]
    assert progress.handovers.tolist() == [1]
    progress.update(np.array([[0, 2]]), np.array([[0, 5]]))  # a new goal is progress
    assert progress.since.tolist() == [[1, 0]]


def test_shield_priorities_put_handed_over_vehicles_first() -> None:
    priorities = shield_priorities(np.array([[9, 0, 3]]), np.array([[0.5, 0.9, 1.0]]),
                                   np.array([[False, True, False]]))
    assert np.argsort(-priorities[0]).tolist() == [1, 0, 2]


def test_a_frame_needs_a_blocked_border() -> None:
    with pytest.raises(Exception, match="blocked border"):
        Frame(np.ones(16, dtype=bool), 4)
