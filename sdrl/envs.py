"""The trainers' view of the warehouse: vector envs, per-vehicle flattening, env snapshots.

The learners see agents, not envs: a ``(B, n, obs_dim)`` observation becomes ``(B * n,
obs_dim)`` rows (env-major), and per-env flags are repeated for each of the env's vehicles.

A snapshot of a vector env holds its engine's per-env arrays and generators, so a resumed
run continues mid-episode exactly where the checkpoint left it: same positions, same
cargo, same step counters, same future resets.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import torch

from sdrl.config import TrainConfig
from sdrl.errors import CheckpointError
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
"""The metrics the vector env reports in ``info["episode"]`` (the paper's four, and more)."""


def make_env(
    scenario: str | None, layout: Path | str | None, num_envs: int, motion: str = "lattice"
) -> WarehouseVectorEnv:
    """The vector env of a scenario or of a custom layout (default options but the motion)."""
    return WarehouseVectorEnv(num_envs=num_envs, scenario=scenario, layout=layout, motion=motion)


def make_train_env(config: TrainConfig) -> WarehouseVectorEnv:
    """The training env of a config."""
    return make_env(config.env_scenario, config.layout, config.num_envs, config.motion)


def obs_dim_of(envs: WarehouseVectorEnv) -> int:
    """Per-vehicle observation width."""
    return int(tuple(envs.single_observation_space.shape or (0,))[-1])


def per_agent(flags: np.ndarray, n_vehicles: int) -> np.ndarray:
    """``(B,)`` per-env values repeated for each vehicle: ``(B * n,)``, env-major."""
    return np.repeat(flags, n_vehicles)


def finished_episodes(info: dict[str, Any]) -> list[dict[str, float]]:
    """The metrics of the episodes that ended in this step, in env order."""
    if "_episode" not in info:
        return []
    episode = info["episode"]
    return [
        {key: float(episode[key][i]) for key in EPISODE_KEYS}
        for i in np.flatnonzero(info["_episode"])
    ]


def check_obs_dim(envs: WarehouseVectorEnv, expected: int, source: str) -> None:
    """Raise :class:`CheckpointError` when the env's observations do not fit ``source``."""
    actual = obs_dim_of(envs)
    if actual != expected:
        raise CheckpointError(
            f"{source} expects observations of size {expected}, but this env's are {actual} "
            "(obs_radius / nearest_cargo differ); use the layout and options it was trained on"
        )


def env_state(envs: WarehouseVectorEnv) -> dict[str, Any]:
    """A snapshot of the engine: its per-env arrays as tensors and its generators' states."""
    core = envs.core
    arrays = {
        name: torch.from_numpy(np.array(value))
        for name, value in vars(core).items()
        if isinstance(value, np.ndarray) and value.ndim > 0 and value.shape[0] == core.num_envs
    }
    rngs = json.dumps([rng.bit_generator.state for rng in core.rngs])
    return {"num_envs": core.num_envs, "arrays": arrays, "rngs": rngs}


def load_env_state(envs: WarehouseVectorEnv, state: dict[str, Any]) -> np.ndarray:
    """Restore a snapshot taken by :func:`env_state`; returns the current observations."""
    core = envs.core
    if state["num_envs"] != core.num_envs:
        raise CheckpointError(
            f"checkpoint holds {state['num_envs']} envs, this run has {core.num_envs}"
        )
    for name, tensor in state["arrays"].items():
        current = getattr(core, name, None)
        if not isinstance(current, np.ndarray) or current.shape != tuple(tensor.shape):
            raise CheckpointError(f"checkpoint env field {name!r} does not fit this env")
        setattr(core, name, tensor.numpy().astype(current.dtype, copy=True))
    for rng, saved in zip(core.rngs, json.loads(state["rngs"]), strict=True):
        rng.bit_generator.state = saved
    return core.observe()


def numpy_rng_state(rng: np.random.Generator) -> str:
    """A generator's state as JSON (checkpoints hold no pickled objects)."""
    return json.dumps(rng.bit_generator.state)


def set_numpy_rng_state(rng: np.random.Generator, state: str) -> None:
    rng.bit_generator.state = json.loads(state)
