"""Behaviour cloning (Pomerleau 1991; Bain & Sammut 1995): supervised on the experts.

The policy is fitted by cross-entropy to the planners' actions, per vehicle. As a baseline
(``--algo bc``) the ``bc.epochs`` passes are spread over the env-step budget: after each
epoch the current policy drives the training envs (sampling its actions) for an equal
share of the budget, so its episodes land in ``metrics.csv`` on the same env-step axis as
the reinforcement learners'. :func:`clone` is also the optional warm start of SDRL.
"""

from __future__ import annotations

import math

import numpy as np
import torch
import torch.nn.functional as F

from sdrl.config import BCConfig, TrainConfig
from sdrl.data import ExpertTransitions
from sdrl.envs import finished_episodes
from sdrl.errors import DataError
from sdrl.nets import Actor, sample_actions
from sdrl.run import Run
from sdrl.session import Session

BC_LOG_KEYS = ("losses/bc_loss", "losses/bc_accuracy", "charts/SPS", "charts/episodic_return")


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


def train(config: TrainConfig, run: Run, experts: ExpertTransitions | None) -> Actor:
    """Behaviour cloning with in-env monitoring; returns the trained policy."""
    if experts is None:
        raise DataError("behaviour cloning needs an expert dataset (--experts PATH)")
    session = Session.start(config)
    device, generator, rng, envs = session.device, session.generator, session.rng, session.envs
    n, num_envs = session.n_vehicles, config.num_envs
    actor = Actor(session.obs_dim, config.ppo.hidden_sizes, generator).to(device)
    optimizer = torch.optim.Adam(actor.parameters(), lr=config.bc.learning_rate)
    epochs = config.bc.epochs
    steps_per_epoch = math.ceil(config.steps / epochs / num_envs)
    global_step, start_epoch = 0, 0
    if (resumed := session.resume(run)) is not None:
        learner, global_step = resumed
        actor.load_state_dict(learner["actor"])
        optimizer.load_state_dict(learner["optimizer"])
        start_epoch = learner["epoch"]
    obs = session.obs
    run.start_clock()

    for epoch in range(start_epoch, epochs):
        stats = bc_epoch(actor, optimizer, experts, config.bc.batch_size, rng, device)
        stats.pop("updates")
        returns = []
        for _ in range(steps_per_epoch):
            with torch.no_grad():
                logits = actor(torch.as_tensor(obs.reshape(num_envs * n, -1), device=device))
                actions = sample_actions(logits, generator).cpu().numpy()
            obs, _, _, _, info = envs.step(actions.reshape(num_envs, n))
            global_step += num_envs
            episodes = finished_episodes(info)
            run.log_episodes(episodes, global_step)
            returns += [ep["return"] for ep in episodes]
        stats["charts/SPS"] = run.sps(global_step)
        stats["charts/episodic_return"] = float(np.mean(returns)) if returns else math.nan
        run.log_losses(global_step, stats)
        run.progress(global_step)
        if run.checkpoint_due(global_step, last=epoch == epochs - 1):
            session.obs = obs
            session.checkpoint(run, global_step, actor.payload(), {
                "actor": actor.state_dict(), "optimizer": optimizer.state_dict(),
                "epoch": epoch + 1,
            })
    return actor
