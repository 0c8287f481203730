"""``python -m sdrl.train`` and ``python -m sdrl.evaluate`` end to end, in subprocesses."""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch

from sdrl.evaluate import main as evaluate_main
from sdrl.experts.generate import generate
from sdrl.experts.spec import ExpertSpec
from sdrl.train import main as train_main
from sdrl.training.rundir import METRIC_COLUMNS
from warehouse.spec import EnvSpec

TINY = ["--scenario", "simple-fixed", "--num-envs", "4",
        "--checkpoint-every", "1000", "--eval.episodes", "3", "--torch-threads", "1"]
ON_POLICY = [*TINY, "--ppo.num-steps", "64"]
ALGO_FLAGS = {
    "sdrl": ["--total-steps", "2048", "--ppo.num-steps", "64"],
    "ppo": ["--total-steps", "2048", "--ppo.num-steps", "64"],
    "gail": ["--total-steps", "2048", "--ppo.num-steps", "64"],
    "bc": ["--total-steps", "2048", "--bc.epochs", "2"],
    "sac": ["--total-steps", "2048", "--sac.learning-starts", "800", "--sac.batch-size", "64"],
}
SUMMARY_KEYS = {"completion_rate", "return", "steps", "collisions_per_episode", "optimality_gap"}


def train_cmd(*args: str) -> list[str]:
    return [sys.executable, "-m", "sdrl.train", *args]


def run(*args: str, env: dict[str, str] | None = None) -> subprocess.CompletedProcess:
    return subprocess.run(train_cmd(*args), capture_output=True, text=True, timeout=300,
                          env={**os.environ, **(env or {})})


def rows(path: Path, drop: tuple[str, ...] = ("wall_time",)) -> list[dict[str, str]]:
    with path.open() as handle:
        return [{k: v for k, v in r.items() if k not in drop} for r in csv.DictReader(handle)]


@pytest.mark.parametrize("algo", list(ALGO_FLAGS))
def test_each_algorithm_writes_the_documented_files(algo, experts, tmp_path):
    out = tmp_path / algo
    result = run("--algo", algo, *TINY, *ALGO_FLAGS[algo], "--experts", str(experts),
                 "--out", str(out))
    assert result.returncode == 0, result.stderr[-2000:]
    assert "completion rate" in result.stdout
    config = json.loads((out / "config.json").read_text())
    assert config["algo"] == algo
    with (out / "metrics.csv").open() as handle:
        assert next(csv.reader(handle)) == list(METRIC_COLUMNS)
    assert len(rows(out / "metrics.csv")) >= 1
    losses = rows(out / "losses.csv")
    assert losses and "charts/SPS" in losses[0]
    for name in ("latest.pt", "best.pt"):
        state = torch.load(out / "checkpoints" / name, weights_only=True)
        assert state["global_step"] >= 2048 or name == "best.pt"
    summary = json.loads((out / "summary.json").read_text())
    assert set(summary) >= SUMMARY_KEYS and summary["episodes"] == 3
    assert 0.0 <= summary["completion_rate"] <= 1.0
    code = evaluate_main([str(out / "checkpoints" / "latest.pt"), "--summary",
                          str(tmp_path / "eval.json")])
    assert code == 0
    again = json.loads((tmp_path / "eval.json").read_text())
    assert again["completion_rate"] == summary["completion_rate"]
    assert again["steps"] == summary["steps"]


PROCEDURAL = ["--scenario", "procedural", "--n-vehicles", "3", "--n-cargo", "4",
              "--min-size", "12", "--max-size", "14"]


@pytest.fixture(scope="module")
def procedural_experts(tmp_path_factory) -> Path:
    """Planner-made experts over the same small generated-layout distribution."""
    out = tmp_path_factory.mktemp("procedural-experts")
    options = {"n_vehicles": 3, "n_cargo": 4, "min_size": 12, "max_size": 14}
    spec = ExpertSpec(env=EnvSpec("procedural", options=options), episodes=4)
    generate(spec, out, show_progress=False)
    return out / spec.dataset_id


