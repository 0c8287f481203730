"""The PettingZoo ``ParallelEnv`` face: one agent per vehicle, over the gymnasium env."""

from __future__ import annotations

import functools
import reprlib
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from pettingzoo import ParallelEnv

from warehouse.actions import NUM_ACTIONS, action_array
from warehouse.continuous import ContinuousCore
from warehouse.core import WarehouseCore
from warehouse.env import RENDER_MODES, WarehouseEnv, check_reset_options, step_limit_alias
from warehouse.errors import ActionError, ResetNeededError
from warehouse.layout import Layout
from warehouse.observe import BLOCKED_BIT, CARGO_BIT, VEHICLE_BIT
from warehouse.worlds import ScenarioName

PETTINGZOO_PROBE = "options"
"""The reset option key PettingZoo's ``api_test`` and ``parallel_api_test`` pass (``{"options":
1}``) to check that reset takes options: the one key the PettingZoo faces let through, and
ignore, so that PettingZoo's own tests pass; any other is refused."""


def agent_action(agent: str, action: Any, names: tuple[str, ...]) -> int:
    """``agent``'s ``Discrete(5)`` action as an int.

    Raises:
        ActionError: naming the agent when the action is not one of the integers 0..4 (NaN,
            2.5, 1e300, a string, an array).
    """
    try:
        value = action_array(action)
    except ActionError:
        value = None
    # Compared before any cast, so that NaN, inf and 2.5 are not wrapped into range.
    if value is None or value.shape != () or not 0 <= value < NUM_ACTIONS or value % 1:
        raise ActionError(
            f"{agent}'s action must be one of the integers 0..{NUM_ACTIONS - 1} "
            f"({', '.join(names)}), got {reprlib.repr(action)}"
        )
    return int(value)


def global_state(core: WarehouseCore, env: int = 0) -> np.ndarray:
    """Env ``env``'s world as one float32 vector (see :class:`WarehouseParallelEnv`)."""
    p, rows, cols = core.pad, core.rows, core.cols
    bits = core.layer[env].reshape(-1, core.padded_cols)[p : p + rows, p : p + cols]
    layers = np.stack([bits & BLOCKED_BIT, (bits & VEHICLE_BIT) >> 1, (bits & CARGO_BIT) >> 2])
    if isinstance(core, ContinuousCore):
        pose = core.pose[env]
        where = pose[:, :2] / (np.array([cols, rows]) * core.cell_size)
        heading = np.column_stack([np.cos(pose[:, 2]), np.sin(pose[:, 2])])
        parts = [layers.ravel(), where.ravel(), heading.ravel()]
    else:
        where = (core.to_cells(core.cell[env]) + 0.5) / np.array([cols, rows])
        parts = [layers.ravel(), where.ravel()]
    return np.concatenate(parts).astype(np.float32)


def state_space(core: WarehouseCore) -> gym.spaces.Box:
    """The space of :func:`global_state`: [0, 1], but the headings' [-1, 1]."""
    grid = 3 * core.rows * core.cols + 2 * core.n_vehicles
    heading = 2 * core.n_vehicles if isinstance(core, ContinuousCore) else 0
    low = np.concatenate([np.zeros(grid), -np.ones(heading)]).astype(np.float32)
    return gym.spaces.Box(low, np.ones_like(low), dtype=np.float32)


