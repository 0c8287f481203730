"""Soft actor-critic for discrete actions (Christodoulou 2019), a baseline of the paper.

With a categorical policy the expectations over actions are exact sums, so there is no
reparameterisation: for a transition ``(s, a, r, s', d)``

* critic target ``y = r + gamma (1 - d) sum_a' pi(a'|s') [min_i Q'_i(s', a') - alpha log
  pi(a'|s')]`` with twin target networks ``Q'_i`` (Fujimoto et al. 2018), updated by
  Polyak averaging;
* actor loss ``E_s sum_a pi(a|s) [alpha log pi(a|s) - min_i Q_i(s, a)]``;
* temperature loss ``E_s sum_a pi(a|s) [-alpha (log pi(a|s) + H_target)]`` (automatic
  entropy tuning), with ``H_target = target_entropy_scale * log(5)``.

Every vehicle's transitions go into one replay buffer of the shared policy. A truncated
episode's last transition keeps its true final observation and is not terminal.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np
import torch
import torch.nn.functional as F

from sdrl.common.envs import obs_dim_of
from sdrl.experts.data import ExpertTransitions
from sdrl.nn.buffers import ReplayBuffer, ReplaySamples
from sdrl.nn.networks import Actor, QNetwork, sample_actions
from sdrl.training.config import (
    MAX_BATCH,
    MAX_BUFFER,
    MAX_LEARNING_RATE,
    LearnerConfig,
    TrainConfig,
    check_above_zero,
    check_at_least_zero,
    check_at_most,
    check_finite,
    check_memory,
    check_positive,
    check_unit,
    check_widths,
    network_bytes,
)
from sdrl.training.session import Session
from warehouse.actions import NUM_ACTIONS
from warehouse.vector import WarehouseVectorEnv


@dataclass(frozen=True)
class SACConfig:
    """Soft actor-critic for discrete actions (Christodoulou 2019)."""

    buffer_size: int = 100_000
    """Replay capacity in per-vehicle transitions."""
    learning_starts: int = 5_000
    """Env steps of uniform random actions before learning."""
    batch_size: int = 256
    """Replay samples per gradient step."""
    policy_lr: float = 3e-4
    """Adam step size of the actor."""
    q_lr: float = 3e-4
    """Adam step size of the twin Q networks and of the temperature."""
    gamma: float = 0.99
    """Discount factor."""
    tau: float = 0.005
    """Polyak rate of the target Q networks."""
    update_every: int = 4
    """Vector-env steps between gradient steps."""
    target_entropy_scale: float = 0.89
    """Target entropy as a fraction of the uniform policy's entropy log(5)."""
    reward_scale: float = 0.1
    """Multiplier of the external reward."""
    hidden_sizes: tuple[int, ...] = (128, 128)
    """Hidden layer widths of the actor and of each Q network."""

    def __post_init__(self) -> None:
        check_finite(self, prefix="sac.")
        check_positive(self, "buffer_size", "batch_size", "update_every", prefix="sac.")
        check_at_most(self, MAX_BUFFER, "buffer_size", prefix="sac.")
        check_at_most(self, MAX_BATCH, "batch_size", prefix="sac.")
        check_at_most(self, MAX_LEARNING_RATE, "policy_lr", "q_lr", prefix="sac.")
        check_at_least_zero(self, "learning_starts", prefix="sac.")
        check_unit(self, "gamma", "tau", "target_entropy_scale", prefix="sac.")
        check_above_zero(self, "policy_lr", "q_lr", "reward_scale", prefix="sac.")
        check_widths(self.hidden_sizes, "sac.")


SAC_LOG_KEYS = (
    "losses/qf1_loss",
    "losses/qf2_loss",
    "losses/actor_loss",
    "losses/alpha",
    "losses/alpha_loss",
)
LOG_EVERY = 100
"""Vector-env steps per iteration (one loss-log row; checkpoints fall on these rows)."""


