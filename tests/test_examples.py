"""Every example runs (its quick mode, on CPU) and what it computes is checked, not its words.

``scripted_demo`` is called in-process (its ``main()`` returns the per-scenario means it
prints) and once as a script, whose table must print those same numbers. ``reproduce_paper
--quick`` runs once as a script into a temporary directory (about 30 s: a 512-step sdrl
and ppo run per scenario), and the tests read what it wrote: ``summary.md`` rows against
each run's own ``summary.json``, the training episodes of ``metrics.csv``, the figures and
the recording, and the published results: the small run files, ``paper.md`` and its
headline, and ``--republish`` redrawing them from those files alone.
"""

from __future__ import annotations

import csv
import gzip
import importlib.util
import json
import re
import struct
import subprocess
import sys
from pathlib import Path
from types import ModuleType

import gymnasium as gym
import numpy as np
import pytest
from matplotlib.image import imread

import warehouse

REPO = Path(__file__).resolve().parents[1]
EXAMPLES = REPO / "examples"
SCENARIOS = warehouse.PAPER_SCENARIOS
METRICS = ("return", "steps", "completion_rate", "collisions")
"""The paper's four metrics, as ``info["metrics"]`` and ``metrics.csv`` name them."""


def load(name: str) -> ModuleType:
    spec = importlib.util.spec_from_file_location(name, EXAMPLES / f"{name}.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def run_example(name: str, *args: str, check: bool = True) -> subprocess.CompletedProcess[str]:
    """``python examples/<name>.py ARGS`` from the repository root; fails on a non-zero exit
    unless ``check`` is off."""
    done = subprocess.run(
        [sys.executable, str(EXAMPLES / f"{name}.py"), *args],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=600,
    )
    if check:
        assert done.returncode == 0, (
            f"{name} exited {done.returncode}:\n{done.stdout}\n{done.stderr}")
    return done


def env_config(scenario: str):
    """The scenario's :class:`~warehouse.scenarios.EnvConfig` (max_steps, reset_on_collision)."""
    env = gym.make(warehouse.ENV_IDS[scenario])
    try:
        return env.unwrapped.config
    finally:
        env.close()


# -- scripted_demo -------------------------------------------------------------------------

DEMO_ARGS = ("--episodes", "5", "--seed", "0")


@pytest.fixture(scope="module")
def demo() -> dict[str, dict[str, float]]:
    """Per scenario, the scripted policy's mean episode metrics over 5 episodes."""
    return load("scripted_demo").main(list(DEMO_ARGS))


def test_scripted_demo_reports_the_four_metrics_of_every_scenario(demo) -> None:
    assert tuple(demo) == SCENARIOS
    for scenario, metrics in demo.items():
        config = env_config(scenario)
        assert all(np.isfinite(metrics[k]) for k in METRICS), (scenario, metrics)
        assert 0.0 <= metrics["completion_rate"] <= 1.0, (scenario, metrics)
        assert 1.0 <= metrics["steps"] <= config.max_steps, (scenario, metrics)
        assert metrics["collisions"] >= 0.0, (scenario, metrics)
        kinds = ("collisions_obstacle", "collisions_wall", "collisions_agent")
        assert metrics["collisions"] == pytest.approx(sum(metrics[k] for k in kinds))


def test_scripted_demo_collects_the_cargo_where_the_greedy_policy_suffices(demo) -> None:
    # Greedy-to-nearest-cargo with sidesteps clears dynamic and simple-fixed: an env whose
    # pickups or observations broke would bring completion down to 0.
    dynamic, simple = demo["dynamic"], demo["simple-fixed"]
    assert dynamic["completion_rate"] >= 0.9, dynamic
    assert dynamic["collisions"] == 0.0, dynamic
    assert dynamic["steps"] < env_config("dynamic").max_steps, dynamic
    assert simple["completion_rate"] == 1.0, simple
    assert simple["collisions"] == 0.0, simple
    assert simple["steps"] < env_config("simple-fixed").max_steps, simple  # ended by completion
    assert simple["return"] > 0.0, simple


def test_scripted_demo_episode_in_complex_fixed_ends_at_its_collision(demo) -> None:
    # The same policy is no planner: in complex-fixed two vehicles meet, and with
    # reset_on_collision that collision (not max_steps) ends the episode, some cargo collected.
    config, complex_ = env_config("complex-fixed"), demo["complex-fixed"]
    assert config.reset_on_collision
    assert complex_["collisions"] >= 1.0, complex_
    assert complex_["steps"] < config.max_steps, complex_
    assert 0.0 < complex_["completion_rate"] < 1.0, complex_


def test_scripted_demo_script_prints_the_returned_numbers(demo) -> None:
    out = run_example("scripted_demo", *DEMO_ARGS).stdout
    printed = {}
    for line in out.splitlines():
        fields = line.split()
        if fields and fields[0] in SCENARIOS:
            printed[fields[0]] = [float(x) for x in fields[1:]]
    assert tuple(printed) == SCENARIOS, out
    for scenario, (ret, steps, completion, collisions) in printed.items():
        expected = demo[scenario]  # same seed, so the same episodes
        assert ret == pytest.approx(expected["return"], abs=0.051), scenario
        assert steps == pytest.approx(expected["steps"], abs=0.051), scenario
        assert completion == pytest.approx(expected["completion_rate"], abs=0.0051), scenario
        assert collisions == pytest.approx(expected["collisions"], abs=0.0051), scenario


# -- reproduce_paper --quick ---------------------------------------------------------------

QUICK_STEPS = 512
"""``--quick``: sdrl and ppo, one seed, 512 env steps, one evaluation episode per scenario."""
QUICK_RUNS = ("sdrl", "ppo")
FIGURES = {
    "return": (600, 400),
    "steps": (600, 400),
    "completion_rate": (600, 400),
    "collisions": (600, 400),
    "all": (1100, 800),
}
"""Figure file stem to its (width, height) in pixels."""
CELL = re.compile(r"^(-?\d+\.\d\d)( ± \d+\.\d\d)?$")


@pytest.fixture(scope="module")
def paper(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, str]:
    """The output directory and stdout of one ``reproduce_paper.py --quick`` run, published
    to ``OUT/results``."""
    out = tmp_path_factory.mktemp("paper")
    return out, run_example("reproduce_paper", "--quick", "--out", str(out), "--results",
                            str(out / "results")).stdout


def summary_table(path: Path) -> list[dict[str, str]]:
    """The rows of a ``summary.md`` table, keyed by its header."""
    rows = [
        [c.strip() for c in line.strip().strip("|").split("|")]
        for line in path.read_text().splitlines()
        if line.startswith("|")
    ]
    header, rule, *body = rows
    assert set("".join(rule)) <= {"-", " "}, rule
    return [dict(zip(header, row, strict=True)) for row in body]


def read_episodes(run: Path) -> list[dict[str, float]]:
    with (run / "metrics.csv").open() as handle:
        return [{k: float(v) for k, v in row.items()} for row in csv.DictReader(handle)]


def png_size(path: Path) -> tuple[int, int]:
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and data[12:16] == b"IHDR", f"{path} is no PNG"
    return struct.unpack(">II", data[16:24])


@pytest.mark.slow
def test_reproduce_paper_quick_prints_each_written_summary(paper) -> None:
    out, stdout = paper
    for scenario in SCENARIOS:
        summary = (out / scenario / "summary.md").read_text()
        assert summary.startswith(f"# {scenario}: 2 algorithms x 1 seeds\n"), summary
        assert f"budget {QUICK_STEPS} env steps" in summary
        assert summary in stdout
        assert f"figures: {out / scenario / 'figures'}" in stdout


@pytest.mark.slow
@pytest.mark.parametrize("scenario", SCENARIOS)
def test_reproduce_paper_quick_summary_row_is_the_runs_evaluation(paper, scenario) -> None:
    out, _ = paper
    sdrl_row, row = summary_table(out / scenario / "summary.md")
    assert sdrl_row["run"] == "sdrl"
    run = out / scenario / "runs" / "ppo-seed1"
    evaluation = json.loads((run / "summary.json").read_text())
    config = json.loads((run / "config.json").read_text())
    env = env_config(scenario)

    assert row["run"] == "ppo"
    assert (evaluation["algo"], evaluation["scenario"]) == ("ppo", scenario)
    assert evaluation["global_step"] == config["total_steps"] == QUICK_STEPS
    assert (config["seed"], config["num_envs"], evaluation["episodes"]) == (1, 4, 1)
    assert 0.0 <= evaluation["completion_rate"] <= 1.0, evaluation
    assert 1.0 <= evaluation["steps"] <= env.max_steps, evaluation
    assert evaluation["collisions_per_episode"] >= 0.0, evaluation
    for column, key in (
        ("return", "return"),
        ("steps", "steps"),
        ("completion rate", "completion_rate"),
        ("collisions / episode", "collisions_per_episode"),
    ):
        match = CELL.match(row[column])
        assert match, (column, row[column])
        assert float(match[1]) == pytest.approx(evaluation[key], abs=0.005), column
        assert match[2] is None, (column, "one seed: the mean alone, no spread")
    assert row["optimality gap"] == "n/a"  # --quick passes --eval.no-optimality-gap
    reached = row["env steps to 0.9 completion"]
    if reached != "not reached":
        assert 0 < float(CELL.match(reached.split(" (")[0])[1]) <= QUICK_STEPS, reached


@pytest.mark.slow
@pytest.mark.parametrize("scenario", SCENARIOS)
def test_reproduce_paper_quick_training_episodes_obey_the_episode_rules(paper, scenario) -> None:
    out, _ = paper
    episodes = read_episodes(out / scenario / "runs" / "ppo-seed1")
    env = env_config(scenario)
    if env.reset_on_collision:  # an untrained policy soon collides: episodes of a few steps
        assert len(episodes) >= 4, len(episodes)
    steps = [e["global_step"] for e in episodes]
    assert steps == sorted(steps) and all(0 < s <= QUICK_STEPS for s in steps)
    assert sum(e["steps"] for e in episodes) <= QUICK_STEPS
    for e in episodes:
        assert 0.0 <= e["completion_rate"] <= 1.0 and 1 <= e["steps"] <= env.max_steps, e
        assert (
            e["collisions"]
            == e["collisions_obstacle"] + e["collisions_wall"] + e["collisions_agent"]
        ), e
        ended_by = [
            e["completion_rate"] == 1.0,
            e["steps"] == env.max_steps,
            env.reset_on_collision and e["collisions"] > 0,
        ]
        assert any(ended_by), f"episode ended for no reason: {e}"


@pytest.mark.slow
@pytest.mark.parametrize("scenario", SCENARIOS)
def test_reproduce_paper_quick_draws_the_figures_and_the_recording(paper, scenario) -> None:
    from sdrl.reporting.viz import algo_colour

    out, _ = paper
    figures = out / scenario / "figures"
    assert sorted(p.stem for p in figures.glob("*.png")) == sorted(FIGURES)
    for stem, size in FIGURES.items():
        path = figures / f"{stem}.png"
        assert path.stat().st_size > 5000 and png_size(path) == size, path
    # PPO's line is on the completion figure exactly when its run finished an episode.
    image = imread(figures / "completion_rate.png")[..., :3]
    ppo = np.abs(image - np.array(algo_colour("ppo")) / 255).max(axis=-1) < 0.02
    has_episodes = bool(read_episodes(out / scenario / "runs" / "ppo-seed1"))
    assert (ppo.sum() > 100) == has_episodes, (scenario, int(ppo.sum()))
    assert (out / scenario / "compare.rrd").stat().st_size > 1000


@pytest.mark.slow
def test_reproduce_paper_rerun_reuses_the_finished_runs(paper) -> None:
    out, stdout = paper
    runs = {s: out / s / "runs" / "ppo-seed1" / "summary.json" for s in SCENARIOS}
    before = {s: (p.stat().st_mtime_ns, p.read_bytes()) for s, p in runs.items()}
    again = run_example("reproduce_paper", "--quick", "--out", str(out)).stdout
    assert {s: (p.stat().st_mtime_ns, p.read_bytes()) for s, p in runs.items()} == before
    for scenario in SCENARIOS:  # the same runs, so the same summaries
        assert (out / scenario / "summary.md").read_text() in again
    assert again.count("| ppo |") == len(SCENARIOS)  # a summary.md row per scenario


@pytest.mark.slow
def test_reproduce_paper_publishes_the_files_behind_the_tables(paper) -> None:
    out, stdout = paper
    results = out / "results"
    for scenario in SCENARIOS:
        for label in QUICK_RUNS:
            run = out / scenario / "runs" / f"{label}-seed1"
            published = results / scenario / f"{label}-seed1"
            assert json.loads((published / "summary.json").read_text()) == json.loads(
                (run / "summary.json").read_text())
            with gzip.open(published / "metrics.csv.gz", "rt") as handle:
                rows = list(csv.DictReader(handle))
            assert [float(r["return"]) for r in rows] == pytest.approx(
                [e["return"] for e in read_episodes(run)], rel=1e-5)
        assert png_size(results / f"{scenario}.png") == FIGURES["all"]
    table = (results / "paper.md").read_text()
    assert table in stdout
    for claim in ("R1", "R6", "R11", "R12"):
        assert f"| {claim} |" in table
    assert "| dynamic | sdrl | 1 | 512 |" in table
    assert "| scenario | sdrl | ppo |" in (results / "paper-headline.md").read_text()
    (results / "paper.md").unlink()
    again = run_example("reproduce_paper", "--results", str(results), "--republish").stdout
    assert (results / "paper.md").read_text() == table and table in again


# -- generalisation ----------------------------------------------------------------------


@pytest.mark.slow
def test_generalisation_scores_every_method_and_reuses_their_results(tmp_path: Path) -> None:
    out = tmp_path / "gen"
    stdout = run_example("generalisation", "--suites", "small", "--out", str(out),
                         "--headline", str(tmp_path / "headline.md")).stdout
    results = out / "small" / "results"
    assert sorted(p.stem for p in results.glob("*.json")) == ["lacam", "pp", "random"]
    pp = json.loads((results / "pp.json").read_text())
    assert pp["success_rate"]["mean"] == 1.0
    assert json.loads((results / "random.json").read_text())["success_rate"]["mean"] < 0.5
    table = (out / "small" / "table.md").read_text()
    assert "| pp |" in table and table.split("\n\n")[1] in stdout
    page = (tmp_path / "gen.md").read_text()
    assert "\n**small**" in page and page in stdout
    assert "| pp | - | " in page  # a planner scores no checkpoint
    assert "| pp | 1.000 |" in (tmp_path / "headline.md").read_text()
    stamp = (results / "pp.json").stat().st_mtime_ns
    run_example("generalisation", "--suites", "small", "--out", str(out))
    assert (results / "pp.json").stat().st_mtime_ns == stamp


def test_generalisation_refuses_runs_without_a_checkpoint(tmp_path: Path) -> None:
    log = tmp_path / "sdrl-seed1.log"
    log.write_text("a log a glob caught\n")
    done = run_example("generalisation", "--runs", str(log), "--out", str(tmp_path / "gen"),
                       check=False)
    assert done.returncode == 2
    assert f"--runs {log}: not a finished run" in done.stderr
    assert not (tmp_path / "gen").exists()
