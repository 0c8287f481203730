"""Sizes are checked before any work (issue 24, item 11): every flag that goes straight to
allocation or process creation is bounded in its config, or its memory is estimated before
the first array exists, and refused on one line with exit 2; a value just inside each bound
is still accepted."""

from __future__ import annotations

import time
from pathlib import Path

import pytest
import torch

from sdrl.benchmark.cli import BenchmarkArgs, check_flags
from sdrl.benchmark.cli import main as benchmark_main
from sdrl.compare import MAX_SEEDS, CompareConfig, max_workers
from sdrl.compare import main as compare_main
from sdrl.evaluate import main as evaluate_main
from sdrl.learners.bc import BCConfig
from sdrl.learners.dagger import OracleConfig
from sdrl.learners.gail import GAILConfig
from sdrl.learners.ppo import PPOConfig
from sdrl.learners.sac import SACConfig
from sdrl.nn.networks import Actor
from sdrl.train import main as train_main
from sdrl.training.checkpoint import Checkpoint, RunProgress, save_checkpoint
from sdrl.training.config import (
    MAX_BATCH,
    MAX_BUFFER,
    MAX_EPISODES,
    MAX_LAYERS,
    MAX_LEARNING_RATE,
    MAX_NUM_ENVS,
    MAX_ROLLOUT,
    MAX_SEED,
    MAX_WIDTH,
    EvalConfig,
    TrainConfig,
)
from warehouse.__main__ import GenerateArgs
from warehouse.__main__ import main as warehouse_main
from warehouse.config import MAX_CELL_PIXELS, physical_memory
from warehouse.generate import family

SIMPLE = ["--scenario", "simple-fixed", "--total-steps", "10"]
REFUSED_BY_TRAIN = [
    (["--num-envs", str(MAX_NUM_ENVS + 1)], "--num-envs must be <= 4,096"),
    (["--seed", str(MAX_SEED + 1)], "--seed must be <= 2**62"),
    (["--seed", str(2**64)], "--seed must be <= 2**62"),
    (["--eval.episodes", str(MAX_EPISODES + 1)], "--eval.episodes must be <= 10,000"),
    (["--eval.seed", str(2**70)], "--eval.seed must be <= 2**62"),
    (["--algo", "ppo", "--ppo.num-steps", str(MAX_ROLLOUT + 1)],
     "--ppo.num-steps must be <= 100,000"),
    (["--algo", "ppo", "--ppo.hidden-sizes", str(MAX_WIDTH + 1)],
     "--ppo.hidden-sizes takes at most 16 layers of at most 8192 units"),
    (["--algo", "ppo", "--ppo.hidden-sizes", *["4"] * (MAX_LAYERS + 1)],
     "--ppo.hidden-sizes takes at most 16 layers"),
    (["--algo", "bc", "--hidden-sizes", "10000000"], "--hidden-sizes takes at most"),
    (["--algo", "ppo", "--ppo.learning-rate", "1e300"], "--ppo.learning-rate must be <= 1e+30"),
    (["--algo", "sac", "--sac.q-lr", "1e31"], "--sac.q-lr must be <= 1e+30"),
    (["--algo", "sdrl", "--gail.learning-rate", "1e31"], "--gail.learning-rate must be <= 1e+30"),
    (["--algo", "sac", "--sac.buffer-size", str(MAX_BUFFER + 1)],
     "--sac.buffer-size must be <= 100,000,000"),
    (["--algo", "sac", "--sac.batch-size", str(MAX_BATCH + 1)],
     "--sac.batch-size must be <= 1,000,000"),
    (["--algo", "sac", "--sac.hidden-sizes", "9000"], "--sac.hidden-sizes takes at most"),
    (["--algo", "sdrl", "--gail.minibatch-size", str(MAX_BATCH + 1)],
     "--gail.minibatch-size must be <= 1,000,000"),
    (["--algo", "sdrl", "--gail.hidden-sizes", "9000"], "--gail.hidden-sizes takes at most"),
    (["--algo", "ppo", "--bc.batch-size", str(MAX_BATCH + 1)],
     "--bc.batch-size must be <= 1,000,000"),
    (["--algo", "ppo", "--oracle", "planner", "--oracle.buffer-size", str(MAX_BUFFER + 1)],
     "--oracle.buffer-size must be <= 100,000,000"),
    # the rollout storage, estimated once the env is built: 1.8 TiB
    (["--algo", "ppo", "--num-envs", str(MAX_NUM_ENVS), "--ppo.num-steps", str(MAX_ROLLOUT)],
     "--ppo.num-steps 100,000 x --num-envs 4,096 x 1 vehicle(s) of"),
    # procedural worlds: vehicles beyond the frame, and 4096 envs of 1000 distance fields
    # over 262 x 262 padded cells (over 500 GiB)
    (["--scenario", "procedural", "--n-vehicles", "1025"],
     "n_vehicles=1025 does not fit procedural worlds of at most 32 x 32 = 1024 cells"),
    (["--scenario", "procedural", "--num-envs", "4096", "--max-size", "256", "--n-cargo", "1000"],
     "4096 procedural envs of 256 x 256 cells with 1000 cargoes need about"),
]


