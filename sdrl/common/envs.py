"""The trainers' view of the warehouse: per-vehicle flattening and finished episodes.

The learners see agents, not envs: a ``(B, n, obs_dim)`` observation becomes ``(B * n,
obs_dim)`` rows (env-major), and per-env flags are repeated for each of the env's vehicles.
The vector env itself comes from the run's :class:`~warehouse.spec.EnvSpec`.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from sdrl.errors import CheckpointError
from warehouse.config import TASK_METRICS
from warehouse.vector import WarehouseVectorEnv

EPISODE_KEYS = (
    "return",
    "steps",
    "completion_rate",
    "collisions",
    "collisions_obstacle",
    "collisions_wall",
    "collisions_agent",
)
"""The metrics the vector env reports in ``info["metrics"]`` (the paper's four, and more)."""


def episode_keys(task: str) -> tuple[str, ...]:
    """The logged metrics of an env of ``task``: :data:`EPISODE_KEYS` and the task's own."""
    return (*EPISODE_KEYS, *TASK_METRICS[task])


_LOGGED = frozenset(EPISODE_KEYS).union(*TASK_METRICS.values())


def obs_dim_of(envs: WarehouseVectorEnv) -> int:
    """Per-vehicle observation width."""
    return int(tuple(envs.single_observation_space.shape or (0,))[-1])


def per_agent(flags: np.ndarray, n_vehicles: int) -> np.ndarray:
    """``(B,)`` per-env values repeated for each vehicle: ``(B * n,)``, env-major."""
    return np.repeat(flags, n_vehicles)


def finished_episodes(info: dict[str, Any]) -> list[dict[str, float]]:
    """The metrics of the episodes that ended in this step, in env order."""
    if "_metrics" not in info:
        return []
    episode = info["metrics"]
    keys = [key for key in episode if key in _LOGGED]
    return [{key: float(episode[key][i]) for key in keys} for i in np.flatnonzero(info["_metrics"])]


def check_obs_dim(envs: WarehouseVectorEnv, expected: int, source: str) -> None:
    """Raise :class:`CheckpointError` when the env's observations do not fit ``source``."""
    actual = obs_dim_of(envs)
    if actual != expected:
        raise CheckpointError(
            f"{source} expects observations of size {expected}, but this env's are {actual} "
            "(obs_radius / nearest_cargo / guidance differ); use the layout and options it "
            "was trained on"
        )
