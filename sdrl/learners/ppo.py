"""Proximal policy optimisation (Schulman et al. 2017) with GAE (Schulman et al. 2016).

The policy module of SDRL. Implementation details follow CleanRL's ``ppo.py`` and
Huang et al. (2022), "The 37 implementation details of PPO": advantages from generalised
advantage estimation, the clipped surrogate objective, a clipped value loss, an entropy
bonus, per-minibatch advantage normalisation, linear learning-rate annealing and global
gradient-norm clipping.

Bootstrapping distinguishes the two ways an episode ends. A *terminated* episode reached a
terminal state: its last transition bootstraps with the terminal value (0, or the
absorbing state's value under DAC, see :mod:`sdrl.learners.gail`). A *truncated* episode was cut by
the time limit: its last transition bootstraps with the critic's value of the true final
observation, which the vector env returns in ``info["final_obs"]`` because its autoreset
has already replaced the observation.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import torch
from torch import nn

from sdrl.errors import TrainConfigError
from sdrl.nn.buffers import RolloutBuffer, rollout_minibatches
from sdrl.nn.networks import ActorCritic, sample_with_log_prob
from sdrl.training.config import (
    MAX_LEARNING_RATE,
    MAX_ROLLOUT,
    check_above_zero,
    check_at_least_zero,
    check_at_most,
    check_finite,
    check_positive,
    check_unit,
    check_widths,
)


@dataclass(frozen=True)
class PPOConfig:
    """Proximal policy optimisation (Schulman et al. 2017), the policy module of SDRL."""

    num_steps: int = 128
    """Rollout length per env between updates."""
    learning_rate: float = 3e-4
    """Adam step size of the actor-critic (annealed linearly to 0 if ``anneal_lr``)."""
    anneal_lr: bool = True
    """Anneal the learning rate linearly to 0 over the run."""
    gamma: float = 0.99
    """Discount factor (kappa in equation 3 of the paper)."""
    gae_lambda: float = 0.95
    """Lambda of generalised advantage estimation."""
    num_minibatches: int = 4
    """Minibatches per epoch over the rollout's per-vehicle samples."""
    update_epochs: int = 4
    """Passes over the rollout per update."""
    norm_adv: bool = True
    """Normalise advantages within each minibatch."""
    clip_coef: float = 0.2
    """Ratio clipping of the surrogate objective."""
    clip_vloss: bool = True
    """Clip the value loss around the rollout's value estimates."""
    ent_coef: float = 0.01
    """Entropy bonus coefficient."""
    vf_coef: float = 0.5
    """Value loss coefficient."""
    max_grad_norm: float = 0.5
    """Global gradient norm clip."""
    reward_scale: float = 0.1
    """Multiplier of the external reward w_ex (Table 1's terms reach +60 in one step)."""
    hidden_sizes: tuple[int, ...] = (128, 128)
    """Hidden layer widths of the actor and of the critic (tanh MLPs)."""
    shared_trunk: bool = False
    """The critic shares the actor's hidden layers and adds a linear value head, instead of
    being a separate MLP: 1.4x the agent-steps/s end to end on procedural worlds with 16
    vehicles. Off by default: there it needed 2.1-3.9x the env steps to a training
    completion of 0.9, 2.5x the wall clock, and collided 2.1x as often on held-out worlds of
    the training distribution (three seeds; docs/training.md)."""
    target_kl: float | None = None
    """Stop an update's epochs early once the approximate KL to the rollout policy exceeds
    this (CleanRL's ``target_kl``); None: always run ``update_epochs``."""

    def __post_init__(self) -> None:
        check_finite(self, prefix="ppo.")
        check_positive(self, "num_steps", "num_minibatches", "update_epochs", prefix="ppo.")
        check_at_most(self, MAX_ROLLOUT, "num_steps", prefix="ppo.")
        check_at_most(self, MAX_LEARNING_RATE, "learning_rate", prefix="ppo.")
        check_unit(self, "gamma", "gae_lambda", prefix="ppo.")
        check_above_zero(self, "learning_rate", "clip_coef", "vf_coef", "max_grad_norm",
                         "reward_scale", prefix="ppo.")
        check_at_least_zero(self, "ent_coef", prefix="ppo.")
        check_widths(self.hidden_sizes, "ppo.")
        if self.target_kl is not None and self.target_kl <= 0:
            raise TrainConfigError(f"--ppo.target-kl must be > 0, got {self.target_kl}")


PPO_LOG_KEYS = (
    "charts/learning_rate",
    "losses/value_loss",
    "losses/policy_loss",
    "losses/entropy",
    "losses/old_approx_kl",
    "losses/approx_kl",
    "losses/clipfrac",
    "losses/explained_variance",
)


