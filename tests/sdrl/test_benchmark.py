"""``python -m sdrl.benchmark``: real planners, the real env, a real (tiny) checkpoint."""

from __future__ import annotations

import json
import time
from dataclasses import replace
from pathlib import Path

import pytest
import torch

from planners.grid.astar import astar_ids
from planners.grid.instance import make_result
from planners.registry import Capabilities, NoOptions, PlannerEntry, register, unregister
from planners.result import PlanStatus
from sdrl.benchmark.cli import main as benchmark_main
from sdrl.benchmark.metrics import AGGREGATES, mean_ci
from sdrl.benchmark.report import colour, fleet_lines
from sdrl.benchmark.suites import SUITES, observation_options, suite_groups
from sdrl.nn.networks import Actor
from sdrl.train import main as train_main
from sdrl.training.checkpoint import load_checkpoint, save_checkpoint
from warehouse.sources import SPLIT_SEEDS
from warehouse.spec import EnvSpec

TOP_KEYS = {*AGGREGATES, "method", "suite", "reference", "groups", "instances"}
ROW_KEYS = {"group", "seed", "layout", "layout_seed", "vehicles", "cargo", "success",
            "completion_rate", "collisions_per_vehicle", "steps", "sum_of_costs",
            "time_per_step_ms", "reference_success", "reference_sum_of_costs", "cost_ratio"}


def bench(capsys, *args: str) -> dict:
    """The --json object of a benchmark run (exit status 0)."""
    assert benchmark_main([*args, "--json"]) == 0
    out = capsys.readouterr().out
    assert len(out.strip().splitlines()) == 1  # exactly one JSON object
    return json.loads(out)


def refused(capsys, *args: str) -> str:
    """The one-line error of a refused command line (exit status 2)."""
    assert benchmark_main(list(args)) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith("python -m sdrl.benchmark: error:")
    return err


@pytest.fixture(scope="module")
def checkpoint(tmp_path_factory) -> Path:
    """A tiny PPO checkpoint trained on simple-fixed (10 x 10, one vehicle)."""
    run = tmp_path_factory.mktemp("bench") / "run"
    assert train_main(["--scenario", "simple-fixed", "--algo", "ppo", "--total-steps", "512",
                       "--num-envs", "2", "--ppo.num-steps", "64", "--eval.episodes", "1",
                       "--eval.no-optimality-gap", "--out", str(run)]) == 0
    return run / "checkpoints" / "best.pt"


@pytest.fixture(scope="module")
def planner_small(tmp_path_factory) -> dict:
    out = tmp_path_factory.mktemp("pp")
    assert benchmark_main(["--planner", "pp", "--suite", "small", "--out", str(out)]) == 0
    return json.loads((out / "results" / "pp.json").read_text())


def test_a_planner_solves_the_small_suite_and_the_json_has_the_documented_keys(planner_small):
    result = planner_small
    assert set(result) >= TOP_KEYS and result["method"] == "pp" and result["suite"] == "small"
    for key in AGGREGATES:
        value = result[key]
        assert set(value) == {"mean", "ci95", "n"}
        assert value["ci95"][0] <= value["mean"] <= value["ci95"][1]
    assert result["success_rate"]["mean"] == 1.0
    assert result["collisions_per_vehicle"]["mean"] == 0.0
    assert result["cost_ratio"]["mean"] == 1.0  # the method is its own reference
    rows = result["instances"]
    assert len(rows) == 8 and all(set(r) >= ROW_KEYS for r in rows)
    assert {g["vehicles"] for g in result["groups"]} == {2, 4}
    # the replay in the env measures exactly the plan's sum of arrival times
    assert all(r["sum_of_costs"] == r["planned_sum_of_costs"] for r in rows)


def test_a_random_policy_fails_on_the_same_instances(capsys, planner_small):
    result = bench(capsys, "--policy", "random", "--suite", "small")
    assert result["method"] == "random" and result["success_rate"]["mean"] <= 0.25
    assert result["completion_rate"]["mean"] < 0.5
    assert result["collisions_per_vehicle"]["mean"] > 0
    rows, planned = result["instances"], planner_small["instances"]
    same = [(r["group"], r["seed"], r["layout"]) for r in rows]
    assert same == [(r["group"], r["seed"], r["layout"]) for r in planned]
    assert [r["reference_sum_of_costs"] for r in rows] == [r["sum_of_costs"] for r in planned]
    assert all(r["steps"] <= 4 * 32 for r in rows)  # the step limit of 16 x 16 layouts