@pytest.mark.parametrize("algo", list(ALGO_FLAGS))
def test_each_algorithm_trains_on_generated_layouts(algo, procedural_experts, tmp_path):
    out = tmp_path / algo
    flags = {"sac": ["--sac.learning-starts", "100"], "bc": ["--bc.epochs", "1"]}.get(
        algo, ["--ppo.num-steps", "64"])
    code = train_main(["--algo", algo, *PROCEDURAL, "--total-steps", "256", "--num-envs", "2",
                       "--eval.episodes", "1",
                       "--eval.no-optimality-gap", "--experts", str(procedural_experts),
                       "--torch-threads", "1", "--out", str(out), *flags])
    assert code == 0
    config = json.loads((out / "config.json").read_text())
    assert (config["n_vehicles"], config["min_size"], config["max_size"]) == (3, 12, 14)
    summary = json.loads((out / "summary.json").read_text())
    # evaluated on the same distribution's held-out layouts (the eval split)
    assert summary["env"]["options"] == {"n_vehicles": 3, "n_cargo": 4, "min_size": 12,
                                         "max_size": 14, "split": "eval"}
    code = evaluate_main([str(out / "checkpoints" / "latest.pt"), "--eval.episodes", "1",
                          "--eval.no-optimality-gap"])
    assert code == 0


def test_experts_are_generated_when_not_given(tmp_path):
    out = tmp_path / "run"
    result = run("--algo", "bc", *TINY, "--total-steps", "512", "--bc.epochs", "1",
                 "--expert-episodes", "2", "--eval.no-optimality-gap", "--out", str(out),
                 env={"SDRL_CACHE": str(tmp_path / "cache")})
    assert result.returncode == 0, result.stderr[-2000:]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["experts"].startswith(str(tmp_path / "cache"))


@pytest.mark.slow
def test_killed_run_resumes_to_the_same_metrics(tmp_path):
    flags = ["--algo", "ppo", *ON_POLICY, "--total-steps", "20480", "--checkpoint-every", "2048",
             "--eval.no-optimality-gap"]
    reference = run(*flags, "--out", str(tmp_path / "reference"))
    assert reference.returncode == 0, reference.stderr[-2000:]

    out = tmp_path / "killed"
    process = subprocess.Popen(train_cmd(*flags, "--out", str(out)),
                               stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    latest = out / "checkpoints" / "latest.pt"
    deadline = time.monotonic() + 120
    while not latest.exists() and time.monotonic() < deadline and process.poll() is None:
        time.sleep(0.05)
    time.sleep(0.3)  # let it run past the checkpoint, writing rows that must be dropped
    os.kill(process.pid, signal.SIGKILL)
    process.wait()
    assert latest.exists()
    killed_at = torch.load(latest, weights_only=True)["global_step"]
    assert killed_at < 20480, "the run finished before it could be killed"

    resumed = run("--out", str(out), "--resume")
    assert resumed.returncode == 0, resumed.stderr[-2000:]
    assert rows(out / "metrics.csv") == rows(tmp_path / "reference" / "metrics.csv")
    drop = ("wall_time", "charts/SPS")
    assert rows(out / "losses.csv", drop) == rows(tmp_path / "reference" / "losses.csv", drop)
    summaries = [json.loads((d / "summary.json").read_text())
                 for d in (out, tmp_path / "reference")]
    assert summaries[0]["completion_rate"] == summaries[1]["completion_rate"]


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--eta", "2"], "--eta must be in [0, 1]"),
        (["--algo", "ppo", "--eta", "0.5"], "--eta applies to --algo sdrl, not --algo ppo"),
        (["--algo", "sac", "--bc-warm-start"], "--bc-warm-start applies to --algo sdrl, ppo, "
                                               "gail, not --algo sac"),
        (["--algo", "bc", "--ppo.num-steps", "8"], "--ppo.num-steps applies to --algo sdrl"),
        (["--algo", "bc", "--experts", "/no/such/dataset"], "does not exist"),
        (["--resume"], "--resume needs --out"),
        (["--layout", "/no/such/layout.yaml", "--algo", "ppo"], "layout"),
        (["--out", "/no/such/run", "--resume"], "not a run directory"),
        (["--min-size", "20"], "need --scenario procedural"),
        (["--scenario", "procedural", "--n-vehicles", "0"], "--n-vehicles must be >= 1"),
        (["--scenario", "lifelong", "--rrd", "x.rrd"], "--task lifelong --out DIR --record N"),
        (["--scenario", "lifelong", "--algo", "ppo", "--oracle", "planner"],
         "no labels for the lifelong task"),
    ],
)
def test_bad_inputs_get_a_clear_error(args, message, capsys):
    # Config errors raised while tyro builds the config exit through tyro's error panel.
    try:
        code = train_main(args)
    except SystemExit as exit_info:
        code = exit_info.code
    assert code == 2
    assert message in capsys.readouterr().err


