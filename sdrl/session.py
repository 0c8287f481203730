"""What every trainer starts from, resumes and checkpoints: device, seeded generators, envs."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import torch

from sdrl.config import TrainConfig
from sdrl.envs import (
    env_state,
    load_env_state,
    make_train_env,
    numpy_rng_state,
    obs_dim_of,
    set_numpy_rng_state,
)
from sdrl.run import Run
from warehouse.vector import WarehouseVectorEnv


@dataclass
class Session:
    """The seeded state a training loop shares with its checkpoints.

    Attributes:
        device: the torch device.
        generator: torch randomness (initialisation, action sampling).
        rng: numpy randomness (minibatches, expert samples).
        envs: the training vector env; ``obs`` its current observations.
        obs: ``(num_envs, n, obs_dim)``.
    """

    device: torch.device
    generator: torch.Generator
    rng: np.random.Generator
    envs: WarehouseVectorEnv
    obs: np.ndarray

    @classmethod
    def start(cls, config: TrainConfig) -> Session:
        """Threads, device and generators seeded by ``config.seed``; the envs reset with it."""
        torch.set_num_threads(config.torch_threads)
        envs = make_train_env(config)
        obs, _ = envs.reset(seed=config.seed)
        return cls(torch.device(config.device), torch.Generator().manual_seed(config.seed),
                   np.random.default_rng(config.seed), envs, obs)

    @property
    def n_vehicles(self) -> int:
        return int(self.envs.n_vehicles)

    @property
    def obs_dim(self) -> int:
        return obs_dim_of(self.envs)

    def resume(self, run: Run) -> tuple[dict[str, Any], int] | None:
        """Restore generators and envs from the run's checkpoint; its learner state and
        global step, or None for a fresh run."""
        if run.state is None:
            return None
        learner = run.state["learner"]
        self.generator.set_state(learner["torch_rng"])
        set_numpy_rng_state(self.rng, learner["numpy_rng"])
        self.obs = load_env_state(self.envs, run.state["env"])
        return learner, int(run.state["global_step"])

    def checkpoint(self, run: Run, global_step: int, policy: dict[str, Any],
                   learner: dict[str, Any]) -> None:
        """Save the policy, the learner state with both generators, and the envs."""
        learner = {**learner, "torch_rng": self.generator.get_state(),
                   "numpy_rng": numpy_rng_state(self.rng)}
        run.save(global_step, {"policy": policy, "learner": learner, "env": env_state(self.envs)})
