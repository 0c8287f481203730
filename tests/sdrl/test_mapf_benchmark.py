"""``sdrl.benchmark --task mapf``: MovingAI instances played as RL episodes beside CBS."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from planners.scen import load_problem
from planners.solvers import solve
from sdrl.benchmark.cli import main as benchmark_main

MAPS = Path(__file__).resolve().parents[3] / "shared" / "data" / "mapf-benchmark"
INSTANCE = ("--map", str(MAPS / "empty-8-8.map"), "--scen", str(MAPS / "empty-8-8-random-1.scen"),
            "--vehicles", "6")


def bench(capsys, *args: str) -> dict:
    assert benchmark_main(["--task", "mapf", *INSTANCE, *args, "--json"]) == 0
    out = capsys.readouterr().out
    assert len(out.strip().splitlines()) == 1
    return json.loads(out)


def test_a_cbs_plan_scores_its_own_optimal_cost_in_the_env(capsys):
    result = bench(capsys, "--planner", "cbs")
    problem = load_problem(MAPS / "empty-8-8.map", MAPS / "empty-8-8-random-1.scen", 6)
    optimum = solve(problem.grid, problem.starts, problem.goals, solver="cbs", time_limit=30)
    (row,) = result["instances"]
    assert row["csr"] == 1.0 and row["isr"] == 1.0 and row["collisions"] == 0
    assert row["sum_of_costs"] == optimum.sum_of_costs and row["status"] == "optimal"
    assert result["lower_bound"] <= optimum.sum_of_costs
    assert row["soc_ratio"] == pytest.approx(optimum.sum_of_costs / result["lower_bound"])


def test_a_shielded_policy_plays_the_instance_without_collisions(trained_run, capsys, tmp_path):
    checkpoint = trained_run / "checkpoints" / "best.pt"
    result = bench(capsys, "--checkpoint", str(checkpoint), "--shield", "pibt",
                   "--episodes", "2", "--horizon", "40", "--out", str(tmp_path))
    assert result["method"].endswith("+pibt") and result["episodes"] == 2
    assert all(row["collisions"] == 0 for row in result["instances"])
    assert all(0 <= row["isr"] <= 1 for row in result["instances"])
    table = (tmp_path / "mapf-empty-8-8-random-1-k6.md").read_text()
    assert result["method"] in table and "csr" in table


@pytest.mark.parametrize(("args", "message"), [
    (["--task", "mapf", "--planner", "cbs"], "needs --map M.map --scen S.scen --vehicles K"),
    (["--task", "mapf", *INSTANCE, "--planner", "rhcr"], "does not solve MAPF instances"),
    (["--task", "mapf", *INSTANCE, "--planner", "cbs", "--cargo", "3"], "--cargo do not go"),
    (["--planner", "cbs", "--scen", "x.scen"], "--scen goes with --task mapf"),
])
def test_bad_mapf_flags_get_one_line(args, message, capsys):
    assert benchmark_main(args) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and message in err


def test_stray_files_in_the_results_folder_do_not_stop_the_mapf_table(tmp_path, capsys):
    results = tmp_path / "results"
    results.mkdir()
    (results / "notes.json").write_text("[1, 2]")
    (results / "broken.json").write_text("{not json")
    (results / "forged.json").write_text(json.dumps({"task": "mapf", "instance": "x"}))
    assert benchmark_main(["--task", "mapf", *INSTANCE, "--planner", "pp",
                           "--out", str(tmp_path)]) == 0
    err = capsys.readouterr().err
    assert f"warning: {results / 'broken.json'} is not a MAPF result" in err
    (table,) = tmp_path.glob("mapf-*.md")
    assert table.read_text().splitlines()[-1].startswith("| pp | 1 | 1 | 1 |")