class WarehouseParallelEnv(ParallelEnv):
    """Vehicles ``vehicle_0 .. vehicle_{n-1}`` as PettingZoo agents.

    Each agent observes its own row of the gymnasium observation, acts with ``Discrete(5)``
    and is rewarded with its own vehicle reward. The episode is shared: when it ends every
    agent terminates (or truncates) together and ``infos[agent]["metrics"]`` holds the
    episode metrics. Arguments are those of :class:`~warehouse.env.WarehouseEnv`;
    ``render_mode="human"`` prints the ``ansi`` picture at every reset and step; PettingZoo's
    ``max_cycles=N`` truncates every agent after ``N`` cycles (one step of all agents), and is
    ``max_steps=N``.

    ``step`` takes one action per live agent (``Discrete(5)``); a missing or extra agent, or an
    action that is not an integer 0..4, is an ``ActionError``, and stepping before ``reset`` or
    after the episode ended a ``ResetNeededError``, as in the gymnasium env. ``reset`` takes
    no options (but PettingZoo's test probe, :data:`PETTINGZOO_PROBE`).

    ``state()`` is the world for a centralised critic, float32 of fixed shape
    ``state_space.shape``: the blocked, vehicle and cargo layers of the ``rows x cols`` grid
    (0 or 1, each row-major; procedural worlds: of the frame of the largest layout, blocked
    beyond the episode's own), then each vehicle's ``(x, y)`` as fractions of the grid's
    width and height, then in the continuous model each vehicle's ``(cos, sin)`` heading.
    """

    metadata = {
        "name": "warehouse_v0",
        "render_modes": list(RENDER_MODES),
        "render_fps": WarehouseEnv.metadata["render_fps"],
        "is_parallelizable": True,
    }

    def __init__(
        self,
        scenario: ScenarioName | None = "dynamic",
        layout: Layout | str | Path | None = None,
        render_mode: str | None = None,
        **options: Any,
    ):
        self.env = WarehouseEnv(
            scenario=scenario, layout=layout, render_mode=render_mode,
            **step_limit_alias(options, "max_cycles"),
        )
        self.render_mode = render_mode
        self.possible_agents = [f"vehicle_{i}" for i in range(self.env.n_vehicles)]
        self.agents: list[str] = []
        self._observation_space = gym.spaces.Box(
            -1.0, 1.0, shape=(self.env.core.observer.size,), dtype=np.float32
        )
        self.state_space = state_space(self.env.core)

    @functools.cache  # noqa: B019 - spaces are fixed per agent name
    def observation_space(self, agent: str) -> gym.spaces.Box:
        return self._observation_space

    @functools.cache  # noqa: B019
    def action_space(self, agent: str) -> gym.spaces.Discrete:
        return gym.spaces.Discrete(NUM_ACTIONS)

    def reset(
        self, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, dict]]:
        check_reset_options({k: v for k, v in (options or {}).items() if k != PETTINGZOO_PROBE},
                            (), type(self).__name__)
        obs, info = self.env.reset(seed=seed)
        self.agents = list(self.possible_agents)
        return self._split(obs), {agent: dict(info) for agent in self.agents}

    def step(self, actions: Mapping[str, Any]) -> tuple[dict, dict, dict, dict, dict]:
        if not self.agents:
            raise ResetNeededError("reset the env before stepping it (not started, or its "
                                   "episode ended)")
        if not isinstance(actions, Mapping):
            raise ActionError(f"actions must be a dict of agent -> action, got "
                              f"{type(actions).__name__}")
        missing = [agent for agent in self.agents if agent not in actions]
        extra = sorted(set(actions) - set(self.agents), key=str)
        if missing or extra:
            raise ActionError(
                f"actions must name every live agent once: missing {missing or 'none'}, "
                f"extra {extra or 'none'}"
            )
        names = self.env.core.action_names
        joint = np.array([agent_action(a, actions[a], names) for a in self.agents])
        obs, _, terminated, truncated, info = self.env.step(joint)
        rewards = info["vehicle_rewards"]
        agents = self.agents
        out = (
            self._split(obs),
            {a: float(rewards[i]) for i, a in enumerate(agents)},
            {a: terminated for a in agents},
            {a: truncated for a in agents},
            {a: dict(info) for a in agents},
        )
        if terminated or truncated:
            self.agents = []
        return out

    def state(self) -> np.ndarray:
        return global_state(self.env.core)

    def _split(self, obs: np.ndarray) -> dict[str, np.ndarray]:
        return {agent: obs[i] for i, agent in enumerate(self.possible_agents)}

    def render(self) -> np.ndarray | str | None:
        return self.env.render()

    def close(self) -> None:
        self.env.close()


def parallel_env(
    scenario: ScenarioName | None = "dynamic",
    layout: Layout | str | Path | None = None,
    **options: Any,
) -> WarehouseParallelEnv:
    """A PettingZoo ``ParallelEnv`` of a scenario or layout (options as the gymnasium env)."""
    return WarehouseParallelEnv(scenario=scenario, layout=layout, **options)
