"""What every learner trains in: device, seeded generators, the vector env and its step.

A learner never steps the env directly: :meth:`Session.step` takes one action per agent,
counts env steps, writes each finished episode to the run's metrics and collects the
episodes' returns and completions for the next loss-log row.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Any, NamedTuple

import numpy as np
import torch

from sdrl.common.envs import finished_episodes, obs_dim_of, per_agent
from sdrl.common.shielding import Shielder
from sdrl.errors import CheckpointError
from sdrl.training.checkpoint import (
    Checkpoint,
    env_snapshot,
    numpy_rng_state,
    restore_env,
    set_numpy_rng_state,
)
from sdrl.training.config import TrainConfig
from sdrl.training.rundir import Run
from warehouse.vector import WarehouseVectorEnv, final_observations


class Transition(NamedTuple):
    """One vector-env step seen per agent (``A = num_envs * n_vehicles`` rows, env-major).

    Attributes:
        obs: ``(A, obs_dim)`` observations after the step (of the next episode where one
            ended).
        rewards: ``(A,)`` each vehicle's external reward.
        terminated: ``(A,)`` the agent's episode terminated.
        truncated: ``(A,)`` the agent's episode was truncated.
        final_obs: ``(A, obs_dim)`` the last observation of the episodes that ended (rows
            of other agents are unspecified), or None when none ended.
        ended: ``(A,)`` the agent's episode ended in this step.
    """

    obs: np.ndarray
    rewards: np.ndarray
    terminated: np.ndarray
    truncated: np.ndarray
    final_obs: np.ndarray | None
    ended: np.ndarray


@dataclass
class Session:
    """The seeded state a training loop shares with its checkpoints.

    Attributes:
        config: the run's config.
        run: the run directory's writer.
        device: the torch device.
        generator: torch randomness (initialisation, action sampling).
        rng: numpy randomness (minibatches, expert samples, random actions).
        envs: the training vector env.
        obs: ``(num_envs * n, obs_dim)`` current per-agent observations.
        global_step: env steps so far.
        shielder: the collision shield the env's actions pass through (``--shield``), or
            None. The learner is trained on the actions it sampled: the shield is part of
            the env's dynamics, and the executed action has no probability under the policy
            for PPO's ratio or the discriminator's pairs.
    """

    config: TrainConfig
    run: Run
    device: torch.device
    generator: torch.Generator
    rng: np.random.Generator
    envs: WarehouseVectorEnv
    obs: np.ndarray
    global_step: int = 0
    shielder: Shielder | None = None
    returns: list[float] = field(default_factory=list)
    completions: list[float] = field(default_factory=list)

    @classmethod
    def start(
        cls, config: TrainConfig, run: Run, envs: WarehouseVectorEnv, generator: torch.Generator
    ) -> Session:
        """The session of a run: ``generator`` (already seeded, it drew the learner's initial
        weights), a numpy generator seeded by ``config.seed``, the envs reset with it."""
        obs, _ = envs.reset(seed=config.seed)
        shielder = Shielder(envs.core, config.shield) if config.shield != "none" else None
        return cls(config, run, torch.device(config.device), generator,
                   np.random.default_rng(config.seed), envs, obs.reshape(-1, obs.shape[-1]),
                   shielder=shielder)

    @property
    def num_envs(self) -> int:
        return int(self.envs.num_envs)

    @property
    def n_vehicles(self) -> int:
        return int(self.envs.n_vehicles)

    @property
    def agents(self) -> int:
        """Agents stepped per env step: ``num_envs * n_vehicles``."""
        return self.num_envs * self.n_vehicles

    @property
    def obs_dim(self) -> int:
        return obs_dim_of(self.envs)

    def step(self, actions: np.ndarray) -> Transition:
        """Step every env with ``(A,)`` actions; log the episodes that ended."""
        n = self.n_vehicles
        joint = actions.reshape(self.num_envs, n)
        if self.shielder is not None:
            joint = self.shielder(joint)
        obs, _, terminated, truncated, info = self.envs.step(joint)
        self.obs = obs.reshape(self.agents, -1)
        self.global_step += self.num_envs
        episodes = finished_episodes(info)
        self.run.log_episodes(episodes, self.global_step)
        self.returns += [ep["return"] for ep in episodes]
        self.completions += [ep["completion_rate"] for ep in episodes]
        final_obs = (final_observations(info, obs).reshape(self.agents, -1)
                     if "_final_obs" in info else None)
        ended = per_agent(info["_final_obs"], n) if "_final_obs" in info else np.zeros(
            self.agents, dtype=bool)
        return Transition(self.obs, info["vehicle_rewards"].reshape(self.agents),
                          per_agent(terminated, n), per_agent(truncated, n), final_obs, ended)

    @contextmanager
    def updating(self, threads: int) -> Iterator[None]:
        """Run a gradient update on ``threads`` torch threads, then act on
        ``config.torch_threads`` again."""
        torch.set_num_threads(threads)
        try:
            yield
        finally:
            torch.set_num_threads(self.config.torch_threads)

    def charts(self) -> dict[str, float]:
        """Steps/s and the mean return and completion of the episodes since the last call."""
        charts = {
            "charts/SPS": self.run.sps(self.global_step),
            "charts/episodic_return": float(np.mean(self.returns)) if self.returns else math.nan,
            "charts/completion_rate": (float(np.mean(self.completions)) if self.completions
                                       else math.nan),
        }
        self.returns, self.completions = [], []
        return charts

    def restore(self, checkpoint: Checkpoint) -> dict[str, Any]:
        """Restore generators, envs and step count from ``checkpoint``; its learner state."""
        learner = checkpoint.learner
        if learner is None or checkpoint.env is None:
            raise CheckpointError("this checkpoint holds no learner or env state (best.pt?); "
                                  "resume from checkpoints/latest.pt")
        self.generator.set_state(learner["torch_rng"])
        set_numpy_rng_state(self.rng, learner["numpy_rng"])
        self.obs = restore_env(self.envs, checkpoint.env).reshape(self.agents, -1)
        self.global_step = checkpoint.global_step
        if self.shielder is not None and "shield" in learner:
            self.shielder.progress.restore(
                {name: tensor.numpy() for name, tensor in learner["shield"].items()})
        return learner

    def checkpoint(self, policy: dict[str, Any], learner: dict[str, Any]) -> None:
        """Save the policy, the learner state with both generators, and the envs."""
        learner = {**learner, "torch_rng": self.generator.get_state(),
                   "numpy_rng": numpy_rng_state(self.rng)}
        if self.shielder is not None:
            learner["shield"] = {name: torch.from_numpy(array) for name, array
                                 in self.shielder.progress.snapshot().items()}
        self.run.save(self.global_step, policy, learner, env_snapshot(self.envs))
