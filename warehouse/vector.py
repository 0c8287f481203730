"""The vector environment: the batched engine at B envs, with gymnasium's three autoreset modes."""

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
    check_reset_options,
    make_core,
    observation_space,
    step_info,
    step_limit,
)
from warehouse.errors import ConfigError, ResetNeededError
from warehouse.layout import Layout
from warehouse.render import render_ansi, render_rgb
from warehouse.worlds import ScenarioName

DEFAULT_NUM_ENVS = 10
"""The paper trained on ten replicas of the environment."""
RESET_OPTIONS = ("reset_mask",)
"""The keys ``WarehouseVectorEnv.reset(options=...)`` takes."""


def parse_autoreset_mode(mode: AutoresetMode | str) -> AutoresetMode:
    """Gymnasium's ``AutoresetMode`` of ``mode``: the enum, its value (``"NextStep"``) or its
    name (``"NEXT_STEP"``, any case).

    Raises:
        ConfigError: naming the modes when ``mode`` is none of them.
    """
    if isinstance(mode, AutoresetMode):
        return mode
    for member in AutoresetMode:
        if isinstance(mode, str) and mode in (member.value, member.name, member.name.lower()):
            return member
    names = ", ".join(f"{m.name} ({m.value!r})" for m in AutoresetMode)
    raise ConfigError(f"autoreset_mode must be one of {names}, got {mode!r}")


def final_observations(info: Mapping[str, Any], obs: np.ndarray) -> np.ndarray:
    """``(B, n, obs_dim)``: ``info["final_obs"][i]`` for the envs flagged in
    ``info["_final_obs"]`` (SAME_STEP), ``obs[i]`` for the others."""
    out = np.array(obs)
    ended = np.flatnonzero(info.get("_final_obs", ()))
    if ended.size:
        out[ended] = np.stack(info["final_obs"][ended])
    return out


def _rows_of(info: Mapping[str, Any], mask: np.ndarray) -> dict[str, Any]:
    """A batched info restricted to the envs of ``mask`` the way gymnasium batches one: zeros
    in the other rows, and every key flagged by a ``_key`` mask."""
    out: dict[str, Any] = {}
    for key, value in info.items():
        if isinstance(value, Mapping):
            out[key] = _rows_of(value, mask)
        else:
            where = mask.reshape(-1, *[1] * (value.ndim - 1))
            out[key] = np.where(where, value, np.zeros_like(value))
        out[f"_{key}"] = mask.copy()
    return out