def test_held_out_layouts_never_meet_training_layouts(planner_small):
    eval_low = SPLIT_SEEDS["eval"]
    assert all(r["layout_seed"] >= eval_low for r in planner_small["instances"])
    for name in ("small", "procedural-32", "fleet"):
        for group in suite_groups(name, episodes=3):
            assert group.env.options["split"] == "eval"
            held_out = group.env.make_vec(3)
            held_out.reset(seed=group.seed)
            assert (held_out.core.layout_keys[:, 0] >= eval_low).all()
            # what `--scenario procedural` training draws from the same env seeds
            train_options = {k: v for k, v in group.env.options.items() if k != "split"}
            training = EnvSpec("procedural", options=train_options).make_vec(3)
            training.reset(seed=group.seed)
            assert (training.core.layout_keys[:, 0] < eval_low).all()


def test_a_checkpoint_runs_on_other_layout_sizes_and_results_accumulate(
        checkpoint, tmp_path, capsys):
    out = tmp_path / "out"
    result = bench(capsys, "--checkpoint", str(checkpoint), "--suite", "small",
                   "--out", str(out))
    assert result["method"] == "ppo" and result["trained_env"]["scenario"] == "simple-fixed"
    assert len(result["instances"]) == 8
    assert {r["layout"].split("-s")[0] for r in result["instances"]} == {"racks-16x16"}
    assert all(r["reference_success"] for r in result["instances"])
    assert 0.0 <= result["success_rate"]["mean"] <= 1.0
    assert benchmark_main(["--planner", "pp", "--suite", "small", "--out", str(out)]) == 0
    table = (out / "table.md").read_text()
    assert "| ppo |" in table and "| pp |" in table
    assert sorted(p.name for p in (out / "results").iterdir()) == ["pp.json", "ppo.json"]
    csv_rows = (out / "table.csv").read_text().splitlines()
    assert len(csv_rows) == 1 + 2 * 3  # per method: all, and the two groups
    for name in ("success_vs_fleet.png", "cost_ratio_vs_fleet.png", "instances.csv"):
        assert (out / name).stat().st_size > 0
    recordings = sorted(p.name for p in (out / "rrd").iterdir())
    assert "ppo-racks-16x16-k2-c4-100000.rrd" in recordings


def test_observation_options_come_from_the_checkpoints_env():
    trained = EnvSpec("procedural", options={"obs_radius": 2, "nearest_cargo": 1,
                                             "n_vehicles": 3, "n_cargo": 5, "min_size": 20,
                                             "max_steps": 50})
    assert observation_options(trained) == {"obs_radius": 2, "nearest_cargo": 1,
                                            "guidance": True, "assignment": "nearest"}
    assert observation_options(EnvSpec("dynamic")) == {"obs_radius": 3, "nearest_cargo": 3,
                                                       "guidance": False,
                                                       "assignment": "nearest"}
    greedy = EnvSpec("procedural", options={"assignment": "greedy"})
    assert observation_options(greedy)["assignment"] == "greedy"  # the target slot is seen


def test_mean_ci_is_a_bootstrap_interval_of_the_mean():
    assert mean_ci([]) == {"mean": None, "ci95": None, "n": 0}
    assert mean_ci([2.0, None]) == {"mean": 2.0, "ci95": [2.0, 2.0], "n": 1}
    value = mean_ci([0.0, 1.0] * 50)
    assert value["mean"] == 0.5 and 0.38 < value["ci95"][0] < 0.5 < value["ci95"][1] < 0.62


def test_every_suite_is_defined():
    sizes = {name: [g.env.options.get("n_vehicles") for g in suite_groups(name, episodes=1)]
             for name in SUITES if name != "movingai"}
    assert sizes["fleet"] == [4, 8, 16, 32]
    assert sizes["procedural-32"] == [8] and sizes["procedural-64"] == [32]
    assert [g.name for g in suite_groups("paper")] == ["dynamic", "simple-fixed",
                                                       "complex-fixed"]


