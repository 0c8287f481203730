"""Deterministic evaluation of a policy: the paper's four metrics and the optimality gap.

Episode ``i`` of an evaluation is the first episode of env ``i`` of a vector env reset with
``seed``, i.e. the single env reset with ``seed + i``: the same instances for every policy
and every run. By default the policy samples its actions with a torch generator seeded by
``seed``, so an evaluation is exactly reproducible (``shield`` runs them through a collision
shield, :mod:`sdrl.common.shielding`); ``greedy`` takes the most likely action
instead. Sampling is the default because a greedy policy on a partially observed grid
loops wherever two states look alike (measured: PPO on ``dynamic`` after 200k steps
completes 1.000 of the cargo sampling, 0.745 greedily).

The **optimality gap** is the mean, over the episodes the policy completed, of the policy's
steps divided by the steps the planners' expert takes on the same instance (1.0 is planner
quality; instances the planner fails on are left out). ``summary.json`` holds
``completion_rate``, ``return``, ``steps`` and ``collisions_per_episode`` (means over the
episodes), ``optimality_gap`` and the counts behind it, and the means of the task's own
metrics (``warehouse.config.TASK_METRICS``: a lifelong run's ``throughput`` ...).

``python -m sdrl.evaluate CHECKPOINT`` (:mod:`sdrl.evaluate`) runs the same evaluation on a
saved checkpoint.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch
from tqdm import tqdm

from sdrl.common.envs import check_obs_dim, episode_keys
from sdrl.common.progress import bar_disabled
from sdrl.common.shielding import Shielder
from sdrl.experts.cache import PlannerSteps
from sdrl.nn.networks import Actor, sample_actions
from sdrl.training.config import EvalConfig
from warehouse.config import TASK_METRICS
from warehouse.spec import EnvSpec
from warehouse.vector import WarehouseVectorEnv

TASK_SUMMARY = ("throughput", "service_time", "csr", "isr")
"""The task metrics :func:`format_summary` prints when a summary has them."""

def run_episodes(
    actor: Actor, envs: WarehouseVectorEnv, config: EvalConfig, device: torch.device
) -> list[dict[str, float]]:
    """The first episode of every env, with metrics, in env order."""
    num_envs, n = envs.num_envs, envs.n_vehicles
    generator = torch.Generator().manual_seed(config.seed)
    obs, _ = envs.reset(seed=config.seed)
    shielder = Shielder(envs.core, config.shield) if config.shield != "none" else None
    results: list[dict[str, float] | None] = [None] * num_envs
    keys = episode_keys(envs.core.config.task)
    actor.eval()
    while any(r is None for r in results):
        with torch.no_grad():
            logits = actor(torch.as_tensor(obs.reshape(num_envs * n, -1), device=device))
            actions = logits.argmax(-1) if config.greedy else sample_actions(logits, generator)
        joint = actions.cpu().numpy().reshape(num_envs, n)
        if shielder is not None:
            probs = torch.softmax(logits, -1).cpu().numpy().reshape(num_envs, n, -1)
            joint = shielder(joint, probs)
        obs, _, _, _, info = envs.step(joint)
        if "_metrics" in info:
            for i in np.flatnonzero(info["_metrics"]):
                if results[i] is None:
                    results[i] = {key: float(info["metrics"][key][i]) for key in keys}
    return [r for r in results if r is not None]


def optimality_gap(
    episodes: list[dict[str, float]],
    seeds: list[int],
    planner_steps: PlannerSteps,
    fixed_instance: bool,
    show_progress: bool = True,
) -> tuple[float | None, int]:
    """Mean policy steps over planner steps on the completed instances, and their count.

    Args:
        episodes: evaluation episodes, episode ``i`` played from env seed ``seeds[i]``.
        seeds: the env reset seed of each episode.
        planner_steps: env seed to the planner's episode length (None if it failed).
        fixed_instance: every seed gives the same instance (plan it once).
        show_progress: show a progress bar over the planned instances.
    """
    ratios = []
    completed = [i for i, ep in enumerate(episodes) if ep["completion_rate"] >= 1.0]
    planned: dict[int, int | None] = {}
    bar = tqdm(completed, desc="planner steps", unit="inst", disable=bar_disabled(show_progress))
    for i in bar:
        key = seeds[0] if fixed_instance else seeds[i]
        if key not in planned:
            planned[key] = planner_steps(key)
        steps = planned[key]
        if steps:
            ratios.append(episodes[i]["steps"] / steps)
    return (float(np.mean(ratios)) if ratios else None), len(ratios)


def evaluate_policy(
    actor: Actor,
    env: EnvSpec,
    config: EvalConfig,
    *,
    planner_steps: PlannerSteps | None = None,
    device: str = "cpu",
    show_progress: bool = True,
) -> dict[str, Any]:
    """The evaluation summary of ``actor`` on ``env`` (see the module doc); the optimality
    gap is measured when ``planner_steps`` is given."""
    envs = env.make_vec(config.episodes)
    check_obs_dim(envs, actor.obs_dim, "the checkpoint's policy")
    episodes = run_episodes(actor, envs, config, torch.device(device))
    seeds = [config.seed + i for i in range(config.episodes)]
    gap, gap_count = None, 0
    if planner_steps is not None:
        gap, gap_count = optimality_gap(
            episodes, seeds, planner_steps, not envs.config.randomize, show_progress
        )

    def mean(key: str) -> float:
        return float(np.mean([ep[key] for ep in episodes]))

    return {
        "scenario": env.scenario,
        "layout": env.layout,
        "motion": env.motion,
        "env": env.to_dict(),
        "episodes": len(episodes),
        "seed": config.seed,
        "greedy": config.greedy,
        "completion_rate": mean("completion_rate"),
        "return": mean("return"),
        "steps": mean("steps"),
        "collisions_per_episode": mean("collisions"),
        "fully_completed": float(np.mean([ep["completion_rate"] >= 1.0 for ep in episodes])),
        "optimality_gap": gap,
        "optimality_gap_instances": gap_count,
        **{key: finite_mean([ep[key] for ep in episodes])
           for key in TASK_METRICS[envs.core.config.task]},
    }


def finite_mean(values: list[float]) -> float:
    """The mean of the finite values (NaN where there are none: no episode delivered)."""
    finite = [v for v in values if np.isfinite(v)]
    return float(np.mean(finite)) if finite else float("nan")


def format_summary(summary: dict[str, Any]) -> str:
    """A short human-readable table of a summary."""
    gap = summary["optimality_gap"]
    rows = [
        ("completion rate", f"{summary['completion_rate']:.3f}"),
        ("return", f"{summary['return']:.1f}"),
        ("steps", f"{summary['steps']:.1f}"),
        ("collisions / episode", f"{summary['collisions_per_episode']:.2f}"),
        *((key.replace("_", " "), f"{summary[key]:.4g}") for key in TASK_SUMMARY
          if key in summary),
        ("optimality gap", "n/a" if gap is None else
         f"{gap:.3f} (over {summary['optimality_gap_instances']} instances)"),
    ]
    title = f"evaluation: {summary['episodes']} episodes from seed {summary['seed']}"
    return "\n".join([title, *(f"  {name:<22}{value}" for name, value in rows)])
