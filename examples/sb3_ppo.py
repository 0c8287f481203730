"""Train Stable-Baselines3's PPO on ``simple-fixed`` and evaluate it as ``sdrl.evaluate`` does.

The batched engine goes to SB3 through :class:`sdrl.deploy.sb3.WarehouseSB3VecEnv` (one SB3 env per
vehicle, rewards scaled by 0.1 as our learners scale them); after training, the SB3 policy
becomes an sdrl actor (:func:`sdrl.deploy.sb3.actor_from_sb3`) and is evaluated on the same fixed
seeds as every ``python -m sdrl.train`` run, in the paper's raw units. The default budget is
a smoke run; PPO needs about 50k env steps to clear ``simple-fixed`` (docs/training.md).

Run: ``python examples/sb3_ppo.py [--total-steps 100000] [--onnx policy.onnx]``.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from stable_baselines3 import PPO

from sdrl.common.commands import run_cli
from sdrl.deploy.policy import Policy
from sdrl.deploy.sb3 import WarehouseSB3VecEnv, actor_from_sb3
from sdrl.export import export_onnx
from sdrl.training.config import EvalConfig
from sdrl.training.evaluation import evaluate_policy, format_summary
from warehouse.spec import EnvSpec


@dataclass(frozen=True)
class SB3PPOArgs:
    """Train SB3's PPO on simple-fixed through the sdrl VecEnv adapter, then evaluate it."""

    total_steps: int = 10_000
    """SB3 timesteps to train (one per vehicle and env step; simple-fixed has one vehicle)."""
    num_envs: int = 8
    """Envs of the batched engine."""
    seed: int = 1
    """Seed of SB3 (weights, sampling) and of the training envs."""
    eval_episodes: int = 10
    """Evaluation episodes (the env seeds of ``python -m sdrl.evaluate``)."""
    onnx: Path | None = None
    """Also export the trained policy to this ONNX file."""


def train_and_evaluate(args: SB3PPOArgs) -> dict[str, float]:
    """Train, print SB3's training episodes and the evaluation; the numbers printed."""
    torch.set_num_threads(1)  # small MLPs run fastest on one thread; the env has the other
    spec = EnvSpec("simple-fixed")
    envs = WarehouseSB3VecEnv(spec.make_vec(args.num_envs), reward_scale=0.1)
    model = PPO("MlpPolicy", envs, n_steps=128, batch_size=256, n_epochs=4, ent_coef=0.01,
                seed=args.seed, device="cpu")
    model.learn(total_timesteps=args.total_steps)
    episodes = list(model.ep_info_buffer)  # SB3 keeps the last 100 of the adapter's reports
    print(f"SB3 PPO: {model.num_timesteps} timesteps; last {len(episodes)} training episodes: "
          f"return {np.mean([e['r'] for e in episodes]):.1f}, "
          f"steps {np.mean([e['l'] for e in episodes]):.1f}")
    actor = actor_from_sb3(model)
    config = EvalConfig(episodes=args.eval_episodes, optimality_gap=False)
    summary = evaluate_policy(actor, spec, config, show_progress=False)
    print(format_summary(summary))
    if args.onnx is not None:
        print(f"exported {export_onnx(Policy(actor, spec), args.onnx)}")
    return {
        "timesteps": float(model.num_timesteps),
        "train_episodes": float(len(episodes)),
        "train_return": float(np.mean([e["r"] for e in episodes])),
        **{key: float(summary[key]) for key in
           ("completion_rate", "return", "steps", "collisions_per_episode")},
    }


def main(argv: list[str] | None = None) -> dict[str, float]:
    """The command line of :class:`SB3PPOArgs`; returns what :func:`train_and_evaluate` does
    (exits 2 on a bad flag)."""
    results: dict[str, float] = {}

    def body(args: SB3PPOArgs) -> int:
        results.update(train_and_evaluate(args))
        return 0

    status = run_cli(SB3PPOArgs, sys.argv[1:] if argv is None else argv, "sb3_ppo.py", body)
    if status:
        raise SystemExit(status)
    return results


if __name__ == "__main__":
    main()
