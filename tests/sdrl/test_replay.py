"""python -m sdrl.replay and record_training_run on a checkpoint trained for a few steps."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from sdrl.replay import main
from sdrl.reporting import viz
from sdrl.reporting.recording import play_expert, record_training_run
from warehouse.env import WarehouseEnv


@pytest.fixture(scope="module")
def run_dir(trained_run: Path) -> Path:
    return trained_run


def test_replay_logs_expert_beside_policy(run_dir: Path, tmp_path: Path,
                                          capsys: pytest.CaptureFixture[str]) -> None:
    rrd = tmp_path / "out.rrd"
    assert main([str(run_dir / "checkpoints" / "best.pt"), "--episodes", "2", "--rrd", str(rrd),
                 "--seed", "7"]) == 0
    assert f"rerun {rrd}" in capsys.readouterr().out
    contents = viz.rrd_contents(rrd)
    for k in (0, 1):
        for tree in ("expert", "policy"):
            assert f"/world/{tree}/episode{k}/vehicles" in contents
        # simple-fixed: the planner's tour takes 29 steps, so 30 logged states.
        assert contents[f"/world/expert/episode{k}/vehicles"]["Points2D"] == 30
        assert f"/world/expert/episode{k}/plan" in contents
    assert contents["/world/expert/episode0"] == {"Clear": 1}
    metrics_rows = len((run_dir / "metrics.csv").read_text().splitlines()) - 1
    assert contents["/curves/simple-fixed/ppo/seed1/return"]["Scalars"] == metrics_rows


def test_record_training_run(run_dir: Path, tmp_path: Path) -> None:
    rrd = record_training_run(run_dir, tmp_path / "run.rrd")
    result = subprocess.run([str(Path(sys.executable).with_name("rerun")), "rrd", "verify",
                             str(rrd)], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    contents = viz.rrd_contents(rrd)
    assert "/world/policy/episode0/trails" in contents
    assert {f"/curves/simple-fixed/ppo/seed1/{m}" for m in viz.CURVE_METRICS} <= set(contents)


def test_bad_checkpoint_is_a_one_line_error(tmp_path: Path,
                                            capsys: pytest.CaptureFixture[str]) -> None:
    assert main([str(tmp_path / "none.pt"), "--rrd", str(tmp_path / "x.rrd")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("python -m sdrl.replay: error: no checkpoint at")
    assert not (tmp_path / "x.rrd").exists()


def test_bad_episode_count_is_rejected(run_dir: Path, tmp_path: Path) -> None:
    assert main([str(run_dir / "checkpoints" / "best.pt"), "--episodes", "0",
                 "--rrd", str(tmp_path / "x.rrd")]) == 2


def test_a_continuous_run_replays_beside_its_ompl_expert(tmp_path: Path) -> None:
    run = tmp_path / "continuous"
    subprocess.run([sys.executable, "-m", "sdrl.train", "--algo", "ppo", "--scenario",
                    "simple-fixed", "--motion", "continuous", "--total-steps", "1000",
                    "--num-envs", "4", "--eval.episodes", "2", "--eval.no-optimality-gap",
                    "--out", str(run), "--rrd", str(tmp_path / "c.rrd")],
                   check=True, capture_output=True)
    contents = viz.rrd_contents(tmp_path / "c.rrd")
    for tree in ("expert", "policy"):
        assert f"/world/{tree}/episode0/vehicles" in contents
    expert = record_training_run(run, tmp_path / "again.rrd")
    assert "/world/expert/episode0/plan" in viz.rrd_contents(expert)
    trace = play_expert(WarehouseEnv(scenario="simple-fixed", motion="continuous"), seed=0)
    assert trace is not None and trace.metrics["completion_rate"] == 1.0
    # Positions are metres off the cell centres, and every cargo is crossed off once picked.
    assert not np.allclose(trace.positions % 1.0, 0.5)
    assert np.isnan(trace.cargo[-1]).all() and len(trace.events) == 4
