"""The vector environment: the batched engine at B envs, with same-step autoreset."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from warehouse.actions import NUM_ACTIONS
from warehouse.env import (
    RENDER_MODES,
    StepLimitSpec,
    make_core,
    observation_space,
    step_info,
    step_limit,
)
from warehouse.errors import ConfigError
from warehouse.layout import Layout
from warehouse.render import render_ansi, render_rgb
from warehouse.worlds import ScenarioName

DEFAULT_NUM_ENVS = 10
"""The paper trained on ten replicas of the environment."""


class WarehouseVectorEnv(StepLimitSpec, VectorEnv):
    """``num_envs`` warehouse episodes stepped together by array operations.

    Equal, env for env, to ``num_envs`` :class:`~warehouse.env.WarehouseEnv` instances reset
    with seeds ``seed, seed + 1, ...`` (same engine, same per-env generators).

    Autoreset is ``SAME_STEP``: when episode ``i`` ends, the observation returned for it is
    the first of its next episode; the last one is ``info["final_obs"][i]`` and its metrics
    ``info["metrics"][key][i]``, both flagged by ``info["_final_obs"]`` / ``info["_metrics"]``
    (``info["episode"]`` is left to ``gymnasium.wrappers.vector.RecordEpisodeStatistics``).
    Per-step infos (``reward_terms``, ``vehicle_rewards``, ``positions``, ``cargo_left``) are
    arrays with the env axis first. The reward is the mean over each env's vehicles.
    ``max_episode_steps`` (what ``gym.make_vec`` passes on) is accepted as ``max_steps`` and
    ``spec.max_episode_steps`` reports the limit, as in the single env.
    """

    metadata = {
        "render_modes": list(RENDER_MODES),
        "render_fps": 8,
        "autoreset_mode": AutoresetMode.SAME_STEP,
    }

    def __init__(
        self,
        num_envs: int = DEFAULT_NUM_ENVS,
        scenario: ScenarioName | None = "dynamic",
        layout: Layout | str | Path | None = None,
        render_mode: str | None = None,
        **options: Any,
    ):
        self.render_mode = render_mode
        self.core = make_core(scenario, layout, render_mode, options, num_envs)
        self.config = self.core.config
        self.max_episode_steps = step_limit(self.core, options)
        self.num_envs = num_envs
        self.n_vehicles = self.core.n_vehicles
        self.single_observation_space = observation_space(self.core)
        self.single_action_space = gym.spaces.MultiDiscrete([NUM_ACTIONS] * self.n_vehicles)
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self._all = np.arange(num_envs)

    @property
    def layout(self) -> Layout:
        """Env 0's layout (all envs share it, but in procedural worlds)."""
        return self.core.layout_of(0)

    def reset(
        self, *, seed: int | list[int | None] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Reset every env (or those in ``options["reset_mask"]``).

        ``seed``: an int seeds env ``i`` with ``seed + i``; a list gives each env its seed.
        """
        envs = self._all
        if options and "reset_mask" in options:
            envs = np.flatnonzero(np.asarray(options["reset_mask"], dtype=bool))
        if seed is not None:
            seeds = [seed + i for i in range(self.num_envs)] if isinstance(seed, int) else seed
            if len(seeds) != self.num_envs:
                raise ConfigError(f"reset got {len(seeds)} seeds for {self.num_envs} envs")
            for i in envs:
                self.core.seed(int(i), seeds[i])
        self.core.reset(envs)
        info = {"positions": self.core.positions(), "cargo_left": self.core.cargo_left()}
        if self.render_mode == "human":
            self.render()
        return self.core.observe(), info

    def step(
        self, actions: Any
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        rewards, terminated, truncated, terms = self.core.step(actions)
        obs = self.core.observe()
        info = step_info(self.core, rewards, terms)
        done = terminated | truncated
        if done.any():
            finished = np.flatnonzero(done)
            info["metrics"] = self.core.episode_metrics()
            info["_metrics"] = done
            info["final_obs"] = obs.copy()
            info["_final_obs"] = done
            self.core.reset(finished)
            obs[finished] = self.core.observe(finished)
        if self.render_mode == "human":
            self.render()
        return obs, rewards.mean(axis=1), terminated, truncated, info

    def snapshot(self) -> dict[str, Any]:
        """The state of every episode (:meth:`~warehouse.core.WarehouseCore.snapshot`)."""
        return self.core.snapshot()

    def restore(self, snapshot: Mapping[str, Any]) -> None:
        """Continue every episode from a :meth:`snapshot` of an env of the same kind; then
        ``self.core.observe()`` is the current observation.

        Raises:
            StateError: naming the field of the snapshot that does not fit this env.
        """
        self.core.restore(snapshot)

    def render(self) -> tuple[Any, ...] | None:
        """Pictures of every env (``rgb_array`` arrays or ``ansi`` strings; ``human`` prints
        the ``ansi`` ones)."""
        if self.render_mode == "rgb_array":
            return tuple(render_rgb(self.core, i) for i in range(self.num_envs))
        if self.render_mode == "ansi":
            return tuple(render_ansi(self.core, i) for i in range(self.num_envs))
        if self.render_mode == "human":
            print("\n".join(render_ansi(self.core, i) for i in range(self.num_envs)))
        return None
