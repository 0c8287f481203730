"""Behaviour cloning (Pomerleau 1991; Bain & Sammut 1995): supervised on the experts.

The policy is fitted by cross-entropy to the planners' actions, per vehicle. As a baseline
(``--algo bc``) the ``bc.epochs`` passes are spread over the env-step budget: after each
epoch the current policy drives the training envs (sampling its actions) for an equal
share of the budget, so its episodes land in ``metrics.csv`` on the same env-step axis as
the reinforcement learners'. :func:`clone` is also the optional warm start of SDRL.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F

from sdrl.common.envs import obs_dim_of
from sdrl.errors import DataError
from sdrl.experts.data import ExpertTransitions
from sdrl.nn.networks import Actor, sample_actions
from sdrl.training.config import BCConfig, TrainConfig
from sdrl.training.session import Session
from warehouse.vector import WarehouseVectorEnv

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


class BehaviourCloning:
    """``--algo bc``: one epoch of cross-entropy per iteration, then the policy drives the
    training envs (sampling) for an equal share of the env-step budget."""

    def __init__(self, config: TrainConfig, envs: WarehouseVectorEnv,
                 experts: ExpertTransitions | None, generator: torch.Generator,
                 device: torch.device):
        if experts is None:
            raise DataError("behaviour cloning needs an expert dataset (--experts PATH)")
        self.config, self.experts, self.generator, self.device = config, experts, generator, device
        self._actor = Actor(obs_dim_of(envs), config.ppo.hidden_sizes, generator).to(device)
        self.optimizer = torch.optim.Adam(self._actor.parameters(), lr=config.bc.learning_rate)
        self.log_keys: tuple[str, ...] = BC_LOG_KEYS
        self.num_iterations = config.bc.epochs
        self.steps_per_epoch = math.ceil(config.steps / config.bc.epochs / config.num_envs)

    @property
    def actor(self) -> Actor:
        return self._actor

    def start(self, session: Session) -> None:
        """Nothing to prepare."""

    def iterate(self, session: Session, iteration: int) -> dict[str, float]:
        """One epoch over the experts, then ``steps_per_epoch`` monitored env steps."""
        stats = bc_epoch(self.actor, self.optimizer, self.experts, self.config.bc.batch_size,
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