def next_values(
    values: np.ndarray,
    last_values: np.ndarray,
    terminations: np.ndarray,
    dones: np.ndarray,
    final_values: np.ndarray,
    terminal_value: float = 0.0,
) -> np.ndarray:
    """The value each transition bootstraps from, ``(T, A)``.

    Args:
        values: ``(T, A)`` critic values of the observations acted on.
        last_values: ``(A,)`` critic values of the observations after the last step.
        terminations: ``(T, A)`` the transition entered a terminal state.
        dones: ``(T, A)`` the episode ended (terminated or truncated).
        final_values: ``(T, A)`` critic values of the final observations of truncated
            episodes.
        terminal_value: value of a terminal state (0, or the DAC absorbing value).
    """
    following = np.concatenate([values[1:], last_values[None]], axis=0)
    out = np.where(dones, final_values, following)
    return np.where(terminations, terminal_value, out).astype(np.float32)


def compute_gae(
    rewards: np.ndarray,
    values: np.ndarray,
    next_vals: np.ndarray,
    dones: np.ndarray,
    gamma: float,
    gae_lambda: float,
) -> tuple[np.ndarray, np.ndarray]:
    """Generalised advantage estimates and the critic's targets, as an explicit reversed loop.

    ``delta_t = r_t + gamma * next_vals_t - V(s_t)`` and
    ``A_t = delta_t + gamma * lambda * (1 - done_t) * A_{t+1}``: the bootstrap value is
    given per transition (:func:`next_values`), and an ended episode stops the recursion.

    Returns:
        ``(advantages, returns)``, both ``(T, A)`` float32, with ``returns = A + V``.
    """
    num_steps = rewards.shape[0]
    advantages = np.zeros_like(rewards, dtype=np.float32)
    last = np.zeros(rewards.shape[1:], dtype=np.float32)
    for t in reversed(range(num_steps)):
        delta = rewards[t] + gamma * next_vals[t] - values[t]
        last = delta + gamma * gae_lambda * (1.0 - dones[t]) * last
        advantages[t] = last
    return advantages, (advantages + values).astype(np.float32)


class PPOLoss(NamedTuple):
    """The total loss and its parts for one minibatch."""

    loss: torch.Tensor
    policy_loss: torch.Tensor
    value_loss: torch.Tensor
    entropy: torch.Tensor
    old_approx_kl: torch.Tensor
    approx_kl: torch.Tensor
    clipfrac: torch.Tensor


def ppo_loss(
    new_logprobs: torch.Tensor,
    entropy: torch.Tensor,
    new_values: torch.Tensor,
    old_logprobs: torch.Tensor,
    old_values: torch.Tensor,
    advantages: torch.Tensor,
    returns: torch.Tensor,
    config: PPOConfig,
) -> PPOLoss:
    """The clipped PPO objective (to minimise) of one minibatch.

    ``policy = mean(max(-A r, -A clip(r, 1 - c, 1 + c)))`` with ``r = exp(logp - logp_old)``;
    ``value = 0.5 mean(max((V - R)^2, (V_old + clip(V - V_old, -c, c) - R)^2))`` when
    ``clip_vloss`` (else ``0.5 mean((V - R)^2)``);
    ``loss = policy - ent_coef * mean(entropy) + vf_coef * value``.
    """
    log_ratio = new_logprobs - old_logprobs
    ratio = log_ratio.exp()
    with torch.no_grad():
        old_approx_kl = (-log_ratio).mean()
        approx_kl = ((ratio - 1) - log_ratio).mean()
        clipfrac = ((ratio - 1.0).abs() > config.clip_coef).float().mean()
    if config.norm_adv and advantages.numel() > 1:
        advantages = (advantages - advantages.mean()) / (advantages.std() + 1e-8)
    surrogate = -advantages * ratio
    clipped = -advantages * torch.clamp(ratio, 1 - config.clip_coef, 1 + config.clip_coef)
    policy_loss = torch.max(surrogate, clipped).mean()
    unclipped_v = (new_values - returns) ** 2
    if config.clip_vloss:
        v_clipped = old_values + torch.clamp(
            new_values - old_values, -config.clip_coef, config.clip_coef
        )
        value_loss = 0.5 * torch.max(unclipped_v, (v_clipped - returns) ** 2).mean()
    else:
        value_loss = 0.5 * unclipped_v.mean()
    entropy_mean = entropy.mean()
    loss = policy_loss - config.ent_coef * entropy_mean + config.vf_coef * value_loss
    return PPOLoss(loss, policy_loss, value_loss, entropy_mean, old_approx_kl, approx_kl, clipfrac)


def explained_variance(predicted: np.ndarray, target: np.ndarray) -> float:
    """``1 - Var(target - predicted) / Var(target)`` (NaN when the target is constant)."""
    var = float(np.var(target))
    return float("nan") if var == 0 else 1.0 - float(np.var(target - predicted)) / var


