"""What a run logs besides its CSV files: TensorBoard events, Rerun loss curves, the bar."""

from __future__ import annotations

import csv
import json
import os
import subprocess
import sys
from itertools import pairwise
from pathlib import Path

import pytest
from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

from sdrl.common.envs import EPISODE_KEYS
from sdrl.reporting import viz
from sdrl.training.config import TrainConfig
from sdrl.training.rundir import Run
from sdrl.training.tensorboard import EPISODE_TAGS

# 1000 env steps in rollouts of 4 x 64: four iterations, the last one ending at 1024.
FLAGS = ["--algo", "ppo", "--scenario", "simple-fixed", "--num-envs", "4",
         "--ppo.num-steps", "64", "--total-steps", "1000", "--eval.episodes", "2",
         "--eval.no-optimality-gap", "--torch-threads", "1"]
BAR = "ppo simple-fixed:"
"""The training bar's description."""


def train(*args: str, env: dict[str, str] | None = None) -> subprocess.CompletedProcess:
    """A tiny run, its bar shown unless ``env`` disables it."""
    inherited = {k: v for k, v in os.environ.items() if k != "TQDM_DISABLE"}
    result = subprocess.run([sys.executable, "-m", "sdrl.train", *FLAGS, *args],
                            capture_output=True, text=True, timeout=300,
                            env={**inherited, **(env or {})})
    assert result.returncode == 0, result.stderr[-2000:]
    return result


def scalars(directory: Path) -> dict[str, list[tuple[int, float]]]:
    """Tag to (step, value) points of the event files in ``directory``, as TensorBoard reads
    them (purged events dropped)."""
    events = EventAccumulator(str(directory))
    events.Reload()
    return {tag: [(e.step, e.value) for e in events.Scalars(tag)]
            for tag in events.Tags()["scalars"]}


def loss_columns(run: Path) -> tuple[list[str], int]:
    """The logged columns of ``RUN/losses.csv`` and its number of rows."""
    with (run / "losses.csv").open() as handle:
        header, *rows = list(csv.reader(handle))
    return header[2:], len(rows)


def test_tensorboard_rerun_and_bar_of_a_tiny_run(tmp_path: Path) -> None:
    run, board, rrd = tmp_path / "run", tmp_path / "tb", tmp_path / "run.rrd"
    result = train("--out", str(run), "--tensorboard", str(board), "--rrd", str(rrd))

    columns, rows = loss_columns(run)
    episodes = (run / "metrics.csv").read_text().count("\n") - 1
    points = scalars(board)
    assert set(points) == set(columns) | set(EPISODE_TAGS)
    for tag, series in points.items():
        steps = [step for step, _ in series]
        per_episode = tag in EPISODE_TAGS
        assert len(steps) == (episodes if per_episode else rows), tag
        # Several envs may end an episode in the same step; iterations strictly follow.
        assert all(a <= b if per_episode else a < b for a, b in pairwise(steps)), tag
    assert points["losses/policy_loss"][-1][0] == 1024

    contents = viz.rrd_contents(rrd)
    for column in columns:
        assert contents[f"/curves/simple-fixed/ppo/seed1/{column}"]["Scalars"] == rows
    for metric in viz.CURVE_METRICS:
        assert contents[f"/curves/simple-fixed/ppo/seed1/{metric}"]["Scalars"] == episodes

    # The bar ends at the steps actually taken, whole rollouts past the budget: 1024 of 1024.
    final = [line for line in result.stderr.replace("\r", "\n").splitlines()
             if line.startswith(BAR)][-1]
    assert "100%" in final and "1.02k/1.02k" in final, final


def test_tqdm_disable_hides_the_bar(tmp_path: Path) -> None:
    result = train("--out", str(tmp_path / "run"), env={"TQDM_DISABLE": "1"})
    assert BAR not in result.stderr and "step/s" not in result.stderr


def test_bar_total_grows_to_the_last_step(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                          monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("TQDM_DISABLE", raising=False)
    config = TrainConfig(scenario="simple-fixed", total_steps=1000)
    run = Run(tmp_path / "run", config, ("losses/x",))
    for step in (512, 1024):
        run.progress(step)
    assert run.bar.n == run.bar.total == 1024
    run.close()
    assert "1.02k/1.02k" in capsys.readouterr().err


def _session(directory: Path, config: TrainConfig, steps: list[int], value: float,
             checkpoint_at: int | None = None, resume: bool = False) -> None:
    """One training session's logging: an episode and a loss row at each of ``steps``."""
    run = Run(directory, config, ("losses/x",), resume=resume, show_progress=False)
    for step in steps:
        run.log_episodes([{key: value for key in EPISODE_KEYS}], step)
        run.log_losses(step, {"losses/x": value, "charts/SPS": float("nan")})
        if step == checkpoint_at:
            run.save(step, {"obs_dim": 1}, {}, {})
    run.close()


def test_a_resumed_run_appends_to_its_tensorboard_directory(tmp_path: Path) -> None:
    board = tmp_path / "tb"
    config = TrainConfig(scenario="simple-fixed", tensorboard=board)
    # The first session checkpoints at 200 and dies after logging 300; the resumed session
    # logs 300 and 400 again.
    _session(tmp_path / "run", config, [100, 200, 300], 1.0, checkpoint_at=200)
    _session(tmp_path / "run", config, [300, 400], 2.0, resume=True)
    assert len(list(board.iterdir())) == 2
    points = scalars(board)
    expected = [(100, 1.0), (200, 1.0), (300, 2.0), (400, 2.0)]
    assert points["losses/x"] == expected
    assert points["charts/episodic_return"] == expected
    assert "charts/SPS" not in points  # NaN has no point


def test_a_lifelong_run_logs_its_throughput_everywhere(tmp_path: Path) -> None:
    run, board = tmp_path / "run", tmp_path / "tb"
    flags = [*FLAGS, "--scenario", "lifelong", "--min-size", "12", "--max-size", "12",
             "--n-vehicles", "3", "--n-cargo", "3", "--total-steps", "400"]
    result = subprocess.run([sys.executable, "-m", "sdrl.train", *flags, "--out", str(run),
                             "--tensorboard", str(board)],
                            capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr[-2000:]
    with (run / "metrics.csv").open() as handle:
        rows = list(csv.DictReader(handle))
    assert rows and all(float(row["throughput"]) >= 0 for row in rows)
    assert len(scalars(board)["charts/throughput"]) == len(rows)
    summary = json.loads((run / "summary.json").read_text())
    assert "throughput" in summary and "throughput" in result.stdout
