"""Storage shared by the learners: numpy buffers that become torch only when sampled.

Shapes use ``T`` rollout steps and ``A`` agents, where an agent is one vehicle of one env
(``A = num_envs * n_vehicles``): every vehicle's samples train the one shared policy.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import torch


class RolloutBuffer:
    """One on-policy rollout, preallocated as ``(T, A, ...)`` arrays (CleanRL's storage).

    Fields per step ``t`` and agent: ``obs`` the observation acted on, ``actions`` and
    ``logprobs`` under the behaviour policy, ``ext_rewards`` the raw external reward w_ex,
    ``terminations`` (the episode ended in a terminal state), ``truncations`` (cut by the
    time limit), ``dones`` (either) and ``final_obs`` the last observation of a truncated
    episode. ``values`` and ``final_values`` (the critic's values of ``obs`` and of
    ``final_obs``, 0 where not truncated) are filled in one batch after the rollout: the
    critic does not change during it.
    """

    def __init__(self, num_steps: int, num_agents: int, obs_dim: int):
        shape = (num_steps, num_agents)
        self.obs = np.zeros((*shape, obs_dim), dtype=np.float32)
        self.actions = np.zeros(shape, dtype=np.int64)
        self.logprobs = np.zeros(shape, dtype=np.float32)
        self.values = np.zeros(shape, dtype=np.float32)
        self.ext_rewards = np.zeros(shape, dtype=np.float32)
        self.terminations = np.zeros(shape, dtype=bool)
        self.truncations = np.zeros(shape, dtype=bool)
        self.dones = np.zeros(shape, dtype=bool)
        self.final_obs = np.zeros((*shape, obs_dim), dtype=np.float32)
        self.final_values = np.zeros(shape, dtype=np.float32)
        self.num_steps, self.num_agents = num_steps, num_agents


class RolloutSamples(NamedTuple):
    """A PPO minibatch as torch tensors, each with a leading batch axis."""

    obs: torch.Tensor
    actions: torch.Tensor
    logprobs: torch.Tensor
    values: torch.Tensor
    advantages: torch.Tensor
    returns: torch.Tensor


def rollout_minibatches(
    buffer: RolloutBuffer,
    advantages: np.ndarray,
    returns: np.ndarray,
    num_minibatches: int,
    rng: np.random.Generator,
    device: torch.device,
) -> list[RolloutSamples]:
    """One shuffled pass over the flattened rollout, split into ``num_minibatches``."""
    flat = {
        "obs": buffer.obs.reshape(-1, buffer.obs.shape[-1]),
        "actions": buffer.actions.reshape(-1),
        "logprobs": buffer.logprobs.reshape(-1),
        "values": buffer.values.reshape(-1),
        "advantages": advantages.reshape(-1),
        "returns": returns.reshape(-1),
    }
    tensors = {k: torch.as_tensor(v, device=device) for k, v in flat.items()}
    order = torch.as_tensor(rng.permutation(buffer.actions.size), device=device)
    return [
        RolloutSamples(**{k: v[index] for k, v in tensors.items()})
        for index in torch.tensor_split(order, num_minibatches)
    ]


class ReplaySamples(NamedTuple):
    """An off-policy minibatch as torch tensors."""

    obs: torch.Tensor
    actions: torch.Tensor
    rewards: torch.Tensor
    next_obs: torch.Tensor
    terminations: torch.Tensor


class ReplayBuffer:
    """A ring buffer of per-vehicle transitions for discrete SAC.

    ``terminations`` marks transitions into a terminal state; a truncated episode's last
    transition stores the true final observation as ``next_obs`` and is not terminal, so the
    target bootstraps through a time limit.
    """

    def __init__(self, capacity: int, obs_dim: int):
        self.obs = np.zeros((capacity, obs_dim), dtype=np.float32)
        self.next_obs = np.zeros((capacity, obs_dim), dtype=np.float32)
        self.actions = np.zeros(capacity, dtype=np.int64)
        self.rewards = np.zeros(capacity, dtype=np.float32)
        self.terminations = np.zeros(capacity, dtype=bool)
        self.capacity, self.pos, self.size = capacity, 0, 0

    def add(
        self,
        obs: np.ndarray,
        actions: np.ndarray,
        rewards: np.ndarray,
        next_obs: np.ndarray,
        terminations: np.ndarray,
    ) -> None:
        """Append ``len(actions)`` transitions, overwriting the oldest when full."""
        index = (self.pos + np.arange(len(actions))) % self.capacity
        self.obs[index], self.next_obs[index] = obs, next_obs
        self.actions[index], self.rewards[index] = actions, rewards
        self.terminations[index] = terminations
        self.pos = int((self.pos + len(actions)) % self.capacity)
        self.size = min(self.size + len(actions), self.capacity)

    def sample(
        self, batch_size: int, rng: np.random.Generator, device: torch.device
    ) -> ReplaySamples:
        """``batch_size`` transitions drawn uniformly with replacement."""
        index = rng.integers(0, self.size, size=batch_size)
        return ReplaySamples(
            obs=torch.as_tensor(self.obs[index], device=device),
            actions=torch.as_tensor(self.actions[index], device=device),
            rewards=torch.as_tensor(self.rewards[index], device=device),
            next_obs=torch.as_tensor(self.next_obs[index], device=device),
            terminations=torch.as_tensor(self.terminations[index], device=device),
        )

    def state_dict(self) -> dict[str, object]:
        """The filled part of the buffer as tensors (checkpoints load with weights_only)."""
        filled = slice(0, self.size)
        arrays = {
            "obs": self.obs[filled],
            "next_obs": self.next_obs[filled],
            "actions": self.actions[filled],
            "rewards": self.rewards[filled],
            "terminations": self.terminations[filled],
        }
        return {
            **{k: torch.from_numpy(np.ascontiguousarray(v)) for k, v in arrays.items()},
            "pos": self.pos,
            "size": self.size,
        }

    def load_state_dict(self, state: dict[str, object]) -> None:
        size = int(state["size"])  # type: ignore[call-overload]
        for name in ("obs", "next_obs", "actions", "rewards", "terminations"):
            getattr(self, name)[:size] = state[name].numpy()  # type: ignore[attr-defined]
        self.pos, self.size = int(state["pos"]), size  # type: ignore[call-overload]


class RunningMeanStd:
    """Running mean and variance by the parallel algorithm (Chan et al. 1979), float64."""

    def __init__(self, epsilon: float = 1e-4):
        self.mean, self.var, self.count = 0.0, 1.0, epsilon

    def update(self, values: np.ndarray) -> None:
        """Merge a batch of values."""
        values = np.asarray(values, dtype=np.float64).ravel()
        if values.size == 0:
            return
        batch_mean, batch_var, n = float(values.mean()), float(values.var()), values.size
        delta = batch_mean - self.mean
        total = self.count + n
        self.mean += delta * n / total
        m2 = self.var * self.count + batch_var * n + delta * delta * self.count * n / total
        self.var, self.count = m2 / total, total

    def normalize(self, values: np.ndarray, clip: float) -> np.ndarray:
        """``(values - mean) / std``, clipped to ``[-clip, clip]``."""
        scaled = (values - self.mean) / np.sqrt(self.var + 1e-8)
        return np.clip(scaled, -clip, clip).astype(np.float32)

    def state_dict(self) -> dict[str, float]:
        return {"mean": self.mean, "var": self.var, "count": self.count}

    def load_state_dict(self, state: dict[str, float]) -> None:
        self.mean, self.var, self.count = state["mean"], state["var"], state["count"]
