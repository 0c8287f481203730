"""The gymnasium environment: the batched engine at B = 1."""

from __future__ import annotations

import copy
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.envs.registration import EnvSpec

from warehouse.actions import NUM_ACTIONS, action_array
from warehouse.continuous import ContinuousCore
from warehouse.core import WarehouseCore
from warehouse.errors import ActionError, ConfigError
from warehouse.layout import Layout
from warehouse.procedural import ProceduralCore
from warehouse.render import render_ansi, render_rgb
from warehouse.worlds import ScenarioName, world

RENDER_MODES = ("rgb_array", "ansi", "human")
"""``human`` prints the ``ansi`` picture to stdout at every reset and step."""


def step_info(core: WarehouseCore, vehicle_rewards: np.ndarray, terms: dict) -> dict[str, Any]:
    """The per-step info of every env, batched over the leading axis."""
    return {
        "reward_terms": terms,
        "vehicle_rewards": vehicle_rewards,
        "positions": core.positions(),
        "cargo_left": core.cargo_left(),
    }


def first_env(batched: dict[str, Any]) -> dict[str, Any]:
    """Env 0's slice of a batched info dict (nested dicts too); scalars become Python numbers."""
    out: dict[str, Any] = {}
    for key, value in batched.items():
        if isinstance(value, dict):
            out[key] = first_env(value)
        else:
            out[key] = value[0].item() if value.ndim == 1 else value[0]
    return out


def step_limit_alias(options: Mapping[str, Any], alias: str) -> dict[str, Any]:
    """``options`` with ``alias``, another library's name for the step limit, as the env's own
    ``max_steps``.

    Raises:
        ConfigError: both are given and differ.
    """
    out = dict(options)
    if alias in out:
        steps = out.pop(alias)
        # Only a max_steps given beside it can disagree (NaN would disagree with itself).
        if out.setdefault("max_steps", steps) is not steps and out["max_steps"] != steps:
            raise ConfigError(
                f"{alias}={steps!r} and max_steps={out['max_steps']!r} are one setting; give "
                "one of them"
            )
    return out


def core_options(options: Mapping[str, Any]) -> dict[str, Any]:
    """``options`` with gymnasium's ``max_episode_steps`` (which ``gym.make_vec`` passes a
    vector entry point) as the env's own ``max_steps``."""
    return step_limit_alias(options, "max_episode_steps")


def check_reset_options(options: Mapping[str, Any] | None, known: tuple[str, ...],
                        face: str) -> None:
    """Refuse the keys of ``reset(options=...)`` that ``face`` does not know.

    Raises:
        ConfigError: naming the first unknown key and the known ones.
    """
    unknown = sorted(set(options or ()) - set(known), key=str)
    if unknown:
        takes = ", ".join(known) if known else "none (env options are given when it is made)"
        raise ConfigError(f"unknown reset option {unknown[0]!r}; {face}'s reset takes: {takes}")


def step_limit(core: WarehouseCore, options: Mapping[str, Any]) -> int | None:
    """Every episode's step limit (gymnasium's ``max_episode_steps``); None for procedural
    worlds without ``max_steps``, whose limit follows each episode's layout."""
    if isinstance(core, ProceduralCore) and "max_steps" not in core_options(options):
        return None
    return core.config.max_steps


class StepLimitSpec:
    """The ``spec`` property of an env face: the spec ``gym.make`` / ``gym.make_vec`` set,
    reported with the face's own step limit (``max_episode_steps``) as
    ``max_episode_steps``, since gymnasium leaves None there even for ids registered with a
    limit (Gymnasium issue #871)."""

    max_episode_steps: int | None
    _spec: EnvSpec | None = None

    @property
    def spec(self) -> EnvSpec | None:
        if self._spec is None:
            return None
        spec = copy.copy(self._spec)
        spec.max_episode_steps = self.max_episode_steps
        return spec

    @spec.setter
    def spec(self, spec: EnvSpec | None) -> None:
        self._spec = spec


def observation_space(core: WarehouseCore) -> gym.spaces.Box:
    """The per-env observation space: ``(n_vehicles, obs_dim)`` float32 in [-1, 1]."""
    shape = (core.n_vehicles, core.observer.size)
    return gym.spaces.Box(-1.0, 1.0, shape=shape, dtype=np.float32)


def make_core(
    scenario: ScenarioName | None,
    layout: Layout | str | Path | None,
    render_mode: str | None,
    options: dict[str, Any],
    num_envs: int,
) -> WarehouseCore:
    """The engine of an env face: checks the render mode; the scenario's world source
    (:func:`warehouse.worlds.world`) makes it with the options."""
    if render_mode is not None and render_mode not in RENDER_MODES:
        raise ConfigError(f"render_mode must be one of {RENDER_MODES} or None, got {render_mode!r}")
    return world(scenario).make_core(layout, core_options(options), num_envs)


