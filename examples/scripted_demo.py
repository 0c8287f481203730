"""Play the paper's scenarios with a simple scripted policy; print the four metrics.

The policy reads only the observation: it steps towards the nearest cargo along the larger
displacement axis, and sidesteps when the next cell is blocked. It is a sanity baseline, not
a planner: the planners (``planners``) and the trained policies do far better.

Run: ``python examples/scripted_demo.py [--episodes N]``.
"""

from __future__ import annotations

import argparse

import gymnasium as gym
import numpy as np

import warehouse
from warehouse.actions import EAST, NORTH, SOUTH, WAIT, WEST

_STEPS = {NORTH: (0, -1), EAST: (1, 0), SOUTH: (0, 1), WEST: (-1, 0)}


def scripted_actions(obs: np.ndarray, obs_radius: int, rng: np.random.Generator) -> np.ndarray:
    """Greedy actions for every vehicle from its observation row."""
    width = 2 * obs_radius + 1
    area = width * width
    actions = np.full(len(obs), WAIT, dtype=np.int64)
    for i, row in enumerate(obs):
        occupied = (row[:area] + row[area : 2 * area]).reshape(width, width) > 0
        dcol, drow, _, present = row[3 * area : 3 * area + 4]
        free = [
            a for a, (dx, dy) in _STEPS.items() if not occupied[obs_radius + dy, obs_radius + dx]
        ]
        if not present or not free:
            continue
        gain = {a: dcol * _STEPS[a][0] + drow * _STEPS[a][1] for a in free}
        best = max(free, key=gain.__getitem__)
        actions[i] = best if gain[best] > 0 or rng.random() < 0.5 else rng.choice(free)
    return actions


def main(argv: list[str] | None = None) -> dict[str, dict[str, float]]:
    """Print, and return, each scenario's episode metrics averaged over ``--episodes``."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=20, help="episodes per scenario")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    rng = np.random.default_rng(args.seed)
    header = f"{'scenario':<15}{'return':>10}{'steps':>8}{'completion':>12}{'collisions':>12}"
    print(header)
    print("-" * len(header))
    results = {}
    for scenario in warehouse.PAPER_SCENARIOS:
        env_id = warehouse.ENV_IDS[scenario]
        env = gym.make(env_id)
        radius = env.unwrapped.config.obs_radius
        metrics = []
        for episode in range(args.episodes):
            obs, _ = env.reset(seed=args.seed + episode)
            while True:
                obs, _, terminated, truncated, info = env.step(scripted_actions(obs, radius, rng))
                if terminated or truncated:
                    metrics.append(info["metrics"])
                    break
        mean = {k: float(np.mean([m[k] for m in metrics])) for k in metrics[0]}
        results[scenario] = mean
        print(
            f"{scenario:<15}{mean['return']:>10.1f}{mean['steps']:>8.1f}"
            f"{mean['completion_rate']:>12.2f}{mean['collisions']:>12.2f}"
        )
    return results


if __name__ == "__main__":
    main()