class WarehouseVectorEnv(StepLimitSpec, VectorEnv):
    """``num_envs`` warehouse episodes stepped together by array operations.

    Equal, env for env, to ``num_envs`` :class:`~warehouse.env.WarehouseEnv` instances reset
    with seeds ``seed, seed + 1, ...`` (same engine, same per-env generators), and to
    gymnasium's ``SyncVectorEnv`` of them in each ``autoreset_mode``:

    * ``SAME_STEP`` (the default, which the trainers use): when episode ``i`` ends, the
      observation returned for it is the first of its next episode; its last one is
      ``info["final_obs"][i]`` (an object array, None where no episode ended) and that step's
      info ``info["final_info"]`` (each key with its ``_key`` mask), flagged by
      ``info["_final_obs"]`` / ``info["_final_info"]``.
    * ``NEXT_STEP`` (gymnasium's default, which its stateful vector wrappers need): the step
      that ends episode ``i`` returns its last observation; the next step resets env ``i``
      instead of stepping it (its action is ignored) and returns reward 0, not terminated,
      not truncated.
    * ``DISABLED``: an ended env stays ended until ``reset(options={"reset_mask": mask})``
      resets it; stepping it before raises ``ResetNeededError``.

    In every mode the step that ends episode ``i`` has its metrics in
    ``info["metrics"][key][i]``, flagged by ``info["_metrics"]`` (``info["episode"]`` is left
    to ``gymnasium.wrappers.vector.RecordEpisodeStatistics``), and the per-step infos
    (``reward_terms``, ``vehicle_rewards``, ``positions``, ``cargo_left``) are arrays with the
    env axis first for every env: that step's, for an env reset by ``NEXT_STEP`` its new
    episode's (rewards 0). The reward is the mean over each env's vehicles.
    ``max_episode_steps`` (what ``gym.make_vec`` passes on) is accepted as ``max_steps`` and
    ``spec.max_episode_steps`` reports the limit, as in the single env;
    ``metadata["autoreset_mode"]`` is the instance's mode.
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
        autoreset_mode: AutoresetMode | str = AutoresetMode.SAME_STEP,
        **options: Any,
    ):
        self.autoreset_mode = parse_autoreset_mode(autoreset_mode)
        # gymnasium's wrappers read the mode from the instance's metadata
        self.metadata = {**type(self).metadata, "autoreset_mode": self.autoreset_mode}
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
        # Envs reset at least once: an ended one of these is due an autoreset (NEXT_STEP).
        self._started = np.zeros(num_envs, dtype=bool)

    @property
    def layout(self) -> Layout:
        """Env 0's layout (all envs share it, but in procedural worlds)."""
        return self.core.layout_of(0)

    def reset(
        self, *, seed: int | list[int | None] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Reset every env (or those in ``options["reset_mask"]``, a ``(num_envs,)`` bool
        array with at least one True).

        ``seed``: an int seeds env ``i`` with ``seed + i``; a list gives each env its seed.

        Raises:
            ConfigError: an unknown option, a bad ``reset_mask`` or the wrong number of seeds.
        """
        options = options or {}
        check_reset_options(options, RESET_OPTIONS, "WarehouseVectorEnv")
        envs = (np.flatnonzero(self._reset_mask(options["reset_mask"]))
                if "reset_mask" in options else self._all)
        if seed is not None:
            seeds = [seed + i for i in range(self.num_envs)] if isinstance(seed, int) else seed
            if len(seeds) != self.num_envs:
                raise ConfigError(f"reset got {len(seeds)} seeds for {self.num_envs} envs")
            for i in envs:
                self.core.seed(int(i), seeds[i])
        self.core.reset(envs)
        self._started[envs] = True
        info = {"positions": self.core.positions(), "cargo_left": self.core.cargo_left()}
        if self.render_mode == "human":
            self.render()
        return self.core.observe(), info

    def _reset_mask(self, mask: Any) -> np.ndarray:
        array = np.asarray(mask)
        if array.dtype != np.bool_ or array.shape != (self.num_envs,) or not array.any():
            raise ConfigError(f"options['reset_mask'] must be a ({self.num_envs},) bool array "
                              f"with at least one True, got {mask!r}")
        return array

    def step(
        self, actions: Any
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        ended = np.flatnonzero(self.core.needs_reset & self._started)
        if ended.size and self.autoreset_mode is AutoresetMode.DISABLED:
            raise ResetNeededError(
                f"env {ended[0]} has ended and autoreset is DISABLED; reset it with "
                "reset(options={'reset_mask': mask})"
            )
        if ended.size and self.autoreset_mode is AutoresetMode.NEXT_STEP:
            rewards, terminated, truncated, terms = self._restart(ended, actions)
        else:
            rewards, terminated, truncated, terms = self.core.step(actions)
        obs = self.core.observe()
        info = step_info(self.core, rewards, terms)
        done = terminated | truncated
        if done.any():
            metrics = self.core.episode_metrics()
            if self.autoreset_mode is AutoresetMode.SAME_STEP:
                self._autoreset(obs, done, info, metrics)
            info["metrics"], info["_metrics"] = metrics, done
        if self.render_mode == "human":
            self.render()
        return obs, rewards.mean(axis=1), terminated, truncated, info

    def _autoreset(self, obs: np.ndarray, done: np.ndarray, info: dict[str, Any],
                   metrics: dict[str, np.ndarray]) -> None:
        """SAME_STEP: gymnasium's ``final_obs`` and ``final_info`` of the ``done`` envs into
        ``info``, then their next episodes' first observations into ``obs``."""
        finished = np.flatnonzero(done)
        final_obs = np.full(self.num_envs, None, dtype=object)
        for i in finished:
            final_obs[i] = obs[i].copy()
        info["final_info"] = _rows_of({**info, "metrics": metrics}, done)
        info["final_obs"], info["_final_obs"], info["_final_info"] = final_obs, done, done.copy()
        self.core.reset(finished)
        obs[finished] = self.core.observe(finished)

    def _restart(
        self, ended: np.ndarray, actions: Any
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, dict]:
        """NEXT_STEP: reset the ``ended`` envs and step the others.

        The engine steps every env at once, so the ended ones are reset first, stepped with
        the wait action, and then put back (their rows of the state arrays and their
        generators) as their reset left them; only those rows are copied.
        """
        actions = self.core.check_actions(actions)  # a copy: every env's action is checked
        actions[ended] = 0
        self.core.reset(ended)
        rows_after_reset = {name: array[ended] for name, array in self.core.state_arrays().items()}
        generators = [self.core.rngs[i].bit_generator.state for i in ended]
        rewards, terminated, truncated, terms = self.core.step(actions)
        for name, array in self.core.state_arrays().items():
            array[ended] = rows_after_reset[name]  # in place: observers keep their views
        for i, state in zip(ended, generators, strict=True):
            self.core.rngs[i].bit_generator.state = state
        stepped = np.ones(self.num_envs, dtype=bool)
        stepped[ended] = False
        rows = stepped[:, None]
        terms = {name: np.where(rows, values, 0.0) for name, values in terms.items()}
        return np.where(rows, rewards, 0.0), terminated & stepped, truncated & stepped, terms

    def snapshot(self) -> dict[str, Any]:
        """The state of every episode (:meth:`~warehouse.core.WarehouseCore.snapshot`)."""
        return self.core.snapshot()

    def restore(self, snapshot: Mapping[str, Any]) -> None:
        """Continue every episode from a :meth:`snapshot` of an env of the same kind; then
        ``self.core.observe()`` is the current observation (with ``NEXT_STEP`` the envs
        whose episode had ended reset at the next step).

        Raises:
            StateError: naming the field of the snapshot that does not fit this env.
        """
        self.core.restore(snapshot)
        self._started[:] = True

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