def test_bad_inputs_are_one_line_errors(checkpoint, tmp_path, capsys):
    assert "no checkpoint at" in refused(capsys, "--checkpoint", str(tmp_path / "no.pt"))
    assert "give one method" in refused(capsys, "--suite", "small")
    assert "give one method" in refused(capsys, "--planner", "pp", "--policy", "random")
    assert "suite" in refused(capsys, "--planner", "pp", "--suite", "nowhere")
    layout = tmp_path / "tiny.yaml"
    layout.write_text("name: tiny\ngrid: |\n  .....\n  .#.#.\n  .....\n")
    err = refused(capsys, "--planner", "pp", "--layout", str(layout), "--vehicles", "40",
                  "--cargo", "2")
    assert "40" in err
    assert "--vehicles" in refused(capsys, "--planner", "pp", "--layout", str(layout))
    saved = load_checkpoint(checkpoint)
    narrow = Actor(50, (8,), torch.Generator().manual_seed(0)).payload()
    save_checkpoint(replace(saved, policy=narrow), tmp_path / "narrow.pt")
    err = refused(capsys, "--checkpoint", str(tmp_path / "narrow.pt"), "--suite", "small")
    assert "size 50" in err
    continuous = replace(saved, config=replace(saved.config, motion="continuous"))
    save_checkpoint(continuous, tmp_path / "continuous.pt")
    assert "lattice" in refused(capsys, "--checkpoint", str(tmp_path / "continuous.pt"),
                                "--suite", "small")


def _result(method: str, means: dict[int, float]) -> dict:
    groups = [{"vehicles": k, "success_rate": {"mean": m, "ci95": [m - 0.1, m + 0.05]}}
              for k, m in means.items()]
    return {"method": method, "groups": groups}


def test_fleet_plots_draw_a_line_per_label_over_its_seeds():
    results = [_result("sdrl-seed1", {4: 0.2, 8: 1.0}), _result("sdrl-seed2", {4: 0.6, 8: 0.8}),
               _result("sdrl-seed3", {4: 1.0}), _result("pp", {4: 1.0, 8: 1.0})]
    sdrl, pp = fleet_lines(results, "success_rate")
    assert (sdrl.name, sdrl.sizes) == ("sdrl (3 seeds)", (4,))  # the sizes every seed has
    assert sdrl.mean == pytest.approx([0.6]) and (sdrl.low, sdrl.high) == (0.2, 1.0)
    assert pp.name == "pp" and pp.low == pytest.approx([0.9, 0.9])  # one run: its interval
    assert (colour("sdrl-seed2") == colour("sdrl")).all()
    assert not (colour("sdrl") == colour("unknown-method")).all()


def _solo(instance, config, *, time_limit, rng):
    """A toy tour planner: each vehicle's shortest path through its own tour, blind to the
    others (A* per leg)."""
    began = time.perf_counter()
    paths = []
    for start, goals in zip(instance.starts, instance.goal_seqs, strict=True):
        path = [start]
        for goal in goals:
            leg, _, _, _ = astar_ids(instance.grid, path[-1], goal)
            path += leg[1:]
        paths.append(path)
    return make_result(instance, "solo", PlanStatus.SOLVED, began, paths=paths,
                       lower_bound=float(instance.lower_bound()))


@pytest.fixture
def solo_planner():
    """The toy planner, registered for one test only."""
    register(PlannerEntry("solo", _solo, NoOptions,
                          Capabilities(frozenset({"fleet", "tours"}), "incomplete"),
                          "independent A* per vehicle", "none: vehicles may collide"))
    yield "solo"
    unregister("solo")


def test_a_planner_registered_in_a_test_runs_through_the_benchmark(capsys, solo_planner):
    flags = ("--suite", "small", "--episodes", "2", "--no-reference")
    result = bench(capsys, "--planner", solo_planner, *flags)
    assert result["method"] == solo_planner and result["kind"] == "planner"
    rows = result["instances"]
    assert len(rows) == 2 * len(result["groups"])
    assert {r["status"] for r in rows} <= {"optimal", "solved"}
    # blind to the others, every vehicle takes its shortest tour: never dearer than pp's plan
    pp = {(r["group"], r["seed"]): r for r in bench(capsys, "--planner", "pp", *flags)[
        "instances"]}
    for row in rows:
        assert row["planned_sum_of_costs"] <= pp[row["group"], row["seed"]][
            "planned_sum_of_costs"]