def test_unknown_flag_values_are_refused_by_the_parser(capsys):
    assert train_main(["--algo", "dqn"]) == 2
    error = capsys.readouterr().err.strip()
    assert len(error.splitlines()) == 1
    assert "invalid choice 'dqn' for argument '--algo'" in error and "'sdrl'" in error


def test_resume_refuses_contradicting_flags_and_fresh_runs_refuse_existing_dirs(tmp_path):
    out = tmp_path / "run"
    first = run("--algo", "ppo", *ON_POLICY, "--total-steps", "256", "--eval.no-optimality-gap",
                "--out", str(out))
    assert first.returncode == 0, first.stderr[-2000:]
    again = run("--algo", "ppo", *ON_POLICY, "--total-steps", "256", "--out", str(out))
    assert again.returncode == 2 and "--resume" in again.stderr
    contradicting = run("--out", str(out), "--resume", "--seed", "7")
    assert contradicting.returncode == 2 and "--seed" in contradicting.stderr


def test_continuous_motion_trains_on_ompl_experts(tmp_path):
    out = tmp_path / "run"
    result = run("--algo", "sdrl", "--motion", "continuous", *ON_POLICY, "--total-steps", "1024",
                 "--expert-episodes", "2", "--out", str(out),
                 env={"SDRL_CACHE": str(tmp_path / "cache")})
    assert result.returncode == 0, result.stderr[-2000:]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["motion"] == "continuous" and "ompl-continuous" in summary["experts"]
    assert summary["optimality_gap"] is None or summary["optimality_gap"] > 0
    assert json.loads((out / "config.json").read_text())["motion"] == "continuous"


def test_resume_keeps_writing_to_the_runs_tensorboard_directory(tmp_path):
    out, board = tmp_path / "run", tmp_path / "tb"
    first = run("--algo", "ppo", *ON_POLICY, "--total-steps", "256", "--eval.no-optimality-gap",
                "--out", str(out), "--tensorboard", str(board))
    assert first.returncode == 0, first.stderr[-2000:]
    assert len(list(board.glob("events.out.tfevents.*"))) == 1
    resumed = run("--out", str(out), "--resume")
    assert resumed.returncode == 0, resumed.stderr[-2000:]
    assert len(list(board.glob("events.out.tfevents.*"))) == 2  # one per session, one directory


def test_a_config_file_keeps_its_update_threads_unless_the_command_line_gives_them(tmp_path):
    from sdrl.training.commandline import config_of, parse_command_line
    from sdrl.training.config import TrainConfig, to_dict

    path = tmp_path / "run.json"
    path.write_text(json.dumps(to_dict(TrainConfig(algo="ppo", update_threads=1))))
    assert config_of(parse_command_line(["--config", str(path)])).update_threads == 1
    given = config_of(parse_command_line(["--config", str(path), "--update-threads", "2"]))
    assert given.update_threads == 2