class PPO:
    """A shared-parameter actor-critic and its optimiser.

    Args:
        obs_dim: per-vehicle observation width.
        config: PPO settings.
        generator: torch generator for the initial weights and the action samples.
        device: torch device.
    """

    def __init__(
        self, obs_dim: int, config: PPOConfig, generator: torch.Generator, device: torch.device
    ):
        self.config, self.generator, self.device = config, generator, device
        self.agent = ActorCritic(obs_dim, config.hidden_sizes, generator,
                                 config.shared_trunk).to(device)
        self.optimizer = torch.optim.Adam(
            self.agent.parameters(), lr=config.learning_rate, eps=1e-5, fused=True
        )

    @torch.inference_mode()
    def act(self, obs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Sampled actions and their log-probabilities for ``(A, obs_dim)`` observations."""
        logits = self.agent.actor(torch.as_tensor(obs, device=self.device))
        actions, logprobs = sample_with_log_prob(logits, self.generator)
        return actions.cpu().numpy(), logprobs.cpu().numpy()

    @torch.inference_mode()
    def value(self, obs: np.ndarray) -> np.ndarray:
        """Critic values of ``(..., obs_dim)`` observations, shaped ``(...)``."""
        flat = torch.as_tensor(obs.reshape(-1, obs.shape[-1]), device=self.device)
        return self.agent.value(flat).cpu().numpy().reshape(obs.shape[:-1])

    def evaluate_rollout(self, buffer: RolloutBuffer, last_obs: np.ndarray) -> np.ndarray:
        """Fill ``buffer.values`` and ``buffer.final_values`` in one batch each; return the
        values of the observations after the last step, ``(A,)``."""
        buffer.values[:] = self.value(buffer.obs)
        buffer.final_values[:] = 0.0
        cut = buffer.truncations
        if cut.any():
            buffer.final_values[cut] = self.value(buffer.final_obs[cut])
        return self.value(last_obs)

    def update(
        self,
        buffer: RolloutBuffer,
        advantages: np.ndarray,
        returns: np.ndarray,
        progress: float,
        rng: np.random.Generator,
        extra_loss: Callable[[], torch.Tensor] | None = None,
    ) -> dict[str, float]:
        """Minibatch epochs of the clipped objective on one rollout.

        Args:
            buffer: the rollout (observations, actions, behaviour log-probs and values).
            advantages: ``(T, A)`` GAE advantages.
            returns: ``(T, A)`` value targets.
            progress: fraction of the run done before this update (anneals the step size).
            rng: shuffles the minibatches.
            extra_loss: called once per minibatch; its value is added to the loss before
                the gradient step (the planner oracle's BC term, :mod:`sdrl.learners.dagger`).

        Returns:
            The ``PPO_LOG_KEYS`` statistics of the last epoch run (epochs stop early once
            the epoch's mean approximate KL exceeds ``config.target_kl``).
        """
        cfg = self.config
        lr = cfg.learning_rate * (1.0 - progress) if cfg.anneal_lr else cfg.learning_rate
        for group in self.optimizer.param_groups:
            group["lr"] = lr
        stats: dict[str, list[float]] = {}
        for _ in range(cfg.update_epochs):
            stats = {}
            batches = rollout_minibatches(
                buffer, advantages, returns, cfg.num_minibatches, rng, self.device
            )
            for mb in batches:
                logprobs, entropy, values = self.agent.evaluate(mb.obs, mb.actions)
                out = ppo_loss(
                    logprobs, entropy, values, mb.logprobs, mb.values, mb.advantages,
                    mb.returns, cfg,
                )
                loss = out.loss if extra_loss is None else out.loss + extra_loss()
                self.optimizer.zero_grad()
                loss.backward()
                nn.utils.clip_grad_norm_(self.agent.parameters(), cfg.max_grad_norm)
                self.optimizer.step()
                for key in ("policy_loss", "value_loss", "entropy", "old_approx_kl",
                            "approx_kl", "clipfrac"):
                    stats.setdefault(key, []).append(float(getattr(out, key).detach()))
            # CleanRL's early stop: the policy moved far enough from the one that collected.
            if cfg.target_kl is not None and np.mean(stats["approx_kl"]) > cfg.target_kl:
                break
        result = {f"losses/{k}": float(np.mean(v)) for k, v in stats.items()}
        result["charts/learning_rate"] = lr
        result["losses/explained_variance"] = explained_variance(
            buffer.values.ravel(), returns.ravel()
        )
        return result

    def state_dict(self) -> dict[str, object]:
        return {"agent": self.agent.state_dict(), "optimizer": self.optimizer.state_dict()}

    def load_state_dict(self, state: dict[str, object]) -> None:
        self.agent.load_state_dict(state["agent"])  # type: ignore[arg-type]
        self.optimizer.load_state_dict(state["optimizer"])  # type: ignore[arg-type]
