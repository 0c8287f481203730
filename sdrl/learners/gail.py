"""The supervision module: a GAIL discriminator and the internal reward w_in it defines.

GAIL (Ho & Ermon 2016) trains a classifier D(s, a) to tell expert samples from the
policy's, and pays the policy for looking like the expert. Here ``D = sigmoid(f(s, a))`` is
the probability that a sample is the expert's (the paper's equation 2 names the other
class, ``D' = 1 - D``: the same game). The discriminator minimises the cross-entropy
``-E_E[log D] - E_pi[log(1 - D)]``; at its optimum ``D = p_E / (p_E + p_pi)``, so
``f = log D - log(1 - D) = log p_E(s, a) - log p_pi(s, a)``. The internal reward is one of

* ``positive``: ``-log(1 - D) = softplus(f) > 0`` (the original GAIL reward),
* ``negative``: ``log D = -softplus(-f) < 0``,
* ``logit``: ``log D - log(1 - D) = f`` (AIRL's form; maximising its return minimises
  ``KL(pi || expert)`` over the occupancy measures, Fu et al. 2018).

A reward of constant sign biases episode length: a positive one pays a vehicle to dawdle
(keep the episode going), a negative one to end it early, e.g. by a collision in the fixed
scenarios. **Absorbing states** (DAC, Kostrikov et al. 2019) remove the bias: a terminal
transition leads to an absorbing state ``s_a`` (zero observation, flag 1) that loops on
itself forever, the discriminator learns ``D(s_a)`` from the expert's and the policy's
terminal transitions, and a terminal transition bootstraps with
``V(s_a) = r(s_a) / (1 - gamma)``, so ending is worth exactly what the discriminator says.
As a bonus, a constant shift of w_in then shifts every return equally, which makes the
running mean/std normalisation of w_in harmless.

**Action centring** (``centre_actions``): at the optimum ``f(s, a) = log p_E(s) / p_pi(s)
+ log pi_E(a | s) / pi(a | s)``, a state-occupancy term plus an action term. Early in
training the state term dominates (measured: its spread over states is twice its spread
over actions after 15k env steps on ``dynamic``, where D ranks the expert's action first
in only half the expert states), and it is a moving target: it pays for being where the
expert is, through whatever the current policy happens to do there. Subtracting each
state's mean of w_in over the five actions removes the state term exactly and keeps the
action term, ``log pi_E(a | s) / pi(a | s)`` up to a per-state constant.

Training is regularised by a gradient penalty on interpolates between expert and policy
inputs (Gulrajani et al. 2017, as in DAC), ``lambda * E[(||grad f|| - 1)^2]``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
import torch
import torch.nn.functional as F

from sdrl.experts.data import ExpertTransitions
from sdrl.nn.buffers import RunningMeanStd
from sdrl.nn.networks import Discriminator, draw_uniform
from sdrl.training.config import (
    MAX_BATCH,
    MAX_LEARNING_RATE,
    check_above_zero,
    check_at_least_zero,
    check_at_most,
    check_finite,
    check_positive,
    check_widths,
)
from warehouse.actions import NUM_ACTIONS

RewardForm = Literal["positive", "negative", "logit"]


@dataclass(frozen=True)
class GAILConfig:
    """The supervision module: a GAIL discriminator (Ho & Ermon 2016) giving w_in."""

    reward_form: RewardForm = "logit"
    """w_in from D = P(expert | s, a): ``positive`` -log(1 - D), ``negative`` log D,
    ``logit`` log D - log(1 - D)."""
    state_only: bool = False
    """Discriminate on the observation alone instead of (observation, one-hot action)."""
    centre_actions: bool = True
    """Subtract each state's mean of w_in over the five actions: keeps the discriminator's
    preference among actions, drops its state-occupancy term (sdrl.learners.gail; measured in
    docs/training.md, "Making equation 4 pay")."""
    absorbing: bool = False
    """Absorbing-state bootstrap of terminal states (Kostrikov et al. 2019); off by default:
    with short expert episodes it pays for ending early (docs/training.md)."""
    grad_penalty: float = 10.0
    """Coefficient of the gradient penalty on expert/policy interpolates."""
    learning_rate: float = 1e-3
    """Adam step size of the discriminator."""
    epochs: int = 4
    """Passes of the discriminator over each rollout."""
    warmup_epochs: int = 0
    """Extra passes over the first rollout, the initial policy's samples against the
    experts, before the first PPO update (a cold discriminator is near chance)."""
    minibatch_size: int = 512
    """Policy samples per discriminator step (with as many expert samples)."""
    hidden_sizes: tuple[int, ...] = (64, 64)
    """Hidden layer widths of the discriminator (ReLU)."""
    normalize_reward: bool = False
    """Normalise w_in by its running mean and standard deviation (off: a discriminator near
    chance then gives a small w_in instead of unit-variance noise; measured)."""
    reward_clip: float = 5.0
    """Clip of the normalised w_in."""

    def __post_init__(self) -> None:
        check_finite(self, prefix="gail.")
        check_positive(self, "epochs", "minibatch_size", prefix="gail.")
        check_at_most(self, MAX_BATCH, "minibatch_size", prefix="gail.")
        check_at_most(self, MAX_LEARNING_RATE, "learning_rate", prefix="gail.")
        check_at_least_zero(self, "warmup_epochs", "grad_penalty", prefix="gail.")
        check_above_zero(self, "learning_rate", "reward_clip", prefix="gail.")
        check_widths(self.hidden_sizes, "gail.")


GAIL_LOG_KEYS = (
    "gail/d_loss",
    "gail/grad_penalty",
    "gail/d_expert",
    "gail/d_policy",
    "gail/d_absorbing",
    "gail/w_in_mean",
    "gail/w_in_std",
    "gail/eta",
)


def disc_inputs(
    obs: torch.Tensor, actions: torch.Tensor, absorbing: torch.Tensor, state_only: bool
) -> torch.Tensor:
    """Discriminator inputs ``[obs, absorbing flag, one-hot action]`` (no action if state-only).

    An absorbing row has a zero observation and a zero action vector, flag 1.
    """
    keep = (~absorbing).float().unsqueeze(1)
    parts = [obs * keep, absorbing.float().unsqueeze(1)]
    if not state_only:
        parts.append(F.one_hot(actions.long(), NUM_ACTIONS).float() * keep)
    return torch.cat(parts, dim=1)


def reward_from_logits(logits: torch.Tensor, form: RewardForm) -> torch.Tensor:
    """The internal reward of discriminator logits ``f = log D - log(1 - D)``."""
    if form == "positive":
        return F.softplus(logits)
    if form == "negative":
        return -F.softplus(-logits)
    return logits


def gradient_penalty(
    disc: Discriminator, expert: torch.Tensor, policy: torch.Tensor, generator: torch.Generator
) -> torch.Tensor:
    """``E[(||grad_x f(x)|| - 1)^2]`` at random interpolates of expert and policy inputs."""
    alpha = draw_uniform((len(expert), 1), generator, expert.device)
    grad = disc.input_gradient(alpha * expert + (1 - alpha) * policy)
    return ((grad.norm(2, dim=1) - 1.0) ** 2).mean()


class GAIL:
    """The discriminator, its optimiser, the expert samples and the w_in normaliser.

    Args:
        obs_dim: per-vehicle observation width.
        config: discriminator settings.
        experts: the expert transitions (per vehicle).
        generator: torch generator for the weights and the interpolation draws.
        device: torch device.
    """

    def __init__(
        self,
        obs_dim: int,
        config: GAILConfig,
        experts: ExpertTransitions,
        generator: torch.Generator,
        device: torch.device,
    ):
        self.config, self.generator, self.device = config, generator, device
        self.disc = Discriminator(obs_dim, config.hidden_sizes, generator, config.state_only)
        self.disc.to(device)
        self.optimizer = torch.optim.Adam(self.disc.parameters(), lr=config.learning_rate,
                                          fused=True)
        ends = int(experts.dones.sum()) if config.absorbing else 0
        obs = np.concatenate([experts.observations, np.zeros((ends, obs_dim), np.float32)])
        actions = np.concatenate([experts.actions, np.zeros(ends, np.int64)])
        absorbing = np.concatenate([np.zeros(len(experts), bool), np.ones(ends, bool)])
        self.expert_inputs = self._inputs(obs, actions, absorbing)
        self.absorbing_input = self._inputs(
            np.zeros((1, obs_dim), np.float32), np.zeros(1, np.int64), np.ones(1, bool)
        )
        self.reward_rms = RunningMeanStd()

    def _inputs(self, obs: np.ndarray, actions: np.ndarray, absorbing: np.ndarray) -> torch.Tensor:
        return disc_inputs(
            torch.as_tensor(obs, device=self.device),
            torch.as_tensor(actions, device=self.device),
            torch.as_tensor(absorbing, device=self.device),
            self.config.state_only,
        )

    def policy_inputs(self, obs: np.ndarray, actions: np.ndarray, terminals: int) -> torch.Tensor:
        """Inputs of policy samples plus one absorbing row per terminal transition (DAC)."""
        ends = terminals if self.config.absorbing else 0
        obs = np.concatenate([obs, np.zeros((ends, obs.shape[1]), np.float32)])
        actions = np.concatenate([actions, np.zeros(ends, np.int64)])
        absorbing = np.concatenate([np.zeros(len(actions) - ends, bool), np.ones(ends, bool)])
        return self._inputs(obs, actions, absorbing)

    def update(self, policy: torch.Tensor, rng: np.random.Generator,
               epochs: int | None = None, labelled: torch.Tensor | None = None
               ) -> dict[str, float]:
        """Train D for ``epochs`` (default ``config.epochs``) passes over the policy inputs,
        each minibatch paired with as many expert inputs drawn uniformly.

        ``labelled`` (inputs of the planner oracle's labels of states the policy visited,
        :mod:`sdrl.learners.dagger`) joins the expert side: expert inputs are then drawn
        uniformly from the fixed experts and ``labelled`` together.

        Returns:
            Mean discriminator loss, gradient penalty and D on expert and policy samples.
        """
        cfg = self.config
        stats: dict[str, list[float]] = {"d_loss": [], "grad_penalty": [], "d_e": [], "d_p": []}
        fixed = len(self.expert_inputs)
        extra = labelled if labelled is not None and len(labelled) else None
        experts = fixed + (len(extra) if extra is not None else 0)
        for _ in range(cfg.epochs if epochs is None else epochs):
            shuffled = policy[torch.as_tensor(rng.permutation(len(policy)))]
            for start in range(0, len(shuffled), cfg.minibatch_size):
                pol = shuffled[start : start + cfg.minibatch_size]
                pick = rng.integers(0, experts, size=len(pol))
                if extra is None:
                    exp = self.expert_inputs[torch.as_tensor(pick)]
                else:
                    exp = torch.cat([self.expert_inputs[torch.as_tensor(pick[pick < fixed])],
                                     extra[torch.as_tensor(pick[pick >= fixed] - fixed)]])
                logit_e, logit_p = self.disc(torch.cat([exp, pol])).split([len(exp), len(pol)])
                bce = F.binary_cross_entropy_with_logits(
                    logit_e, torch.ones_like(logit_e)
                ) + F.binary_cross_entropy_with_logits(logit_p, torch.zeros_like(logit_p))
                penalty = gradient_penalty(self.disc, exp, pol, self.generator)
                loss = bce + cfg.grad_penalty * penalty
                self.optimizer.zero_grad()
                loss.backward()
                self.optimizer.step()
                with torch.no_grad():
                    stats["d_loss"].append(float(bce))
                    stats["grad_penalty"].append(float(penalty))
                    stats["d_e"].append(float(torch.sigmoid(logit_e).mean()))
                    stats["d_p"].append(float(torch.sigmoid(logit_p).mean()))
        return {
            "gail/d_loss": float(np.mean(stats["d_loss"])),
            "gail/grad_penalty": float(np.mean(stats["grad_penalty"])),
            "gail/d_expert": float(np.mean(stats["d_e"])),
            "gail/d_policy": float(np.mean(stats["d_p"])),
        }

    @torch.no_grad()
    def raw_rewards(self, inputs: torch.Tensor) -> np.ndarray:
        """Unnormalised w_in of assembled inputs."""
        return reward_from_logits(self.disc(inputs), self.config.reward_form).cpu().numpy()

    @torch.no_grad()
    def action_rewards(self, obs: np.ndarray) -> np.ndarray:
        """``(N, NUM_ACTIONS)`` unnormalised w_in of every action at each observation."""
        logits = self.disc.action_logits(torch.as_tensor(obs, device=self.device))
        return reward_from_logits(logits, self.config.reward_form).cpu().numpy()

    @torch.no_grad()
    def internal_rewards(
        self, obs: np.ndarray, actions: np.ndarray
    ) -> tuple[np.ndarray, float, dict[str, float]]:
        """w_in of policy samples and of the absorbing state, normalised, plus statistics.

        The running statistics are updated with this batch's raw rewards first, then both
        the samples' and the absorbing state's rewards are normalised with them.

        Returns:
            ``(w_in (N,), w_in of the absorbing state, stats)``.
        """
        if self.config.centre_actions and not self.config.state_only:
            every = self.action_rewards(obs)
            raw = every[np.arange(len(obs)), actions] - every.mean(axis=1)
        else:
            raw = self.raw_rewards(self.policy_inputs(obs, actions, 0))
        raw_absorbing = self.raw_rewards(self.absorbing_input)
        stats = {
            "gail/d_absorbing": float(torch.sigmoid(self.disc(self.absorbing_input))[0]),
            "gail/w_in_mean": float(raw.mean()),
            "gail/w_in_std": float(raw.std()),
        }
        if not self.config.normalize_reward:
            return raw.astype(np.float32), float(raw_absorbing[0]), stats
        self.reward_rms.update(raw)
        clip = self.config.reward_clip
        scaled = self.reward_rms.normalize(raw, clip)
        return scaled, float(self.reward_rms.normalize(raw_absorbing, clip)[0]), stats

    def state_dict(self) -> dict[str, object]:
        return {
            "disc": self.disc.state_dict(),
            "optimizer": self.optimizer.state_dict(),
            "reward_rms": self.reward_rms.state_dict(),
        }

    def load_state_dict(self, state: dict[str, object]) -> None:
        self.disc.load_state_dict(state["disc"])  # type: ignore[arg-type]
        self.optimizer.load_state_dict(state["optimizer"])  # type: ignore[arg-type]
        self.reward_rms.load_state_dict(state["reward_rms"])  # type: ignore[arg-type]