class SAC:
    """Actor, twin critics with targets, temperature, and their optimisers."""

    def __init__(
        self, obs_dim: int, config: SACConfig, generator: torch.Generator, device: torch.device
    ):
        self.config, self.generator, self.device = config, generator, device
        sizes = config.hidden_sizes
        self.actor = Actor(obs_dim, sizes, generator).to(device)
        self.qf1, self.qf2 = (QNetwork(obs_dim, sizes, generator).to(device) for _ in range(2))
        self.qf1_target, self.qf2_target = (QNetwork(obs_dim, sizes, generator).to(device)
                                            for _ in range(2))
        self.qf1_target.load_state_dict(self.qf1.state_dict())
        self.qf2_target.load_state_dict(self.qf2.state_dict())
        q_params = list(self.qf1.parameters()) + list(self.qf2.parameters())
        self.q_optimizer = torch.optim.Adam(q_params, lr=config.q_lr, eps=1e-4)
        self.actor_optimizer = torch.optim.Adam(self.actor.parameters(), lr=config.policy_lr,
                                                eps=1e-4)
        self.target_entropy = config.target_entropy_scale * math.log(NUM_ACTIONS)
        self.log_alpha = torch.zeros(1, requires_grad=True, device=device)
        self.alpha_optimizer = torch.optim.Adam([self.log_alpha], lr=config.q_lr, eps=1e-4)

    def _policy(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        log_probs = torch.log_softmax(self.actor(obs), dim=-1)
        return log_probs.exp(), log_probs

    @torch.no_grad()
    def act(self, obs: np.ndarray) -> np.ndarray:
        logits = self.actor(torch.as_tensor(obs, device=self.device))
        return sample_actions(logits, self.generator).cpu().numpy()

    def update(self, batch: ReplaySamples) -> dict[str, float]:
        """One gradient step of the critics, the actor and the temperature."""
        cfg = self.config
        alpha = self.log_alpha.exp().item()
        with torch.no_grad():
            next_probs, next_log_probs = self._policy(batch.next_obs)
            next_q = torch.min(self.qf1_target(batch.next_obs), self.qf2_target(batch.next_obs))
            soft_value = (next_probs * (next_q - alpha * next_log_probs)).sum(-1)
            target = batch.rewards + cfg.gamma * (~batch.terminations).float() * soft_value
        index = batch.actions.long().unsqueeze(1)
        q1 = self.qf1(batch.obs).gather(1, index).squeeze(1)
        q2 = self.qf2(batch.obs).gather(1, index).squeeze(1)
        qf1_loss, qf2_loss = F.mse_loss(q1, target), F.mse_loss(q2, target)
        self.q_optimizer.zero_grad()
        (qf1_loss + qf2_loss).backward()
        self.q_optimizer.step()

        probs, log_probs = self._policy(batch.obs)
        with torch.no_grad():
            q = torch.min(self.qf1(batch.obs), self.qf2(batch.obs))
        actor_loss = (probs * (alpha * log_probs - q)).sum(-1).mean()
        self.actor_optimizer.zero_grad()
        actor_loss.backward()
        self.actor_optimizer.step()

        entropy_gap = (probs.detach() * (log_probs.detach() + self.target_entropy)).sum(-1)
        alpha_loss = -(self.log_alpha.exp() * entropy_gap).mean()
        self.alpha_optimizer.zero_grad()
        alpha_loss.backward()
        self.alpha_optimizer.step()

        with torch.no_grad():
            for net, target_net in ((self.qf1, self.qf1_target), (self.qf2, self.qf2_target)):
                for p, tp in zip(net.parameters(), target_net.parameters(), strict=True):
                    tp.mul_(1 - cfg.tau).add_(p, alpha=cfg.tau)
        return {
            "losses/qf1_loss": qf1_loss.item(),
            "losses/qf2_loss": qf2_loss.item(),
            "losses/actor_loss": actor_loss.item(),
            "losses/alpha": alpha,
            "losses/alpha_loss": alpha_loss.item(),
        }

    def state_dict(self) -> dict[str, object]:
        nets = ("actor", "qf1", "qf2", "qf1_target", "qf2_target",
                "q_optimizer", "actor_optimizer", "alpha_optimizer")
        return {**{k: getattr(self, k).state_dict() for k in nets}, "log_alpha": self.log_alpha}

    def load_state_dict(self, state: dict[str, object]) -> None:
        for key, value in state.items():
            if key == "log_alpha":
                with torch.no_grad():
                    self.log_alpha.copy_(value)  # type: ignore[arg-type]
            else:
                getattr(self, key).load_state_dict(value)


@dataclass(frozen=True)
class SACBaselineConfig(LearnerConfig):
    """``--algo sac``: discrete soft actor-critic on the env reward."""

    algo: ClassVar[str] = "sac"

    sac: SACConfig = field(default_factory=SACConfig)
    """Discrete SAC settings."""


class SACLearner:
    """``--algo sac``: each iteration is ``LOG_EVERY`` vector-env steps, a gradient step
    every ``update_every`` of them once ``learning_starts`` env steps are collected."""

    def __init__(self, config: TrainConfig, envs: WarehouseVectorEnv,
                 experts: ExpertTransitions | None, generator: torch.Generator,
                 device: torch.device):
        options = config.options
        if not isinstance(options, SACBaselineConfig):
            raise TypeError(f"SACLearner runs sac, not {config.algo}")
        self.options, self.device = options.sac, device
        obs_dim = obs_dim_of(envs)
        sac = options.sac
        # the actor and the twin critics train with Adam; the target critics are weights only
        check_memory(network_bytes(obs_dim, sac.hidden_sizes, NUM_ACTIONS) * 7 // 2,
                     f"--sac.hidden-sizes {' '.join(map(str, sac.hidden_sizes))} over "
                     f"{obs_dim} observation values", "use fewer or narrower layers")
        check_memory(sac.buffer_size * (8 * obs_dim + 13),
                     f"--sac.buffer-size {sac.buffer_size:,} transitions of {obs_dim} "
                     "observation values", "lower --sac.buffer-size")
        self.sac = SAC(obs_dim, options.sac, generator, device)
        self.replay = ReplayBuffer(options.sac.buffer_size, obs_dim)
        self.log_keys: tuple[str, ...] = SAC_LOG_KEYS
        self.num_vector_steps = math.ceil(config.steps / config.num_envs)
        self.num_iterations = math.ceil(self.num_vector_steps / LOG_EVERY)

    @property
    def actor(self) -> Actor:
        return self.sac.actor

    def start(self, session: Session) -> None:
        """Nothing to prepare."""

    def iterate(self, session: Session, iteration: int) -> dict[str, float]:
        cfg, stats = self.options, {}
        first = iteration * LOG_EVERY
        for step in range(first, min(first + LOG_EVERY, self.num_vector_steps)):
            obs = session.obs
            if session.global_step < cfg.learning_starts:
                actions = session.rng.integers(0, NUM_ACTIONS, size=session.agents)
            else:
                actions = self.sac.act(obs)
            out = session.step(actions)
            following = out.obs
            if out.final_obs is not None:
                following = np.where(out.ended[:, None], out.final_obs, following)
            self.replay.add(obs, actions, cfg.reward_scale * out.rewards, following,
                            out.terminated)
            if session.global_step >= cfg.learning_starts and step % cfg.update_every == 0:
                stats = self.sac.update(self.replay.sample(cfg.batch_size, session.rng,
                                                           self.device))
        return stats

    def state_dict(self) -> dict[str, Any]:
        return {"sac": self.sac.state_dict(), "replay": self.replay.state_dict()}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.sac.load_state_dict(state["sac"])
        self.replay.load_state_dict(state["replay"])