def refused(capsys: pytest.CaptureFixture[str], code: int, *needles: str) -> str:
    """The one stderr line of a refusal with exit 2, holding every needle."""
    err = capsys.readouterr().err
    assert code == 2, err
    assert len(err.strip().splitlines()) == 1, err
    for needle in needles:
        assert needle in err
    return err


@pytest.mark.parametrize(("args", "message"), REFUSED_BY_TRAIN)
def test_train_refuses_each_size_on_one_line_before_allocating(args, message, tmp_path,
                                                               capsys):
    start = time.perf_counter()
    args = [*SIMPLE, *args] if "--scenario" not in args else [*args, "--total-steps", "10"]
    code = train_main([*args, "--out", str(tmp_path / "run")])
    refused(capsys, code, message)
    assert time.perf_counter() - start < 10  # no allocation: parsing, at most an env
    assert {p.name for p in (tmp_path / "run").glob("*")} <= {".lock"}  # nothing written


@pytest.mark.skipif(physical_memory() > 100 * 2**30, reason="this machine holds the buffer")
def test_train_refuses_a_replay_buffer_beyond_the_machines_memory(tmp_path, capsys):
    code = train_main([*SIMPLE, "--algo", "sac", "--sac.buffer-size", str(MAX_BUFFER),
                       "--out", str(tmp_path / "run")])
    refused(capsys, code, "--sac.buffer-size 100,000,000 transitions of", "lower --sac.buffer-size")


def test_each_bound_still_accepts_the_value_on_it():
    run = TrainConfig(num_envs=MAX_NUM_ENVS, seed=MAX_SEED,
                      eval=EvalConfig(episodes=MAX_EPISODES, seed=MAX_SEED))
    assert run.num_envs == MAX_NUM_ENVS and run.eval.episodes == MAX_EPISODES
    assert PPOConfig(num_steps=MAX_ROLLOUT, hidden_sizes=(MAX_WIDTH,) * MAX_LAYERS,
                     learning_rate=MAX_LEARNING_RATE).num_steps == MAX_ROLLOUT
    assert SACConfig(buffer_size=MAX_BUFFER, batch_size=MAX_BATCH, policy_lr=MAX_LEARNING_RATE,
                     q_lr=MAX_LEARNING_RATE).buffer_size == MAX_BUFFER
    assert GAILConfig(minibatch_size=MAX_BATCH, learning_rate=MAX_LEARNING_RATE).minibatch_size
    assert BCConfig(batch_size=MAX_BATCH, learning_rate=MAX_LEARNING_RATE).batch_size
    assert OracleConfig(kind="planner", buffer_size=MAX_BUFFER).buffer_size == MAX_BUFFER
    check_flags(BenchmarkArgs(policy="random", episodes=MAX_EPISODES, seed=MAX_SEED))
    assert CompareConfig(seeds=MAX_SEEDS, workers=max_workers()).workers == max_workers()
    params = family("racks").params(width=16, height=16)
    assert GenerateArgs(params, Path("x.yaml"), cell_pixels=MAX_CELL_PIXELS).cell_pixels == 32


@pytest.fixture
def checkpoint(tmp_path: Path) -> Path:
    """An untrained simple-fixed policy's best.pt (nothing in these tests evaluates it)."""
    config = TrainConfig(algo="ppo", scenario="simple-fixed")
    actor = Actor(config.env.make().observation_space.shape[-1], (4,), torch.Generator())
    path = tmp_path / "best.pt"
    save_checkpoint(Checkpoint(config=config, global_step=0, policy=actor.payload(),
                               progress=RunProgress()), path)
    return path


@pytest.mark.parametrize(("flag", "value", "message"), [
    ("--eval.episodes", str(MAX_EPISODES + 1), "--eval.episodes must be <= 10,000"),
    ("--eval.seed", str(2**64), "--eval.seed must be <= 2**62"),
])
def test_evaluate_refuses_sizes(checkpoint, flag, value, message, capsys):
    refused(capsys, evaluate_main([str(checkpoint), flag, value]), message)


@pytest.mark.parametrize(("flag", "value", "message"), [
    ("--episodes", str(MAX_EPISODES + 1), "--episodes must be in 1..10,000"),
    ("--seed", str(2**64), "--seed must be <= 2**62"),
])
def test_benchmark_refuses_sizes(flag, value, message, capsys):
    refused(capsys, benchmark_main(["--policy", "random", flag, value]), message)


@pytest.mark.parametrize(("flag", "value", "message"), [
    ("--workers", str(max_workers() + 1), f"--workers must be <= {max_workers()}"),
    ("--seeds", str(MAX_SEEDS + 1), "--seeds must be <= 1000"),
])
def test_compare_refuses_sizes(flag, value, message, tmp_path, capsys):
    refused(capsys, compare_main([flag, value, "--out", str(tmp_path / "cmp")]), message)
    assert not (tmp_path / "cmp").exists()


def test_generate_refuses_a_preview_beyond_the_pixel_bound(tmp_path, capsys):
    code = warehouse_main(["generate", "racks", "--out", str(tmp_path / "x.yaml"), "--preview",
                           str(tmp_path / "x.png"), "--cell-pixels", "100000"])
    refused(capsys, code, "--cell-pixels is 100000; use 1 to 32")
    assert not list(tmp_path.iterdir())
