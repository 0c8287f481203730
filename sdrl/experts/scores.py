"""Reference scores of an expert dataset, for ``minari.get_normalized_score`` (D4RL's
normalisation: 0 is a random policy's mean return, 1 the expert's).

``ref_max_score`` is the planner's mean episode return over the dataset's own episodes (the
undiscounted sum of the env's reward, as Minari's ``rewards`` hold it). ``ref_min_score`` is
the mean return of :data:`RANDOM_EPISODES` episodes of a uniformly random policy on the same
instances: episode ``k`` resets with the seed of the dataset's episode ``k`` (cycled when
the dataset has fewer) and draws every vehicle's action from one generator seeded with
:data:`RANDOM_SEED`, so the score is a function of the dataset alone. A random episode runs
to the env's own end (all cargo collected, a collision that ends it, or its step limit), cut
at :data:`RANDOM_MAX_STEPS` steps.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from sdrl.experts.episode import Attempt
from sdrl.experts.spec import ExpertSpec
from warehouse.actions import NUM_ACTIONS

RANDOM_EPISODES = 10
"""Episodes of the random policy behind ``ref_min_score``."""
RANDOM_SEED = 0
"""Seed of the random policy's action generator."""
RANDOM_MAX_STEPS = 10_000
"""A random episode is cut here, so a huge ``max_steps`` cannot stall the writer."""


@dataclass(frozen=True)
class ReferenceScores:
    """Mean episode returns: ``expert`` (``ref_max_score``), ``random`` (``ref_min_score``)."""

    expert: float
    random: float


def reference_scores(spec: ExpertSpec, episodes: Sequence[Attempt]) -> ReferenceScores:
    """The reference scores of a dataset of ``episodes`` recorded under ``spec``."""
    expert = float(np.mean([e.arrays["rewards"].sum() for e in episodes]))
    seeds = [int(e.meta["seed"]) for e in episodes]
    env = spec.env.make()
    rng = np.random.default_rng(RANDOM_SEED)
    returns = []
    try:
        for k in range(RANDOM_EPISODES):
            env.reset(seed=seeds[k % len(seeds)])
            total = 0.0
            for _ in range(RANDOM_MAX_STEPS):
                _, reward, terminated, truncated, _ = env.step(
                    rng.integers(0, NUM_ACTIONS, size=env.n_vehicles))
                total += float(reward)
                if terminated or truncated:
                    break
            returns.append(total)
    finally:
        env.close()
    return ReferenceScores(expert=expert, random=float(np.mean(returns)))