class WarehouseEnv(StepLimitSpec, gym.Env):
    """ULVs pick up cargo in a warehouse with obstacles (the SDRL paper's environment).

    ## Action space
    ``MultiDiscrete([5] * n_vehicles)``, one action per vehicle (``warehouse.actions``). With
    ``motion="lattice"`` (default): 0 wait, 1 north (row - 1), 2 east (col + 1), 3 south
    (row + 1), 4 west (col - 1). With ``motion="continuous"`` (unicycle, float poses;
    :mod:`warehouse.continuous`): 0 noop, 1 forward, 2 backward, 3 turn left, 4 turn right.

    ## Observation space
    ``Box(-1, 1, (n_vehicles, obs_dim), float32)``; row ``i`` is vehicle ``i``'s egocentric
    view: blocked / other-vehicle / cargo windows of ``(2 r + 1)^2`` cells, the ``m`` nearest
    cargoes as (dcol, drow, distance, present), and its own position and the cargo left.
    The exact layout is in :mod:`warehouse.observe`; the continuous model appends the
    heading as ``(cos, sin)``.

    ## Rewards
    Table 1 of the paper per vehicle (:mod:`warehouse.rewards`); the returned reward is the
    mean over vehicles, ``info["vehicle_rewards"]`` has each one and
    ``info["reward_terms"]`` each term per vehicle.

    ## Episode end
    ``terminated`` when all cargo is collected, or (``reset_on_collision``) at any collision;
    ``truncated`` after ``max_steps``. Then ``info["metrics"]`` holds ``return`` (mean per
    vehicle), ``steps``, ``completion_rate``, ``collisions`` and ``collisions_obstacle``,
    ``collisions_wall``, ``collisions_agent`` (``info["episode"]`` is left to gymnasium's
    ``RecordEpisodeStatistics`` and SB3's ``Monitor``). Every info has ``positions`` ((n, 2)
    cells, or ``(x, y)`` metres in the continuous model) and ``cargo_left``. Stepping an ended
    episode raises ``ResetNeededError``.

    ``max_steps`` is the env's own step limit, and the one to set: the env truncates there
    with the episode's metrics, and ``env.spec.max_episode_steps`` reports it (None for
    procedural worlds without ``max_steps``, whose limit follows each layout's size).
    ``max_episode_steps=N`` given to the env (as ``gym.make_vec`` does) is ``max_steps=N``.
    ``gym.make(id, max_episode_steps=N)`` is gymnasium's own ``TimeLimit`` wrapper: it
    truncates at N, but the env does not see it, so an episode it cuts short has no
    ``info["metrics"]``; ``gym.make(id, max_steps=N)`` has both.

    ## Arguments
    ``scenario`` (a registered world, :mod:`warehouse.worlds`: ``dynamic``,
    ``simple-fixed``, ``complex-fixed``, ``procedural``, ...) or ``layout`` (a
    :class:`~warehouse.layout.Layout` or a layout file), ``render_mode`` (``rgb_array``,
    ``ansi``, or ``human``: the ``ansi`` picture printed at every reset and step), and any
    :class:`~warehouse.scenarios.EnvConfig` field (``randomize``, ``reset_on_collision``,
    ``max_steps``, ``rewards``, ``obs_radius``, ``nearest_cargo``, ``motion``, ``linear_step``,
    ``angular_step_deg``, ``pick_radius``).

    ## Version history
    * v0: first release.
    """

    metadata = {"render_modes": list(RENDER_MODES), "render_fps": 8}

    def __init__(
        self,
        scenario: ScenarioName | None = "dynamic",
        layout: Layout | str | Path | None = None,
        render_mode: str | None = None,
        **options: Any,
    ):
        self.render_mode = render_mode
        self.core = make_core(scenario, layout, render_mode, options, num_envs=1)
        self.config = self.core.config
        self.max_episode_steps = step_limit(self.core, options)
        self.n_vehicles = self.core.n_vehicles
        self.observation_space = observation_space(self.core)
        self.action_space = gym.spaces.MultiDiscrete([NUM_ACTIONS] * self.n_vehicles)

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Start an episode (``seed`` reseeds the env's generator).

        Raises:
            ConfigError: ``options`` has a key: this env's reset takes none.
        """
        check_reset_options(options, (), "WarehouseEnv")
        super().reset(seed=seed)
        self.core.rngs[0] = self.np_random
        self.core.reset(np.zeros(1, dtype=np.int64))
        info = first_env({"positions": self.core.positions(), "cargo_left": self.core.cargo_left()})
        if self.render_mode == "human":
            self.render()
        return self.core.observe()[0], info

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        action = action_array(action)
        if action.ndim == 0 and self.n_vehicles == 1:
            action = action.reshape(1)
        if action.shape != (self.n_vehicles,):
            raise ActionError(
                f"action must have shape ({self.n_vehicles},), one per vehicle, got {action.shape}"
            )
        rewards, terminated, truncated, terms = self.core.step(action[None])
        info = first_env(step_info(self.core, rewards, terms))
        if terminated[0] or truncated[0]:
            info["metrics"] = first_env(self.core.episode_metrics())
        obs = self.core.observe()[0]
        if self.render_mode == "human":
            self.render()
        return obs, float(rewards[0].mean()), bool(terminated[0]), bool(truncated[0]), info

    @property
    def layout(self) -> Layout:
        """The layout of the current episode (procedural worlds: it changes every reset)."""
        return self.core.layout_of(0)

    def current_layout(self) -> Layout:
        """The episode's instance as a layout: vehicles where they stand, the uncollected cargo.

        This is what a planner needs to solve the episode from here (in ``dynamic`` the
        positions differ at every reset).
        """
        core = self.core
        if isinstance(core, ContinuousCore):
            return self.layout.with_agents(
                core.positions()[0], core.cargo_xy[0][core.alive[0]]
            )
        return self.layout.replace_agents(
            core.positions()[0], core.to_cells(core.cargo_cell[0][core.alive[0]])
        )

    def render(self) -> np.ndarray | str | None:
        if self.render_mode == "rgb_array":
            return render_rgb(self.core)
        if self.render_mode == "ansi":
            return render_ansi(self.core)
        if self.render_mode == "human":
            print(render_ansi(self.core))
        return None
