"""One vehicle as a plain single-agent gymnasium env (CleanRL's DQN, SB3's ``check_env``)."""

from __future__ import annotations

from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np

from warehouse.actions import NUM_ACTIONS
from warehouse.errors import ConfigError


class SingleVehicle(gym.Wrapper, gym.utils.RecordConstructorArgs):
    """A one-vehicle warehouse env with the spaces single-agent libraries expect.

    ``SingleVehicle(gym.make("warehouse/Dynamic-v0"))``; in a vector of them,
    ``gym.make_vec(id, num_envs, vectorization_mode="sync", wrappers=[SingleVehicle])``.

    ## Action space
    ``Discrete(5)``: the vehicle's action (:mod:`warehouse.actions`).

    ## Observation space
    ``Box(-1, 1, (obs_dim,), float32)``: the vehicle's row of the wrapped env's
    ``(1, obs_dim)`` observation.

    Rewards, episode ends and infos are the wrapped env's.

    Raises:
        ConfigError: the env has more than one vehicle (a fleet is a multi-agent env:
            ``warehouse.parallel_env``), or is not a warehouse env.
    """

    def __init__(self, env: gym.Env):
        # Recorded in the spec, so that gymnasium (and its checker) can make the env again.
        gym.utils.RecordConstructorArgs.__init__(self)
        super().__init__(env)
        actions, observations = env.action_space, env.observation_space
        vehicles = len(actions.nvec) if isinstance(actions, gym.spaces.MultiDiscrete) else None
        if vehicles != 1 or not (isinstance(observations, gym.spaces.Box)
                                 and observations.shape[:1] == (1,)
                                 and len(observations.shape) == 2):
            raise ConfigError(
                f"SingleVehicle wraps a warehouse env with one vehicle; this one has "
                f"{vehicles if vehicles is not None else 'no'} (action space {actions}): give "
                "n_vehicles=1, or use warehouse.parallel_env for a fleet"
            )
        self.action_space = gym.spaces.Discrete(NUM_ACTIONS)
        self.observation_space = gym.spaces.Box(
            observations.low[0], observations.high[0], dtype=observations.dtype
        )

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        obs, info = self.env.reset(seed=seed, options=options)
        return obs[0], info

    def step(self, action: Any) -> tuple[np.ndarray, SupportsFloat, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self.env.step(action)
        return obs[0], reward, terminated, truncated, info
