"""CBSH2-style CBS (WDG, rectangle and corridor reasoning) keeps the optimum, and pays.

Every configuration, each improvement alone and all together, must equal a brute-force joint
optimum on tiny grids with corridors and open rectangles; the DG and WDG values at the root
never exceed the optimum minus the root cost; and on instances built to contain one
rectangle or one corridor conflict, the reasoning fires and expands fewer nodes.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from planners import CBSConfig, GridMap, PlanStatus, cbs
from planners.errors import InstanceError
from planners.grid.cbs import root_bound
from planners.grid.cbs_heuristics import matching_bound, min_weighted_vertex_cover
from planners.grid.instance import Instance

PLAIN = CBSConfig(prioritize=False, bypass=False, heuristic="none", conflict_avoidance=False,
                  target_reasoning=False, rectangle_reasoning=False, corridor_reasoning=False)
ALONE = {
    "prioritize": {"prioritize": True},
    "bypass": {"bypass": True},
    "cg": {"heuristic": "cg"},
    "dg": {"heuristic": "dg"},
    "wdg": {"heuristic": "wdg"},
    "cat": {"conflict_avoidance": True},
    "target": {"target_reasoning": True},
    "rectangle": {"rectangle_reasoning": True},
    "corridor": {"corridor_reasoning": True},
}
CONFIGS = {name: CBSConfig(**{**PLAIN.__dict__, **on}) for name, on in ALONE.items()}
CONFIGS["all"] = CBSConfig()
CONFIGS["symmetry-only"] = CBSConfig(**{**PLAIN.__dict__, "rectangle_reasoning": True,
                                        "corridor_reasoning": True, "target_reasoning": True})


def grid_of(rows: list[str]) -> np.ndarray:
    return np.array([[ch == "." for ch in row] for row in rows])


RECTANGLE = (np.ones((6, 6), dtype=bool), [(0, 2), (2, 0)], [(5, 4), (4, 5)])
"""Two agents cross a 3 x 3 rectangle on time: every pair of shortest paths collides."""
CORRIDOR = (grid_of(["..#####..", ".........", "..#####.."]), [(0, 1), (8, 1)],
            [(8, 1), (0, 1)])
"""Two agents swap ends through a 5-cell corridor between two small rooms."""

_DOOR = np.ones((7, 7), dtype=bool)
_DOOR[:, 1] = False
_DOOR[4, 1] = True
DOORWAY = (_DOOR, [(0, 5), (3, 0)], [(6, 6), (4, 6)])
"""As RECTANGLE, but the first agent turns through a doorway: on time only from t = 2."""


@st.composite
def symmetric_instances(draw):
    """Tiny grids with walls (so corridors and doorways) or open (so rectangles)."""
    rows, cols = draw(st.integers(2, 5)), draw(st.integers(3, 5))
    free = np.ones((rows, cols), dtype=bool)
    if draw(st.booleans()):  # a wall with a gap makes a doorway or a corridor
        r = draw(st.integers(0, rows - 1))
        free[r, :] = False
        free[r, draw(st.integers(0, cols - 1))] = True
    for _ in range(draw(st.integers(0, 3))):
        free[draw(st.integers(0, rows - 1)), draw(st.integers(0, cols - 1))] = False
    cells = [(int(c), int(r)) for r, c in np.argwhere(free)]
    n = draw(st.integers(2, 3 if len(cells) <= 12 else 2))
    if len(cells) < n + 1:
        free[:] = True
        cells = [(c, r) for r in range(rows) for c in range(cols)]
    starts = draw(st.lists(st.sampled_from(cells), min_size=n, max_size=n, unique=True))
    goals = draw(st.lists(st.sampled_from(cells), min_size=n, max_size=n, unique=True))
    return free, starts, goals


@st.composite
def crossing_instances(draw):
    """Two agents crossing an open grid on time (rectangle conflicts), a third sometimes."""
    rows, cols = draw(st.integers(3, 5)), draw(st.integers(3, 5))
    free = np.ones((rows, cols), dtype=bool)
    if draw(st.booleans()):
        free[draw(st.integers(0, rows - 1)), draw(st.integers(0, cols - 1))] = False
    d = draw(st.integers(1, min(rows, cols) - 2))  # both reach cell (d, d) at time d
    starts = [(0, d), (d, 0)]
    goals = [(cols - 1, draw(st.integers(d, rows - 1))), (draw(st.integers(d, cols - 1)), rows - 1)]
    if draw(st.booleans()):  # the first agent comes through a doorway: on time from later
        free = np.hstack([np.ones((rows, 2), dtype=bool), free])
        free[:, 1] = False
        free[d, 1] = True
        starts = [(0, draw(st.integers(0, rows - 1))), (d + 2 + draw(st.integers(-1, 1)), 0)]
        goals = [(goals[0][0] + 2, goals[0][1]), (goals[1][0] + 2, goals[1][1])]
    elif rows * cols <= 12 and draw(st.booleans()):
        cells = [(int(c), int(r)) for r, c in np.argwhere(free)]
        starts.append(draw(st.sampled_from(cells)))
        goals.append(draw(st.sampled_from(cells)))
    for cell in starts + goals:
        free[cell[1], cell[0]] = True
    assume(len(set(starts)) == len(starts) and len(set(goals)) == len(goals))
    return free, starts, goals


@st.composite
def corridor_instances(draw):
    """Two rooms joined by a one-cell-wide corridor, agents on both sides."""
    room, length = draw(st.integers(1, 2)), draw(st.integers(1, 4))
    cols = 2 * room + length
    free = np.ones((3, cols), dtype=bool)
    free[0, room:room + length] = free[2, room:room + length] = False
    if draw(st.booleans()):  # sometimes a detour around the corridor
        free = np.vstack([free, np.ones((1, cols), dtype=bool)])
        free[2, room:room + length] = False
        free[3, room:room + length] = True
    cells = [(int(c), int(r)) for r, c in np.argwhere(free)]
    n = draw(st.integers(2, 3 if len(cells) <= 12 else 2))
    lefts = [c for c in cells if c[0] < room]
    rights = [c for c in cells if c[0] >= room + length]
    starts = [draw(st.sampled_from(lefts)), draw(st.sampled_from(rights))]
    goals = [draw(st.sampled_from(rights)), draw(st.sampled_from(lefts))]
    if n == 3:
        starts.append(draw(st.sampled_from(cells)))
        goals.append(draw(st.sampled_from(cells)))
    assume(len(set(starts)) == len(starts) and len(set(goals)) == len(goals))
    return free, starts, goals


INSTANCES = st.one_of(symmetric_instances(), crossing_instances(), corridor_instances())


def _check_optimal(free, starts, goals, config, expected, plan_checker):
    limit = 0.3 if expected is None else 10.0
    result = cbs(GridMap(free), starts, goals, time_limit=limit, config=config)
    if expected is None:
        assert result.status in (PlanStatus.INFEASIBLE, PlanStatus.TIMEOUT)
        return
    if result.status is PlanStatus.TIMEOUT:
        assert result.paths == () and result.lower_bound <= expected
        return
    assert result.status is PlanStatus.OPTIMAL, result.message
    assert result.sum_of_costs == expected
    plan_checker(free, starts, [[g] for g in goals], result.paths)


@settings(max_examples=300, deadline=None)
@given(INSTANCES, st.sampled_from(sorted(CONFIGS)))
def test_every_config_equals_brute_force(joint_optimum, plan_checker, case, name):
    free, starts, goals = case
    expected = joint_optimum(free, starts, goals)
    _check_optimal(free, starts, goals, CONFIGS[name], expected, plan_checker)


@pytest.mark.parametrize("name", sorted(CONFIGS))
@pytest.mark.parametrize("case", [RECTANGLE, CORRIDOR, DOORWAY],
                         ids=["rectangle", "corridor", "doorway"])
def test_hand_built_instances_are_optimal(joint_optimum, plan_checker, case, name):
    free, starts, goals = case
    _check_optimal(free, starts, goals, CONFIGS[name], joint_optimum(free, starts, goals),
                   plan_checker)


def test_four_agents_in_a_corridor_with_rooms(joint_optimum, plan_checker):
    free = grid_of(["..##.", ".....", "..##."])
    starts, goals = [(0, 0), (4, 1), (1, 2), (4, 0)], [(4, 2), (0, 1), (4, 0), (1, 0)]
    expected = joint_optimum(free, starts, goals)
    assert expected is not None
    for config in (CONFIGS["all"], CONFIGS["symmetry-only"], CONFIGS["wdg"]):
        _check_optimal(free, starts, goals, config, expected, plan_checker)


@settings(max_examples=150, deadline=None)
@given(INSTANCES, st.sampled_from(["cg", "dg", "wdg"]))
def test_root_heuristic_is_admissible(joint_optimum, case, heuristic):
    free, starts, goals = case
    expected = joint_optimum(free, starts, goals)
    try:
        cost, h = root_bound(Instance(GridMap(free), starts, [[g] for g in goals]),
                             CBSConfig(heuristic=heuristic))
    except InstanceError:
        assert expected is None
        return
    if expected is not None:
        assert 0 <= h <= expected - cost


def test_wdg_is_at_least_dg_on_the_corridor(joint_optimum):
    free, starts, goals = CORRIDOR
    instance = Instance(GridMap(free), starts, [[g] for g in goals])
    cost, dg = root_bound(instance, CBSConfig(heuristic="dg"))
    _, wdg = root_bound(instance, CBSConfig(heuristic="wdg"))
    assert dg == 1
    assert wdg == joint_optimum(free, starts, goals) - cost  # two agents: WDG is exact


@pytest.mark.parametrize(("case", "flag", "stat", "saving"), [
    (RECTANGLE, "rectangle_reasoning", "rectangle_splits", 4),
    (CORRIDOR, "corridor_reasoning", "corridor_splits", 4),
    (DOORWAY, "rectangle_reasoning", "rectangle_splits", 2),
], ids=["rectangle", "corridor", "doorway"])
def test_reasoning_fires_and_saves_nodes(case, flag, stat, saving):
    free, starts, goals = case
    on = cbs(GridMap(free), starts, goals, time_limit=10,
             config=CBSConfig(**{**PLAIN.__dict__, flag: True}))
    off = cbs(GridMap(free), starts, goals, time_limit=10, config=PLAIN)
    assert on.status is off.status is PlanStatus.OPTIMAL
    assert on.sum_of_costs == off.sum_of_costs
    assert on.stats[stat] >= 1
    assert on.nodes_expanded <= off.nodes_expanded / saving


def test_weighted_vertex_cover():
    assert min_weighted_vertex_cover({}) == 0
    assert min_weighted_vertex_cover({(0, 1): 3}) == 3
    assert min_weighted_vertex_cover({(0, 1): 2, (1, 2): 2}) == 2  # x1 = 2 covers both
    assert min_weighted_vertex_cover({(0, 1): 1, (1, 2): 1, (0, 2): 1}) == 2
    assert min_weighted_vertex_cover({(0, 1): 2, (1, 2): 1, (0, 2): 1}) == 2  # x0 = x1 = 1
    assert min_weighted_vertex_cover({(0, 1): 3, (2, 3): 2}) == 5  # two components
    path = {(i, i + 1): 1 + i % 3 for i in range(8)}
    assert matching_bound(path) <= min_weighted_vertex_cover(path)


@settings(max_examples=200, deadline=None)
@given(st.dictionaries(st.tuples(st.integers(0, 4), st.integers(0, 4)).filter(
    lambda e: e[0] < e[1]), st.integers(0, 3), max_size=7))
def test_weighted_vertex_cover_equals_brute_force(weights):
    best = min(sum(x) for x in itertools.product(range(4), repeat=5)
               if all(x[a] + x[b] >= w for (a, b), w in weights.items()))
    assert min_weighted_vertex_cover(weights) == best
    assert matching_bound(weights) <= best


def test_unknown_heuristic_is_rejected():
    with pytest.raises(InstanceError, match="heuristic must be one of"):
        CBSConfig(heuristic="cbsh")  # type: ignore[arg-type]
