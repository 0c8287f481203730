"""Stable-Baselines3 over the batched engine: every vehicle of every env is one SB3 env.

:class:`WarehouseSB3VecEnv` is a ``stable_baselines3.common.vec_env.VecEnv`` over a
:class:`~warehouse.vector.WarehouseVectorEnv` of ``B`` envs with ``n`` vehicles each: SB3
sees ``B * n`` envs (env-major: SB3 env ``i * n + v`` is vehicle ``v`` of env ``i``), all
driven by one shared policy, as the IPPO-style learners of :mod:`sdrl.learners` are.

- Observation space ``Box(-1, 1, (obs_dim,), float32)``, action space ``Discrete(5)``
  (:mod:`warehouse.actions`).
- Rewards: each vehicle's own (``info["vehicle_rewards"]`` of the engine), times
  ``reward_scale``.
- Dones: an env's episode end, repeated for each of its vehicles; the engine resets the env
  in the same step, so the returned observation is the next episode's first and the last
  one is ``infos[k]["terminal_observation"]``, with ``infos[k]["TimeLimit.truncated"]``
  when the step limit (not a terminal state) ended it, as SB3's ``DummyVecEnv`` reports.
- Episodes are reported as SB3's ``Monitor`` does, ``infos[k]["episode"] = {"r": return,
  "l": length, "t": seconds}`` (the vehicle's return in the paper's raw units, whatever
  ``reward_scale``), so SB3 logs ``rollout/ep_rew_mean`` and ``env_is_wrapped(Monitor)`` is
  True; ``infos[k]["is_success"]`` (all cargo collected) feeds ``rollout/success_rate`` and
  ``infos[k]["metrics"]`` has the env's metrics (:data:`sdrl.common.envs.EPISODE_KEYS`).
- Seeds: ``seed(s)`` gives SB3 env ``k`` the seed ``s + k`` for the next ``reset()`` (SB3's
  rule); as a warehouse env's vehicles cannot be reset apart, env ``i`` takes the seed of its
  first vehicle, ``s + i * n`` (with one vehicle: the vector env reset with ``seed=s``).

:func:`actor_from_sb3` turns a trained SB3 ``MlpPolicy`` into an :class:`~sdrl.nn.networks.
Actor`, so that :func:`sdrl.evaluate.evaluate_policy`, :class:`sdrl.deploy.policy.Policy` and
:mod:`sdrl.export` work on it. ::

    envs = WarehouseSB3VecEnv(EnvSpec("simple-fixed").make_vec(8), reward_scale=0.1)
    model = stable_baselines3.PPO("MlpPolicy", envs, seed=1).learn(100_000)
    actor = actor_from_sb3(model)
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
import torch
from torch import nn

from sdrl.common.envs import finished_episodes, obs_dim_of, per_agent
from sdrl.errors import SdrlError
from sdrl.nn.networks import Actor
from warehouse.actions import NUM_ACTIONS
from warehouse.extras import require
from warehouse.vector import WarehouseVectorEnv

try:
    from stable_baselines3.common.base_class import BaseAlgorithm
    from stable_baselines3.common.monitor import Monitor
    from stable_baselines3.common.policies import ActorCriticPolicy
    from stable_baselines3.common.torch_layers import FlattenExtractor
    from stable_baselines3.common.vec_env import VecEnv
    from stable_baselines3.common.vec_env.base_vec_env import VecEnvIndices, VecEnvStepReturn
except ModuleNotFoundError:
    require("sb3", "sdrl.deploy.sb3")  # names the extra when it is the one missing
    raise


class WarehouseSB3VecEnv(VecEnv):
    """SB3's ``VecEnv`` over the batched engine, one SB3 env per vehicle (see the module doc).

    Args:
        envs: the vector env; its ``B * n`` vehicles become the SB3 envs.
        reward_scale: factor on the rewards SB3 learns from (Table 1's terms reach +60 in
            one step; :mod:`sdrl.learners` learn from 0.1 times them). The episode returns in
            the infos stay in raw units.
    """

    def __init__(self, envs: WarehouseVectorEnv, reward_scale: float = 1.0):
        self.envs, self.reward_scale = envs, reward_scale
        self.n_vehicles, self.obs_dim = envs.n_vehicles, obs_dim_of(envs)
        space = envs.single_observation_space
        assert isinstance(space, gym.spaces.Box)
        observations = gym.spaces.Box(space.low[0], space.high[0], dtype=np.float32)
        super().__init__(envs.num_envs * self.n_vehicles, observations,
                         gym.spaces.Discrete(NUM_ACTIONS))
        self._returns = np.zeros((envs.num_envs, self.n_vehicles))
        self._actions = np.zeros((envs.num_envs, self.n_vehicles), dtype=np.int64)
        self._started = time.perf_counter()

    def _flat(self, obs: np.ndarray) -> np.ndarray:
        return obs.reshape(self.num_envs, self.obs_dim)

    def reset(self) -> np.ndarray:
        """Start new episodes in every env, with the seeds of :meth:`seed` if it was called."""
        seeds = self._seeds[:: self.n_vehicles]
        obs, _ = self.envs.reset(seed=None if all(s is None for s in seeds) else seeds)
        self._reset_seeds()
        self._returns[:] = 0.0
        self.reset_infos = [{} for _ in range(self.num_envs)]
        return self._flat(obs)

    def set_options(self, options: list[dict] | dict | None = None) -> None:
        """Refuse reset options: the warehouse envs take none that SB3 could pass per env."""
        if options:
            raise SdrlError("WarehouseSB3VecEnv takes no reset options; set them on the env")

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions).reshape(self.envs.num_envs, self.n_vehicles)

    def step_wait(self) -> VecEnvStepReturn:
        obs, _, terminated, truncated, info = self.envs.step(self._actions)
        rewards = info["vehicle_rewards"]
        self._returns += rewards
        done = terminated | truncated
        infos: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
        if done.any():
            seconds = round(time.perf_counter() - self._started, 6)
            for i, metrics in zip(np.flatnonzero(done), finished_episodes(info), strict=True):
                for v in range(self.n_vehicles):
                    infos[i * self.n_vehicles + v] = {
                        "terminal_observation": info["final_obs"][i][v],
                        "TimeLimit.truncated": bool(truncated[i] and not terminated[i]),
                        "episode": {"r": float(self._returns[i, v]),
                                    "l": int(metrics["steps"]), "t": seconds},
                        "is_success": metrics["completion_rate"] >= 1.0,
                        "metrics": dict(metrics),
                    }
            self._returns[done] = 0.0
        scaled = (rewards * self.reward_scale).reshape(-1).astype(np.float32)
        return self._flat(obs), scaled, per_agent(done, self.n_vehicles), infos

    def close(self) -> None:
        self.envs.close()

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        """The vector env's attribute, once per index (every vehicle shares the env)."""
        return [getattr(self.envs, attr_name) for _ in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        """Set an attribute of the vector env, which every index shares: all or none."""
        if sorted(self._get_indices(indices)) != list(range(self.num_envs)):
            raise SdrlError(f"{attr_name} is shared by every vehicle; set it for all indices")
        setattr(self.envs, attr_name, value)

    def env_method(
        self, method_name: str, *method_args: Any, indices: VecEnvIndices = None,
        **method_kwargs: Any,
    ) -> list[Any]:
        """Call a method of the vector env once; its result, once per index."""
        result = getattr(self.envs, method_name)(*method_args, **method_kwargs)
        return [result for _ in self._get_indices(indices)]

    def env_is_wrapped(
        self, wrapper_class: type[gym.Wrapper], indices: VecEnvIndices = None
    ) -> list[bool]:
        """True for SB3's ``Monitor`` alone, whose episode reports the infos carry."""
        return [wrapper_class is Monitor for _ in self._get_indices(indices)]

    def get_images(self) -> Sequence[np.ndarray | None]:
        """Each vehicle's env picture (``render_mode="rgb_array"``), else None per env."""
        images = self.envs.render() if self.render_mode == "rgb_array" else None
        if images is None:
            return [None] * self.num_envs
        return [image for image in images for _ in range(self.n_vehicles)]


def actor_from_sb3(model: BaseAlgorithm | ActorCriticPolicy) -> Actor:
    """An SB3 actor-critic's policy network as an :class:`~sdrl.nn.networks.Actor` with the
    same logits (weights copied).

    The policy must be an ``MlpPolicy`` over ``Box(obs_dim)`` observations and
    ``Discrete(5)`` actions with ``Tanh`` activations (SB3's default for PPO and A2C).

    Raises:
        SdrlError: naming what does not fit.
    """
    policy = model.policy if isinstance(model, BaseAlgorithm) else model
    if not isinstance(policy, ActorCriticPolicy):
        raise SdrlError(f"need an SB3 actor-critic policy (PPO, A2C), got {type(policy).__name__}")
    actions, observations = policy.action_space, policy.observation_space
    if not isinstance(actions, gym.spaces.Discrete) or actions.n != NUM_ACTIONS:
        raise SdrlError(f"need Discrete({NUM_ACTIONS}) actions, got {actions}")
    if not isinstance(observations, gym.spaces.Box) or len(observations.shape) != 1:
        raise SdrlError(f"need Box(obs_dim) observations, got {observations}")
    if policy.activation_fn is not nn.Tanh:
        raise SdrlError(f"need Tanh activations (policy_kwargs activation_fn=torch.nn.Tanh), "
                        f"got {policy.activation_fn.__name__}")
    if not isinstance(policy.pi_features_extractor, FlattenExtractor):
        raise SdrlError("need the MlpPolicy's flatten features extractor, got "
                        f"{type(policy.pi_features_extractor).__name__}")
    layers = [m for m in policy.mlp_extractor.policy_net if isinstance(m, nn.Linear)]
    actor = Actor(observations.shape[0], tuple(layer.out_features for layer in layers),
                  torch.Generator())
    head = policy.action_net
    assert isinstance(head, nn.Linear)  # SB3's logits layer for Discrete actions
    targets = [m for m in actor.net if isinstance(m, nn.Linear)]
    with torch.no_grad():
        for target, source in zip(targets, [*layers, head], strict=True):
            target.weight.copy_(source.weight)
            target.bias.copy_(source.bias)
    return actor
