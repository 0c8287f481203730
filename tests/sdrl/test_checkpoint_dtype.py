"""A checkpoint is loaded only with the tensors the network holds (issue 24, item 13g):
weights of another dtype, or sizes that describe a larger network than the weights it
holds, are refused by name, even when the file's digest is valid."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch

from sdrl.deploy.policy import load_policy
from sdrl.errors import CheckpointError
from sdrl.evaluate import main as evaluate_main
from sdrl.nn.networks import Actor
from sdrl.training.checkpoint import Checkpoint, RunProgress, load_checkpoint, save_checkpoint
from sdrl.training.config import TrainConfig


def write_checkpoint(path: Path, policy_of=lambda payload: payload) -> Path:
    """An untrained simple-fixed policy, its payload changed by ``policy_of``, saved by the
    project's own writer (so its digest is valid)."""
    config = TrainConfig(algo="ppo", scenario="simple-fixed")
    obs_dim = config.env.make().observation_space.shape[-1]
    payload = Actor(obs_dim, (8,), torch.Generator().manual_seed(0)).payload()
    save_checkpoint(Checkpoint(config=config, global_step=0, policy=policy_of(payload),
                               progress=RunProgress()), path)
    return path


@pytest.mark.parametrize("dtype", [torch.float64, torch.float16, torch.int32])
def test_weights_of_another_dtype_are_refused_by_name(dtype, tmp_path, capsys):
    def cast(payload):
        state = dict(payload["state"])
        state["net.2.weight"] = state["net.2.weight"].to(dtype)
        return {**payload, "state": state}

    path = write_checkpoint(tmp_path / "best.pt", cast)
    load_checkpoint(path)  # the file itself is whole
    with pytest.raises(CheckpointError, match=rf"policy tensor net.2.weight is {dtype}, the "
                                              r"network holds torch.float32"):
        load_policy(path)
    assert evaluate_main([str(path)]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "net.2.weight" in err


def test_sizes_larger_than_the_weights_are_refused_before_building(tmp_path):
    path = write_checkpoint(tmp_path / "best.pt",
                            lambda payload: {**payload, "hidden_sizes": [8192] * 16})
    with pytest.raises(CheckpointError, match="describe .* weights, the state holds"):
        load_policy(path)


def test_the_project_s_own_checkpoint_still_loads(tmp_path):
    policy = load_policy(write_checkpoint(tmp_path / "best.pt"))
    assert policy.actor.hidden_sizes == (8,)
