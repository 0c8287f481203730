"""Drive any warehouse env with a trained policy under a collision shield.

::

    policy = sdrl.load_policy("runs/x/checkpoints/best.pt")
    env = policy.env.make_vec(8)                      # or .make(), or a PettingZoo env
    controller = sdrl.Controller(policy, env, shield="pibt")
    obs, _ = env.reset(seed=0)
    obs, *_ = env.step(controller(obs))               # the shielded joint action

or play whole episodes in one call: ``sdrl.drive(policy, env, shield="pibt", seed=0)``.

The controller turns the policy's logits into preferences over the five actions (the
proposed action first, then the others by probability) and hands them, with the vehicles'
cells, the grid and their goals read from the env's engine
(:class:`warehouse.goals.EngineGoals`), to a shield of :mod:`planners.shield`:

* ``none``: the proposed actions, unchanged (the engine counts their collisions);
* ``naive``: a move that would collide becomes a wait;
* ``pibt``: CS-PIBT with the swap operation, priorities from the time since a vehicle last
  progressed and the policy's confidence; a vehicle with no progress for
  ``fallback.patience`` steps is driven by the planner's shortest-path ranking for
  ``fallback.window`` steps (:mod:`planners.shield.fallback`).

The engine still resolves every step and counts collisions, so a shielded run's zero
collisions is the same zero the planners score.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt
import torch

from planners.shield import (
    FallbackConfig,
    Frame,
    GoalDistances,
    PIBTShield,
    Progress,
    ShieldName,
    naive_shield,
    shield_priorities,
)
from planners.shield.fallback import planner_preferences
from sdrl.deploy.policy import Policy
from sdrl.errors import SdrlError
from sdrl.nn.networks import sample_actions
from warehouse.core import WarehouseCore
from warehouse.geometry import FREE
from warehouse.goals import EngineGoals

PROPOSAL_BONUS = 2.0
"""Added to the proposed action's probability so that it is every vehicle's first choice."""


@dataclass(frozen=True)
class ControllerConfig:
    """How proposals are drawn and shielded."""

    shield: ShieldName = "pibt"
    """none, naive or pibt (:data:`planners.shield.SHIELDS`)."""
    greedy: bool = True
    """Propose the most likely action; False samples it (with the controller's generator)."""
    swap: bool = True
    """pibt: the swap operation for corridors."""
    fallback: FallbackConfig = field(default_factory=FallbackConfig)
    """pibt: when a stuck vehicle is handed to the planner."""


def engine_of(env: Any) -> WarehouseCore:
    """The lattice engine behind a warehouse env face (gymnasium, vector or PettingZoo).

    Raises:
        SdrlError: not a warehouse env, or not on the lattice.
    """
    for candidate in (env, getattr(env, "unwrapped", None), getattr(env, "env", None)):
        core = getattr(candidate, "core", None)
        if isinstance(core, WarehouseCore):
            if core.config.motion != "lattice":
                raise SdrlError("a shield drives lattice envs; this env has motion="
                                f"{core.config.motion!r}")
            return core
    raise SdrlError(f"{type(env).__name__} is not a warehouse env (no engine found)")


class Controller:
    """A policy driving one env under a shield (see the module doc).

    Args:
        policy: the trained policy.
        env: the env it drives (any face; its engine is read, never changed).
        shield: none, naive or pibt (overrides ``config.shield``).
        config: the other options.
        generator: the source of sampled proposals (``config.greedy`` False).
    """

    def __init__(self, policy: Policy, env: Any, shield: ShieldName | None = None,
                 config: ControllerConfig | None = None,
                 generator: torch.Generator | None = None):
        config = config or ControllerConfig()
        if shield is not None:
            config = ControllerConfig(shield, config.greedy, config.swap, config.fallback)
        if not config.greedy and generator is None:
            raise SdrlError("a sampling controller needs generator=torch.Generator()."
                            "manual_seed(s)")
        self.policy, self.config, self.generator = policy, config, generator
        self.core = engine_of(env)
        self.agents: tuple[str, ...] | None = getattr(env, "possible_agents", None)
        self.pibt = PIBTShield(swap=config.swap)
        shape = (self.core.num_envs, self.core.n_vehicles)
        self.progress = Progress(config.fallback, shape)
        self.frames: dict[int, Frame] = {}
        self.goals = EngineGoals(self.core)
        self.altered = 0
        self.decided = 0

    def __call__(self, obs: Any) -> Any:
        """The shielded actions for the env face's observations: an ``(n, obs_dim)`` array
        gives ``(n,)`` actions, ``(B, n, obs_dim)`` gives ``(B, n)``, a PettingZoo dict a
        dict."""
        if isinstance(obs, Mapping):
            if self.agents is None:
                raise SdrlError("a dict of observations needs a PettingZoo env")
            joint = self.joint(np.stack([obs[a] for a in self.agents])[None])[0]
            return {a: int(joint[i]) for i, a in enumerate(self.agents)}
        array = np.asarray(obs, dtype=np.float32)
        if array.ndim == 2:
            return self.joint(array[None])[0]
        return self.joint(array)

    def joint(self, obs: npt.ArrayLike) -> np.ndarray:
        """``(B, n)`` int64 shielded actions for ``(B, n, obs_dim)`` observations."""
        core = self.core
        logits = torch.from_numpy(self.policy.logits(obs).reshape(-1, 5))
        if self.config.greedy or self.generator is None:
            proposed = logits.argmax(-1)
        else:
            proposed = sample_actions(logits, self.generator)
        shape = (core.num_envs, core.n_vehicles)
        actions = proposed.numpy().reshape(shape).astype(np.int64)
        shield = self.config.shield
        if shield == "none":
            chosen = actions
        elif shield == "naive":
            free = np.stack([self._frame(e).free for e in range(core.num_envs)])
            chosen = naive_shield(free, core.padded_cols, core.cell, actions)
        else:
            probs = torch.softmax(logits, -1).numpy().reshape(*shape, 5)
            chosen = self._pibt(actions, probs)
        self.altered += int((chosen != actions).sum())
        self.decided += chosen.size
        return chosen

    def _frame(self, env: int) -> Frame:
        """Env ``env``'s frame, checked at each episode's start (a procedural env may have
        drawn a new layout)."""
        core, known = self.core, self.frames.get(env)
        if known is None or core.steps[env] == 0:
            free = core.static_of(env) == FREE
            if known is None or not np.array_equal(known.free, free):
                self.frames[env] = Frame.from_padded(free, core.padded_cols)
        return self.frames[env]

    def _pibt(self, actions: np.ndarray, probs: np.ndarray) -> np.ndarray:
        """CS-PIBT over every env, with the fallback's handovers."""
        core, progress = self.core, self.progress
        fresh = np.flatnonzero(core.steps == 0)
        progress.reset(fresh)
        view = self.goals.view()
        progress.update(view.goals, view.distance(core.cell))
        preferences = probs.copy()
        np.put_along_axis(preferences, actions[:, :, None], PROPOSAL_BONUS, axis=2)
        handed = progress.handed_over
        priorities = shield_priorities(progress.since, probs.max(axis=2), handed)
        chosen = np.empty_like(actions)
        for e in range(core.num_envs):
            frame = self._frame(e)
            goals = GoalDistances(view.table(e), view.rows[e], core.cells_per_env)
            prefs = preferences[e]
            if handed[e].any():
                moves = core.cell[e][:, None] + frame.moves
                prefs = np.where(handed[e][:, None], planner_preferences(goals.at(moves)),
                                 prefs)
            chosen[e] = self.pibt(frame, core.cell[e], prefs, goals, priorities[e])
        return chosen

    @property
    def handovers(self) -> np.ndarray:
        """``(B,)`` handovers to the planner in each env's current episode."""
        return self.progress.handovers.copy()


def drive(policy: Policy, env: Any, *, shield: ShieldName = "pibt", seed: int | None = None,
          config: ControllerConfig | None = None, max_steps: int | None = None
          ) -> dict[str, Any]:
    """Play one episode of a gymnasium warehouse env (or a PettingZoo parallel env) with
    ``policy`` under ``shield``; returns the env's end-of-episode ``metrics`` with the
    handovers and the share of actions the shield changed."""
    controller = Controller(policy, env, shield, config)
    obs, _ = env.reset(seed=seed)
    limit = max_steps if max_steps is not None else 10**9
    for _ in range(limit):
        obs, _, terminated, truncated, info = env.step(controller(obs))
        if isinstance(info, Mapping) and controller.agents is not None and \
                controller.agents[0] in info:
            info = info[controller.agents[0]]
            terminated = any(terminated.values())
            truncated = any(truncated.values())
        if terminated or truncated:
            metrics = dict(info.get("metrics", {}))
            metrics["handovers"] = int(controller.handovers[0])
            metrics["shield_changed"] = controller.altered / max(controller.decided, 1)
            return metrics
    raise SdrlError(f"the episode did not end within max_steps={max_steps}")
