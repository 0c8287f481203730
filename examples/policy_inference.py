"""Use a trained policy outside the trainer: gymnasium episodes, a batch, ONNX Runtime.

``sdrl.load_policy`` reads a checkpoint of ``python -m sdrl.train``; the policy acts on the
observations of any env face. This plays ``--episodes`` episodes of the run's env through
``gymnasium.make``, sampling with an explicit torch generator, then exports the policy to
ONNX and checks that ONNX Runtime picks the same greedy actions as torch on a batch of
vector-env observations.

Run (train a policy first)::

    python -m sdrl.train --algo ppo --scenario simple-fixed --out runs/x
    python examples/policy_inference.py runs/x/checkpoints/best.pt
"""

from __future__ import annotations

import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated

import gymnasium as gym
import numpy as np
import onnxruntime
import torch
import tyro

import sdrl
from sdrl.common.commands import run_cli
from sdrl.export import INPUT_NAME, export_onnx


@dataclass(frozen=True)
class InferenceArgs:
    """Play a checkpoint's policy in gymnasium and check its ONNX export."""

    checkpoint: Annotated[Path, tyro.conf.Positional]
    """A checkpoint written by ``python -m sdrl.train`` (e.g. RUN/checkpoints/best.pt)."""
    episodes: int = 3
    """Episodes to play, and envs in the ONNX batch."""
    seed: int = 0
    """Seed of the first episode (then seed + 1, ...) and of the action sampler."""


def play(policy: sdrl.Policy, episodes: int, seed: int) -> dict[str, float]:
    """Mean episode metrics of ``policy`` in ``gym.make`` of its env, actions sampled."""
    env = gym.make(policy.env.env_id, **policy.env.gym_make_kwargs())
    generator = torch.Generator().manual_seed(seed)
    metrics = []
    for episode in range(episodes):
        obs, _ = env.reset(seed=seed + episode)  # (n_vehicles, obs_dim)
        while True:
            actions = policy.act(obs, greedy=False, generator=generator)  # (n_vehicles,)
            obs, _, terminated, truncated, info = env.step(actions)
            if terminated or truncated:
                metrics.append(info["metrics"])
                break
    env.close()
    return {key: float(np.mean([m[key] for m in metrics])) for key in
            ("return", "steps", "completion_rate", "collisions")}


def onnx_agreement(policy: sdrl.Policy, num_envs: int, seed: int) -> tuple[float, float]:
    """Share of equal greedy actions and largest logit difference, ONNX Runtime vs torch,
    on the first observations of ``num_envs`` vector envs."""
    obs, _ = policy.env.make_vec(num_envs).reset(seed=seed)  # (B, n, obs_dim)
    with tempfile.TemporaryDirectory() as folder:
        path = export_onnx(policy, Path(folder) / "policy.onnx")
        session = onnxruntime.InferenceSession(str(path), providers=["CPUExecutionProvider"])
        (logits,) = session.run(None, {INPUT_NAME: obs.reshape(-1, policy.obs_dim)})
    same = logits.argmax(-1).reshape(obs.shape[:-1]) == policy.act(obs)  # (B, n)
    return float(same.mean()), float(np.abs(logits - policy.logits(obs).reshape(-1, 5)).max())


def run(args: InferenceArgs) -> dict[str, float]:
    """Play, export, compare; print and return the numbers."""
    policy = sdrl.load_policy(args.checkpoint)
    print(f"policy: obs_dim {policy.obs_dim}, trained on {policy.env.name}")
    results = play(policy, args.episodes, args.seed)
    for key, value in results.items():
        print(f"{key}: {value:.3f}")
    agreement, difference = onnx_agreement(policy, args.episodes, args.seed)
    print(f"onnx greedy agreement: {agreement:.3f}")
    print(f"onnx max logit difference: {difference:.2e}")
    return {**results, "onnx_agreement": agreement, "onnx_max_logit_difference": difference}


def main(argv: list[str] | None = None) -> dict[str, float]:
    """The command line of :class:`InferenceArgs`; returns what :func:`run` prints (exits 2
    on a bad flag or checkpoint)."""
    results: dict[str, float] = {}

    def body(args: InferenceArgs) -> int:
        results.update(run(args))
        return 0

    status = run_cli(InferenceArgs, sys.argv[1:] if argv is None else argv,
                     "policy_inference.py", body)
    if status:
        raise SystemExit(status)
    return results


if __name__ == "__main__":
    main()
