"""The planner registry: its table is the docs' table, its claims hold, its lookups refuse."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from planners import GridMap, InstanceError, PlanStatus, plan_cargo_tours, solve
from planners.__main__ import main as planners_main
from planners.grid.cbs import CBSConfig
from planners.grid.ecbs import ECBSConfig
from planners.grid.prioritized import solve_prioritized
from planners.registry import (
    Capabilities,
    NoOptions,
    PlannerEntry,
    from_saved,
    markdown_table,
    planner,
    planner_names,
    register,
    saved_name,
    tour_planners,
    unregister,
)
from warehouse.scenarios import get_scenario

DOCS = Path(__file__).resolve().parents[2] / "docs" / "planners.md"
# three agents crossing an open 4 x 4 room: every planner solves it, brute force proves 11
FREE = np.ones((4, 4), dtype=bool)
STARTS = [(0, 1), (3, 1), (1, 0)]
GOALS = [(3, 2), (0, 1), (1, 3)]


def test_the_docs_table_is_the_rendered_registry():
    text = DOCS.read_text()
    found = re.search(r"<!-- planner table:[^\n]*-->\n(.*?)<!-- end planner table -->", text,
                      re.DOTALL)
    assert found is not None, "docs/planners.md lost its planner table markers"
    assert found.group(1) == markdown_table()


@pytest.mark.parametrize("name", planner_names("fleet"))
def test_every_fleet_planner_keeps_its_guarantee(name, plan_checker, joint_optimum):
    result = solve(GridMap(FREE), STARTS, GOALS, solver=name, time_limit=10)
    assert result.status.solved, result.message
    plan_checker(FREE, STARTS, [[g] for g in GOALS], result.paths)
    optimum = joint_optimum(FREE, STARTS, GOALS)
    guarantee = planner(name).capabilities.guarantee
    if guarantee == "optimal":
        assert result.sum_of_costs == optimum
    if guarantee == "bounded":
        assert result.sum_of_costs <= ECBSConfig().weight * optimum
    assert result.lower_bound is None or result.lower_bound <= optimum


def test_the_single_agent_planner_refuses_a_fleet_and_tours():
    assert planner_names("single")[0] == "astar" and "astar" not in planner_names("fleet")
    with pytest.raises(InstanceError, match="one agent"):
        solve(GridMap(FREE), STARTS, GOALS, solver="astar")
    with pytest.raises(InstanceError, match="unknown tours planner 'astar'; choose one of cbs"):
        plan_cargo_tours(get_scenario("simple-fixed").layout, solver="astar")


def test_unknown_names_and_foreign_configs_are_refused_naming_the_choices():
    with pytest.raises(InstanceError, match="unknown planner 'prioritized'; choose one of "
                                            "astar, cbs, ecbs, pp"):
        solve(GridMap(FREE), STARTS, GOALS, solver="prioritized")
    with pytest.raises(InstanceError, match="'ecbs' takes a ECBSConfig, got CBSConfig"):
        solve(GridMap(FREE), STARTS, GOALS, solver="ecbs", config=CBSConfig())
    with pytest.raises(InstanceError, match="weight"):
        ECBSConfig(weight=0.5)


def test_a_config_reaches_its_planner(joint_optimum):
    loose = solve(GridMap(FREE), STARTS, GOALS, solver="ecbs", config=ECBSConfig(weight=1000))
    tight = solve(GridMap(FREE), STARTS, GOALS, solver="ecbs", config=ECBSConfig(weight=1.0))
    assert tight.status is PlanStatus.OPTIMAL
    assert loose.sum_of_costs > tight.sum_of_costs == joint_optimum(FREE, STARTS, GOALS)
    assert planner("ecbs").configure(weight=2.0, connectivity=8) == ECBSConfig(weight=2.0)
    assert planner("pp").configure(weight=2.0) == NoOptions()


def test_saved_names_read_back_and_are_no_choice():
    assert (from_saved("cbs"), from_saved("prioritized"), from_saved("lacam")) == (
        "auto", "pp", "lacam")
    assert (saved_name("auto"), saved_name("pp"), saved_name("cbs")) == (
        "cbs", "prioritized", "cbs")
    assert "cbs" in tour_planners() and "cbs" not in tour_planners(storable=True)
    assert all(from_saved(name) == name for name in tour_planners(storable=True))
    with pytest.raises(SystemExit) as exit_info:
        planners_main(["solve", "--map", "m.map", "--scen", "s.scen", "--agents", "2",
                       "--solver", "prioritized"])
    assert exit_info.value.code == 2


def _copy_of_pp(instance, config, *, time_limit, rng):
    return solve_prioritized(instance, time_limit=time_limit, rng=rng)


def test_a_registered_planner_is_a_choice_until_it_is_removed():
    entry = PlannerEntry("pp-copy", _copy_of_pp, NoOptions,
                         Capabilities(frozenset({"fleet"}), "incomplete"), "a copy", "none")
    register(entry)
    try:
        with pytest.raises(InstanceError, match="already registered"):
            register(entry)
        assert planner_names()[-1] == "pp-copy" and "pp-copy" not in tour_planners()
        result = solve(GridMap(FREE), STARTS, GOALS, solver="pp-copy", time_limit=5)
        assert result.status.solved and result.solver == "pp"
        assert "`pp-copy` | fleet | incomplete" in markdown_table()
    finally:
        unregister("pp-copy")
    assert "pp-copy" not in planner_names()
    with pytest.raises(InstanceError, match="unknown planner"):
        unregister("pp-copy")
