"""Callbacks of the training loop (Stable-Baselines3's ``EvalCallback`` and early stop).

A callback runs after every iteration, before the iteration's losses.csv row is written;
it may add columns (its ``log_keys``) and stops training by returning False.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import torch

from sdrl.training.config import EvalConfig
from sdrl.training.evaluation import run_episodes
from sdrl.training.loop import IterationEnd
from warehouse.spec import EnvSpec

EVAL_KEYS = ("eval/completion_rate", "eval/return", "eval/steps", "eval/collisions")
"""Columns of :class:`EvalCallback` (means over its episodes)."""


class EvalCallback:
    """Evaluate the policy every ``config.every`` env steps, as the final evaluation does
    (the same episodes and seeds, no optimality gap), and log the means as ``eval/*``.

    Args:
        env: the env to evaluate in (the training env's spec).
        config: the evaluation settings (``every``, ``episodes``, ``seed``, ``greedy``).
        device: torch device of the policy.
    """

    log_keys: tuple[str, ...] = EVAL_KEYS

    def __init__(self, env: EnvSpec, config: EvalConfig, device: str = "cpu"):
        self.config, self.device = replace(config, optimality_gap=False), torch.device(device)
        self.envs = env.make_vec(config.episodes)
        self.next_step = config.every

    def __call__(self, end: IterationEnd) -> bool:
        if end.global_step < self.next_step:
            return True
        self.next_step = (end.global_step // self.config.every + 1) * self.config.every
        training = end.actor.training
        episodes = run_episodes(end.actor, self.envs, self.config, self.device)
        end.actor.train(training)
        for key in EVAL_KEYS:
            name = key.split("/")[1]
            end.stats[key] = float(np.mean([ep[name] for ep in episodes]))
        return True


class StopOnCompletion:
    """Stop once the recent training completion (a full window of episodes) reaches
    ``threshold``: the run's ``log_window`` most recent episodes, as on the progress bar."""

    log_keys: tuple[str, ...] = ()

    def __init__(self, threshold: float):
        self.threshold = threshold

    def __call__(self, end: IterationEnd) -> bool:
        run = end.session.run
        full = len(run.recent) == run.recent.maxlen
        return not (full and run.recent_completion() >= self.threshold)
