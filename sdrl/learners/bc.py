"""Behaviour cloning (Pomerleau 1991; Bain & Sammut 1995): supervised on the experts.

The policy is fitted by cross-entropy to the planners' actions, per vehicle. As a baseline
(``--algo bc``) the ``bc.epochs`` passes are spread over the env-step budget: after each
epoch the current policy drives the training envs (sampling its actions) for an equal
share of the budget, so its episodes land in ``metrics.csv`` on the same env-step axis as
the reinforcement learners'. :func:`clone` is also the optional warm start of SDRL.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np
import torch
import torch.nn.functional as F

from sdrl.common.envs import obs_dim_of
from sdrl.errors import DataError
from sdrl.experts.data import ExpertTransitions
from sdrl.nn.networks import Actor, sample_actions
from sdrl.training.config import (
    MAX_BATCH,
    MAX_LEARNING_RATE,
    LearnerConfig,
    TrainConfig,
    check_above_zero,
    check_at_most,
    check_finite,
    check_memory,
    check_positive,
    check_widths,
    network_bytes,
)
from sdrl.training.session import Session
from warehouse.actions import NUM_ACTIONS
from warehouse.vector import WarehouseVectorEnv


@dataclass(frozen=True)
class BCConfig:
    """Behaviour cloning (Pomerleau 1991): cross-entropy on the expert actions."""

    epochs: int = 20
    """Passes over the expert transitions (``--algo bc``: spread over the env-step budget)."""
    batch_size: int = 256
    """Expert samples per gradient step."""
    learning_rate: float = 1e-3
    """Adam step size."""
    warm_start_updates: int = 1000
    """Gradient steps of the BC warm start of the actor (sdrl; gail and ppo on request)."""

    def __post_init__(self) -> None:
        check_finite(self, prefix="bc.")
        check_positive(self, "epochs", "batch_size", "warm_start_updates", prefix="bc.")
        check_at_most(self, MAX_BATCH, "batch_size", prefix="bc.")
        check_at_most(self, MAX_LEARNING_RATE, "learning_rate", prefix="bc.")
        check_above_zero(self, "learning_rate", prefix="bc.")


BC_LOG_KEYS = ("losses/bc_loss", "losses/bc_accuracy")


def bc_epoch(
    actor: Actor,
    optimizer: torch.optim.Optimizer,
    experts: ExpertTransitions,
    batch_size: int,
    rng: np.random.Generator,
    device: torch.device,
    max_updates: int | None = None,
) -> dict[str, float]:
    """One shuffled pass of cross-entropy steps over the expert transitions (or its first
    ``max_updates`` minibatches)."""
    obs = torch.as_tensor(experts.observations, device=device)
    actions = torch.as_tensor(experts.actions, device=device)
    order = torch.as_tensor(rng.permutation(len(actions)), device=device)
    losses, correct, seen = [], 0, 0
    for index in torch.split(order, batch_size)[:max_updates]:
        logits = actor(obs[index])
        loss = F.cross_entropy(logits, actions[index])
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
        losses.append(float(loss.detach()))
        correct += int((logits.argmax(-1) == actions[index]).sum())
        seen += len(index)
    return {"losses/bc_loss": float(np.mean(losses)), "losses/bc_accuracy": correct / seen,
            "updates": float(len(losses))}


def clone(
    actor: Actor,
    experts: ExpertTransitions,
    config: BCConfig,
    rng: np.random.Generator,
    device: torch.device,
) -> dict[str, float]:
    """Fit ``actor`` to the experts with ``config.warm_start_updates`` Adam steps (the warm
    start); returns the last pass's loss and accuracy."""
    optimizer = torch.optim.Adam(actor.parameters(), lr=config.learning_rate)
    left, stats = config.warm_start_updates, {}
    while left > 0:
        stats = bc_epoch(actor, optimizer, experts, config.batch_size, rng, device, left)
        left -= int(stats.pop("updates"))
    return stats


@dataclass(frozen=True)
class BCBaselineConfig(LearnerConfig):
    """``--algo bc``: behaviour cloning alone."""

    algo: ClassVar[str] = "bc"

    bc: BCConfig = field(default_factory=BCConfig)
    """Behaviour cloning settings."""
    hidden_sizes: tuple[int, ...] = (128, 128)
    """Hidden layer widths of the actor (the same network as PPO's actor)."""

    def __post_init__(self) -> None:
        check_widths(self.hidden_sizes, "")

    @property
    def needs_experts(self) -> bool:
        return True

    @classmethod
    def from_legacy(cls, values: dict[str, Any]) -> dict[str, Any]:
        """The actor's widths were PPO's then."""
        fields = super().from_legacy(values)
        if "ppo" in values and "hidden_sizes" in values["ppo"]:
            fields["hidden_sizes"] = values["ppo"]["hidden_sizes"]
        return fields


class BehaviourCloning:
    """``--algo bc``: one epoch of cross-entropy per iteration, then the policy drives the
    training envs (sampling) for an equal share of the env-step budget."""

    def __init__(self, config: TrainConfig, envs: WarehouseVectorEnv,
                 experts: ExpertTransitions | None, generator: torch.Generator,
                 device: torch.device):
        if experts is None:
            raise DataError("behaviour cloning needs an expert dataset (--experts PATH)")
        options = config.options
        if not isinstance(options, BCBaselineConfig):
            raise TypeError(f"BehaviourCloning runs bc, not {config.algo}")
        self.bc, self.experts, self.generator, self.device = options.bc, experts, generator, device
        obs_dim, sizes = obs_dim_of(envs), options.hidden_sizes
        check_memory(network_bytes(obs_dim, sizes, NUM_ACTIONS),
                     f"--hidden-sizes {' '.join(map(str, sizes))} over {obs_dim} observation "
                     "values", "use fewer or narrower layers")
        self._actor = Actor(obs_dim, sizes, generator).to(device)
        self.optimizer = torch.optim.Adam(self._actor.parameters(), lr=self.bc.learning_rate)
        self.log_keys: tuple[str, ...] = BC_LOG_KEYS
        self.num_iterations = self.bc.epochs
        self.steps_per_epoch = math.ceil(config.steps / self.bc.epochs / config.num_envs)

    @property
    def actor(self) -> Actor:
        return self._actor

    def start(self, session: Session) -> None:
        """Nothing to prepare."""

    def iterate(self, session: Session, iteration: int) -> dict[str, float]:
        """One epoch over the experts, then ``steps_per_epoch`` monitored env steps."""
        stats = bc_epoch(self.actor, self.optimizer, self.experts, self.bc.batch_size,
                         session.rng, self.device)
        stats.pop("updates")
        for _ in range(self.steps_per_epoch):
            with torch.no_grad():
                logits = self.actor(torch.as_tensor(session.obs, device=self.device))
                actions = sample_actions(logits, self.generator).cpu().numpy()
            session.step(actions)
        return stats

    def state_dict(self) -> dict[str, Any]:
        return {"actor": self.actor.state_dict(), "optimizer": self.optimizer.state_dict()}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.actor.load_state_dict(state["actor"])
        self.optimizer.load_state_dict(state["optimizer"])
