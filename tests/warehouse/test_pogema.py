"""POGEMA conventions: agent and target letters in ``grid:`` blocks, the MovingAI-paste
warning, and the conversions of :mod:`warehouse.pogema` (issue 24, item 3)."""

from __future__ import annotations

import textwrap
import warnings

import gymnasium as gym
import numpy as np
import pytest

import warehouse  # noqa: F401 - registers the env ids
from warehouse import LayoutError, load_layout
from warehouse.actions import MOVES, NUM_ACTIONS
from warehouse.geometry import FREE, occupancy_grid
from warehouse.pogema import (
    FROM_POGEMA,
    POGEMA_MOVES,
    TO_POGEMA,
    from_pogema_actions,
    from_pogema_xy,
    layout_from_pogema,
    pogema_grid,
    to_pogema_actions,
    to_pogema_xy,
    window_channels,
    window_side,
)

LETTERS = """\
name: letters
grid: |
  a..#B
  .#..$
  b..#A
"""


def write(tmp_path, text, name="layout.yaml"):
    path = tmp_path / name
    path.write_text(textwrap.dedent(text))
    return path


def test_letters_are_vehicles_and_their_targets_in_letter_order(tmp_path):
    layout = load_layout(write(tmp_path, LETTERS))
    # a at row 0 col 0, b at row 2 col 0; A at row 2 col 4, B at row 0 col 4
    assert layout.vehicles == ((0.5, 0.5), (0.5, 2.5))
    assert layout.cargo == ((4.5, 2.5), (4.5, 0.5))
    assert occupancy_grid(layout)[0, 0] == FREE and len(layout.obstacles) == 3


@pytest.mark.parametrize(
    ("grid", "where", "problem"),
    [("a...\n....", ":3:3", "agent 'a' has no target 'A'"),
     ("A...\n....", ":3:3", "target 'A' has no agent 'a'"),
     ("a..A\na...", ":4:3", "letter 'a' appears twice"),
     ("a..A\n..A.", ":4:5", "letter 'A' appears twice")],
)
def test_bad_letters_name_line_and_column(tmp_path, grid, where, problem):
    text = "name: bad\ngrid: |\n" + "".join(f"  {row}\n" for row in grid.split("\n"))
    path = write(tmp_path, text)
    with pytest.raises(LayoutError) as error:
        load_layout(path)
    assert f"{path}{where}:" in str(error.value) and problem in str(error.value)


def test_letters_and_explicit_vehicles_are_refused_together(tmp_path):
    path = write(tmp_path, LETTERS + "vehicles: [[1.5, 0.5], [1.5, 2.5]]\n")
    with pytest.raises(LayoutError, match="letters .* and the key 'vehicles'"):
        load_layout(path)


def test_a_movingai_body_in_a_grid_block_warns(tmp_path):
    path = write(tmp_path, "name: pasted\ngrid: |\n  ..@@\n  ....\n  @@..\n")
    with pytest.warns(UserWarning, match=r"'@' cells but no '#'.*MovingAI") as record:
        load_layout(path)
    assert str(path) in str(record[0].message) and "grid" in str(record[0].message)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        load_layout(write(tmp_path, "grid: |\n  .@#\n  ...\n", "fine.yaml"))


def test_action_tables_match_the_moves_both_ways():
    for ours in range(NUM_ACTIONS):
        dcol, drow = MOVES[ours]
        assert tuple(POGEMA_MOVES[TO_POGEMA[ours]]) == (drow, dcol)
        assert FROM_POGEMA[TO_POGEMA[ours]] == ours
    actions = np.arange(NUM_ACTIONS).repeat(3).reshape(5, 3)
    assert np.array_equal(from_pogema_actions(to_pogema_actions(actions)), actions)
    assert to_pogema_actions([2, 3]).tolist() == [4, 2]  # east is POGEMA's right, south down
    with pytest.raises(ValueError, match="0..4"):
        from_pogema_actions([5])


def test_positions_swap_axes_and_round_trip():
    rows_cols = np.array([[0, 4], [2, 1]])
    cells = from_pogema_xy(rows_cols)
    assert cells.tolist() == [[4, 0], [1, 2]]
    assert np.array_equal(to_pogema_xy(cells), rows_cols)


def test_a_pogema_grid_round_trips_through_a_layout():
    text = "a..#B\n.#...\nb..#A"
    layout = layout_from_pogema(text, name="rt")
    assert pogema_grid(layout) == text
    assert layout.vehicles == ((0.5, 0.5), (0.5, 2.5))


def test_window_channels_are_the_observation_window():
    env = gym.make("warehouse/SimpleFixed-v0")
    obs, _ = env.reset(seed=0)
    radius = env.unwrapped.core.config.obs_radius
    side = window_side(radius)
    channels = window_channels(obs, radius)
    assert channels.shape == (obs.shape[0], 3, side, side)
    layout = env.unwrapped.current_layout()
    blocked = occupancy_grid(env.unwrapped.layout) != FREE
    col, row = layout.vehicle_cells()[0].tolist()
    for drow in (-1, 0, 1):
        for dcol in (-1, 0, 1):
            r, c = row + drow, col + dcol
            inside = 0 <= r < blocked.shape[0] and 0 <= c < blocked.shape[1]
            expected = blocked[r, c] if inside else True
            assert channels[0, 0, radius + drow, radius + dcol] == expected
